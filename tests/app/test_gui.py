"""The Qt application driven through its widgets under Xvfb (pytest-xvfb), on the real GL stack.

Assertions are on rendered illuminance (the last RenderResult, the viewport's framebuffer),
compared with the headless CLI paths (``skylight probe`` / ``skylight render``), never on
widget state alone. Images are small (160×120, Δ = 15°, 256² shadow maps) to keep this fast.
"""
from __future__ import annotations

import math
import os
import re
import subprocess
import sys

import numpy as np
import pytest
from PySide6.QtCore import QDate, QPoint, Qt, QTime
from PySide6.QtWidgets import QMessageBox

from app.gui import DEFAULT_SCENE, GuiApp
from app.settings import Settings
from tests.support import REPO_ROOT
from tests.support.gui import TIMEOUT_MS, small_settings
from ui.viewport import release_current_egl

ROOT = REPO_ROOT


def settle(qtbot, gui):
    """Wait for the fine render of every edit; fail at once on an error shown in the window."""
    errors = gui.window.error_count
    qtbot.waitUntil(lambda: gui.up_to_date() or (gui.window.error_count > errors and not gui.busy), timeout=TIMEOUT_MS)
    assert gui.window.error_count == errors, gui.window.last_error
    return gui.last_result


def lit(result) -> np.ndarray:
    return result.illuminance[result.mask]


def test_window_shows_the_courtyard_in_false_colour(make_gui, qtbot):
    gui = make_gui()
    w = gui.window
    assert set(w.docks) >= {"Sky", "Sun", "Accuracy", "Display", "Effect plan"}
    result = gui.last_result
    assert result.illuminance.shape == (120, 160)
    assert result.mask.any() and (lit(result) > 0).all()
    # CIE overcast (type 1) by default; the plan is shown before rendering
    assert gui.settings.sky.model == "cie" and gui.settings.sky.parameters["cie_type"] == 1
    assert "Effect plan" in w.plan_panel.text.toPlainText()
    assert "error bound" in w.accuracy_panel.plan_label.text()
    assert w.accuracy_panel.time_label.text().endswith(" s")
    # the viewport's framebuffer shows the display image (false colour + legend)
    frame = gui.viewport.grabFramebuffer()
    image = gui.viewport.image
    assert image.shape[1] > 160  # legend beside the render
    rows, cols = np.nonzero(result.mask)
    k = len(rows) // 2
    p = gui.viewport.pixel_to_widget(cols[k], rows[k]) * gui.viewport.devicePixelRatioF()
    c = frame.pixelColor(p)
    assert np.allclose([c.red(), c.green(), c.blue()], image[rows[k], cols[k]], atol=40)
    # The image's edges show its own edge rows and columns (not blended with the opposite edge).
    x0, y0, w, h = gui.viewport.image_rect()
    ratio = gui.viewport.devicePixelRatioF()
    ih, iw = image.shape[:2]
    edges = [(math.ceil(y0 * ratio), 0), (math.floor((y0 + h) * ratio) - 1, ih - 1)]
    checked = 0
    for col in range(0, iw, 7):
        for y, row in edges:
            if np.abs(image[0, col].astype(int) - image[ih - 1, col].astype(int)).max() < 80:
                continue        # both edges alike here: a blend would not show
            c = frame.pixelColor(int((x0 + (col + 0.5) * w / iw) * ratio), y)
            assert np.allclose([c.red(), c.green(), c.blue()], image[row, col], atol=40), (col, y, row)
            checked += 1
    assert checked >= 10


def test_sky_parameter_scales_illuminance(make_gui, qtbot):
    gui = make_gui()
    before = lit(gui.last_result)
    editors = gui.window.sky_panel.editors
    name = next(n for n in ("diffuse_illuminance", "zenith_luminance") if n in editors)
    editor = editors[name]
    assert "[" in gui.window.sky_panel.form.labelForField(editor).text()  # unit in the label
    assert editor.toolTip()
    editor.setValue(editor.value() * 2.0)
    after = lit(settle(qtbot, gui))
    np.testing.assert_allclose(after, 2.0 * before, rtol=2e-3, atol=1.0)
    # The same distribution at twice its level: the sky's sum is scaled, no shadow map or pass drawn.
    stats = gui.last_result.stats
    assert stats.sky_rescaled and stats.shadow_maps_drawn == 0 and stats.element_passes == 0
    assert "sky's sum scaled" in gui.window.message.text()


def test_sky_model_choice_changes_the_distribution(make_gui, qtbot):
    gui = make_gui()
    before = gui.last_result.illuminance.copy()
    box = gui.window.sky_panel.model_box
    others = [box.itemData(i) for i in range(box.count()) if box.itemData(i) not in ("cie", "none")]
    if others:
        box.setCurrentIndex(box.findData(others[0]))
    else:
        gui.window.sky_panel.set_parameter("cie_type", 12)
    after = settle(qtbot, gui)
    assert gui.window.last_error == ""
    assert not np.allclose(after.illuminance, before)


def test_moving_the_sun_moves_the_shadow(make_gui, qtbot):
    gui = make_gui()
    sun = gui.window.sun_panel
    sun.dni_auto.setChecked(False)
    sun.dni.setValue(50000.0)
    r1 = settle(qtbot, gui)
    lit1 = r1.sun_illuminance > 1.0
    assert lit1[r1.mask].any() and not lit1[r1.mask].all()   # sunlit and shadowed surfaces
    sun.azimuth.spin.setValue(90.0)
    r2 = settle(qtbot, gui)
    lit2 = r2.sun_illuminance > 1.0
    assert r2.stats.visibility_reused                          # sky visibility unchanged: reused
    changed = (lit1 != lit2) & r1.mask & r2.mask
    assert changed.mean() > 0.01                               # the shadow moved


def test_naive8_loses_light_that_bits_keeps_and_slices(make_gui, qtbot):
    s = small_settings()
    s.sun.enabled = False
    gui = make_gui(s)
    panel = gui.window.accuracy_panel
    panel.dtheta.setValue(5.0)
    panel.dphi.setValue(5.0)
    float_mode = panel.mode.findData("float")
    panel.mode.setCurrentIndex(float_mode)
    reference = lit(settle(qtbot, gui))
    panel.mode.setCurrentIndex(panel.mode.findData("bits"))
    bits = settle(qtbot, gui)
    bound = bits.plan.error_bound_lux
    assert np.abs(lit(bits) - reference).max() <= bound + 1e-3 * reference.max()
    panel.slices.setValue(2)
    two = settle(qtbot, gui)
    assert "2" in two.plan.mode_summary
    assert np.abs(lit(two) - reference).max() <= two.plan.error_bound_lux + 1e-3 * reference.max()
    assert panel.warning.text() == ""
    panel.mode.setCurrentIndex(panel.mode.findData("naive8"))
    assert "loses light" in panel.warning.text()
    naive = settle(qtbot, gui)
    assert lit(naive).mean() < 0.97 * reference.mean()


def test_probe_click_matches_skylight_probe(make_gui, qtbot, gl_context, tmp_path):
    from app.commands.probe import probe_values

    gui = make_gui()
    result = gui.last_result
    # the darkest upward-facing lit pixel: the court's ground by a wall, which sees the wall tops
    # cut through sky elements (so the click's edge refinement has pairs to refine)
    upward = result.mask & (result.normals[..., 2] > 0.9) & (result.illuminance > 0.0)
    rows, cols = np.nonzero(upward)
    k = int(np.argmin(result.illuminance[rows, cols]))
    qtbot.mouseClick(gui.viewport, Qt.MouseButton.LeftButton, pos=gui.viewport.pixel_to_widget(cols[k], rows[k]))
    qtbot.waitUntil(lambda: gui.last_probe is not None, timeout=TIMEOUT_MS)
    point, normal, value = gui.last_probe
    np.testing.assert_allclose(point, result.positions[rows[k], cols[k]], atol=1e-5)
    assert "lx" in gui.window.probe_label.text()
    refinement = re.search(r"edge refinement: .*?(\d+) probe × element pairs seen partly", gui.last_probe_plan.format())
    assert refinement and int(refinement[1]) > 0, gui.last_probe_plan.format()
    with gl_context:
        reference = probe_values(gui.settings, gui.scene, point[None], normal[None], ctx=gl_context).illuminance[0]
    assert value == pytest.approx(reference, rel=1e-4)                 # refined as `skylight probe`
    gui.pin_last_probe()
    assert len(gui.window.probes_panel.rows) == 1
    table_widget = gui.window.probes_panel.table
    # the value comes first, in lux, so a narrow dock shows it without scrolling
    assert table_widget.horizontalHeaderItem(0).text() == "E [lx]"
    assert table_widget.item(0, 0).text() == f"{value:.1f}"
    csv = tmp_path / "probes.csv"
    assert gui.export_probes(csv)
    table = np.genfromtxt(csv, delimiter=",", names=True)
    assert float(table["illuminance_lx"]) == pytest.approx(value, rel=1e-5)
    # a click on the background, then one beside the image (the legend): no surface, nothing to pin
    empty = np.argwhere(~result.mask)
    assert len(empty)
    x0, y0, w, h = gui.viewport.image_rect()
    for pos in (gui.viewport.pixel_to_widget(int(empty[0][1]), int(empty[0][0])),
                QPoint(int(x0 + w) - 2, int(y0 + h / 2))):
        gui.last_probe = (point, normal, value)
        qtbot.mouseClick(gui.viewport, Qt.MouseButton.LeftButton, pos=pos)
        qtbot.waitUntil(lambda: gui.last_probe is None, timeout=TIMEOUT_MS)
        assert gui.window.probe_label.text() == "No surface under the cursor"
        gui.pin_last_probe()
        assert len(gui.window.probes_panel.rows) == 1


def test_accuracy_panel_sets_the_probe_clicks_refinement_levels(make_gui, qtbot):
    """The panel's "Edge refinement" box is the settings' refine_levels: off, one level, two."""
    gui = make_gui()
    result = gui.last_result
    upward = result.mask & (result.normals[..., 2] > 0.9) & (result.illuminance > 0.0)
    rows, cols = np.nonzero(upward)
    k = int(np.argmin(result.illuminance[rows, cols]))
    panel = gui.window.accuracy_panel
    assert panel.refine.value() == gui.settings.accuracy.refine_levels == 2
    seen = {}
    for levels in (0, 1, 2):
        panel.refine.setValue(levels)
        assert gui.settings.accuracy.refine_levels == levels
        settle(qtbot, gui)
        gui.last_probe = None
        qtbot.mouseClick(gui.viewport, Qt.MouseButton.LeftButton, pos=gui.viewport.pixel_to_widget(cols[k], rows[k]))
        qtbot.waitUntil(lambda: gui.last_probe is not None, timeout=TIMEOUT_MS)
        plan = gui.last_probe_plan.format()
        assert ("edge refinement" in plan) == (levels > 0) and ("2 levels deep" in plan) == (levels == 2), plan
        seen[levels] = gui.last_probe[2]
    assert len(set(seen.values())) == 3                      # each level changes the value


def test_export_equals_skylight_render(make_gui, qtbot, tmp_path):
    from app.cli import main
    from render.output.image_files import read_exr

    gui = make_gui()
    gui.viewport.setFocus()
    qtbot.keyClick(gui.viewport, Qt.Key.Key_Left)             # a camera of the GUI's own
    settle(qtbot, gui)
    assert gui.settings.camera is not None
    settings_file = tmp_path / "gui.json"
    assert gui.save_settings(settings_file)
    assert gui.export(tmp_path / "gui.exr") and gui.export(tmp_path / "gui.png")
    argv = ["render", str(DEFAULT_SCENE), "--settings", str(settings_file), "--out", str(tmp_path / "cli.exr")]
    assert main(argv) == 0
    release_current_egl()                                     # the CLI's headless context, before Qt's GLX
    e_gui, _, _ = read_exr(tmp_path / "gui.exr")
    e_cli, _, _ = read_exr(tmp_path / "cli.exr")
    np.testing.assert_array_equal(e_gui, e_cli)
    assert main(argv[:-1] + [str(tmp_path / "cli.png")]) == 0
    release_current_egl()
    from PIL import Image

    with Image.open(tmp_path / "gui.png") as a, Image.open(tmp_path / "cli.png") as b:
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
        assert a.text["skylight_caption"].startswith(f"{gui.scene.name}: illuminance [lx]")
    # the Display panel's caption box off: the same picture without the band under it
    gui.window.display_panel.caption.click()
    assert gui.settings.display.caption is False
    assert gui.export(tmp_path / "bare.png")
    with Image.open(tmp_path / "gui.png") as a, Image.open(tmp_path / "bare.png") as b:
        assert b.size[0] <= a.size[0] and b.size[1] < a.size[1] and b.text["skylight_caption"] == ""
        np.testing.assert_array_equal(np.asarray(a)[:b.size[1], :b.size[0]], np.asarray(b))
    # a bad path is reported and writes nothing
    assert not gui.export(tmp_path / "missing" / "x.png")
    assert "Export failed" in gui.window.last_error


def test_camera_keys_and_home(make_gui, qtbot):
    gui = make_gui()
    before = gui.last_result.illuminance.copy()
    mask_before = gui.last_result.mask.copy()
    gui.viewport.setFocus()
    qtbot.keyClick(gui.viewport, Qt.Key.Key_Right)
    moved = settle(qtbot, gui)
    assert not np.array_equal(moved.mask, mask_before) or not np.allclose(moved.illuminance, before)
    qtbot.keyClick(gui.viewport, Qt.Key.Key_Home)
    home = settle(qtbot, gui)
    assert gui.settings.camera is None
    np.testing.assert_allclose(home.illuminance, before, rtol=1e-5, atol=1e-2)


def test_errors_are_shown_and_the_app_keeps_running(make_gui, qtbot, tmp_path):
    gui = make_gui()
    assert not gui.open_scene(tmp_path / "nope.toml")
    assert "Cannot open scene" in gui.window.last_error
    panel = gui.window.accuracy_panel
    assert (panel.slices.maximum(), panel.bits.minimum(), panel.bits.maximum()) == (8, 2, 24)  # validate_bits' limits
    lit(settle(qtbot, gui))                                    # an image on the screen, then failures
    assert gui.viewport.stale_banner.isHidden()
    panel.slices.setValue(4)
    for bits in (15, 13):                                      # neither splits into 4 slices
        errors = gui.window.error_count
        panel.bits.setValue(bits)
        qtbot.waitUntil(lambda: gui.window.error_count > errors and not gui.timer.isActive() and not gui.busy,
                        timeout=TIMEOUT_MS)
        assert "Render failed" in gui.window.last_error
        # the Accuracy panel says why, in place of the previous plan
        assert f"{bits} bits do not split into 4 equal slices" in panel.plan_label.text()
        # and which slice counts would: 15 = 3 × 5 = 5 × 3; 13 is prime and over 8 bits whole
        assert panel.slice_hint.text() == {15: "B = 15 splits into S = 3, 5 (slices of ≤ 8 bits)",
                                           13: "no S splits B = 13 into equal slices of ≤ 8 bits"}[bits]
        # and the image still on the screen says it is not the current settings'
        banner = gui.viewport.stale_banner
        assert not banner.isHidden() and "Not up to date" in banner.text() and f"{bits} bits" in banner.text()
    # one message box, with the latest error (a run of failures does not pile them up)
    boxes = [b for b in gui.window.findChildren(QMessageBox) if b.isVisible()]
    assert len(boxes) == 1 and "13 bits" in boxes[0].text()
    panel.bits.setValue(16)
    assert panel.slice_hint.text() == "B = 16 splits into S = 2, 4, 8 (slices of ≤ 8 bits)"
    assert lit(settle(qtbot, gui)).size
    assert "error bound" in panel.plan_label.text()
    assert gui.viewport.stale_banner.isHidden()
    # no probes pinned: nothing written, and the reason
    assert not gui.export_probes(tmp_path / "none.csv")
    assert "no probes pinned" in gui.window.last_error and not (tmp_path / "none.csv").exists()


def test_an_impossible_display_range_is_reported_until_it_is_mended(make_gui, qtbot):
    gui = make_gui()
    panel = gui.window.display_panel
    panel.auto.setChecked(False)
    panel.hi.setValue(1000.0)
    panel.lo.setValue(5000.0)                                 # min above max
    assert gui.window.message.text().startswith("⚠ Display failed") and "lux_range" in gui.window.message.text()
    panel.auto.setChecked(True)
    assert gui.window.message.text() == "Display updated"


def test_cancel_stops_a_render(make_gui, qtbot):
    gui = make_gui()
    progress = gui.scheduler.progress

    def cancel_on_first(fraction, message):
        gui.window.cancel_button.click()
        progress(fraction, message)

    gui.scheduler.progress = cancel_on_first
    gui.viewport.makeCurrent()
    gui.renderer.invalidate_visibility()                      # so that shadow maps are drawn (with progress)
    gui.viewport.doneCurrent()
    count = gui.render_count
    assert gui.render(False) is None
    assert gui.render_count == count and "cancelled" in gui.window.message.text()


def test_settings_roundtrip_and_recent_files(make_gui, qtbot, tmp_path):
    gui = make_gui()
    gui.window.display_panel.view.setCurrentIndex(gui.window.display_panel.view.findData("shaded"))
    assert gui.settings.display.view == "shaded"
    path = tmp_path / "s.json"
    gui.save_settings(path)
    assert Settings.load(path).display.view == "shaded"
    gui.settings.display.view = "falsecolor"
    assert gui.load_settings(path)
    assert gui.window.display_panel.view.currentData() == "shaded"
    assert str(DEFAULT_SCENE) in gui.recent_files()
    assert GuiApp.stored_settings(gui.store) is not None


def test_screenshot_command(tmp_path):
    settings = small_settings()
    settings_file = tmp_path / "s.json"
    settings.save(settings_file)
    out = tmp_path / "shot.png"
    env = dict(os.environ, QT_QPA_PLATFORM="xcb", XDG_CONFIG_HOME=str(tmp_path))
    proc = subprocess.run([sys.executable, "-m", "app", "gui", str(DEFAULT_SCENE), "--settings", str(settings_file),
                           "--screenshot", str(out), "--quit"], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    from PIL import Image

    from app.cli import main

    reference = tmp_path / "cli.png"
    assert main(["render", str(DEFAULT_SCENE), "--settings", str(settings_file), "--out", str(reference)]) == 0
    release_current_egl()
    with Image.open(out) as im, Image.open(reference) as ref:
        assert im.size[1] > 120 and im.size[0] > 160         # the view, its legend, the caption under them
        np.testing.assert_array_equal(np.asarray(im), np.asarray(ref))


def test_sample_scene_menu_and_drop_open_scenes(make_gui, qtbot):
    gui = make_gui()
    actions = {a.text(): a for a in gui.window.samples_menu.actions()}
    assert {"courtyard", "pavilion"} <= set(actions)
    actions["pavilion"].trigger()
    result = settle(qtbot, gui)
    assert gui.scene.name != "courtyard" and "pavilion" in str(gui.scene_path)
    assert result.mask.any() and (lit(result) > 0).all()
    gui.viewport.files_dropped.emit([str(DEFAULT_SCENE)])    # what a drop of a scene folder emits
    settle(qtbot, gui)
    assert gui.scene_path == DEFAULT_SCENE
    recent = [a.text() for a in gui.window.recent_menu.actions()]
    assert recent[0] == str(DEFAULT_SCENE) and any("pavilion" in r for r in recent)


def test_dragging_shows_a_coarse_preview_then_refines(make_gui, qtbot):
    gui = make_gui()
    seen = []
    gui.on_rendered.append(lambda result, coarse: seen.append((coarse, result.plan.mode_summary, result.illuminance.copy())))
    v = gui.viewport
    start = v.pixel_to_widget(80, 60)
    qtbot.mousePress(v, Qt.MouseButton.LeftButton, pos=start)
    for dx in (10, 20, 30):
        qtbot.mouseMove(v, start + type(start)(dx, 0))
    assert seen and seen[0][0]                                 # a coarse result at once, while dragging
    qtbot.mouseRelease(v, Qt.MouseButton.LeftButton, pos=start + type(start)(30, 0))
    settle(qtbot, gui)
    assert not seen[-1][0] and not gui.last_coarse               # refined at the chosen Δ after the pause
    assert gui.last_result.illuminance.shape == (120, 160)


def test_sun_from_site_and_time_stays_in_sync(make_gui, qtbot):
    from sky_models.sun import parse_time, sun_position_from_site

    gui = make_gui()
    panel = gui.window.sun_panel
    panel.dni_auto.setChecked(False)
    panel.dni.setValue(60000.0)
    before = settle(qtbot, gui).sun_illuminance.copy()
    panel.source.setCurrentIndex(panel.source.findData("site"))
    panel.latitude.setValue(48.85)
    panel.longitude.setValue(2.35)
    result = settle(qtbot, gui)
    s = gui.settings.sun
    expected = sun_position_from_site(s.latitude_deg, s.longitude_deg, s.elevation_m, parse_time(s.local_time))
    assert panel.altitude.value() == pytest.approx(expected.altitude_deg, abs=0.5)
    assert panel.azimuth.value() == pytest.approx(expected.azimuth_deg, abs=1.0)
    assert "altitude" in panel.info.text()
    assert not np.allclose(result.sun_illuminance, before)


def test_local_time_keeps_its_utc_offset(qtbot):
    from sky_models.sun import parse_time, sun_position_from_site
    from ui.panels.sun import SunPanel

    s = Settings()
    s.sun.source, s.sun.latitude_deg, s.sun.longitude_deg = "site", 40.0, -74.0
    s.sun.local_time = "2026-03-01T08:30:00-05:00"
    edits = []
    panel = SunPanel(s, edits.append)
    qtbot.addWidget(panel)
    assert panel.when.dateTime().time().hour() == 8 and panel.utc_offset.value() == -5.0
    panel.latitude.setValue(41.0)
    assert s.sun.local_time == "2026-03-01T08:30:00-05:00" and edits == [False]
    # another place's offset: the clock time stays, the instant moves (Sydney at noon, +10 h in June)
    s.sun.local_time = "2026-06-21T12:00:00+01:00"
    panel.sync()
    panel.latitude.setValue(-33.87)
    panel.longitude.setValue(151.21)
    # Sydney's longitude at the old +1 h: 9.1 h from its mean solar time (+10.08 h), said under the angles
    assert "UTC offset +1.00 h is 9.1 h from mean solar time at longitude 151.21° (+10.1 h)" in panel.info.text()
    panel.utc_offset.setValue(10.0)
    assert s.sun.local_time == "2026-06-21T12:00:00+10:00"
    position = sun_position_from_site(-33.87, 151.21, 0.0, parse_time(s.sun.local_time))
    assert 32.0 < position.altitude_deg < 33.5               # winter noon: 90° − 33.9° − 23.4°
    assert "check the offset" not in panel.info.text()
    # at midnight the sun is far below the horizon: the angle controls show where, not a clamp
    panel.when.setTime(QTime(0, 0))
    night = sun_position_from_site(-33.87, 151.21, 0.0, parse_time(s.sun.local_time))
    assert s.sun.local_time == "2026-06-21T00:00:00+10:00" and night.altitude_deg < -60.0
    assert panel.altitude.value() == pytest.approx(night.altitude_deg, abs=0.1)


def test_sun_slider_drag_previews_with_reused_visibility(make_gui, qtbot):
    gui = make_gui()
    sun = gui.window.sun_panel
    sun.dni_auto.setChecked(False)
    sun.dni.setValue(40000.0)
    first = settle(qtbot, gui).sun_illuminance.copy()
    count = gui.render_count
    slider = sun.altitude.slider
    slider.setSliderDown(True)
    slider.setValue(slider.value() + 30)                       # +15°, while held down
    assert gui.render_count == count + 1                       # shown at once, before the debounce
    assert gui.last_result.stats.visibility_reused             # the sky's shadow maps were not redrawn
    slider.setSliderDown(False)
    result = settle(qtbot, gui)
    assert gui.settings.sun.altitude_deg == pytest.approx(50.0)
    assert result.sun_illuminance[result.mask].mean() != pytest.approx(first[result.mask].mean(), rel=1e-3)


def test_sky_panel_follows_the_registry_schemas(qtbot):
    from sky_models.registry import SKY_MODELS
    from ui.panels.sky import SkyPanel

    s = Settings()
    panel = SkyPanel(s, SKY_MODELS, lambda live: None)
    qtbot.addWidget(panel)
    for key, spec in SKY_MODELS.items():
        panel.set_model(key)
        assert s.sky.model == key
        for p in spec.parameters:
            editor = panel.editors[p.name]
            assert editor.toolTip() == p.description
            assert editor.maximum() == pytest.approx(p.maximum)
            if p.default is None and p.example is not None:   # an input the model needs: its example
                assert s.sky.parameters[p.name] == p.example and editor.value() == pytest.approx(p.example)
            elif p.default is None:                            # optional: lowest value reads "not set"
                assert editor.specialValueText() == "not set" and p.name not in s.sky.parameters
            elif spec.twin(p.name) is None:
                assert editor.minimum() == pytest.approx(p.minimum)
            else:                                              # one of a pair: may be "not set" too
                assert editor.specialValueText() == "not set" and s.sky.parameters[p.name] == p.default
            if p.unit:
                assert f"[{p.unit}]" in panel.form.labelForField(editor).text()


@pytest.mark.parametrize("model", ["cie", "cie-overcast"])
def test_sky_level_is_set_by_zenith_luminance_or_diffuse_illuminance(qtbot, model):
    """Setting one of the pair clears the other (the model refuses both), in the settings and the editors."""
    from sky_models.registry import SKY_MODELS
    from ui.panels.sky import NOT_SET, SkyPanel

    s = Settings()
    s.sun.altitude_deg, s.sun.azimuth_deg = 40.0, 180.0
    panel = SkyPanel(s, SKY_MODELS, lambda live: None)
    qtbot.addWidget(panel)
    panel.set_model(model)
    panel.set_parameter("zenith_luminance", 3000.0)
    assert s.sky.parameters.get("zenith_luminance") == 3000.0 and "diffuse_illuminance" not in s.sky.parameters
    assert panel.editors["diffuse_illuminance"].text() == NOT_SET
    assert s.sky_model().zenith_luminance == pytest.approx(3000.0)
    panel.set_parameter("diffuse_illuminance", 8000.0)
    assert "zenith_luminance" not in s.sky.parameters and panel.editors["zenith_luminance"].text() == NOT_SET
    assert s.sky_model().parameters["diffuse_illuminance"] == 8000.0
    panel.sync()  # rebuilt from the settings: the same
    assert panel.editors["zenith_luminance"].text() == NOT_SET


def test_choosing_perez_renders_from_its_example_irradiances(make_gui, qtbot):
    """The Perez sky needs measured D_h and I: chosen from the list, it starts from a clear-sky
    example (not a failed render), with the sun's illuminance from the model."""
    gui = make_gui()
    gui.window.sky_panel.set_model("perez")
    result = settle(qtbot, gui)
    assert gui.settings.sky.parameters["dhi"] == 100.0 and gui.settings.sky.parameters["dni"] == 800.0
    assert lit(result).size and result.sun_illuminance[result.mask].max() > 0


def test_a_perez_sky_takes_the_sun_panels_date(make_gui, qtbot):
    """Site and time: the Perez sky's day of year is the local date's (21 December: day 355), as
    `skylight render --time` takes it, and the Sky panel shows it; a new date moves it."""
    gui = make_gui()
    sun = gui.window.sun_panel
    sun.source.setCurrentIndex(sun.source.findData("site"))
    sun.when.setDate(QDate(2026, 12, 21))
    gui.window.sky_panel.set_model("perez")
    assert gui.settings.sky.parameters["day_of_year"] == 355.0
    assert gui.window.sky_panel.editors["day_of_year"].value() == 355.0
    sun.when.setDate(QDate(2026, 3, 1))
    assert gui.settings.sky.parameters["day_of_year"] == 60.0                     # 31 + 28 + 1
    assert gui.window.sky_panel.editors["day_of_year"].value() == 60.0
    # a day typed in the Sky panel stands (as --day-of-year beats --time) until the date changes
    gui.window.sky_panel.set_parameter("day_of_year", 100.0)
    assert gui.settings.sky.parameters["day_of_year"] == 100.0
    sun.when.setDate(QDate(2026, 3, 2))
    assert gui.settings.sky.parameters["day_of_year"] == 61.0
    settle(qtbot, gui)


def test_sun_panel_takes_the_scene_site_and_shows_the_model_dni(make_gui, qtbot):
    gui = make_gui()
    p, sun = gui.window.sun_panel, gui.settings.sun
    # the courtyard's [site] is London: prefilled where the settings name no place
    assert (sun.latitude_deg, sun.longitude_deg, sun.elevation_m) == (51.5072, -0.1276, 11.0)
    assert sun.local_time == "2026-06-21T12:00:00+01:00"                  # Europe/London in June
    assert p.latitude.value() == pytest.approx(51.5072) and p.longitude.value() == pytest.approx(-0.1276)
    # Perez defines the sun's illuminance: shown read-only when "from the sky model" is ticked
    gui.settings.sky.model, gui.settings.sky.parameters = "perez", {"dhi": 120.0, "dni": 600.0}
    gui.settings.sun.direct_normal_illuminance = None
    p.sync()
    model_ev = gui.settings.sky_model().sun.direct_normal_illuminance
    assert p.dni_auto.isChecked() and not p.dni.isEnabled()
    assert p.dni.value() == pytest.approx(model_ev, abs=1.0) and model_ev > 1000.0 and p.dni_note.text() == ""
    # CIE defines none: the plan's reason inline instead of a silent skip
    gui.settings.sky.model, gui.settings.sky.parameters = "cie", {"cie_type": 1, "diffuse_illuminance": 10000.0}
    p.refresh_dni()
    assert "no direct sun: give a direct normal illuminance" in p.dni_note.text()
    assert "palette(mid)" in p.dni_note.styleSheet()         # an overcast sky: a plain note, not a warning
    gui.settings.sky.parameters["cie_type"] = 12                # a sky with a sun in it: a warning
    p.refresh_dni()
    assert "no direct sun" in p.dni_note.text() and "#b45309" in p.dni_note.styleSheet()
    gui.settings.sky.parameters["cie_type"] = 1
    p.dni_auto.setChecked(False)
    p.dni.setValue(50000.0)
    assert sun.direct_normal_illuminance == 50000.0 and p.dni_note.text() == ""


def test_settings_file_place_wins_over_the_scene_site(make_gui):
    s = small_settings()
    s.sun.latitude_deg, s.sun.longitude_deg, s.sun.local_time = 40.0, 10.0, "2026-03-01T09:00:00+01:00"
    gui = make_gui(s)
    assert (gui.settings.sun.latitude_deg, gui.settings.sun.longitude_deg) == (40.0, 10.0)
    assert gui.settings.sun.local_time == "2026-03-01T09:00:00+01:00"


def test_panels_fit_a_narrow_dock_without_scrolling_sideways(make_gui, qtbot):
    """Every panel, with every sky model's editors, fits its dock at the docks' minimum width."""
    from PySide6.QtWidgets import QWidget

    from ui.main_window import DOCK_MIN_WIDTH

    gui = make_gui()
    window = gui.window
    docks = list(window.docks.values())
    window.resizeDocks(docks, [DOCK_MIN_WIDTH] * len(docks), Qt.Orientation.Horizontal)
    for model in [*window.sky_panel.models, "none"]:
        window.sky_panel.set_model(model)
        for dock in docks:
            dock.raise_()
            qtbot.wait(10)
            scroll = dock.widget()
            assert dock.width() <= DOCK_MIN_WIDTH + 40
            room = scroll.viewport().width()
            wide = [(type(w).__name__, w.objectName() or getattr(w, "text", lambda: "")(), w.minimumSizeHint().width())
                    for w in scroll.widget().findChildren(QWidget) if w.isVisible() and w.minimumSizeHint().width() > room - 60]
            assert scroll.horizontalScrollBar().maximum() == 0, (model, dock.windowTitle(), room, wide)
    window.sky_panel.set_model(next(iter(window.sky_panel.models)))   # "none" with no sun renders nothing
    settle(qtbot, gui)


def test_accuracy_arrows_step_only_through_values_that_can_render(qtbot):
    """Δθ's arrows give steps that divide 90°, Δφ's those that divide 360° (5 → 6 → 7.5 and
    5 → 6 → 7.2 → 7.5), S's the slice counts that split B; a typed value stands (the plan says why
    it cannot render)."""
    from sky_models.discretisation import discretise_sky
    from sky_models.registry import create_sky_model
    from ui.panels.accuracy import AccuracyPanel

    settings = Settings()
    edits = []
    panel = AccuracyPanel(settings, edits.append)
    qtbot.addWidget(panel)
    for box, total, path in ((panel.dtheta, 90, [6.0, 7.5, 9.0]), (panel.dphi, 360, [6.0, 7.2, 7.5])):
        box.setValue(5.0)
        seen = []
        for _ in path:
            qtbot.keyClick(box, Qt.Key.Key_Up)
            seen.append(box.value())
            assert (total / box.value()).is_integer()
        assert seen == path
        qtbot.keyClick(box, Qt.Key.Key_Down)
        assert box.value() == path[-2]
    assert (settings.accuracy.dtheta_deg, settings.accuracy.dphi_deg) == (7.5, 7.2)
    model = create_sky_model("uniform", luminance=1000.0)
    assert len(discretise_sky(model, 7.5, 7.2)) == 12 * 50                   # both render
    panel.dtheta.setValue(7.0)                                                # typed: it stands
    assert settings.accuracy.dtheta_deg == 7.0
    qtbot.keyClick(panel.dtheta, Qt.Key.Key_Up)
    assert panel.dtheta.value() == 7.5
    # slices: B = 16 splits into 2, 4, 8; B = 12 into 2, 3, 4, 6 (1 slice of 12 bits is over 8)
    panel.mode.setCurrentIndex(panel.mode.findData("bits"))
    panel.bits.setValue(16)
    panel.slices.setValue(8)
    for expected in (4, 2, 2):
        qtbot.keyClick(panel.slices, Qt.Key.Key_Down)
        assert panel.slices.value() == expected
    panel.bits.setValue(12)
    for expected in (3, 4, 6, 6):
        qtbot.keyClick(panel.slices, Qt.Key.Key_Up)
        assert panel.slices.value() == expected
    assert (settings.accuracy.bits, settings.accuracy.slices) == (12, 6) and edits


def test_the_plan_panel_lists_the_scene_loaders_notes(make_gui, qtbot, tmp_path):
    """A bare glTF's defaults (up axis, units) and a dropped face show above the effect plan."""
    from tests.support.meshes import write_gltf

    ground = np.array([[-20, 0, -20], [20, 0, -20], [20, 0, 20], [-20, 0, 20], [0, 0, 0]], float)   # y up
    path = write_gltf(tmp_path / "plain.gltf", [("ground", ground, np.array([[0, 2, 1], [0, 3, 2], [0, 4, 4]]))])
    gui = make_gui()
    assert gui.open_scene(path)
    settle(qtbot, gui)
    text = gui.window.plan_panel.text.toPlainText()
    assert "Scene plain: the loader's notes" in text
    assert "up axis y (glTF default)" in text and "dropped 1 zero-area face(s)" in text
    assert "Effect plan" in text
