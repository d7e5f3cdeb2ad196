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
from PySide6.QtCore import QPoint, Qt
from PySide6.QtWidgets import QMessageBox

from app.gui import DEFAULT_SCENE, GuiApp
from app.settings import Settings
from tests.support import REPO_ROOT
from tests.support.gui import TIMEOUT_MS, darkest_upward_pixel, lit, settle, small_settings
from ui.viewport import release_current_egl

ROOT = REPO_ROOT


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
    # the court's ground by a wall (so the click's edge refinement has pairs to refine)
    col, row = darkest_upward_pixel(result)
    qtbot.mouseClick(gui.viewport, Qt.MouseButton.LeftButton, pos=gui.viewport.pixel_to_widget(col, row))
    qtbot.waitUntil(lambda: gui.last_probe is not None, timeout=TIMEOUT_MS)
    point, normal, value = gui.last_probe
    np.testing.assert_allclose(point, result.positions[row, col], atol=1e-5)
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
    col, row = darkest_upward_pixel(result)
    panel = gui.window.accuracy_panel
    assert panel.refine.value() == gui.settings.accuracy.refine_levels == 2
    seen = {}
    for levels in (0, 1, 2):
        panel.refine.setValue(levels)
        assert gui.settings.accuracy.refine_levels == levels
        settle(qtbot, gui)
        gui.last_probe = None
        qtbot.mouseClick(gui.viewport, Qt.MouseButton.LeftButton, pos=gui.viewport.pixel_to_widget(col, row))
        qtbot.waitUntil(lambda: gui.last_probe is not None, timeout=TIMEOUT_MS)
        plan = gui.last_probe_plan.format()
        assert ("edge refinement" in plan) == (levels > 0) and ("2 levels deep" in plan) == (levels == 2), plan
        seen[levels] = gui.last_probe[2]
    assert len(set(seen.values())) == 3                      # each level changes the value


def test_accuracy_panel_chooses_the_method_of_probe_clicks(make_gui, qtbot, gl_context):
    """The panel's "Points" box is the settings' point_method: a click by per-receiver maps says so
    with its bound in the probe label and equals `skylight probe` with the same settings."""
    from app.commands.probe import probe_values

    gui = make_gui()
    result = gui.last_result
    col, row = darkest_upward_pixel(result)
    panel = gui.window.accuracy_panel
    assert panel.points.currentData() == gui.settings.accuracy.point_method == "auto"
    panel.points.setCurrentIndex(panel.points.findData("receivers"))
    assert gui.settings.accuracy.point_method == "receivers"
    settle(qtbot, gui)
    qtbot.mouseClick(gui.viewport, Qt.MouseButton.LeftButton, pos=gui.viewport.pixel_to_widget(col, row))
    qtbot.waitUntil(lambda: gui.last_probe is not None, timeout=TIMEOUT_MS)
    point, normal, value = gui.last_probe
    label = gui.window.probe_label.text()
    assert re.search(r"E = [\d.]+ lx ± [\d.]+ lx \(per-receiver maps\)", label), label
    assert "method: per-receiver maps, as asked" in gui.last_probe_plan.format()
    with gl_context:
        reference = probe_values(gui.settings, gui.scene, point[None], normal[None], ctx=gl_context)
    assert reference.method == "receivers"
    assert value == pytest.approx(reference.illuminance[0], rel=1e-6)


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
