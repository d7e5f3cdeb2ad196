"""The GUI's files: scenes opened (File menu, samples, recent files, drops), settings saved,
loaded and remembered (``QSettings``), the view exported, and their dialogs.

A PNG/EXR export is ``app.pipeline.export_image`` of the fine result, as ``skylight render``;
saved settings replay headless with ``skylight render SCENE --settings FILE``.
"""
from __future__ import annotations

import json
from pathlib import Path

from PySide6.QtCore import QSettings
from PySide6.QtWidgets import QFileDialog

from app.pipeline import export_image
from app.settings import Settings
from render.scene import load_scene
from sample_scenes import SAMPLES_DIR

MAX_RECENT = 8


def sample_scenes() -> list[Path]:
    """The sample scenes' folders (those holding a scene.toml), by name."""
    if not SAMPLES_DIR.is_dir():
        return []
    return sorted(p for p in SAMPLES_DIR.iterdir() if p.is_dir() and (p / "scene.toml").exists())


class FileActions:
    """The files of ``app`` (a ``GuiApp``): ``store`` (QSettings or None) keeps recent files and the
    last settings."""

    def __init__(self, app, store: QSettings | None = None):
        self.app = app
        self.store = store
        self._site_filled = {}               # what the last scene's [site] filled in the Sun panel

    # ------------------------------------------------------------ persistence
    def rebuild_menus(self) -> None:
        w = self.app.window
        w.samples_menu.clear()
        for path in sample_scenes():
            w.samples_menu.addAction(path.name, lambda p=path: self.open_scene(p))
        w.recent_menu.clear()
        for path in self.recent_files():
            w.recent_menu.addAction(path, lambda p=path: self.open_scene(p))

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
        self.rebuild_menus()

    def persist_settings(self) -> None:
        if self.store is not None:
            self.store.setValue("last_settings", self.app.settings.copy(camera=None).to_json())
            self.store.sync()

    @staticmethod
    def stored_settings(store: QSettings) -> Settings | None:
        text = store.value("last_settings")
        if not text:
            return None
        try:
            return Settings.from_dict(json.loads(text))
        except Exception:  # noqa: BLE001 - a stale or broken entry is ignored
            return None

    # ------------------------------------------------------------ scene
    def open_scene(self, path) -> bool:
        app = self.app
        path = Path(path)
        if app.scheduler.busy:     # its renderers are running (events run in the render's progress)
            app.window.show_message("Busy: open the scene when the render has finished")
            return False
        try:
            scene = load_scene(path)
        except Exception as exc:  # noqa: BLE001 - shown, the app keeps the old scene
            app.window.show_error("Cannot open scene", str(exc))
            return False
        app.viewport.make_current()
        try:
            app.release_renderers()
            app.renderer = app.make_renderer(scene)
        except Exception as exc:  # noqa: BLE001
            app.window.show_error("Cannot prepare the scene for rendering", str(exc))
            return False
        finally:
            app.viewport.doneCurrent()
        app.scene, app.scene_path = scene, path
        self._prefill_site(scene)
        app.scheduler.last_result = None
        app.grids.clear()
        app.window.setWindowTitle(f"Skylight Studio — {scene.name}")
        self._remember(path)
        app.reset_camera()
        app.scheduler.request_render(False)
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

        sun = self.app.settings.sun
        try:
            when = datetime(2026, 6, 21, 12, 0, 0, tzinfo=ZoneInfo(site.timezone)).isoformat(timespec="seconds")
        except Exception:  # noqa: BLE001 - the scene loader checked the zone; keep the settings' time
            when = None
        fill = {"latitude_deg": float(site.latitude_deg), "longitude_deg": float(site.longitude_deg),
                "elevation_m": float(site.elevation_m), "local_time": when}
        previous = self._site_filled
        no_place = sun.latitude_deg is None or sun.longitude_deg is None
        filled = {}
        for name, value in fill.items():
            current = getattr(sun, name)
            unset = current is None or (name == "elevation_m" and no_place and current == 0.0)
            if value is not None and (unset or (name in previous and current == previous[name])):
                setattr(sun, name, value)
                filled[name] = value
        self._site_filled = filled
        self.app.window.sun_panel.sync()

    # ------------------------------------------------------------ files
    def export(self, path) -> bool:
        """PNG (view with legend) or EXR of the current settings: equal to ``skylight render`` with them."""
        app = self.app
        result = app.scheduler.ensure_fine()
        if result is None:
            app.window.show_error("Export failed", "no finished render to export")
            return False
        try:
            export_image(path, result, app.settings, getattr(app.scene, "name", None))
        except Exception as exc:  # noqa: BLE001
            app.window.show_error("Export failed", str(exc))
            return False
        app.window.show_message(f"Wrote {path}")
        return True

    def export_dialog(self, kind: str) -> None:
        filters = {"png": "PNG image (*.png)", "exr": "OpenEXR illuminance (*.exr)"}
        path, _ = QFileDialog.getSaveFileName(self.app.window, "Export", f"skylight.{kind}", filters[kind])
        if path:
            if not path.lower().endswith("." + kind):
                path += "." + kind
            self.export(path)

    def save_settings(self, path) -> bool:
        w = self.app.window
        try:
            self.app.settings.save(path)
        except Exception as exc:  # noqa: BLE001
            w.show_error("Cannot save settings", str(exc))
            return False
        w.show_message(f"Saved settings to {path}")
        return True

    def load_settings(self, path) -> bool:
        try:
            loaded = Settings.load(path)
        except Exception as exc:  # noqa: BLE001
            self.app.window.show_error("Cannot load settings", str(exc))
            return False
        self.apply_settings(loaded)
        return True

    def apply_settings(self, loaded: Settings) -> None:
        """Replace the settings in place (the panels hold this object) and render."""
        app = self.app
        for name in ("sky", "sun", "accuracy", "display", "camera"):
            setattr(app.settings, name, getattr(loaded, name))
        w = app.window
        for panel in (w.sky_panel, w.sun_panel, w.accuracy_panel, w.display_panel):
            panel.sync()
        if app.scene is not None:
            app.reset_camera()
        app.edited("settings", False)        # not a switch of sky: the file's day of year stands

    def save_settings_dialog(self) -> None:
        path, _ = QFileDialog.getSaveFileName(self.app.window, "Save settings", "settings.json", "JSON (*.json)")
        if path:
            self.save_settings(path)

    def load_settings_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self.app.window, "Load settings", "",
                                              "Settings or exported view (*.json *.png *.exr)")
        if path:
            self.load_settings(path)

    def open_scene_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self.app.window, "Open scene", str(SAMPLES_DIR),
                                              "Scenes (scene.toml *.obj *.gltf *.glb *.stl *.ply *.rad);;All files (*)")
        if path:
            self.open_scene(path)
