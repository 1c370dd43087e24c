"""Headless rendering with MuJoCo's renderer: object images, scene figures, videos."""

from __future__ import annotations

import os
from pathlib import Path

import mujoco
import numpy as np

from darkdrawer.sim import hand, scene

IMAGE_SIZE = 64  # px, the dataset's grayscale object image
VIDEO_SIZE = (640, 480)  # px, videos and env frames (width, height)
VIDEO_FPS = 25  # frames / s of every video
LUMA = np.array([0.299, 0.587, 0.114])  # ITU-R 601 grayscale weights


def _check_gl() -> None:
    """Fail clearly when mujoco was imported before darkdrawer could choose a GL backend."""
    if not os.environ.get("MUJOCO_GL"):
        raise RuntimeError(
            "no headless OpenGL backend: mujoco was imported before darkdrawer. "
            "Import darkdrawer first, or set MUJOCO_GL=egl (or osmesa) in the environment."
        )


def object_only_option() -> mujoco.MjvOption:
    """Visual option showing only object geoms: no hand, no sites, no floor."""
    opt = mujoco.MjvOption()
    opt.geomgroup[:] = 0
    opt.geomgroup[scene.OBJECT_GEOM_GROUP] = 1
    opt.sitegroup[:] = 0
    return opt


def figure_option(show_sites: bool = True) -> mujoco.MjvOption:
    """Visual option for figures: hand, object, floor, and (optionally) the touch sites."""
    opt = mujoco.MjvOption()
    for g in (0, hand.HAND_GEOM_GROUP, scene.OBJECT_GEOM_GROUP, scene.FLOOR_GROUP):
        opt.geomgroup[g] = 1
    opt.sitegroup[:] = 0
    opt.sitegroup[hand.SITE_GROUP] = int(show_sites)
    return opt


def to_gray(rgb: np.ndarray) -> np.ndarray:
    """Grayscale of an RGB image: (..., H, W, 3) uint8 -> (..., H, W) uint8."""
    return np.clip(np.rint(rgb.astype(np.float32) @ LUMA.astype(np.float32)), 0, 255).astype(
        np.uint8
    )


class _Renderer:
    """A MuJoCo renderer of ``height`` x ``width`` px; close() or a ``with`` block frees its GL."""

    def __init__(self, model: mujoco.MjModel, height: int, width: int):
        _check_gl()
        self._renderer = mujoco.Renderer(model, height, width)

    def close(self) -> None:
        """Release the GL context."""
        self._renderer.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class ObjectImager(_Renderer):
    """Renders the 64x64 grayscale image of the object alone from the fixed image camera."""

    def __init__(self, model: mujoco.MjModel, size: int = IMAGE_SIZE):
        super().__init__(model, size, size)
        self._option = object_only_option()
        self._data = mujoco.MjData(model)
        self._model = model
        self._pose = self._data.joint(scene.OBJECT_JOINT).qpos  # a view into data.qpos

    def image(self, pose: np.ndarray) -> np.ndarray:
        """Image of the object in ``pose`` (w, x, y, z): (size, size) uint8."""
        self._pose[:] = pose
        mujoco.mj_kinematics(self._model, self._data)
        mujoco.mj_camlight(self._model, self._data)
        self._renderer.update_scene(self._data, scene.IMAGE_CAMERA, scene_option=self._option)
        return to_gray(self._renderer.render())


class FigureRenderer(_Renderer):
    """Renders RGB frames of the whole scene for figures and videos."""

    def __init__(self, model: mujoco.MjModel, width: int = VIDEO_SIZE[0],
                 height: int = VIDEO_SIZE[1],
                 camera: str = scene.SCENE_CAMERA, show_sites: bool = True):
        super().__init__(model, height, width)
        self._option = figure_option(show_sites)
        self._camera = camera

    def frame(self, data: mujoco.MjData) -> np.ndarray:
        """One frame of ``data``: (height, width, 3) uint8."""
        self._renderer.update_scene(data, self._camera, scene_option=self._option)
        return self._renderer.render().copy()


def write_video(frames: list[np.ndarray], path: Path, fps: int = VIDEO_FPS) -> Path:
    """Write RGB frames (H, W, 3) uint8 to an MP4 (ffmpeg) or, failing that, a GIF; return it."""
    import imageio.v2 as imageio

    path = Path(path)
    try:
        mp4 = path.with_suffix(".mp4")
        with imageio.get_writer(mp4, fps=fps, codec="libx264", quality=7,
                                macro_block_size=8) as writer:
            for frame in frames:
                writer.append_data(frame)
        return mp4
    except (ImportError, OSError, RuntimeError):  # no ffmpeg here: a GIF always works
        gif = path.with_suffix(".gif")
        imageio.mimsave(gif, frames, duration=1000 / fps, loop=0)
        return gif


INSET = 128  # px, the object image drawn into a video's corner


def inset_image(frame: np.ndarray, image: np.ndarray) -> np.ndarray:
    """The frame (H, W, 3) with the 64x64 grayscale image, enlarged and framed, top right."""
    big = np.kron(image, np.ones((INSET // image.shape[0],) * 2, np.uint8))
    out = frame.copy()
    out[6:INSET + 14, -INSET - 14:-6] = 255
    out[10:INSET + 10, -INSET - 10:-10] = big[..., None]
    return out
