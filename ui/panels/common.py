"""Small helpers shared by the panels."""
from __future__ import annotations

from PySide6.QtCore import Qt, Signal
from PySide6.QtWidgets import (
    QAbstractSpinBox,
    QComboBox,
    QDoubleSpinBox,
    QFormLayout,
    QHBoxLayout,
    QLabel,
    QSizePolicy,
    QSlider,
    QWidget,
)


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


NARROW_EDITOR_WIDTH = 72   # [px] the least an editor shrinks to in a narrow dock


def fit_narrow(panel: QWidget) -> None:
    """Let ``panel`` shrink to a narrow dock without a horizontal scroll bar.

    Spin boxes size themselves to their widest possible value (a ±10¹² range is 16 characters)
    and combo boxes to their longest item; here they take the width the dock gives, down to
    NARROW_EDITOR_WIDTH; form rows put a long label above its field when both do not fit, and a
    label longer than the dock breaks into lines.
    """
    for form in panel.findChildren(QFormLayout) + ([panel.layout()] if isinstance(panel.layout(), QFormLayout) else []):
        form.setRowWrapPolicy(QFormLayout.RowWrapPolicy.WrapLongRows)
        for row in range(form.rowCount()):
            item = form.itemAt(row, QFormLayout.ItemRole.LabelRole)
            if item is not None and isinstance(item.widget(), QLabel):
                item.widget().setWordWrap(True)    # a long label breaks into lines
    for editor in panel.findChildren(QAbstractSpinBox) + panel.findChildren(QComboBox):
        editor.setSizePolicy(QSizePolicy.Policy.Ignored, editor.sizePolicy().verticalPolicy())
        editor.setMinimumWidth(NARROW_EDITOR_WIDTH)
        if isinstance(editor, QComboBox):
            editor.setSizeAdjustPolicy(QComboBox.SizeAdjustPolicy.AdjustToMinimumContentsLengthWithIcon)
            editor.setMinimumContentsLength(8)
