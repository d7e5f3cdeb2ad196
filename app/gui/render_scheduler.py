"""When and how the GUI renders the settings' view, and how the result is shown.

Edits are debounced (``DEBOUNCE_MS``); a live edit (a drag) shows a coarse preview at once; a
render asked for while one runs waits, or cancels it when it is a complete edit. A render is
one ``Renderer.image_request`` (its effect plan shown while it runs), then ``Renderer.run`` of
that request, on ``app.pipeline.build_inputs`` as ``skylight render``; it is shown with ``app.pipeline.view_images`` and the grid's dots.
"""
from __future__ import annotations

from contextlib import contextmanager

import numpy as np
from PySide6.QtCore import QTimer
from PySide6.QtWidgets import QApplication

from app.pipeline import build_inputs, view_images
from app.settings import Settings
from render.gpu.renderer import RenderCancelled

COARSE_DELTA_DEG = 15.0
COARSE_SHADOW = 256
DEBOUNCE_MS = 300


class RenderScheduler:
    """The view's renders for ``app`` (a ``GuiApp``): scheduling, progress, cancel and display."""

    def __init__(self, app):
        self.app = app
        self.last_result = None              # the last fine RenderResult (the settings' accuracy)
        self.last_coarse = False
        self.busy = False
        self.pending: bool | None = None     # a render requested while busy: its coarseness
        self.cancel_requested = False
        self.generation = 0                  # edits to the settings
        self.rendered_generation = -1        # the edit the last fine render reflects
        self.render_count = 0
        self.on_rendered = []                # callbacks(result, coarse)
        self._display_failed = False         # the status bar shows a display error
        self._shown = None                   # (result, settings) of the image on the viewport
        self.timer = QTimer()
        self.timer.setSingleShot(True)
        self.timer.setInterval(DEBOUNCE_MS)
        self.timer.timeout.connect(lambda: self.request_render(coarse=False))

    def edited(self, section: str, live: bool) -> None:
        """A settings edit: re-colour (``display``), or render (a coarse preview when a live camera
        move) and a fine render after the debounce."""
        self.generation += 1
        if section == "display":
            self.redisplay()
            self.rendered_generation = self.generation if self.rendered_generation == self.generation - 1 \
                else self.rendered_generation
            return
        if live:
            self.request_render(coarse=section == "camera")
        self.timer.start()

    def up_to_date(self) -> bool:
        """True when the last fine render reflects every edit and nothing is running."""
        return not self.busy and not self.timer.isActive() and self.pending is None and \
            self.rendered_generation == self.generation and self.last_result is not None

    def cancel(self) -> None:
        self.cancel_requested = True

    @contextmanager
    def working(self):
        """Busy (Cancel armed) while the body works on the viewport's GL context; after it, the
        context is released and the window is idle again."""
        w = self.app.window
        self.busy = True
        self.cancel_requested = False
        w.set_busy(True)
        try:
            yield
        finally:
            self.app.viewport.doneCurrent()
            self.busy = False
            w.set_busy(False)

    def catch_up(self) -> None:
        """After other GL work (a grid): render the edits made while it ran."""
        if self.pending is not None:
            coarse, self.pending = self.pending, None
            self.request_render(coarse)
        elif self.rendered_generation != self.generation:
            self.timer.start()

    def _render_settings_for(self, coarse: bool) -> Settings:
        settings = self.app.settings
        if not coarse:
            return settings
        s = settings.copy(camera=settings.camera)
        s.accuracy.dtheta_deg = max(COARSE_DELTA_DEG, s.accuracy.dtheta_deg)
        s.accuracy.dphi_deg = max(COARSE_DELTA_DEG, s.accuracy.dphi_deg)
        s.accuracy.shadow_resolution = min(COARSE_SHADOW, s.accuracy.shadow_resolution)
        return s

    def progress(self, fraction: float, message: str) -> None:
        """The renderer's progress callback (renders and grids): the window's bar, events handled.
        Looked up at each render, so it may be wrapped (as the cancel test does)."""
        self.app.window.set_progress(fraction, message)
        QApplication.processEvents()
        self.app.viewport.make_current()

    def request_render(self, coarse: bool = False) -> None:
        if self.app.renderer is None:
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
        app = self.app
        settings = settings or app.settings
        inputs = build_inputs(settings, app.scene)
        app.viewport.make_current()
        try:
            return app.renderer.plan_image(inputs.camera, settings.display.width, settings.display.height,
                                           inputs.elements, inputs.sun, settings.render_settings())
        finally:
            app.viewport.doneCurrent()

    def render(self, coarse: bool = False):
        """Render the settings' view now on the viewport's context; returns the RenderResult or None."""
        app, w = self.app, self.app.window
        generation = self.generation
        settings = self._render_settings_for(coarse)
        with self.working():
            try:
                settings.validate()
                inputs = build_inputs(settings, app.scene)
                rs = settings.render_settings()
                width, height = settings.display.width, settings.display.height
                app.viewport.make_current()
                request = app.renderer.image_request(inputs.camera, width, height, inputs.elements, inputs.sun, rs)
                plan = request.effects   # shown while it runs: the plan the render follows
                passes = sum(p.count for p in plan.passes)
                w.accuracy_panel.show_plan(plan, passes, warn=not coarse)   # the preview's Δ is not the settings'
                notes = app.scene.report.notes
                w.plan_panel.show_plan((f"Scene {app.scene.name}: the loader's notes\n"
                                        + "".join(f"  - {note}\n" for note in notes) + "\n" if notes else "")
                                       + plan.format())
                w.show_message("Rendering (coarse preview)…" if coarse else "Rendering…")
                result = app.renderer.run(request, progress=self.progress, cancel=lambda: self.cancel_requested)
            except RenderCancelled:
                w.show_message("Render cancelled")
                return None
            except Exception as exc:  # noqa: BLE001 - shown in the UI, the app keeps running
                w.show_error("Render failed", str(exc), modal=not coarse)
                w.accuracy_panel.show_plan_error(str(exc))
                if self._shown is not None:
                    app.viewport.set_stale(f"the render failed ({exc})")
                return None
        self.render_count += 1
        self.last_coarse = coarse
        self._shown = (result, settings)
        app.viewport.set_stale(None)
        if not coarse:
            self.last_result = result
            self.rendered_generation = generation
            app.files.persist_settings()
        self.redisplay()
        seconds = result.stats.seconds.get("total", 0.0)
        w.accuracy_panel.show_time(seconds, coarse)
        w.show_message(self._summary(result, coarse, seconds))
        for callback in self.on_rendered:
            callback(result, coarse)
        return result

    @staticmethod
    def _summary(result, coarse: bool, seconds: float) -> str:
        """The status bar's line after a render: its time, what it reused, the illuminance's range."""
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
        return text

    def redisplay(self) -> None:
        """Re-colour the shown result with the display settings (no re-render)."""
        shown = self._shown
        if shown is None:
            return
        result, settings = shown
        w = self.app.window
        try:
            display_settings = settings.copy(camera=settings.camera)
            display_settings.display = self.app.settings.copy().display
            display, _ = view_images(result, display_settings)
            display = self.app.grids.draw(display, result, settings, display_settings)
        except Exception as exc:  # noqa: BLE001
            w.show_error("Display failed", str(exc), modal=False)
            self._display_failed = True
            return
        if self._display_failed:
            self._display_failed = False
            w.show_message("Display updated")   # the range is valid again
        self.app.viewport.set_image(display, result.illuminance.shape[1])

    def ensure_fine(self):
        """The fine result of the current settings, rendering it first when needed."""
        self.timer.stop()
        if self.last_result is None or self.rendered_generation != self.generation or self.last_coarse:
            self.render(False)
        return self.last_result if self.rendered_generation == self.generation else None
