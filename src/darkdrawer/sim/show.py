"""Pictures of one exploration episode (scene figure, object image, touch traces, video) and
of an object's collision parts."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
from matplotlib.figure import Figure  # a bare Figure draws with Agg: no pyplot, no global backend
from PIL import Image

from darkdrawer.objects import ObjectModel
from darkdrawer.sim import hand, routine, scene
from darkdrawer.sim.render import FigureRenderer, ObjectImager, inset_image, write_video

VIDEO_STRIDE = 4  # control steps per video frame: at 25 frames/s and 0.01 s steps, real time
FIGURE_SIZE = (960, 720)  # px


def plot_touch(touch: np.ndarray, path: Path, title: str = "") -> Path:
    """Plot the 19 touch traces (T, 19) N over the episode with the routine's phases shaded."""
    steps = len(touch)
    fig = Figure(figsize=(11, 9))
    axes = fig.subplots(5, 1, sharex=True)
    groups = (("palm", slice(0, 4)), ("thumb", slice(4, 7)), ("index", slice(7, 10)),
              ("middle", slice(10, 13)), ("ring & pinky", slice(13, 19)))
    t = np.arange(steps)
    for ax, (label, cols) in zip(axes, groups, strict=True):
        for i in range(*cols.indices(len(hand.TOUCH_SENSORS))):
            ax.plot(t, touch[:, i], lw=1.2, label=hand.TOUCH_SENSORS[i].removeprefix("S_"))
        for k, (_, start, end) in enumerate(routine.phase_bounds(steps)):
            if k % 2:
                ax.axvspan(start, end, color="0.93", lw=0)
        ax.set_ylabel(f"{label}\n(N)")
        ax.legend(loc="upper right", fontsize=7, ncol=3, frameon=False)
    for name, start, end in routine.phase_bounds(steps):
        axes[0].text((start + end) / 2, 1.02, name, rotation=60, fontsize=6, ha="left",
                     va="bottom", transform=axes[0].get_xaxis_transform())
    axes[-1].set_xlabel("control step (0.01 s)")
    fig.suptitle(title, y=0.995)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


PART_VIEWS = ((20, -60), (90, -90))  # (elevation, azimuth) deg: a side view and the top


def draw_parts(obj: ObjectModel, path: Path) -> Path:
    """PNG of ``obj``'s convex collision parts, one colour each, from the side and the top."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    fig = Figure(figsize=(8, 4))
    cm = 100 * np.vstack([p.vertices for p in obj.parts])
    lo, hi = cm.min(axis=0), cm.max(axis=0)
    centre, half = (lo + hi) / 2, (hi - lo).max() / 2
    for k, (elev, azim) in enumerate(PART_VIEWS):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        for i, part in enumerate(obj.parts):
            ax.add_collection3d(Poly3DCollection(100 * part.vertices[part.faces], alpha=0.85,
                                                 facecolor=f"C{i % 10}", edgecolor="0.3",
                                                 linewidth=0.2))
        for axis, c in zip("xyz", centre, strict=True):
            getattr(ax, f"set_{axis}lim")(c - half, c + half)
        ax.set_box_aspect((1, 1, 1))
        ax.view_init(elev=elev, azim=azim)
        ax.set_xlabel("x (cm)")
        ax.set_ylabel("y (cm)")
        ax.set_zlabel("z (cm)")
    fig.suptitle(f"{obj.name}: {len(obj.parts)} convex parts, {100 * obj.size:.1f} cm")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    return Path(path)


def show(obj: ObjectModel, out: Path, pose_deg: float = 30.0,
         steps: int = routine.DEFAULT_STEPS) -> dict[str, Path]:
    """Run one episode of ``obj`` at a z-rotation of ``pose_deg`` and write its pictures."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    model = scene.build_model(obj)
    pose = scene.z_rotation(np.deg2rad(pose_deg))
    data = scene.initial_state(model, pose)
    with ObjectImager(model) as imager:
        image = imager.image(pose)
    controls = routine.controls(steps)
    grasp_step = next(e for n, _, e in routine.phase_bounds(steps) if n == "grasp") - 1
    touch = np.empty((steps, model.nsensordata), np.float32)
    frames, figure = [], None
    with FigureRenderer(model, *FIGURE_SIZE) as fig_r, FigureRenderer(model) as vid_r:
        for t, ctrl in enumerate(controls):
            data.ctrl[:] = ctrl
            mujoco.mj_step(model, data)
            touch[t] = data.sensordata
            if t % VIDEO_STRIDE == 0:
                frames.append(inset_image(vid_r.frame(data), image))
            if t == grasp_step:
                figure = fig_r.frame(data)
    paths = {
        "scene": out / "scene.png",
        "image": out / "image.png",
        "touch_plot": out / "touch.png",
    }
    Image.fromarray(figure).save(paths["scene"])
    Image.fromarray(image).save(paths["image"])
    plot_touch(touch, paths["touch_plot"], f"{obj.name}, z-rotation {pose_deg:g} deg")
    paths["video"] = write_video(frames, out / "routine.mp4")
    np.save(out / "touch.npy", touch)
    paths["touch"] = out / "touch.npy"
    return paths
