"""Headless rendering with MuJoCo's renderer: object images, scene figures, videos."""

from __future__ import annotations

import atexit
import copy
import os
import threading
from pathlib import Path

import mujoco
import numpy as np

from darkdrawer.sim import hand, scene

IMAGE_SIZE = 64  # px, the dataset's grayscale object image
VIDEO_SIZE = (640, 480)  # px, videos and env frames (width, height)
VIDEO_FPS = 25  # frames / s of every video
X264_PRESET = "veryfast"  # measured on 500 frames: half x264's default's time, the same size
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


def _meshes_only(model: mujoco.MjModel) -> bool:
    """Whether a GL context holds nothing of ``model`` but its meshes and model-wide settings
    (no textures, height fields or skins)."""
    return model.ntex == 0 and model.nhfield == 0 and model.nskin == 0


class ObjectImager:
    """Renders the 64x64 grayscale image of the object alone from the fixed image camera, as
    mujoco.Renderer would; ``use`` moves it to another model in the same GL context (a GL
    context and its compiled state cost more than a unit's images); close() or a ``with``
    block frees it. Use it in the thread that made it."""

    def __init__(self, model: mujoco.MjModel, size: int = IMAGE_SIZE):
        _check_gl()
        self._gl = mujoco.GLContext(size, size)
        self._rect = mujoco.MjrRect(0, 0, size, size)
        self._option = object_only_option()
        self._context = None
        self.use(model)

    def use(self, model: mujoco.MjModel) -> None:
        """Render ``model`` from now on (its meshes uploaded to this context)."""
        size = self._rect.width
        if size > min(model.vis.global_.offwidth, model.vis.global_.offheight):
            raise ValueError(f"image size {size} px exceeds the model's offscreen buffer")
        self._gl.make_current()
        if self._context is not None and _meshes_only(model) and model.nmesh <= self._meshes:
            # the scene differs from the last one in its object's meshes alone: upload those
            # into the context's mesh slots (a new context costs more than a unit's images)
            for mesh in range(model.nmesh):
                mujoco.mjr_uploadMesh(model, self._context, mesh)
        else:
            if self._context is not None:
                self._context.free()
            # the offscreen buffer only as large as the image: every render clears all of it,
            # and the scene's own (sized for videos) costs more to clear than to draw into
            small = copy.copy(model)
            small.vis.global_.offwidth = small.vis.global_.offheight = size
            self._context = mujoco.MjrContext(small, mujoco.mjtFontScale.mjFONTSCALE_150.value)
            self._meshes = model.nmesh if _meshes_only(model) else -1
            mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._context)
        # room for every geom the object-only option can show (mujoco.Renderer's 10,000
        # cost ~17 ms of allocation per model, more than rendering a unit's images)
        self._scene = mujoco.MjvScene(model, maxgeom=model.ngeom + 1)
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._camera.fixedcamid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA,
                                                    scene.IMAGE_CAMERA)
        self._model, self._data = model, mujoco.MjData(model)
        self._pose = self._data.joint(scene.OBJECT_JOINT).qpos  # a view into data.qpos
        self._rgb = np.empty((size, size, 3), np.uint8)

    @property
    def model(self) -> mujoco.MjModel:
        """The model it renders now."""
        return self._model

    def image(self, pose: np.ndarray) -> np.ndarray:
        """Image of the object in ``pose`` (w, x, y, z): (size, size) uint8."""
        self._pose[:] = pose
        mujoco.mj_kinematics(self._model, self._data)
        mujoco.mj_camlight(self._model, self._data)
        mujoco.mjv_updateScene(self._model, self._data, self._option, None, self._camera,
                               mujoco.mjtCatBit.mjCAT_ALL.value, self._scene)
        if self._scene.ngeom > self._model.ngeom:
            raise RuntimeError("the object image's scene overflowed its geoms")
        self._gl.make_current()
        mujoco.mjr_render(self._rect, self._scene, self._context)
        mujoco.mjr_readPixels(self._rgb, None, self._rect, self._context)
        return to_gray(self._rgb[::-1])  # GL's rows run bottom-up

    def images(self, poses: np.ndarray) -> np.ndarray:
        """Images of the object in each pose (k, 4): (k, size, size) uint8, one new array."""
        out = np.empty((len(poses), self._rect.height, self._rect.width), np.uint8)
        for image, pose in zip(out, poses, strict=True):
            image[:] = self.image(pose)
        return out

    def close(self) -> None:
        """Release the GL context."""
        if self._context is not None:
            self._gl.make_current()
            self._context.free()
            self._gl.free()
        self._context = None

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class Imagers:
    """One ObjectImager, made on first use and moved to each new model (its GL context lives in
    the thread using it); close() frees it."""

    def __init__(self):
        self.imager = None

    def imager_for(self, model: mujoco.MjModel) -> ObjectImager:
        """The imager, moved to ``model``."""
        if self.imager is None:
            self.imager = ObjectImager(model)
        elif model is not self.imager.model:
            self.imager.use(model)
        return self.imager

    def images(self, model: mujoco.MjModel, poses: np.ndarray) -> np.ndarray:
        """Object images of ``model`` in ``poses`` (k, 4): (k, 64, 64) uint8."""
        return self.imager_for(model).images(poses)

    def close(self) -> None:
        """Release the imager's GL context."""
        if self.imager is not None:
            self.imager.close()
        self.imager = None


_THREAD = threading.local()  # each thread's Imagers (a GL context is used where it was made)


def thread_imager(model: mujoco.MjModel) -> ObjectImager:
    """This thread's ObjectImager, moved to ``model``: kept for the thread's life (the main
    thread's closed at exit), since a new GL context and its first render cost more than a
    handful of images (an env's reset)."""
    imagers = getattr(_THREAD, "imagers", None)
    fresh = imagers is None
    if fresh:
        imagers = _THREAD.imagers = Imagers()
    imager = imagers.imager_for(model)
    if fresh and threading.current_thread() is threading.main_thread():
        atexit.register(imagers.close)  # after the GL backend's own handler: runs before it
    return imager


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
        with imageio.get_writer(mp4, fps=fps, codec="libx264", quality=7, macro_block_size=8,
                                ffmpeg_params=["-preset", X264_PRESET]) as writer:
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
