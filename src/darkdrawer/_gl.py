"""Choose MuJoCo's OpenGL backend in one place, before ``mujoco`` is first imported."""

import ctypes.util
import os
import sys


def configure() -> str:
    """Set ``MUJOCO_GL`` (EGL, else OSMesa) unless the user chose one; return the backend name.

    Mesa's software rasterizer draws in the calling thread unless the user set
    ``LP_NUM_THREADS``: its worker threads halve the cost of a 640x480 frame at best, double
    that of a 64x64 object image (the datasets' images), and take cores from the physics."""
    os.environ.setdefault("LP_NUM_THREADS", "0")
    chosen = os.environ.get("MUJOCO_GL")
    if chosen or "mujoco" in sys.modules:
        return chosen or ""
    backend = "egl" if ctypes.util.find_library("EGL") else "osmesa"
    os.environ["MUJOCO_GL"] = backend
    os.environ.setdefault("PYOPENGL_PLATFORM", backend)
    return backend
