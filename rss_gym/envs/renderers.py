"""MuJoCo offscreen renderers that are closed before the interpreter exits.

A ``mujoco.Renderer`` left open (an env nobody closed) is otherwise freed during interpreter
shutdown, after the EGL bindings are gone, and prints "Exception ignored in Renderer.__del__"
tracebacks. :func:`open_renderer` registers each renderer, weakly, to be closed at exit.
"""

from __future__ import annotations

import atexit
import weakref

import mujoco

_open: weakref.WeakSet[mujoco.Renderer] = weakref.WeakSet()
_registered = False


def open_renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    """A new ``mujoco.Renderer`` of ``model`` at ``height`` x ``width``, closed at exit if still open."""
    global _registered
    renderer = mujoco.Renderer(model, height, width)
    _open.add(renderer)
    if not _registered:
        # registered after the first renderer, so after mujoco.egl's eglTerminate: exit handlers
        # run last-registered first, and the renderers must close while the display is alive
        atexit.register(_close_open_renderers)
        _registered = True
    return renderer


def _close_open_renderers() -> None:
    for renderer in list(_open):
        renderer.close()
