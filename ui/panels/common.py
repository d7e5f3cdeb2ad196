"""Small helpers shared by the panels."""
from __future__ import annotations

from PySide6.QtCore import Qt, Signal
from PySide6.QtWidgets import QDoubleSpinBox, QHBoxLayout, QSlider, QWidget


class SliderSpin(QWidget):
    """A slider and a spinbox for one float value [unit]; ``moving(v)`` while dragging, ``settled(v)`` after."""

    moving = Signal(float)
    settled = Signal(float)

    def __init__(self, minimum: float, maximum: float, value: float, step: float = 1.0, decimals: int = 1,
                 suffix: str = "", parent=None):
        super().__init__(parent)
        self._scale = 1.0 / step
        self.slider = QSlider(Qt.Orientation.Horizontal)
        self.slider.setRange(round(minimum * self._scale), round(maximum * self._scale))
        self.spin = QDoubleSpinBox()
        self.spin.setRange(minimum, maximum)
        self.spin.setDecimals(decimals)
        self.spin.setSingleStep(step)
        self.spin.setSuffix(suffix)
        self.spin.setKeyboardTracking(False)
        layout = QHBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addWidget(self.slider, 2)
        layout.addWidget(self.spin, 1)
        self.set_value(value)
        self.slider.valueChanged.connect(self._slider_moved)
        self.slider.sliderReleased.connect(lambda: self.settled.emit(self.value()))
        self.spin.valueChanged.connect(self._spin_changed)

    def value(self) -> float:
        return float(self.spin.value())

    def set_value(self, value: float) -> None:
        for w in (self.slider, self.spin):
            w.blockSignals(True)
        self.spin.setValue(float(value))
        self.slider.setValue(round(float(value) * self._scale))
        for w in (self.slider, self.spin):
            w.blockSignals(False)

    def _slider_moved(self, raw: int) -> None:
        value = raw / self._scale
        self.spin.blockSignals(True)
        self.spin.setValue(value)
        self.spin.blockSignals(False)
        if self.slider.isSliderDown():
            self.moving.emit(value)
        else:                       # keyboard / page steps / programmatic: a complete edit
            self.settled.emit(value)

    def _spin_changed(self, value: float) -> None:
        self.slider.blockSignals(True)
        self.slider.setValue(round(value * self._scale))
        self.slider.blockSignals(False)
        self.settled.emit(value)
