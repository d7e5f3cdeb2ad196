"""The GUI's wiring: builds the main window from a ``Settings`` object and connects it to the renderer.

The widgets (``ui``) edit the settings; this module renders them on the viewport's own GL
context with the same ``Renderer``, ``build_inputs`` and ``export_image`` as the CLI, so a GUI
state saved as JSON replays headless with ``skylight render SCENE --settings FILE``.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from PySide6.QtCore import QSettings, QTimer
from PySide6.QtWidgets import QApplication, QFileDialog

from app.pipeline import build_inputs, export_image, picture_caption, settings_where, sky_label, view_images
from app.settings import CameraSettings, Settings
from render.analysis.grids import drop_outdoor, work_plane_grid
from render.analysis.results import (
    DF_NAME,
    DF_SHORT,
    compute_grid,
    grid_statistics,
    illuminance_quantity,
    render_picture,
    write_grid_csv,
    write_grid_vtk,
)
from render.gpu.camera import nearest_distance, view_projection
from render.gpu.renderer import RenderCancelled, Renderer
from render.output.export import ExportError, check_target, prepare_folder, write_csv
from render.output.false_colour import COLORMAPS, false_colour, resolve_range
from render.scene import Camera, load_scene
from sample_scenes import SAMPLES_DIR
from sky_models.errors import InputError
from sky_models.registry import create_sky_model
from sky_models.sun import day_of_year
from ui.main_window import MainWindow
from ui.viewport import OrbitCamera, set_default_gl_format

DEFAULT_SCENE = SAMPLES_DIR / "courtyard"
COARSE_DELTA_DEG = 15.0
#: [lx] Level of the daylight factor's CIE overcast sky (the factor is a ratio: any level gives it).
DF_SKY_LUX = 10000.0
COARSE_SHADOW = 256
DEBOUNCE_MS = 300
MAX_RECENT = 8


@dataclass
class GridState:
    """The Analysis panel's last computed grid: what the viewport shows and Export writes."""

    result: object              # render.analysis.results.GridResult
    daylight_factor: bool       # the quantity: DF (sky component) [%] or illuminance [lx]
    values: np.ndarray          # (N,) the quantity's values, in ``statistics.unit``
    statistics: object          # render.analysis.results.GridStatistics
    stem: str                   # file stem: "df" or "grid", as ``skylight df/grid --out DIR``
    # DF: the unobstructed horizontal sky illuminance [lx] of the view's sky when it was computed
    # (None: no sky in the view), to show the DF on the image's lux scale.
    view_unobstructed: float | None = None
    caption: tuple = ()         # the exported picture's lines (app.pipeline.picture_caption)

    @property
    def grid(self):
        return self.result.grid

    def arrays(self) -> dict:
        """The CSV/VTK columns ``skylight df/grid`` writes."""
        arrays = {"illuminance_lx": self.result.illuminance}
        if self.daylight_factor:
            arrays["df_sky_component_pct"] = self.result.daylight_factor
        return arrays

    def overlay_lux(self) -> np.ndarray:
        """Per-sensor illuminance [lx] for the dots (the image's legend is in lx): the total; for the DF
        (under its own overcast sky) DF × the view sky's unobstructed horizontal illuminance, else
        the overcast sky's illuminance."""
        if not self.daylight_factor:
            return self.result.illuminance
        if self.view_unobstructed is None:
            return self.result.sky_illuminance
        return np.asarray(self.result.daylight_factor, dtype=np.float64) / 100.0 * self.view_unobstructed


def sky_model_specs() -> dict:
    try:
        from sky_models.registry import SKY_MODELS
    except ImportError:  # the registry is not installed yet: only "none" is offered
        return {}
    return dict(SKY_MODELS)


def sample_scenes() -> list[Path]:
    if not SAMPLES_DIR.is_dir():
        return []
    return sorted(p for p in SAMPLES_DIR.iterdir() if p.is_dir() and (p / "scene.toml").exists())


def ensure_application() -> QApplication:
    """The QApplication, created with the OpenGL 4.3 core default format."""
    app = QApplication.instance()
    if app is None:
        set_default_gl_format()
        app = QApplication(sys.argv[:1])
        app.setOrganizationName("SkylightStudio")
        app.setApplicationName("Skylight Studio")
    return app


class GuiApp:
    """One main window, its scene, its settings and its renderers (image and probes)."""

    def __init__(self, settings: Settings | None = None, scene_path=None, store: QSettings | None = None):
        self.settings = settings or Settings()
        self.store = store
        self.scene = None
        self.scene_path: Path | None = None
        self.renderer: Renderer | None = None
        self.probe_renderer: Renderer | None = None
        self.last_result = None              # the last fine RenderResult (the settings' accuracy)
        self.last_coarse = False
        self.last_probe = None               # (point_local, normal, E)
        self._display_failed = False         # the status bar shows a display error
        self._shown = None                   # (result, settings) of the image on the viewport
        self._sky_model_seen = self.settings.sky.model   # at the last edit (a switch to Perez takes the date)
        self.last_probe_plan = None          # its effect plan (edge refinement included)
        self.grid_state: GridState | None = None   # the Analysis panel's last grid
        self.grid_pixels = None              # (cols, rows) of the grid dots drawn on the shown image
        self.busy = False
        self.pending: bool | None = None     # a render requested while busy: its coarseness
        self.cancel_requested = False
        self.generation = 0                  # edits to the settings
        self.rendered_generation = -1        # the edit the last fine render reflects
        self.render_count = 0
        self.on_rendered = []                # callbacks(result, coarse)
        self.window = MainWindow(self.settings, sky_model_specs(), COLORMAPS, self._changed, self.export_probes_dialog)
        self.viewport = self.window.viewport
        self.timer = QTimer()
        self.timer.setSingleShot(True)
        self.timer.setInterval(DEBOUNCE_MS)
        self.timer.timeout.connect(lambda: self.request_render(coarse=False))
        self._connect()
        self._rebuild_menus()
        self._scene_to_load = Path(scene_path) if scene_path else DEFAULT_SCENE

    # ------------------------------------------------------------ wiring
    def _connect(self) -> None:
        w, v = self.window, self.viewport
        v.context_ready.connect(self._context_ready)
        v.camera_changed.connect(lambda: self._camera_moved(True))
        v.camera_settled.connect(lambda: self._camera_moved(False))
        v.probe_clicked.connect(self.probe_pixel)
        v.probe_missed.connect(self.probe_missed)
        v.home_requested.connect(self.home_view)
        v.fit_requested.connect(self.fit_view)
        v.files_dropped.connect(lambda paths: self.open_scene(paths[0]))
        w.cancel_button.clicked.connect(self.cancel)
        w.open_action.triggered.connect(self.open_scene_dialog)
        w.save_settings_action.triggered.connect(self.save_settings_dialog)
        w.load_settings_action.triggered.connect(self.load_settings_dialog)
        w.export_png_action.triggered.connect(lambda: self.export_dialog("png"))
        w.export_exr_action.triggered.connect(lambda: self.export_dialog("exr"))
        w.export_probes_action.triggered.connect(self.export_probes_dialog)
        w.quit_action.triggered.connect(w.close)
        w.home_action.triggered.connect(self.home_view)
        w.fit_action.triggered.connect(self.fit_view)
        w.refresh_action.triggered.connect(lambda: self.request_render(False))
        w.probes_panel.pin.clicked.connect(self.pin_last_probe)
        a = w.analysis_panel
        a.compute_requested.connect(self.compute_grid)
        a.export_requested.connect(self.export_grid)
        a.clear_requested.connect(self.clear_grid)

    def _rebuild_menus(self) -> None:
        w = self.window
        w.samples_menu.clear()
        for path in sample_scenes():
            w.samples_menu.addAction(path.name, lambda p=path: self.open_scene(p))
        w.recent_menu.clear()
        for path in self.recent_files():
            w.recent_menu.addAction(path, lambda p=path: self.open_scene(p))

    def show(self) -> None:
        self.window.resize(1280, 800)
        self.window.show()

    def _context_ready(self) -> None:
        QTimer.singleShot(0, lambda: self.open_scene(self._scene_to_load))

    # ------------------------------------------------------------ persistence
    def recent_files(self) -> list[str]:
        if self.store is None:
            return []
        value = self.store.value("recent", [])
        if isinstance(value, str):
            value = [value]
        return [str(v) for v in (value or [])]

    def _remember(self, path: Path) -> None:
        if self.store is None:
            return
        recent = [str(path)] + [p for p in self.recent_files() if p != str(path)]
        self.store.setValue("recent", recent[:MAX_RECENT])
        self._rebuild_menus()

    def persist_settings(self) -> None:
        if self.store is not None:
            self.store.setValue("last_settings", self.settings.copy(camera=None).to_json())
            self.store.sync()

    @staticmethod
    def stored_settings(store: QSettings) -> Settings | None:
        text = store.value("last_settings")
        if not text:
            return None
        try:
            import json
            return Settings.from_dict(json.loads(text))
        except Exception:  # noqa: BLE001 - a stale or broken entry is ignored
            return None

    # ------------------------------------------------------------ scene
    def open_scene(self, path) -> bool:
        path = Path(path)
        try:
            scene = load_scene(path)
        except Exception as exc:  # noqa: BLE001 - shown, the app keeps the old scene
            self.window.show_error("Cannot open scene", str(exc))
            return False
        self.viewport.make_current()
        try:
            for r in (self.renderer, self.probe_renderer):
                if r is not None:
                    r.release()
            self.renderer = self.probe_renderer = None
            self.renderer = Renderer(self.viewport.ctx, scene, self.settings.render_settings())
        except Exception as exc:  # noqa: BLE001
            self.window.show_error("Cannot prepare the scene for rendering", str(exc))
            return False
        finally:
            self.viewport.doneCurrent()
        self.scene, self.scene_path = scene, path
        self._prefill_site(scene)
        self.last_result = None
        self.clear_grid()
        self.window.setWindowTitle(f"Skylight Studio — {scene.name}")
        self._remember(path)
        self._reset_camera()
        self.request_render(False)
        return True

    def _prefill_site(self, scene) -> None:
        """Fill the Sun panel's place and time from the scene's ``[site]`` where the settings name
        none (or hold what a previous scene's site filled in): latitude, longitude, elevation and
        noon on 21 June in the site's time zone."""
        site = getattr(scene, "site", None)
        if site is None:
            return
        from datetime import datetime
        from zoneinfo import ZoneInfo

        sun = self.settings.sun
        try:
            when = datetime(2026, 6, 21, 12, 0, 0, tzinfo=ZoneInfo(site.timezone)).isoformat(timespec="seconds")
        except Exception:  # noqa: BLE001 - the scene loader checked the zone; keep the settings' time
            when = None
        fill = {"latitude_deg": float(site.latitude_deg), "longitude_deg": float(site.longitude_deg),
                "elevation_m": float(site.elevation_m), "local_time": when}
        previous = getattr(self, "_site_filled", {})
        no_place = sun.latitude_deg is None or sun.longitude_deg is None
        filled = {}
        for name, value in fill.items():
            current = getattr(sun, name)
            unset = current is None or (name == "elevation_m" and no_place and current == 0.0)
            if value is not None and (unset or (name in previous and current == previous[name])):
                setattr(sun, name, value)
                filled[name] = value
        self._site_filled = filled
        self.window.sun_panel.sync()

    def _reset_camera(self) -> None:
        c = self.scene.camera if self.settings.camera is None else self.settings.camera
        self.viewport.camera = OrbitCamera(c.position, c.target, c.fov_deg)

    def home_view(self) -> None:
        if self.scene is None:
            return
        self.settings.camera = None
        self._reset_camera()
        self._changed("camera", False)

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
        self._changed("camera", live)

    # ------------------------------------------------------------ rendering
    def _changed(self, section: str, live: bool) -> None:
        self.generation += 1
        # the Sun panel's date, or a sky just switched to Perez (not an edit of the day itself)
        switched = section == "sky" and self.settings.sky.model != self._sky_model_seen
        self._sky_model_seen = self.settings.sky.model
        if section == "sun" or switched:
            self._perez_day_from_sun_date()
        if section == "display":
            self.redisplay()
            self.rendered_generation = self.generation if self.rendered_generation == self.generation - 1 \
                else self.rendered_generation
            return
        if section == "sky":
            self.window.sun_panel.refresh_dni()
        if section in ("sky", "sun", "accuracy", "settings") and self.grid_state is not None:
            self.window.analysis_panel.mark_stale()   # its values are the old inputs'
        if live:
            self.request_render(coarse=section == "camera")
        self.timer.start()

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

    def up_to_date(self) -> bool:
        """True when the last fine render reflects every edit and nothing is running."""
        return not self.busy and not self.timer.isActive() and self.pending is None and \
            self.rendered_generation == self.generation and self.last_result is not None

    def cancel(self) -> None:
        self.cancel_requested = True

    def _render_settings_for(self, coarse: bool) -> Settings:
        if not coarse:
            return self.settings
        s = self.settings.copy(camera=self.settings.camera)
        s.accuracy.dtheta_deg = max(COARSE_DELTA_DEG, s.accuracy.dtheta_deg)
        s.accuracy.dphi_deg = max(COARSE_DELTA_DEG, s.accuracy.dphi_deg)
        s.accuracy.shadow_resolution = min(COARSE_SHADOW, s.accuracy.shadow_resolution)
        return s

    def _progress(self, fraction: float, message: str) -> None:
        self.window.set_progress(fraction, message)
        QApplication.processEvents()
        self.viewport.make_current()

    def request_render(self, coarse: bool = False) -> None:
        if self.renderer is None:
            return
        if self.busy:
            self.pending = coarse if self.pending is None else (self.pending and coarse)
            if not coarse:
                self.cancel_requested = True   # a newer complete edit supersedes this render
            return
        self.render(coarse)
        while self.pending is not None and not self.busy:
            coarse, self.pending = self.pending, None
            self.render(coarse)

    def plan(self, settings: Settings | None = None):
        """The effect plan of the current settings (before rendering)."""
        settings = settings or self.settings
        inputs = build_inputs(settings, self.scene)
        self.viewport.make_current()
        try:
            return self.renderer.plan_image(inputs.camera, settings.display.width, settings.display.height,
                                            inputs.elements, inputs.sun, settings.render_settings())
        finally:
            self.viewport.doneCurrent()

    def render(self, coarse: bool = False):
        """Render the settings' view now on the viewport's context; returns the RenderResult or None."""
        generation = self.generation
        settings = self._render_settings_for(coarse)
        w = self.window
        self.busy = True
        self.cancel_requested = False
        w.set_busy(True)
        try:
            settings.validate()
            inputs = build_inputs(settings, self.scene)
            rs = settings.render_settings()
            width, height = settings.display.width, settings.display.height
            self.viewport.make_current()
            request = self.renderer.image_request(inputs.camera, width, height, inputs.elements, inputs.sun, rs)
            plan = request.effects   # shown while it runs: the plan the render follows
            passes = sum(p.count for p in plan.passes)
            w.accuracy_panel.show_plan(plan, passes, warn=not coarse)   # the preview's Δ is not the settings'
            notes = self.scene.report.notes
            w.plan_panel.show_plan((f"Scene {self.scene.name}: the loader's notes\n"
                                    + "".join(f"  - {note}\n" for note in notes) + "\n" if notes else "")
                                   + plan.format())
            w.show_message("Rendering (coarse preview)…" if coarse else "Rendering…")
            result = self.renderer.run(request, progress=self._progress, cancel=lambda: self.cancel_requested)
        except RenderCancelled:
            w.show_message("Render cancelled")
            return None
        except Exception as exc:  # noqa: BLE001 - shown in the UI, the app keeps running
            w.show_error("Render failed", str(exc), modal=not coarse)
            w.accuracy_panel.show_plan_error(str(exc))
            if self._shown is not None:
                self.viewport.set_stale(f"the render failed ({exc})")
            return None
        finally:
            self.viewport.doneCurrent()
            self.busy = False
            w.set_busy(False)
        self.render_count += 1
        self.last_coarse = coarse
        self._shown = (result, settings)
        self.viewport.set_stale(None)
        if not coarse:
            self.last_result = result
            self.rendered_generation = generation
            self.persist_settings()
        self.redisplay()
        seconds = result.stats.seconds.get("total", 0.0)
        w.accuracy_panel.show_time(seconds, coarse)
        e = result.illuminance[result.mask] if result.mask is not None else result.illuminance.ravel()
        stats = result.stats
        kept = [name for name, kept in (("sky", stats.sky_reused and not stats.sky_rescaled),
                                        ("sun", stats.sun_reused and not stats.sun_rescaled)) if kept]
        reuse = (f", {' and '.join(kept)} unchanged (reused)" if kept
                 else ", visibility reused" if stats.visibility_reused and not stats.sky_rescaled else "")
        if stats.sky_rescaled:
            reuse += ", the sky's sum scaled to its new level"
        if stats.sun_rescaled:
            reuse += ", the sun's sum scaled to its new brightness"
        text = f"{'Coarse preview' if coarse else 'Rendered'} in {seconds:.2f} s{reuse}"
        if e.size:
            text += f" — E min {e.min():.0f} lx, median {np.median(e):.0f} lx, max {e.max():.0f} lx"
        w.show_message(text)
        for callback in self.on_rendered:
            callback(result, coarse)
        return result

    def redisplay(self) -> None:
        """Re-colour the shown result with the display settings (no re-render)."""
        shown = self._shown
        if shown is None:
            return
        result, settings = shown
        try:
            display_settings = settings.copy(camera=settings.camera)
            display_settings.display = self.settings.copy().display
            display, _ = view_images(result, display_settings)
            display = self._draw_grid(display, result, settings, display_settings)
        except Exception as exc:  # noqa: BLE001
            self.window.show_error("Display failed", str(exc), modal=False)
            self._display_failed = True
            return
        if self._display_failed:
            self._display_failed = False
            self.window.show_message("Display updated")   # the range is valid again
        self.viewport.set_image(display, result.illuminance.shape[1])

    def ensure_fine(self):
        """The fine result of the current settings, rendering it first when needed."""
        self.timer.stop()
        if self.last_result is None or self.rendered_generation != self.generation or self.last_coarse:
            self.render(False)
        return self.last_result if self.rendered_generation == self.generation else None

    # ------------------------------------------------------------ probes
    def probe_pixel(self, col: int, row: int):
        """Illuminance [lx] at the surface under image pixel (col, row): the same path as ``skylight probe``."""
        result = self.last_result
        if result is None or self.scene is None:
            return None
        if not result.mask[row, col]:
            self.probe_missed()
            return None
        point = result.positions[row, col].astype(np.float64)
        normal = result.normals[row, col].astype(np.float64)
        normal /= np.linalg.norm(normal)
        try:
            inputs = build_inputs(self.settings, self.scene)
            self.viewport.make_current()
            if self.probe_renderer is None:
                self.probe_renderer = Renderer(self.viewport.ctx, self.scene, self.settings.render_settings())
            refined = self.settings.refined_sky_elements(inputs.model) if inputs.elements is not None else None
            probe = self.probe_renderer.render_probes(point[None], normal[None], inputs.elements, inputs.sun,
                                                      self.settings.render_settings(), refined=refined)
        except Exception as exc:  # noqa: BLE001
            self.last_probe = None
            self.window.show_error("Probe failed", str(exc), modal=False)
            return None
        finally:
            self.viewport.doneCurrent()
        value = float(probe.illuminance[0])
        self.last_probe = (point, normal, value)
        self.last_probe_plan = probe.plan
        shown = self.scene.points_from_local(point[None])[0]
        self.window.probe_label.setText(
            f"Probe ({shown[0]:.2f}, {shown[1]:.2f}, {shown[2]:.2f}) m, normal ({normal[0]:.2f}, {normal[1]:.2f}, "
            f"{normal[2]:.2f}): E = {value:.1f} lx")
        return value

    def probe_missed(self) -> None:
        """A click on no surface: say so, and leave nothing to pin (the previous probe is not it)."""
        self.last_probe = None
        self.window.probe_label.setText("No surface under the cursor")

    def pin_last_probe(self) -> None:
        if self.last_probe is None:
            self.window.show_message("Nothing to pin: click a surface first")
            return
        point, normal, value = self.last_probe
        shown = self.scene.points_from_local(point[None])[0]
        self.window.probes_panel.add_row([*shown, *normal, value])

    def export_probes(self, path) -> bool:
        rows = np.array(self.window.probes_panel.rows, dtype=float).reshape(-1, 7)
        if not len(rows):
            self.window.show_error("Export failed", "no probes pinned: click a surface, then Pin", modal=False)
            return False
        try:
            write_csv(path, ["x", "y", "z", "nx", "ny", "nz", "illuminance_lx"], rows, float_format="%.6f")
        except Exception as exc:  # noqa: BLE001
            self.window.show_error("Export failed", str(exc))
            return False
        self.window.show_message(f"Wrote {len(rows)} probes to {path}")
        return True

    def export_probes_dialog(self) -> None:
        path, _ = QFileDialog.getSaveFileName(self.window, "Export probes", "probes.csv", "CSV (*.csv)")
        if path:
            self.export_probes(path)

    # ------------------------------------------------------------ analysis grid
    def compute_grid(self) -> GridState | None:
        """The Analysis panel's work-plane grid, computed as ``skylight grid`` / ``skylight df`` do.

        The grid comes from ``render.analysis.grids.work_plane_grid`` (the scene's footprint; for the
        daylight factor without its outdoor sensors, ``drop_outdoor``, as ``skylight df``); it is
        computed by ``render.analysis.results.compute_grid`` on the probe renderer with the viewport's
        context current (as a probe click), under the current settings' sky and accuracy, with the
        edge refinement of ``skylight grid``. The daylight factor (sky component) runs no sun pass
        and is always taken under the CIE standard overcast sky (``skylight df``'s default), at the
        settings' Δθ × Δφ, whatever sky the view shows.
        """
        w, panel = self.window, self.window.analysis_panel
        if self.scene is None:
            w.show_error("Grid failed", "no scene is open")
            return None
        if self.busy:
            w.show_message("Busy: compute the grid when the render has finished")
            return None
        p = panel.parameters()
        df = p["quantity"] == "daylight_factor"
        self.timer.stop()
        self.busy = True
        self.cancel_requested = False
        w.set_busy(True)
        try:
            self.settings.validate()
            grid = work_plane_grid(self.scene, p["height"], p["spacing"], wall_margin=p["wall_margin"])
            if df:  # an interior measure, as `skylight df`: drop sensors with open sky above
                grid, _, note = drop_outdoor(self.scene, grid)
                if note:
                    w.show_message(note)
            view_unobstructed = None
            if df:  # the daylight factor's own sky, whatever the view's: the CIE standard overcast sky
                model = create_sky_model("cie-overcast", diffuse_illuminance=DF_SKY_LUX)
                elements, sun = self.settings.sky_elements(model), None
                view_unobstructed = self._view_unobstructed()
            else:
                inputs = build_inputs(self.settings, self.scene)
                model, elements, sun = inputs.model, inputs.elements, inputs.sun
            if elements is None and (sun is None or not sun.direct_normal_illuminance):
                raise InputError("nothing to compute: no sky and no sun with a direct normal illuminance")
            rs = self.settings.render_settings()
            w.show_message(f"Computing grid: {grid.describe()}…")
            self.viewport.make_current()
            if self.probe_renderer is None:
                self.probe_renderer = Renderer(self.viewport.ctx, self.scene, rs)
            refined = self.settings.refined_sky_elements(model) if elements is not None else None
            result = compute_grid(self.probe_renderer, grid, elements, sun, rs, progress=self._progress,
                                  cancel=lambda: self.cancel_requested, refined=refined)
            if df:
                if result.daylight_factor is None:
                    raise InputError("the sky's unobstructed horizontal illuminance is 0 lx: no daylight factor")
                values = result.daylight_factor
                stats = grid_statistics(values, quantity=DF_NAME, unit="%", target=p["target"])
            else:
                values = result.illuminance
                stats = grid_statistics(values, quantity=illuminance_quantity(result.plan, elements is not None),
                                        unit="lx", target=p["target"])
        except RenderCancelled:
            w.show_message("Grid cancelled")
            return None
        except Exception as exc:  # noqa: BLE001 - shown in the UI, the app keeps running
            self.clear_grid()
            panel.show_error(str(exc))
            w.show_error("Grid failed", str(exc))
            return None
        finally:
            self.viewport.doneCurrent()
            self.busy = False
            w.set_busy(False)
        acc = self.settings.accuracy
        caption = picture_caption(self.scene, grid, sky_label(model, acc.dtheta_deg, acc.dphi_deg), model, sun,
                                  result.plan.includes("sun"), rs, refined,
                                  settings_where(self.settings, getattr(self.scene, "site", None)))
        self.grid_state = GridState(result, df, np.asarray(values, dtype=np.float64), stats, "df" if df else "grid",
                                    view_unobstructed, tuple(caption))
        rows = stats.rows()
        if df:
            rows.append(("sky", "CIE standard overcast (the daylight factor's; not the view's)"))
            rows.append(("unobstructed horizontal", f"{result.unobstructed_horizontal:.1f} lx"))
        panel.show_statistics(f"{stats.quantity} [{stats.unit}]", rows, grid.describe())
        w.show_message(f"Grid computed: {len(grid)} sensors, mean {stats.mean:.2f} {stats.unit}")
        self.redisplay()
        if self.pending is not None:                  # edits made while the grid was computing
            coarse, self.pending = self.pending, None
            self.request_render(coarse)
        elif self.rendered_generation != self.generation:
            self.timer.start()
        return self.grid_state

    def _view_unobstructed(self) -> float | None:
        """The view sky's unobstructed horizontal illuminance [lx] (the DF dots' lux scale), or None
        where the view has no sky or its sky cannot be built (the render says why)."""
        try:
            elements = build_inputs(self.settings, self.scene).elements
        except Exception:  # noqa: BLE001 - the view's own error is the render's to show
            return None
        return None if elements is None else float(elements.horizontal_illuminance())

    def clear_grid(self) -> None:
        """Forget the grid: its dots leave the viewport, the read-out is cleared."""
        had = self.grid_state is not None
        self.grid_state = None
        self.grid_pixels = None
        self.window.analysis_panel.clear_results()
        if had:
            self.redisplay()

    def export_grid(self, folder) -> bool:
        """``df.csv/df.vtp/df.png`` (or ``grid.*``) of the last grid into ``folder``: as ``--out DIR``."""
        state, w = self.grid_state, self.window
        if state is None:
            w.show_error("Export failed", "no grid computed")
            return False
        out = Path(folder)
        targets = [out / f"{state.stem}.{ext}" for ext in ("csv", "vtp", "png")]
        try:   # as `skylight grid --out`: every file checked first, all of them or none written
            prepare_folder(out)
            for path in targets:
                check_target(path)
        except ExportError as exc:
            w.show_error("Export failed", str(exc))
            return False
        written = []
        try:
            arrays = state.arrays()
            written.append(write_grid_csv(targets[0], self.scene, state.grid, arrays))
            written.append(write_grid_vtk(targets[1], self.scene, state.grid, arrays))
            title = f"{DF_SHORT} [%]" if state.daylight_factor else "illuminance [lx]"
            written.append(render_picture(targets[2], self.scene, state.grid, state.values, title=title,
                                          caption=state.caption))
        except Exception as exc:  # noqa: BLE001 - shown in the UI; nothing half-written stays
            for path in written:
                Path(path).unlink(missing_ok=True)
            w.show_error("Export failed", str(exc))
            return False
        w.show_message(f"Wrote {', '.join(Path(p).name for p in written)} to {out}")
        return True

    def _camera_of(self, settings: Settings) -> Camera:
        c = settings.camera
        if c is None:
            return self.scene.camera
        return Camera(np.asarray(c.position, float), np.asarray(c.target, float), np.asarray(c.up, float),
                      float(c.fov_deg))

    def _nearest_distance(self, position) -> float:
        """The renderer's near-plane distance for this eye position (the same view-projection)."""
        if self.renderer is not None:
            return self.renderer.nearest_distance(position)
        return nearest_distance(self.scene.vertices[self.scene.faces], position)

    def project_points(self, points, settings: Settings, width: int, height: int):
        """Image pixel coordinates (col, row; row 0 at the top, pixel centres at +0.5) and an in-view mask of
        local points, with the view-projection the renderer uses for the settings' view."""
        bounds = np.array([self.scene.vertices.min(0), self.scene.vertices.max(0)], dtype=np.float64)
        camera = self._camera_of(settings)
        vp = view_projection(camera, width, height, bounds, self._nearest_distance(camera.position))
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        clip = np.c_[points, np.ones(len(points))] @ vp.T
        wc = clip[:, 3]
        with np.errstate(divide="ignore", invalid="ignore"):
            ndc = clip[:, :3] / wc[:, None]
        # In the view's x/y range and in front of the eye; not depth-clipped: a sensor can be nearer
        # than the near plane, which is fitted to the nearest *geometry* (hidden dots are culled later).
        inside = (wc > 0) & np.all(np.abs(ndc[:, :2]) <= 1.0, axis=1)
        cols = (ndc[:, 0] + 1.0) * 0.5 * width
        rows = (1.0 - ndc[:, 1]) * 0.5 * height
        return cols, rows, inside

    def _draw_grid(self, display: np.ndarray, result, settings: Settings, display_settings: Settings) -> np.ndarray:
        """The display image with the grid's sensors as dots, coloured by the Display settings' map and range.

        The dots use the image's legend [lx] (the sensors' illuminance; for the daylight factor, DF ×
        the view sky's unobstructed horizontal illuminance); a sensor behind the surface seen at
        its pixel is not drawn.
        """
        state = self.grid_state
        self.grid_pixels = None
        if state is None:
            return display
        height, width = result.illuminance.shape
        cols, rows, inside = self.project_points(state.grid.points, settings, width, height)
        ci = np.clip(np.floor(cols), 0, width - 1).astype(int)
        ri = np.clip(np.floor(rows), 0, height - 1).astype(int)
        eye = np.asarray(self._camera_of(settings).position, dtype=np.float64)
        d_point = np.linalg.norm(state.grid.points - eye, axis=1)
        surface = np.asarray(result.positions[ri, ci], dtype=np.float64)
        d_surface = np.where(result.mask[ri, ci], np.linalg.norm(surface - eye, axis=1), np.inf)
        visible = inside & (d_surface >= d_point - (0.01 * d_point + 0.05))
        lux = np.asarray(state.overlay_lux(), dtype=np.float64)
        fc = replace(display_settings.false_colour_settings(), contours=0)
        if display_settings.display.view == "falsecolor":
            fc = resolve_range(fc, result.illuminance, result.mask)     # the image's legend
        else:
            fc = resolve_range(fc, lux[None, :], np.ones((1, len(lux)), bool))
        colours = false_colour(lux[None, :], np.ones((1, len(lux)), bool), fc)[0]
        out = np.array(display, copy=True)
        radius = max(2, int(round(min(width, height) / 100.0)))
        dy, dx = np.mgrid[-radius - 1:radius + 2, -radius - 1:radius + 2]
        ring, disc = dx * dx + dy * dy <= (radius + 1) ** 2, dx * dx + dy * dy <= radius * radius
        for k in np.flatnonzero(visible):
            for mask, colour in ((ring, (0, 0, 0)), (disc, colours[k])):
                r, c = ri[k] + dy[mask], ci[k] + dx[mask]
                keep = (r >= 0) & (r < height) & (c >= 0) & (c < width)
                out[r[keep], c[keep]] = colour
        self.grid_pixels = (ci[visible], ri[visible], np.flatnonzero(visible))
        return out

    # ------------------------------------------------------------ files
    def export(self, path) -> bool:
        """PNG (view with legend) or EXR of the current settings: equal to ``skylight render`` with them."""
        result = self.ensure_fine()
        if result is None:
            self.window.show_error("Export failed", "no finished render to export")
            return False
        try:
            export_image(path, result, self.settings, getattr(self.scene, "name", None))
        except Exception as exc:  # noqa: BLE001
            self.window.show_error("Export failed", str(exc))
            return False
        self.window.show_message(f"Wrote {path}")
        return True

    def export_dialog(self, kind: str) -> None:
        filters = {"png": "PNG image (*.png)", "exr": "OpenEXR illuminance (*.exr)"}
        path, _ = QFileDialog.getSaveFileName(self.window, "Export", f"skylight.{kind}", filters[kind])
        if path:
            if not path.lower().endswith("." + kind):
                path += "." + kind
            self.export(path)

    def save_settings(self, path) -> bool:
        try:
            self.settings.save(path)
        except Exception as exc:  # noqa: BLE001
            self.window.show_error("Cannot save settings", str(exc))
            return False
        self.window.show_message(f"Saved settings to {path}")
        return True

    def load_settings(self, path) -> bool:
        try:
            loaded = Settings.load(path)
        except Exception as exc:  # noqa: BLE001
            self.window.show_error("Cannot load settings", str(exc))
            return False
        self.apply_settings(loaded)
        return True

    def apply_settings(self, loaded: Settings) -> None:
        """Replace the settings in place (the panels hold this object) and render."""
        for name in ("sky", "sun", "accuracy", "display", "camera"):
            setattr(self.settings, name, getattr(loaded, name))
        w = self.window
        for panel in (w.sky_panel, w.sun_panel, w.accuracy_panel, w.display_panel):
            panel.sync()
        if self.scene is not None:
            self._reset_camera()
        self._sky_model_seen = self.settings.sky.model   # the file's day of year stands
        self._changed("settings", False)

    def save_settings_dialog(self) -> None:
        path, _ = QFileDialog.getSaveFileName(self.window, "Save settings", "settings.json", "JSON (*.json)")
        if path:
            self.save_settings(path)

    def load_settings_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self.window, "Load settings", "", "Settings or exported view (*.json *.png *.exr)")
        if path:
            self.load_settings(path)

    def open_scene_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self.window, "Open scene", str(SAMPLES_DIR),
                                              "Scenes (scene.toml *.obj *.gltf *.glb *.stl *.ply *.rad);;All files (*)")
        if path:
            self.open_scene(path)

    def close(self) -> None:
        self.timer.stop()
        if self.viewport.ctx is not None:
            self.viewport.make_current()
            for r in (self.renderer, self.probe_renderer):
                if r is not None:
                    r.release()
            self.viewport.doneCurrent()
        self.renderer = self.probe_renderer = None
        self.viewport.release_gl()
        self.window.close()
