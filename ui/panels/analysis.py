"""Analysis panel: a work-plane sensor grid, its statistics, export and clear.

Widgets only (docs/design.md §5): the panel holds the grid parameters and shows what the app
computed. ``app.gui`` builds the grid (``render.analysis.placement``), computes it on the viewport's
renderer and answers the signals; the panel never touches the scene or the renderer.
"""
from __future__ import annotations

from PySide6.QtCore import Qt, Signal
from PySide6.QtGui import QFontDatabase
from PySide6.QtWidgets import (
    QComboBox,
    QDoubleSpinBox,
    QFileDialog,
    QFormLayout,
    QHBoxLayout,
    QLabel,
    QPushButton,
    QSizePolicy,
    QWidget,
)

#: (key, label, unit, default target) of each quantity.
STALE = "⚠ out of date: the sky, sun or accuracy changed since (Compute grid again)"
QUANTITIES = (("illuminance", "Illuminance [lx]", "lx", 300.0),
              ("daylight_factor", "Daylight factor (sky component) [%]", "%", 2.0))


def _metres(minimum: float, maximum: float, step: float, value: float, tooltip: str) -> QDoubleSpinBox:
    """A length editor [m], two decimals."""
    box = QDoubleSpinBox()
    box.setRange(minimum, maximum)
    box.setDecimals(2)
    box.setSingleStep(step)
    box.setValue(value)
    box.setSuffix(" m")
    box.setToolTip(tooltip)
    return box


class AnalysisPanel(QWidget):
    """Grid parameters, a statistics read-out and the compute / export / clear buttons.

    Signals
    -------
    compute_requested()
        "Compute grid" was pressed; read :meth:`parameters`.
    export_requested(str)
        "Export…" chose a folder for the CSV, VTK and PNG files.
    clear_requested()
        "Clear" was pressed (the panel has already cleared its read-out).
    """

    compute_requested = Signal()
    export_requested = Signal(str)
    clear_requested = Signal()

    def __init__(self, parent=None):
        super().__init__(parent)
        form = QFormLayout(self)
        self.height = _metres(-1000.0, 10000.0, 0.05, 0.85,
                              "Work-plane height above ground level (the scene's lowest z) [m]")
        form.addRow("Height [m]", self.height)
        self.spacing = _metres(0.0, 10000.0, 0.5, 1.0,
                               "Distance between neighbouring sensors [m]; the boundary is the scene's footprint")
        form.addRow("Spacing [m]", self.spacing)
        self.wall_margin = _metres(0.0, 100.0, 0.1, 0.0,
                                   "Drop sensors nearer than this to a wall [m] (the perimeter band a daylight "
                                   "assessment leaves out, commonly 0.5 m); 0: none")
        form.addRow("Wall margin [m]", self.wall_margin)
        self.quantity = QComboBox()
        for key, label, _unit, _target in QUANTITIES:
            self.quantity.addItem(label, key)
        self.quantity.setToolTip("Illuminance: sky + sun. Daylight factor: sky component only (no reflected light, "
                                 "no sun), against the unobstructed horizontal illuminance of the same sky")
        form.addRow("Quantity", self.quantity)
        self.target = QDoubleSpinBox()
        self.target.setRange(0.0, 1e6)
        self.target.setDecimals(1)
        self.target.setToolTip("Threshold of the 'share ≥ target' statistic, in the quantity's unit")
        form.addRow("Target", self.target)
        self.compute = QPushButton("Compute grid")
        form.addRow(self.compute)
        self.statistics = QLabel("No grid computed")
        self.statistics.setWordWrap(True)
        self.statistics.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Preferred)
        self.statistics.setTextFormat(Qt.TextFormat.PlainText)
        self.statistics.setFont(QFontDatabase.systemFont(QFontDatabase.SystemFont.FixedFont))
        self.statistics.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        form.addRow(self.statistics)
        self.export = QPushButton("Export…")
        self.export.setToolTip("Write the CSV, VTK and PNG files into a folder (as skylight grid/df --out DIR)")
        self.export.setEnabled(False)
        self.clear = QPushButton("Clear")
        buttons = QHBoxLayout()
        buttons.addWidget(self.export)
        buttons.addWidget(self.clear)
        form.addRow(buttons)
        self._quantity_changed()
        self.quantity.currentIndexChanged.connect(self._quantity_changed)
        self.compute.clicked.connect(self.compute_requested.emit)
        self.export.clicked.connect(self._choose_folder)
        self.clear.clicked.connect(self._clear_clicked)

    # ------------------------------------------------------------ values
    def unit(self) -> str:
        return next(u for k, _l, u, _t in QUANTITIES if k == self.quantity.currentData())

    def parameters(self) -> dict:
        """height [m], spacing [m], wall_margin [m], quantity ('illuminance' or 'daylight_factor'),
        target [lx or %]."""
        return {"height": float(self.height.value()), "spacing": float(self.spacing.value()),
                "wall_margin": float(self.wall_margin.value()), "quantity": self.quantity.currentData(),
                "target": float(self.target.value())}

    def set_quantity(self, key: str) -> None:
        self.quantity.setCurrentIndex(self.quantity.findData(key))

    def _quantity_changed(self, *_args) -> None:
        key = self.quantity.currentData()
        unit, target = next((u, t) for k, _l, u, t in QUANTITIES if k == key)
        self.target.setSuffix(f" {unit}")
        self.target.setSingleStep(0.5 if unit == "%" else 50.0)
        self.target.setValue(target)

    # ------------------------------------------------------------ read-out
    def show_statistics(self, title: str, rows, detail: str = "") -> None:
        """Show ``rows`` of (label, value with unit) under ``title``; ``detail`` (the grid, in words) as tooltip."""
        self.statistics.setToolTip(detail)
        width = max((len(label) for label, _ in rows), default=0)
        self.statistics.setText("\n".join([title, *(f"{label:<{width}}  {value}" for label, value in rows)]))
        self.export.setEnabled(True)

    def mark_stale(self) -> None:
        """The sky, sun or accuracy changed since the grid was computed: say so, and export nothing
        that no longer matches the settings shown."""
        text = self.statistics.text()
        if not text.startswith(STALE):
            self.statistics.setText(f"{STALE}\n{text}")
        self.export.setEnabled(False)

    def show_error(self, text: str) -> None:
        self.statistics.setToolTip("")
        self.statistics.setText(f"⚠ {text}")
        self.export.setEnabled(False)

    def clear_results(self) -> None:
        self.statistics.setToolTip("")
        self.statistics.setText("No grid computed")
        self.export.setEnabled(False)

    def _clear_clicked(self) -> None:
        self.clear_results()
        self.clear_requested.emit()

    def _choose_folder(self) -> None:
        folder = QFileDialog.getExistingDirectory(self, "Export grid files into a folder")
        if folder:
            self.export_requested.emit(folder)
