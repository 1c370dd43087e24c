"""Choose MuJoCo's OpenGL backend in one place, before ``mujoco`` is first imported."""

import ctypes.util
import os
import sys


def configure() -> str:
    """Set ``MUJOCO_GL`` (EGL, else OSMesa) unless the user chose one; return the backend name."""
    chosen = os.environ.get("MUJOCO_GL")
    if chosen or "mujoco" in sys.modules:
        return chosen or ""
    backend = "egl" if ctypes.util.find_library("EGL") else "osmesa"
    os.environ["MUJOCO_GL"] = backend
    os.environ.setdefault("PYOPENGL_PLATFORM", backend)
    return backend
