"""The Analysis panel driven through its widgets under Xvfb, on the real GL stack.

A work-plane grid placed and computed in the GUI equals ``render.analysis.results.compute_grid`` run
headless and ``skylight df --settings FILE`` with the same settings; its dots are drawn on the
displayed image where the renderer's camera puts them; errors are shown and the window lives on.
Small settings (Δ = 15°, 256² shadow maps, 160×120 images) keep this fast.
"""
from __future__ import annotations

import csv

import numpy as np
import pytest
from PySide6.QtCore import Qt

from app.gui import DEFAULT_SCENE
from tests.support import REPO_ROOT
from tests.support.gui import small_settings
from ui.viewport import release_current_egl

ROOT = REPO_ROOT
OPEN_GROUND = ROOT / "sample_scenes" / "open_ground"


def compute(qtbot, gui, *, quantity="daylight_factor", height=0.85, spacing=5.0, target=None, wall_margin=0.0):
    panel = gui.window.analysis_panel
    panel.set_quantity(quantity)
    panel.height.setValue(height)
    panel.spacing.setValue(spacing)
    panel.wall_margin.setValue(wall_margin)
    if target is not None:
        panel.target.setValue(target)
    errors = gui.window.error_count
    qtbot.mouseClick(panel.compute, Qt.MouseButton.LeftButton)   # synchronous: computes on the click
    return gui.window.error_count > errors


def read_csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_open_ground_daylight_factor_is_100_percent(make_gui, qtbot):
    gui = make_gui(small_settings(), OPEN_GROUND)
    assert gui.settings.sky.model == "cie" and gui.settings.sky.parameters["cie_type"] == 1
    assert not compute(qtbot, gui, spacing=50.0), gui.window.last_error
    state = gui.grid_state
    assert len(state.grid) == 16 and state.statistics.unit == "%"
    np.testing.assert_allclose(state.values, 100.0, rtol=5e-3)
    text = gui.window.analysis_panel.statistics.text()
    assert "daylight factor (sky component only: no reflected light) [%]" in text
    for label in ("mean", "minimum", "median", "uniformity (min/mean)", "share >= 2.00%"):
        assert label in text
    mean_line = next(line for line in text.splitlines() if line.startswith("mean"))
    assert float(mean_line.split()[-1].rstrip("%")) == pytest.approx(100.0, abs=0.5)
    assert gui.window.analysis_panel.export.isEnabled()
    # the sensors are drawn as dots on the shown image, in the display's false colour
    from app.pipeline import view_images

    cols, rows, _ = gui.grid_pixels
    assert len(cols) > 0
    plain, _ = view_images(gui.last_result, gui.settings)
    assert gui.viewport.image.shape == plain.shape and (gui.viewport.image != plain).any()   # dark rings
    # the ground's colour: DF 100 % × the view sky's unobstructed horizontal lux is the ground's E
    # (to the rounding of the two `bits` sums: one colour level)
    np.testing.assert_allclose(gui.viewport.image[rows, cols].astype(int), plain[rows, cols].astype(int), atol=1)
    qtbot.mouseClick(gui.window.analysis_panel.clear, Qt.MouseButton.LeftButton)
    assert gui.grid_state is None and gui.grid_pixels is None
    assert "No grid" in gui.window.analysis_panel.statistics.text()


@pytest.mark.slow
def test_courtyard_grid_equals_headless_compute_grid(make_gui, qtbot, gl_context):
    from app.pipeline import build_inputs, view_images
    from render.analysis.placement import work_plane_grid
    from render.analysis.results import compute_grid
    from render.gpu.renderer import Renderer
    from render.output.colour_scale import resolve_range
    from render.output.false_colour import false_colour

    gui = make_gui()
    shown_before = gui.viewport.image.copy()
    assert not compute(qtbot, gui, quantity="illuminance", height=0.8, spacing=5.0, target=1000.0), \
        gui.window.last_error
    state = gui.grid_state
    assert state.statistics.unit == "lx" and "share >= 1000.0 lx" in gui.window.analysis_panel.statistics.text()
    with gl_context:
        scene = gui.scene
        rs = gui.settings.render_settings()
        inputs = build_inputs(gui.settings, scene)
        renderer = Renderer(gl_context, scene, rs)
        try:
            reference = compute_grid(renderer, work_plane_grid(scene, 0.8, 5.0), inputs.elements, inputs.sun, rs,
                                     refined=gui.settings.refined_sky_elements(inputs.model))
        finally:
            renderer.release()
    release_current_egl()
    assert len(reference.grid) == len(state.grid) == 16
    np.testing.assert_allclose(state.grid.points, reference.grid.points)
    # wiring, not accuracy: the GUI refines its grid as the headless path does (tests/app/test_cli_grid.py checks the accuracy)
    np.testing.assert_allclose(state.values, reference.illuminance, rtol=1e-6)
    assert "edge refinement" in state.result.plan.format()

    # the projection is the renderer's: a surface point seen at a pixel projects back onto that pixel
    result = gui.last_result
    r, c = np.nonzero(result.mask)
    pick = np.linspace(0, len(r) - 1, 25).astype(int)
    h, w = result.illuminance.shape
    cols, rows, inside = gui.project_points(result.positions[r[pick], c[pick]], gui.settings, w, h)
    assert inside.all()
    np.testing.assert_allclose(cols, c[pick] + 0.5, atol=0.6)
    np.testing.assert_allclose(rows, r[pick] + 0.5, atol=0.6)

    # dots: the visible sensors at their pixels, coloured with the Display range of the image
    cols, rows, index = gui.grid_pixels
    assert 0 < len(index) <= 16
    fc = resolve_range(gui.settings.false_colour_settings(), result.illuminance, result.mask)
    expected = false_colour(state.result.illuminance[index][None, :], np.ones((1, len(index)), bool), fc)[0]
    np.testing.assert_array_equal(gui.viewport.image[rows, cols], expected)
    plain, _ = view_images(result, gui.settings)
    np.testing.assert_array_equal(plain, shown_before)
    assert (gui.viewport.image != plain).any()
    # a changed colour range re-colours the dots without recomputing
    gui.window.display_panel.auto.setChecked(False)
    gui.window.display_panel.hi.setValue(50000.0)
    assert gui.grid_state is state
    fc = resolve_range(gui.settings.false_colour_settings(), result.illuminance, result.mask)
    expected = false_colour(state.result.illuminance[index][None, :], np.ones((1, len(index)), bool), fc)[0]
    np.testing.assert_array_equal(gui.viewport.image[rows, cols], expected)


@pytest.mark.slow
def test_the_daylight_factor_is_taken_under_the_cie_overcast_sky_whatever_the_view_shows(make_gui, qtbot, gl_context):
    """The view under a uniform sky: the Analysis panel's daylight factor is still the CIE overcast
    sky's (the headless compute_grid under cie-overcast), not the uniform sky's ratio, which is
    smaller in the court (a uniform sky is brighter low down, where the court's walls cut it off)."""
    from app.pipeline import build_inputs
    from render.analysis.outdoor import drop_outdoor
    from render.analysis.placement import work_plane_grid
    from render.analysis.results import compute_grid
    from render.gpu.renderer import Renderer
    from sky_models.registry import create_sky_model

    gui = make_gui()
    gui.window.sky_panel.set_model("uniform")
    qtbot.waitUntil(gui.up_to_date, timeout=60_000)
    assert gui.settings.sky.model == "uniform"
    assert not compute(qtbot, gui, quantity="daylight_factor", height=0.8, spacing=5.0), gui.window.last_error
    state = gui.grid_state
    assert "CIE standard overcast" in gui.window.analysis_panel.statistics.text()
    with gl_context:
        scene, rs = gui.scene, gui.settings.render_settings()
        grid, _, _ = drop_outdoor(scene, work_plane_grid(scene, 0.8, 5.0))
        renderer = Renderer(gl_context, scene, rs)
        try:
            df = {}
            for name, model in (("overcast", create_sky_model("cie-overcast", diffuse_illuminance=10000.0)),
                                ("uniform", build_inputs(gui.settings, scene).model)):
                df[name] = compute_grid(renderer, grid, gui.settings.sky_elements(model), None, rs,
                                        refined=gui.settings.refined_sky_elements(model)).daylight_factor
        finally:
            renderer.release()
    release_current_egl()
    np.testing.assert_allclose(state.values, df["overcast"], rtol=1e-6)
    assert 0 < np.mean(df["uniform"]) < 0.95 * np.mean(df["overcast"])
    # the dots: DF × the view sky's unobstructed horizontal illuminance, π L for the uniform sky
    luminance = gui.settings.sky.parameters["luminance"]
    assert state.view_unobstructed == pytest.approx(np.pi * luminance, rel=1e-3)
    np.testing.assert_allclose(state.overlay_lux(), state.values / 100.0 * state.view_unobstructed, rtol=1e-12)


@pytest.mark.slow
def test_the_daylight_factor_does_not_need_the_views_sky_to_work(make_gui, qtbot):
    """A Perez view at midnight cannot render (its sun is below the horizon); the daylight factor,
    under its own overcast sky, is computed all the same (its dots then take the overcast lux)."""
    from PySide6.QtCore import QTime

    gui = make_gui()
    gui.window.sky_panel.set_model("perez")
    sun = gui.window.sun_panel
    sun.source.setCurrentIndex(sun.source.findData("site"))
    errors = gui.window.error_count
    sun.when.setTime(QTime(0, 0))
    qtbot.waitUntil(lambda: gui.window.error_count > errors and not gui.busy and not gui.timer.isActive(),
                    timeout=60_000)
    assert "below the horizon" in gui.window.last_error
    assert not compute(qtbot, gui, quantity="daylight_factor", height=0.8, spacing=5.0), gui.window.last_error
    state = gui.grid_state
    assert len(state.grid) == 16 and state.view_unobstructed is None
    assert np.all((state.values > 0) & (state.values < 100))
    np.testing.assert_allclose(state.overlay_lux(), state.result.sky_illuminance)


@pytest.mark.parametrize("height, spacing, message", [
    (0.85, 0.0, "spacing must be > 0 m, got 0 m"),
    (50.0, 5.0, "is above the model's top"),
])
@pytest.mark.slow
def test_bad_grid_shows_an_error_and_the_window_survives(make_gui, qtbot, height, spacing, message):
    gui = make_gui()
    assert compute(qtbot, gui, height=height, spacing=spacing)
    assert "Grid failed" in gui.window.last_error and message in gui.window.last_error
    assert message in gui.window.analysis_panel.statistics.text()
    assert gui.grid_state is None and not gui.window.analysis_panel.export.isEnabled()
    assert not gui.busy and gui.window.isVisible()
    assert not compute(qtbot, gui, spacing=5.0), gui.window.last_error    # and it still works
    assert len(gui.grid_state.grid) == 16


@pytest.mark.slow
def test_export_writes_the_files_of_skylight_df(make_gui, qtbot, tmp_path):
    from app.cli import main

    gui = make_gui()
    assert not compute(qtbot, gui, quantity="daylight_factor", height=0.8, spacing=5.0, wall_margin=3.0), \
        gui.window.last_error
    state = gui.grid_state
    assert state.grid.excluded_margin > 0 and "within 3 m of a wall dropped" in state.grid.describe()
    out = tmp_path / "gui"
    assert gui.export_grid(out), gui.window.last_error
    assert sorted(p.name for p in out.iterdir()) == ["df.csv", "df.png", "df.vtp"]
    rows = read_csv(out / "df.csv")
    df = np.array([float(r["df_sky_component_pct"]) for r in rows])
    np.testing.assert_allclose(df, state.values, rtol=1e-5, atol=1e-5)
    assert df.mean() == pytest.approx(state.statistics.mean, rel=1e-5)
    assert f"{state.statistics.mean:.2f}%" in gui.window.analysis_panel.statistics.text()
    # the same files as `skylight df --settings FILE --out DIR` with the GUI's settings
    settings_file = tmp_path / "gui.json"
    assert gui.save_settings(settings_file)
    cli = tmp_path / "cli"
    assert main(["df", str(DEFAULT_SCENE), "--settings", str(settings_file), "--plane", "0.8", "--spacing", "5",
                 "--wall-margin", "3", "--out", str(cli)]) == 0
    release_current_egl()                                     # the CLI's headless context, before Qt's GLX
    assert sorted(p.name for p in cli.iterdir()) == ["df.csv", "df.png", "df.vtp"]
    from PIL import Image

    with Image.open(out / "df.png") as a, Image.open(cli / "df.png") as b:    # the same caption
        assert a.text["skylight_caption"] == b.text["skylight_caption"]
        assert "sky: cie-overcast (diffuse_illuminance 10000 lx)" in a.text["skylight_caption"]
    cli_rows = read_csv(cli / "df.csv")
    assert list(cli_rows[0]) == list(rows[0])
    np.testing.assert_allclose([[float(r[k]) for k in "xyz"] for r in cli_rows],
                               [[float(r[k]) for k in "xyz"] for r in rows], atol=1e-6)
    np.testing.assert_allclose([float(r["df_sky_component_pct"]) for r in cli_rows], df, rtol=0.01)
    # a bad folder is reported in words (not an errno), the window lives on
    (tmp_path / "file").write_text("x")
    assert not gui.export_grid(tmp_path / "file")
    assert f"Export failed: {tmp_path / 'file'}: exists and is not a folder" == gui.window.last_error
    # a picture path taken by a folder: refused before anything is written
    taken = tmp_path / "taken"
    (taken / "df.png").mkdir(parents=True)
    assert not gui.export_grid(taken)
    assert "it is a directory" in gui.window.last_error and sorted(p.name for p in taken.iterdir()) == ["df.png"]


def test_a_sensor_nearer_than_any_geometry_is_still_in_view(make_gui):
    """The near plane is fitted to the nearest face; a work-plane sensor between the eye and the
    floor is not geometry, and must not be depth-clipped out of the dots."""
    from app.settings import CameraSettings

    settings = small_settings()
    settings.camera = CameraSettings(position=[0.0, 0.0, 1.6], target=[0.0, 10.0, 0.0])
    gui = make_gui(settings, OPEN_GROUND)
    cols, rows, inside = gui.project_points(np.array([[0.0, 1.0, 1.45], [0.0, -1.0, 1.0]]), gui.settings, 160, 120)
    assert inside.tolist() == [True, False]          # ahead of the eye: in view; behind it: not
    assert 0 <= cols[0] < 160 and 0 <= rows[0] < 120


@pytest.mark.slow
def test_a_grid_goes_out_of_date_when_its_inputs_change(make_gui, qtbot):
    """After a sky, sun or accuracy edit the read-out says its values are the old inputs' and
    offers no export; a camera move does not (the grid does not depend on it); computing again
    clears the mark. The illuminance grid says what it summed: the sky alone when no sun ran."""
    gui = make_gui()
    panel = gui.window.analysis_panel
    assert not compute(qtbot, gui, quantity="illuminance", spacing=5.0), gui.window.last_error
    assert panel.export.isEnabled() and "illuminance (sky) [lx]" in panel.statistics.text()
    gui.fit_view()
    assert panel.export.isEnabled() and not panel.statistics.text().startswith("⚠")
    gui.window.sky_panel.set_model("uniform")
    assert panel.statistics.text().startswith("⚠ out of date") and not panel.export.isEnabled()
    assert not compute(qtbot, gui, quantity="illuminance", spacing=5.0), gui.window.last_error
    assert panel.export.isEnabled() and not panel.statistics.text().startswith("⚠")
