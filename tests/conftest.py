"""Shared fixtures: one EGL context for the session, checked for GL errors around each test.

Without a GL context the GL tests fail, so a broken GL install never passes silently; on a machine
known to have none, SKYLIGHT_ALLOW_NO_GL=1 turns those failures into skips (SKYLIGHT_REQUIRE_GL=1,
set by `make test` and CI, never allows them).
"""
from __future__ import annotations

import os

import pytest

GL_FIXTURES = {"gl_context", "ctx"}
QT_FIXTURES = {"qtbot", "qapp", "make_gui"}


def pytest_collection_modifyitems(items):
    """Mark what each test needs, from the fixtures it uses (directly or through others): ``gl``
    (an OpenGL context) and ``qt`` (Qt widgets). ``slow`` is marked by hand on the tests that take
    ten seconds or more on two llvmpipe cores. ``make test`` runs them all; a quick subset:
    ``pytest -m "not slow"``; the GPU or the widget tests alone: ``-m gl``, ``-m qt``."""
    for item in items:
        used = set(getattr(item, "fixturenames", ()))
        if used & GL_FIXTURES:
            item.add_marker(pytest.mark.gl)
        if used & QT_FIXTURES:
            item.add_marker(pytest.mark.qt)


@pytest.fixture(scope="session")
def gl_context():
    from render.gpu.context import GLContextError, create_headless_context

    try:
        ctx = create_headless_context()
    except GLContextError as exc:
        if os.environ.get("SKYLIGHT_ALLOW_NO_GL") == "1" and os.environ.get("SKYLIGHT_REQUIRE_GL") != "1":
            pytest.skip(f"no GL context (SKYLIGHT_ALLOW_NO_GL=1): {exc}")
        pytest.fail(f"no GL context: {exc} (set SKYLIGHT_ALLOW_NO_GL=1 to skip the GL tests instead)")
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
