"""The main window: the viewport in the centre, one dock per panel, a status bar with progress.

It is layout only. ``app.gui`` connects its actions and panels to the settings and the renderer.
"""
from __future__ import annotations

from PySide6.QtCore import Qt
from PySide6.QtGui import QAction, QKeySequence
from PySide6.QtWidgets import QDockWidget, QLabel, QMainWindow, QMessageBox, QProgressBar, QPushButton, QScrollArea

from ui.panels.accuracy import AccuracyPanel
from ui.panels.analysis import AnalysisPanel
from ui.panels.common import fit_narrow
from ui.panels.display import DisplayPanel
from ui.panels.plan import PlanPanel
from ui.panels.probes import ProbesPanel
from ui.panels.sky import SkyPanel
from ui.panels.sun import SunPanel
from ui.viewport import Viewport

#: Default and least width of the side docks [px]: at 1280 px the render gets over half the window.
DOCK_WIDTH = 290
DOCK_MIN_WIDTH = 220


class MainWindow(QMainWindow):
    def __init__(self, settings, sky_models: dict, colormaps, changed, export_probes, parent=None):
        """``changed(section, live)`` is called whenever a panel edits ``settings``."""
        super().__init__(parent)
        self.setWindowTitle("Skylight Studio")
        self.setAcceptDrops(True)
        self.viewport = Viewport()
        self.setCentralWidget(self.viewport)
        self.sky_panel = SkyPanel(settings, sky_models, lambda live: changed("sky", live))
        self.sun_panel = SunPanel(settings, lambda live: changed("sun", live))
        self.accuracy_panel = AccuracyPanel(settings, lambda live: changed("accuracy", live))
        self.display_panel = DisplayPanel(settings, colormaps, lambda live: changed("display", live))
        self.plan_panel = PlanPanel()
        self.probes_panel = ProbesPanel(export_probes)
        self.analysis_panel = AnalysisPanel()
        self.docks = {}
        left = Qt.DockWidgetArea.LeftDockWidgetArea
        right = Qt.DockWidgetArea.RightDockWidgetArea
        for name, panel, area in (("Sky", self.sky_panel, left), ("Sun", self.sun_panel, left),
                                  ("Accuracy", self.accuracy_panel, right), ("Display", self.display_panel, right),
                                  ("Effect plan", self.plan_panel, right), ("Probes", self.probes_panel, right),
                                  ("Analysis", self.analysis_panel, right)):
            dock = QDockWidget(name, self)
            dock.setObjectName(f"dock_{name}")
            scroll = QScrollArea()
            scroll.setWidgetResizable(True)
            dock.setMinimumWidth(DOCK_MIN_WIDTH)
            fit_narrow(panel)
            scroll.setWidget(panel)
            dock.setWidget(scroll)
            self.addDockWidget(area, dock)
            self.docks[name] = dock
        # two tab groups per side keep the docks narrow and leave the width to the render
        self.tabifyDockWidget(self.docks["Sky"], self.docks["Sun"])
        self.tabifyDockWidget(self.docks["Accuracy"], self.docks["Display"])
        self.tabifyDockWidget(self.docks["Effect plan"], self.docks["Probes"])
        self.tabifyDockWidget(self.docks["Probes"], self.docks["Analysis"])
        for name in ("Sky", "Accuracy", "Effect plan"):
            self.docks[name].raise_()
        self.resizeDocks([self.docks["Sky"], self.docks["Accuracy"]], [DOCK_WIDTH, DOCK_WIDTH],
                         Qt.Orientation.Horizontal)

        status = self.statusBar()
        self.message = QLabel("Ready")
        self.probe_label = QLabel("")
        self.progress = QProgressBar()
        self.progress.setRange(0, 1000)
        self.progress.setMinimumWidth(260)      # its text: "shadow maps 2816/8100", "edge refinement: …"
        self.progress.setMaximumWidth(420)
        self.progress.setVisible(False)
        self.cancel_button = QPushButton("Cancel")
        self.cancel_button.setVisible(False)
        status.addWidget(self.message, 1)
        status.addWidget(self.probe_label, 1)
        status.addPermanentWidget(self.progress)
        status.addPermanentWidget(self.cancel_button)

        self._build_menus()
        self.last_error = ""
        self.error_count = 0
        self._error_box: QMessageBox | None = None

    def _action(self, menu, text: str, shortcut=None) -> QAction:
        action = QAction(text, self)
        if shortcut is not None:
            action.setShortcut(QKeySequence(shortcut))
        menu.addAction(action)
        return action

    def _build_menus(self) -> None:
        bar = self.menuBar()
        file = bar.addMenu("&File")
        self.open_action = self._action(file, "&Open scene…", QKeySequence.StandardKey.Open)
        self.samples_menu = file.addMenu("Sample scenes")
        self.recent_menu = file.addMenu("Recent scenes")
        file.addSeparator()
        self.load_settings_action = self._action(file, "&Load settings…", "Ctrl+L")
        self.save_settings_action = self._action(file, "&Save settings…", QKeySequence.StandardKey.Save)
        file.addSeparator()
        self.export_png_action = self._action(file, "Export screenshot &PNG…", "Ctrl+E")
        self.export_exr_action = self._action(file, "Export illuminance &EXR…", "Ctrl+Shift+E")
        self.export_probes_action = self._action(file, "Export probes &CSV…")
        file.addSeparator()
        self.quit_action = self._action(file, "&Quit", QKeySequence.StandardKey.Quit)
        view = bar.addMenu("&View")
        self.home_action = self._action(view, "Scene's default view", "Home")
        self.fit_action = self._action(view, "Fit to scene", "F")
        self.refresh_action = self._action(view, "Render again", "F5")
        view.addSeparator()
        for dock in self.docks.values():
            view.addAction(dock.toggleViewAction())

    # ------------------------------------------------------------ feedback
    def show_message(self, text: str) -> None:
        self.message.setText(text)

    def show_error(self, title: str, text: str, modal: bool = True) -> None:
        """Show an error and keep running (a status-bar line; a message box when ``modal``)."""
        self.last_error = f"{title}: {text}"
        self.error_count += 1
        self.message.setText(f"⚠ {self.last_error}")
        if modal:
            # One box, showing the latest error: a run of failed renders does not pile up boxes.
            box = self._error_box
            if box is None:
                box = QMessageBox(QMessageBox.Icon.Warning, title, text, QMessageBox.StandardButton.Ok, self)
                box.setModal(False)
                self._error_box = box
            box.setWindowTitle(title)
            box.setText(text)
            box.show()
            box.raise_()

    def set_busy(self, busy: bool) -> None:
        self.progress.setVisible(busy)
        self.cancel_button.setVisible(busy)
        self.cancel_button.setEnabled(busy)
        if busy:
            self.progress.setValue(0)

    def set_progress(self, fraction: float, message: str) -> None:
        self.progress.setValue(int(max(0.0, min(1.0, fraction)) * 1000))
        self.progress.setFormat(message or "%p%")

    def dragEnterEvent(self, event) -> None:
        if event.mimeData().hasUrls():
            event.acceptProposedAction()

    def dropEvent(self, event) -> None:
        self.viewport.dropEvent(event)
