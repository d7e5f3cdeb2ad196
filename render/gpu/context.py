"""The only place an OpenGL context is created (docs/design.md §5)."""
from __future__ import annotations

import weakref

import moderngl

REQUIRED_GL_VERSION = 330


# Contexts this module created headless: other GL users in the same process (VTK's EGL window,
# Qt widgets) can make their own context current, so these are made current again before use.
_HEADLESS: "weakref.WeakSet[moderngl.Context]" = weakref.WeakSet()


class GLContextError(RuntimeError):
    """No usable OpenGL context could be made."""


def create_headless_context() -> moderngl.Context:
    """A standalone EGL context (Mesa llvmpipe on CPU machines, the GPU where one exists)."""
    try:
        ctx = moderngl.create_standalone_context(backend="egl", require=REQUIRED_GL_VERSION)
    except Exception as exc:  # moderngl raises plain Exception subclasses here
        raise GLContextError(
            f"no OpenGL {REQUIRED_GL_VERSION // 100}.{REQUIRED_GL_VERSION // 10 % 10} context through EGL: {exc}. "
            "Install Mesa's EGL (Debian: libegl1 libegl-mesa0 libgl1-mesa-dri)."
        ) from exc
    _HEADLESS.add(ctx)
    return ctx


def ensure_current(ctx: moderngl.Context) -> None:
    """Make a headless context current again (a no-op for a context owned by a Qt widget)."""
    if ctx in _HEADLESS:
        ctx.__enter__()


def wrap_current_context() -> moderngl.Context:
    """The context current in this thread (a QOpenGLWidget's, inside ``initializeGL``)."""
    try:
        return moderngl.create_context(require=REQUIRED_GL_VERSION)
    except Exception as exc:
        raise GLContextError(f"the current OpenGL context is unusable: {exc}") from exc
