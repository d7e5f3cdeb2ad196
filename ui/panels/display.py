"""Display panel: false colour or shaded, colormap, automatic or fixed range, log scale, contours, and
whether an exported PNG carries a caption (sky, sun, date, accuracy) under the view."""
from __future__ import annotations

from PySide6.QtWidgets import QCheckBox, QComboBox, QDoubleSpinBox, QFormLayout, QSpinBox, QWidget


class DisplayPanel(QWidget):
    def __init__(self, settings, colormaps, changed, parent=None):
        super().__init__(parent)
        self.settings = settings
        self.changed = changed
        form = QFormLayout(self)
        self.view = QComboBox()
        self.view.addItem("False-colour illuminance", "falsecolor")
        self.view.addItem("Shaded", "shaded")
        form.addRow("View", self.view)
        self.colormap = QComboBox()
        for name in colormaps:
            self.colormap.addItem(name, name)
        form.addRow("Colormap", self.colormap)
        self.auto = QCheckBox("Automatic range")
        form.addRow(self.auto)
        self.lo = QDoubleSpinBox(); self.hi = QDoubleSpinBox()
        for w, tip in ((self.lo, "Lower end of the false-colour range [lx]"),
                       (self.hi, "Upper end of the false-colour range [lx]")):
            w.setRange(0.0, 1e6); w.setDecimals(1); w.setSuffix(" lx"); w.setKeyboardTracking(False); w.setToolTip(tip)
            w.setSingleStep(100.0)
        form.addRow("Min [lx]", self.lo)
        form.addRow("Max [lx]", self.hi)
        self.log = QCheckBox("Logarithmic scale")
        form.addRow(self.log)
        self.contours = QSpinBox(); self.contours.setRange(0, 20)
        self.contours.setToolTip("Number of isolux contour lines (0: none)")
        form.addRow("Contours", self.contours)
        self.caption = QCheckBox("Caption on PNG export")
        self.caption.setToolTip("A band under the exported view naming the scene, the scale, the sky and its "
                                "parameters, the sun's position, place and time, and the accuracy settings "
                                "(a grid's picture always has its own)")
        form.addRow(self.caption)
        self.sync()
        for sig in (self.view.currentIndexChanged, self.colormap.currentIndexChanged, self.auto.toggled,
                    self.lo.valueChanged, self.hi.valueChanged, self.log.toggled, self.contours.valueChanged,
                    self.caption.toggled):
            sig.connect(self._edited)

    def _widgets(self):
        return (self.view, self.colormap, self.auto, self.lo, self.hi, self.log, self.contours, self.caption)

    def sync(self) -> None:
        d = self.settings.display
        for w in self._widgets():
            w.blockSignals(True)
        self.view.setCurrentIndex(self.view.findData(d.view))
        self.colormap.setCurrentIndex(max(0, self.colormap.findData(d.colormap)))
        self.auto.setChecked(not d.lux_range)
        lo, hi = d.lux_range if d.lux_range else (0.0, 10000.0)
        self.lo.setValue(lo); self.hi.setValue(hi)
        self.log.setChecked(bool(d.log))
        self.contours.setValue(int(d.contours))
        self.caption.setChecked(bool(d.caption))
        for w in self._widgets():
            w.blockSignals(False)
        self._update()

    def _update(self) -> None:
        falsecolor = self.view.currentData() == "falsecolor"
        for w in (self.colormap, self.auto, self.log, self.contours):
            w.setEnabled(falsecolor)
        for w in (self.lo, self.hi):
            w.setEnabled(falsecolor and not self.auto.isChecked())

    def _edited(self, *_args) -> None:
        d = self.settings.display
        d.view = self.view.currentData()
        d.colormap = self.colormap.currentData()
        d.lux_range = None if self.auto.isChecked() else [float(self.lo.value()), float(self.hi.value())]
        d.log = self.log.isChecked()
        d.contours = int(self.contours.value())
        d.caption = self.caption.isChecked()
        self._update()
        self.changed(False)
