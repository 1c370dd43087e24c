"""darkdrawer: find an object in a dark drawer by touch, given its picture."""

from darkdrawer import _gl

_gl.configure()

__version__ = "0.1.0"
