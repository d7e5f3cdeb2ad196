"""``GuiApp``: the main window built from a ``Settings`` object, wired to its scene, its renderers
and the parts that use them.

The parts, one concern each: ``RenderScheduler`` (when and how the view renders and shows),
``Probes`` (probe clicks and pins), ``AnalysisGrid`` (the Analysis panel's grid) and
``FileActions`` (scenes, settings, exports, their dialogs). ``GuiApp`` keeps the attributes that
``app/commands/gui.py`` and the tests use, each delegating to its part.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from PySide6.QtCore import QSettings, QTimer
from PySide6.QtWidgets import QApplication

from app.gui.files import FileActions
from app.gui.grids import AnalysisGrid
from app.gui.probes import Probes
from app.gui.render_scheduler import RenderScheduler
from app.settings import CameraSettings, Settings
from render.gpu.renderer import Renderer
from render.output.colour_scale import COLORMAPS
from sample_scenes import SAMPLES_DIR
from sky_models.errors import InputError
from sky_models.sun import day_of_year
from ui.main_window import MainWindow
from ui.viewport import OrbitCamera, set_default_gl_format

DEFAULT_SCENE = SAMPLES_DIR / "courtyard"


def sky_model_specs() -> dict:
    try:
        from sky_models.registry import SKY_MODELS
    except ImportError:  # the registry is not installed yet: only "none" is offered
        return {}
    return dict(SKY_MODELS)


def ensure_application() -> QApplication:
    """The QApplication, created with the OpenGL 4.3 core default format."""
    app = QApplication.instance()
    if app is None:
        set_default_gl_format()
        app = QApplication(sys.argv[:1])
        app.setOrganizationName("SkylightStudio")
        app.setApplicationName("Skylight Studio")
    return app


def _part(part: str, name: str) -> property:
    """A ``GuiApp`` attribute that is ``self.<part>.<name>``, read and written there."""
    return property(lambda self: getattr(getattr(self, part), name),
                    lambda self, value: setattr(getattr(self, part), name, value),
                    doc=f"``{part}.{name}``")


class GuiApp:
    """One main window, its scene, its settings and its renderers (image and probes)."""

    def __init__(self, settings: Settings | None = None, scene_path=None, store: QSettings | None = None):
        self.settings = settings or Settings()
        self.scene = None
        self.scene_path: Path | None = None
        self.renderer: Renderer | None = None
        self.probe_renderer: Renderer | None = None
        self._sky_model_seen = self.settings.sky.model   # at the last edit (a switch to Perez takes the date)
        self.scheduler = RenderScheduler(self)
        self.probes = Probes(self)
        self.grids = AnalysisGrid(self)
        self.files = FileActions(self, store)
        self.window = MainWindow(self.settings, sky_model_specs(), COLORMAPS, self.edited, self.probes.export_dialog)
        self.viewport = self.window.viewport
        self._connect()
        self.files.rebuild_menus()
        self._scene_to_load = Path(scene_path) if scene_path else DEFAULT_SCENE

    # ------------------------------------------------------------ the parts' attributes
    store = _part("files", "store")
    last_result = _part("scheduler", "last_result")
    last_coarse = _part("scheduler", "last_coarse")
    busy = _part("scheduler", "busy")
    pending = _part("scheduler", "pending")
    cancel_requested = _part("scheduler", "cancel_requested")
    generation = _part("scheduler", "generation")
    rendered_generation = _part("scheduler", "rendered_generation")
    render_count = _part("scheduler", "render_count")
    on_rendered = _part("scheduler", "on_rendered")
    timer = _part("scheduler", "timer")
    up_to_date = _part("scheduler", "up_to_date")
    cancel = _part("scheduler", "cancel")
    request_render = _part("scheduler", "request_render")
    plan = _part("scheduler", "plan")
    render = _part("scheduler", "render")
    redisplay = _part("scheduler", "redisplay")
    ensure_fine = _part("scheduler", "ensure_fine")
    last_probe = _part("probes", "last_probe")
    last_probe_plan = _part("probes", "last_plan")
    probe_pixel = _part("probes", "probe_pixel")
    probe_missed = _part("probes", "missed")
    pin_last_probe = _part("probes", "pin_last")
    export_probes = _part("probes", "export")
    export_probes_dialog = _part("probes", "export_dialog")
    grid_state = _part("grids", "state")
    grid_pixels = _part("grids", "pixels")
    compute_grid = _part("grids", "compute")
    clear_grid = _part("grids", "clear")
    export_grid = _part("grids", "export")
    project_points = _part("grids", "project_points")
    recent_files = _part("files", "recent_files")
    persist_settings = _part("files", "persist_settings")
    stored_settings = staticmethod(FileActions.stored_settings)
    open_scene = _part("files", "open_scene")
    export = _part("files", "export")
    export_dialog = _part("files", "export_dialog")
    save_settings = _part("files", "save_settings")
    load_settings = _part("files", "load_settings")
    apply_settings = _part("files", "apply_settings")
    save_settings_dialog = _part("files", "save_settings_dialog")
    load_settings_dialog = _part("files", "load_settings_dialog")
    open_scene_dialog = _part("files", "open_scene_dialog")

    # ------------------------------------------------------------ wiring
    def _connect(self) -> None:
        w, v = self.window, self.viewport
        files, probes, grids, scheduler = self.files, self.probes, self.grids, self.scheduler
        v.context_ready.connect(self._context_ready)
        v.camera_changed.connect(lambda: self._camera_moved(True))
        v.camera_settled.connect(lambda: self._camera_moved(False))
        v.probe_clicked.connect(probes.probe_pixel)
        v.probe_missed.connect(probes.missed)
        v.home_requested.connect(self.home_view)
        v.fit_requested.connect(self.fit_view)
        v.files_dropped.connect(lambda paths: files.open_scene(paths[0]))
        w.cancel_button.clicked.connect(scheduler.cancel)
        w.open_action.triggered.connect(files.open_scene_dialog)
        w.save_settings_action.triggered.connect(files.save_settings_dialog)
        w.load_settings_action.triggered.connect(files.load_settings_dialog)
        w.export_png_action.triggered.connect(lambda: files.export_dialog("png"))
        w.export_exr_action.triggered.connect(lambda: files.export_dialog("exr"))
        w.export_probes_action.triggered.connect(probes.export_dialog)
        w.quit_action.triggered.connect(w.close)
        w.home_action.triggered.connect(self.home_view)
        w.fit_action.triggered.connect(self.fit_view)
        w.refresh_action.triggered.connect(lambda: scheduler.request_render(False))
        w.probes_panel.pin.clicked.connect(probes.pin_last)
        a = w.analysis_panel
        a.compute_requested.connect(grids.compute)
        a.export_requested.connect(grids.export)
        a.clear_requested.connect(grids.clear)

    def show(self) -> None:
        self.window.resize(1280, 800)
        self.window.show()

    def _context_ready(self) -> None:
        QTimer.singleShot(0, lambda: self.files.open_scene(self._scene_to_load))

    # ------------------------------------------------------------ renderers
    def make_renderer(self, scene) -> Renderer:
        """The one place the GUI builds a ``Renderer``: ``scene`` on the viewport's GL context (the
        caller makes it current) with the settings' ``render_settings()``."""
        return Renderer(self.viewport.ctx, scene, self.settings.render_settings())

    def ensure_probe_renderer(self) -> Renderer:
        """The renderer of probe clicks and grids (beside the image's), built on first use; the
        viewport's context current."""
        if self.probe_renderer is None:
            self.probe_renderer = self.make_renderer(self.scene)
        return self.probe_renderer

    def release_renderers(self) -> None:
        """Release both renderers' GL objects (the viewport's context current) and forget them."""
        for r in (self.renderer, self.probe_renderer):
            if r is not None:
                r.release()
        self.renderer = self.probe_renderer = None

    # ------------------------------------------------------------ edits
    def edited(self, section: str, live: bool) -> None:
        """A panel (or the camera, or loaded settings: ``section``) edited the settings; ``live``
        while a control is dragged. The render scheduler then renders or re-colours."""
        # the Sun panel's date, or a sky just switched to Perez (not an edit of the day itself)
        switched = section == "sky" and self.settings.sky.model != self._sky_model_seen
        self._sky_model_seen = self.settings.sky.model
        if section == "sun" or switched:
            self._perez_day_from_sun_date()
        if section == "sky":
            self.window.sun_panel.refresh_dni()
        if section in ("sky", "sun", "accuracy", "settings") and self.grids.state is not None:
            self.window.analysis_panel.mark_stale()   # its values are the old inputs'
        self.scheduler.edited(section, live)

    def _perez_day_from_sun_date(self) -> None:
        """A Perez sky with the sun from site and time takes the local time's day of year (its
        extraterrestrial irradiance), as ``skylight render --time`` does; the Sky panel shows it.
        Run when the date changes or the sky becomes Perez: a day typed in the Sky panel stands
        until the date changes (as ``--day-of-year`` beats ``--time``)."""
        s = self.settings
        if s.sky.model != "perez" or s.sun.source != "site" or not s.sun.local_time:
            return
        try:
            day = float(day_of_year(s.sun.local_time))
        except InputError:
            return   # the render reports the bad time
        if s.sky.parameters.get("day_of_year") != day:
            s.sky.parameters["day_of_year"] = day
            self.window.sky_panel.show_parameter("day_of_year", day)

    # ------------------------------------------------------------ camera
    def reset_camera(self) -> None:
        """The viewport's camera from the settings' camera, or the scene's where the settings have none."""
        c = self.scene.camera if self.settings.camera is None else self.settings.camera
        self.viewport.camera = OrbitCamera(c.position, c.target, c.fov_deg)

    def home_view(self) -> None:
        if self.scene is None:
            return
        self.settings.camera = None
        self.reset_camera()
        self.edited("camera", False)

    def fit_view(self) -> None:
        if self.scene is None or self.viewport.camera is None:
            return
        cam = self.viewport.camera
        bounds = np.asarray(self.scene.bounds, dtype=float)
        cam.target = bounds.mean(axis=0)
        radius = max(0.5 * float(np.linalg.norm(bounds[1] - bounds[0])), 1.0)
        cam.distance = radius / np.sin(np.radians(cam.fov_deg / 2.0))
        self._camera_moved(False)

    def _camera_moved(self, live: bool) -> None:
        cam = self.viewport.camera
        if cam is None:
            return
        self.settings.camera = CameraSettings([float(x) for x in cam.position], [float(x) for x in cam.target],
                                              [0.0, 0.0, 1.0], float(cam.fov_deg))
        self.edited("camera", live)

    def close(self) -> None:
        self.scheduler.timer.stop()
        if self.viewport.ctx is not None:
            self.viewport.make_current()
            self.release_renderers()
            self.viewport.doneCurrent()
        self.renderer = self.probe_renderer = None
        self.viewport.release_gl()
        self.window.close()
