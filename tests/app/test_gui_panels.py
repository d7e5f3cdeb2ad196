"""The application's panels driven through their widgets under Xvfb, on the real GL stack: the sun
from site and time, the sky panel's schemas and levels, Perez from the sun's date, the accuracy
panel's steps, the plan panel."""
from __future__ import annotations

import numpy as np
import pytest
from PySide6.QtCore import QDate, Qt, QTime

from app.settings import Settings
from tests.support.gui import lit, settle, small_settings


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
