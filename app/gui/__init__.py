"""The GUI's wiring: builds the main window from a ``Settings`` object and connects it to the renderer.

The widgets (``ui``) edit the settings; this package renders them on the viewport's own GL
context with the same ``Renderer``, ``build_inputs`` and ``export_image`` as the CLI, so a GUI
state saved as JSON replays headless with ``skylight render SCENE --settings FILE``.
``application.GuiApp`` wires the parts: ``render_scheduler``, ``probes``, ``grids`` and ``files``.
"""
from app.gui.application import DEFAULT_SCENE, GuiApp, ensure_application
from app.gui.grids import GridState

__all__ = ["DEFAULT_SCENE", "GridState", "GuiApp", "ensure_application"]
