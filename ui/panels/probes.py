"""Probes panel: pinned probe points with their illuminance, exportable as CSV."""
from __future__ import annotations

from PySide6.QtWidgets import QGridLayout, QPushButton, QTableWidget, QTableWidgetItem, QVBoxLayout, QWidget

# The value first: the coordinates need a sideways scroll in a narrow dock, the illuminance must not.
COLUMNS = ("E [lx]", "x [m]", "y [m]", "z [m]", "normal")


class ProbesPanel(QWidget):
    """Rows of (x, y, z, nx, ny, nz, E), shown value first; ``export`` and ``clear`` are callbacks of the app."""

    def __init__(self, export, parent=None):
        super().__init__(parent)
        self.rows: list[tuple] = []
        self.table = QTableWidget(0, len(COLUMNS))
        self.table.setHorizontalHeaderLabels(COLUMNS)
        self.pin = QPushButton("Pin last probe")
        self.export = QPushButton("Export CSV…")
        self.clear = QPushButton("Clear")
        buttons = QGridLayout()      # two rows: the panel fits a narrow dock
        buttons.addWidget(self.pin, 0, 0)
        buttons.addWidget(self.clear, 0, 1)
        buttons.addWidget(self.export, 1, 0, 1, 2)
        layout = QVBoxLayout(self)
        layout.addWidget(self.table)
        layout.addLayout(buttons)
        self.export.clicked.connect(export)
        self.clear.clicked.connect(self.clear_rows)

    def add_row(self, row) -> None:
        self.rows.append(tuple(float(v) for v in row))
        r = self.table.rowCount()
        self.table.insertRow(r)
        x, y, z, nx, ny, nz, value = self.rows[-1]
        cells = (f"{value:.1f}", f"{x:.3f}", f"{y:.3f}", f"{z:.3f}", f"({nx:.2f}, {ny:.2f}, {nz:.2f})")
        for c, text in enumerate(cells):
            self.table.setItem(r, c, QTableWidgetItem(text))
        self.table.resizeColumnsToContents()

    def clear_rows(self) -> None:
        self.rows.clear()
        self.table.setRowCount(0)
