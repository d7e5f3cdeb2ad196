"""The only place an OpenGL context is created (DESIGN.md §5)."""
from __future__ import annotations

import moderngl

REQUIRED_GL_VERSION = 330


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
    return ctx


def wrap_current_context() -> moderngl.Context:
    """The context current in this thread (a QOpenGLWidget's, inside ``initializeGL``)."""
    try:
        return moderngl.create_context(require=REQUIRED_GL_VERSION)
    except Exception as exc:
        raise GLContextError(f"the current OpenGL context is unusable: {exc}") from exc
