"""Headless rendering: EGL where the machine has it, else OSMesa, unless the user chose."""

import subprocess
import sys

CONFIGURE = ("import ctypes.util, os\n"
             "found = ctypes.util.find_library\n"
             "ctypes.util.find_library = lambda name: {egl} if name == 'EGL' else found(name)\n"
             "from darkdrawer import _gl\n"
             "print(_gl.configure(), os.environ['MUJOCO_GL'], os.environ['PYOPENGL_PLATFORM'])")


def _configure(env: dict, egl: str) -> list[str]:
    """What _gl.configure chooses in a fresh interpreter (before mujoco is imported)."""
    run = subprocess.run([sys.executable, "-c", CONFIGURE.format(egl=egl)], env=env,
                         capture_output=True, text=True, check=True)
    return run.stdout.split()


def _env(**extra) -> dict:
    import os

    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    return {**env, **extra}


def test_egl_where_there_is_egl_else_osmesa():
    assert _configure(_env(), "'libEGL.so.1'") == ["egl", "egl", "egl"]
    assert _configure(_env(), "None") == ["osmesa", "osmesa", "osmesa"]


def test_the_users_choice_is_kept():
    assert _configure(_env(MUJOCO_GL="osmesa", PYOPENGL_PLATFORM="osmesa"),
                      "'libEGL.so.1'") == ["osmesa", "osmesa", "osmesa"]
