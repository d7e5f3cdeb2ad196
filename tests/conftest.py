"""Shared fixtures: one EGL context for the session, checked for GL errors around each test.

GL tests skip only where no context can be made; with SKYLIGHT_REQUIRE_GL=1 (set by `make test`
and CI) such a skip becomes a failure, so a broken GL install never passes silently.
"""
from __future__ import annotations

import os

import pytest


@pytest.fixture(scope="session")
def gl_context():
    from render.gpu.context import GLContextError, create_headless_context

    try:
        ctx = create_headless_context()
    except GLContextError as exc:
        if os.environ.get("SKYLIGHT_REQUIRE_GL") == "1":
            pytest.fail(f"SKYLIGHT_REQUIRE_GL=1 but no GL context: {exc}")
        pytest.skip(f"no GL context: {exc}")
    yield ctx
    ctx.release()


@pytest.fixture
def ctx(gl_context):
    """The session context, current, asserting no GL error before and after the test."""
    from render.gpu.context import ensure_current

    ensure_current(gl_context)
    assert gl_context.error == "GL_NO_ERROR"
    yield gl_context
    assert gl_context.error == "GL_NO_ERROR"


@pytest.fixture(scope="module")
def courtyard(gl_context):
    """(scene, renderer) of the courtyard sample, one renderer per test module (a module may
    define its own ``courtyard``: tests/render/analysis/test_grids.py does, without GL)."""
    from render.gpu.renderer import Renderer
    from render.scene import load_scene

    scene = load_scene("sample_scenes/courtyard/scene.toml")
    renderer = Renderer(gl_context, scene)
    yield scene, renderer
    renderer.release()
