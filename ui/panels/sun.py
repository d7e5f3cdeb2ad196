"""Sun panel: altitude/azimuth, or site and local time (kept in sync), direct normal illuminance."""
from __future__ import annotations

from PySide6.QtCore import QDateTime, Qt, QTimeZone
from PySide6.QtWidgets import QCheckBox, QComboBox, QDateTimeEdit, QDoubleSpinBox, QFormLayout, QLabel, QWidget

from sky_models.registry import sky_depends_on_sun
from sky_models.sun import parse_time, sun_position_from_site, utc_offset_note
from ui.panels.common import SliderSpin

DEFAULT_TIME = "2026-06-21T12:00:00+01:00"


def _to_qt(text: str) -> QDateTime:
    """ISO 8601 with offset -> QDateTime in that same offset."""
    when = parse_time(text)
    offset = int(when.utcoffset().total_seconds())
    return QDateTime.fromString(text, Qt.DateFormat.ISODate).toOffsetFromUtc(offset)


def _from_qt(value: QDateTime, offset_s: int | None = None) -> str:
    """QDateTime's wall-clock time -> ISO 8601 with a UTC offset (its own, or ``offset_s``), e.g.
    2026-06-21T12:00:00+01:00."""
    offset = value.offsetFromUtc() if offset_s is None else int(offset_s)
    sign = "+" if offset >= 0 else "-"
    hours, minutes = divmod(abs(offset) // 60, 60)
    return value.toString("yyyy-MM-ddTHH:mm:ss") + f"{sign}{hours:02d}:{minutes:02d}"


class SunPanel(QWidget):
    def __init__(self, settings, changed, parent=None):
        super().__init__(parent)
        self.settings = settings
        self.changed = changed
        form = QFormLayout(self)
        self.enabled = QCheckBox("Direct sun pass")
        self.enabled.setToolTip("Add the direct sun (its own shadow map); the sky model still uses the position")
        form.addRow(self.enabled)
        self.source = QComboBox()
        self.source.addItem("Altitude / azimuth", "angles")
        self.source.addItem("Site and local time", "site")
        form.addRow("Position from", self.source)
        self.altitude = SliderSpin(-90.0, 90.0, 35.0, 0.5, 1, " °")   # below 0: no sun (night, in site mode)
        self.altitude.setToolTip("Sun altitude above the horizon [°]")
        form.addRow("Altitude [°]", self.altitude)
        self.azimuth = SliderSpin(0.0, 360.0, 180.0, 1.0, 1, " °")
        self.azimuth.setToolTip("Sun azimuth clockwise from north (N 0, E 90, S 180, W 270) [°]")
        form.addRow("Azimuth [°]", self.azimuth)
        self.latitude = QDoubleSpinBox(); self.latitude.setRange(-90, 90); self.latitude.setDecimals(4)
        self.latitude.setToolTip("Site latitude, north positive [°]")
        self.longitude = QDoubleSpinBox(); self.longitude.setRange(-180, 180); self.longitude.setDecimals(4)
        self.longitude.setToolTip("Site longitude, east positive [°]")
        self.when = QDateTimeEdit(); self.when.setCalendarPopup(True)
        self.when.setDisplayFormat("yyyy-MM-dd HH:mm")
        self.when.setToolTip("Local date and time (clock time at the UTC offset below)")
        self.utc_offset = QDoubleSpinBox(); self.utc_offset.setRange(-12.0, 14.0); self.utc_offset.setDecimals(2)
        self.utc_offset.setSingleStep(0.5); self.utc_offset.setSuffix(" h"); self.utc_offset.setKeyboardTracking(False)
        self.utc_offset.setToolTip("The local time's offset from UTC [h], e.g. +10 for Sydney in June, −4 for New York")
        self.elevation = QDoubleSpinBox(); self.elevation.setRange(-500.0, 9000.0); self.elevation.setDecimals(1)
        self.elevation.setSuffix(" m")
        self.elevation.setToolTip("Site elevation above sea level [m]")
        for w in (self.latitude, self.longitude, self.elevation):
            w.setKeyboardTracking(False)
        form.addRow("Latitude [°]", self.latitude)
        form.addRow("Longitude [°]", self.longitude)
        form.addRow("Elevation [m]", self.elevation)
        form.addRow("Local time", self.when)
        form.addRow("UTC offset [h]", self.utc_offset)
        self.dni_auto = QCheckBox("DNI from the sky model")
        self.dni_auto.setToolTip("Take the direct normal illuminance from the sky model (CIE, Perez), not the value below")
        self.dni = QDoubleSpinBox(); self.dni.setRange(0.0, 150000.0); self.dni.setDecimals(0)
        self.dni.setSingleStep(1000.0); self.dni.setSuffix(" lx"); self.dni.setKeyboardTracking(False)
        self.dni.setToolTip("Direct normal illuminance of the sun [lx]")
        form.addRow(self.dni_auto)
        form.addRow("Direct normal [lx]", self.dni)
        self.dni_note = QLabel(); self.dni_note.setWordWrap(True); self.dni_note.setStyleSheet("color: #b45309")
        form.addRow(self.dni_note)
        self.info = QLabel(); self.info.setWordWrap(True)
        form.addRow(self.info)
        self.sync()
        self.enabled.toggled.connect(self._edited)
        self.source.currentIndexChanged.connect(self._edited)
        self.altitude.moving.connect(lambda _v: self._angles(True))
        self.altitude.settled.connect(lambda _v: self._angles(False))
        self.azimuth.moving.connect(lambda _v: self._angles(True))
        self.azimuth.settled.connect(lambda _v: self._angles(False))
        for w in (self.latitude, self.longitude, self.elevation, self.utc_offset):
            w.valueChanged.connect(self._edited)
        self.when.dateTimeChanged.connect(self._edited)
        self.dni_auto.toggled.connect(self._edited)
        self.dni.valueChanged.connect(self._edited)

    def _widgets(self):
        return (self.enabled, self.source, self.latitude, self.longitude, self.elevation, self.when,
                self.utc_offset, self.dni_auto, self.dni)

    def sync(self) -> None:
        s = self.settings.sun
        for w in self._widgets():
            w.blockSignals(True)
        self.enabled.setChecked(bool(s.enabled))
        self.source.setCurrentIndex(self.source.findData(s.source))
        self.altitude.set_value(s.altitude_deg if s.altitude_deg is not None else 35.0)
        self.azimuth.set_value(s.azimuth_deg if s.azimuth_deg is not None else 180.0)
        self.latitude.setValue(s.latitude_deg if s.latitude_deg is not None else 51.5)
        self.longitude.setValue(s.longitude_deg if s.longitude_deg is not None else 0.0)
        self.elevation.setValue(s.elevation_m or 0.0)
        try:
            when = _to_qt(s.local_time or DEFAULT_TIME)
        except Exception:  # noqa: BLE001 - a bad stored time: show the default, the render reports it
            when = _to_qt(DEFAULT_TIME)
        self.when.setTimeZone(QTimeZone(when.offsetFromUtc()))   # edit in the site's own UTC offset
        self.when.setDateTime(when)
        self.utc_offset.setValue(when.offsetFromUtc() / 3600.0)
        self.dni_auto.setChecked(s.direct_normal_illuminance is None)
        self.dni.setValue(s.direct_normal_illuminance or 0.0)
        for w in self._widgets():
            w.blockSignals(False)
        self._update_enabled()
        self._update_site_angles()

    def _update_enabled(self) -> None:
        site = self.source.currentData() == "site"
        for w in (self.latitude, self.longitude, self.elevation, self.when, self.utc_offset):
            w.setEnabled(site)
        for w in (self.altitude, self.azimuth):
            w.setEnabled(not site)
        self.dni.setEnabled(not self.dni_auto.isChecked())
        self.refresh_dni()

    def refresh_dni(self) -> None:
        """With "from the sky model" ticked, show the model's direct normal illuminance (read-only);
        a note where the direct sun pass is on but nothing gives it an illuminance."""
        s = self.settings.sun
        model_ev = None
        try:
            model = self.settings.sky_model()
            sun = getattr(model, "sun", None) if model is not None else None
            model_ev = getattr(sun, "direct_normal_illuminance", None)
        except Exception:  # noqa: BLE001 - the render reports a bad sky; no value to show here
            model_ev = None
        if self.dni_auto.isChecked():
            self.dni.blockSignals(True)
            self.dni.setValue(float(model_ev) if model_ev is not None else 0.0)
            self.dni.blockSignals(False)
            self.dni.setSpecialValueText("" if model_ev is not None else "none")
            self.dni.setToolTip("Direct normal illuminance of the sun from the sky model [lx] (read-only)"
                                if model_ev is not None else "The sky model defines no direct normal illuminance")
        else:
            self.dni.setSpecialValueText("")
            self.dni.setToolTip("Direct normal illuminance of the sun [lx]")
        given = bool(s.direct_normal_illuminance) or bool(model_ev)
        if s.enabled and not given:
            self.dni_note.setText("no direct sun: give a direct normal illuminance "
                                  "(untick \"from the sky model\" and enter one)")
            # a warning under a sky with a sun in it; a plain note under one without (an overcast
            # sky: nothing is wrong, the sun pass just has nothing to add)
            sunny = sky_depends_on_sun(self.settings.sky.model, self.settings.sky.parameters)
            self.dni_note.setStyleSheet("color: #b45309" if sunny else "color: palette(mid)")
        else:
            self.dni_note.setText("")

    def _update_site_angles(self) -> None:
        """Show the site's sun position on the angle controls (kept in sync)."""
        s = self.settings.sun
        if s.source != "site":
            self.info.setText("")
            return
        try:
            pos = sun_position_from_site(s.latitude_deg, s.longitude_deg, s.elevation_m, parse_time(s.local_time))
        except Exception as exc:  # noqa: BLE001 - shown to the user
            self.info.setText(f"Sun position: {exc}")
            return
        self.altitude.set_value(pos.altitude_deg)
        self.azimuth.set_value(pos.azimuth_deg)
        text = f"Sun at altitude {pos.altitude_deg:.2f}°, azimuth {pos.azimuth_deg:.2f}°"
        note = utc_offset_note(s.longitude_deg, parse_time(s.local_time).utcoffset().total_seconds() / 3600.0)
        self.info.setText(text if note is None else f"{text}\n{note}")

    def set_angles(self, altitude: float, azimuth: float) -> None:
        self.altitude.set_value(altitude)
        self.azimuth.set_value(azimuth)
        self._angles(False)

    def _angles(self, live: bool) -> None:
        self.settings.sun.altitude_deg = self.altitude.value()
        self.settings.sun.azimuth_deg = self.azimuth.value()
        self.changed(live)

    def _edited(self, *_args) -> None:
        s = self.settings.sun
        s.enabled = self.enabled.isChecked()
        s.source = self.source.currentData()
        if s.source == "site":
            s.latitude_deg = self.latitude.value()
            s.longitude_deg = self.longitude.value()
            s.elevation_m = self.elevation.value()
            # the clock time shown, at the offset given (a new offset keeps the clock time)
            s.local_time = _from_qt(self.when.dateTime(), round(self.utc_offset.value() * 4) * 900)
        s.direct_normal_illuminance = None if self.dni_auto.isChecked() else float(self.dni.value())
        self._update_enabled()
        self._update_site_angles()
        self.changed(False)
