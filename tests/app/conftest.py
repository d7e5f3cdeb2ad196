"""Fixtures of the application tests: GUIs on Qt's GLX context under Xvfb (pytest-xvfb).

PySide6 is a hard dependency: it is imported, not skipped, so a broken install fails the suite.
"""
from __future__ import annotations

import os

os.environ.setdefault("QT_QPA_PLATFORM", "xcb")  # QOpenGLWidget has no GL on "offscreen"

import pytest  # noqa: E402
from PySide6.QtCore import QSettings  # noqa: E402

from ui.viewport import set_default_gl_format  # noqa: E402

set_default_gl_format()  # before pytest-qt creates the QApplication

from app.gui import DEFAULT_SCENE, GuiApp  # noqa: E402
from tests.support.gui import TIMEOUT_MS, small_settings  # noqa: E402


@pytest.fixture
def make_gui(qtbot, tmp_path, gl_context):
    """GUIs on Qt's GLX context; the session's headless EGL context is made current again after."""
    made = []

    def make(settings=None, scene=DEFAULT_SCENE):
        store = QSettings(str(tmp_path / "qsettings.ini"), QSettings.Format.IniFormat)
        gui = GuiApp(settings or small_settings(), scene, store=store)
        qtbot.addWidget(gui.window)
        gui.window.resize(900, 600)
        gui.show()
        made.append(gui)
        qtbot.waitUntil(gui.up_to_date, timeout=TIMEOUT_MS)
        return gui

    yield make
    from PySide6.QtCore import QCoreApplication, QEvent

    for gui in made:
        gui.close()
        gui.window.deleteLater()
    # Deleted now, while Qt's GLX context can still be made current (the widget's compositor frees
    # its resources on it); with the EGL context current first, Qt fails to ("QRhiGles2: Failed to
    # make context current") at the exit of the test run.
    QCoreApplication.sendPostedEvents(None, QEvent.Type.DeferredDelete)
    gl_context.__enter__()


