"""The Analysis panel's work-plane grid: computed as ``skylight grid`` / ``skylight df`` do, drawn
as dots on the shown image, exported as their ``--out DIR`` files.

The grid is ``render.analysis.placement.work_plane_grid`` (``drop_outdoor`` for the daylight factor)
computed by ``render.analysis.results.compute_grid``; the dots are placed with the renderer's
view-projection (``render.gpu.camera.view_projection``).
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from app.pipeline import build_inputs, picture_caption, settings_where, sky_label
from app.settings import Settings
from render.analysis.grid_files import write_grid_csv, write_grid_vtk
from render.analysis.grid_picture import render_picture
from render.analysis.outdoor import drop_outdoor
from render.analysis.placement import work_plane_grid
from render.analysis.results import DF_NAME, DF_SHORT, compute_grid, grid_statistics, illuminance_quantity
from render.gpu.camera import nearest_distance, view_projection
from render.gpu.renderer import RenderCancelled
from render.output.atomic_files import ExportError, check_target, prepare_folder
from render.output.colour_scale import resolve_range
from render.output.false_colour import false_colour
from render.scene import Camera
from sky_models.errors import InputError
from sky_models.registry import create_sky_model

#: [lx] Level of the daylight factor's CIE overcast sky (the factor is a ratio: any level gives it).
DF_SKY_LUX = 10000.0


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


class AnalysisGrid:
    """The grid of ``app`` (a ``GuiApp``): its last ``GridState`` and the pixels of its dots."""

    def __init__(self, app):
        self.app = app
        self.state: GridState | None = None
        self.pixels = None                   # (cols, rows, index) of the grid dots drawn on the shown image

    def compute(self) -> GridState | None:
        """The Analysis panel's work-plane grid, computed as ``skylight grid`` / ``skylight df`` do.

        The grid comes from ``render.analysis.placement.work_plane_grid`` (the scene's footprint; for the
        daylight factor without its outdoor sensors, ``drop_outdoor``, as ``skylight df``); it is
        computed by ``render.analysis.results.compute_grid`` on the probe renderer with the viewport's
        context current (as a probe click), under the current settings' sky and accuracy, with the
        edge refinement of ``skylight grid``. The daylight factor (sky component) runs no sun pass
        and is always taken under the CIE standard overcast sky (``skylight df``'s default), at the
        settings' Δθ × Δφ, whatever sky the view shows.
        """
        app, scheduler = self.app, self.app.scheduler
        w, panel, settings = app.window, app.window.analysis_panel, app.settings
        if app.scene is None:
            w.show_error("Grid failed", "no scene is open")
            return None
        if scheduler.busy:
            w.show_message("Busy: compute the grid when the render has finished")
            return None
        p = panel.parameters()
        df = p["quantity"] == "daylight_factor"
        scheduler.timer.stop()
        with scheduler.working():
            try:
                settings.validate()
                grid = work_plane_grid(app.scene, p["height"], p["spacing"], wall_margin=p["wall_margin"])
                if df:  # an interior measure, as `skylight df`: drop sensors with open sky above
                    grid, _, note = drop_outdoor(app.scene, grid)
                    if note:
                        w.show_message(note)
                view_unobstructed = None
                if df:  # the daylight factor's own sky, whatever the view's: the CIE standard overcast sky
                    model = create_sky_model("cie-overcast", diffuse_illuminance=DF_SKY_LUX)
                    elements, sun = settings.sky_elements(model), None
                    view_unobstructed = self._view_unobstructed()
                else:
                    inputs = build_inputs(settings, app.scene)
                    model, elements, sun = inputs.model, inputs.elements, inputs.sun
                if elements is None and (sun is None or not sun.direct_normal_illuminance):
                    raise InputError("nothing to compute: no sky and no sun with a direct normal illuminance")
                rs = settings.render_settings()
                w.show_message(f"Computing grid: {grid.describe()}…")
                app.viewport.make_current()
                renderer = app.ensure_probe_renderer()
                refined = settings.refined_sky_elements(model) if elements is not None else None
                result = compute_grid(renderer, grid, elements, sun, rs, progress=scheduler.progress,
                                      cancel=lambda: scheduler.cancel_requested, refined=refined)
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
                self.clear()
                panel.show_error(str(exc))
                w.show_error("Grid failed", str(exc))
                return None
        acc = settings.accuracy
        caption = picture_caption(app.scene, grid, sky_label(model, acc.dtheta_deg, acc.dphi_deg), model, sun,
                                  result.plan.includes("sun"), rs, refined,
                                  settings_where(settings, getattr(app.scene, "site", None)))
        self.state = GridState(result, df, np.asarray(values, dtype=np.float64), stats, "df" if df else "grid",
                               view_unobstructed, tuple(caption))
        rows = stats.rows()
        if df:
            rows.append(("sky", "CIE standard overcast (the daylight factor's; not the view's)"))
            rows.append(("unobstructed horizontal", f"{result.unobstructed_horizontal:.1f} lx"))
        panel.show_statistics(f"{stats.quantity} [{stats.unit}]", rows, grid.describe())
        w.show_message(f"Grid computed: {len(grid)} sensors, mean {stats.mean:.2f} {stats.unit}")
        scheduler.redisplay()
        scheduler.catch_up()                          # edits made while the grid was computing
        return self.state

    def _view_unobstructed(self) -> float | None:
        """The view sky's unobstructed horizontal illuminance [lx] (the DF dots' lux scale), or None
        where the view has no sky or its sky cannot be built (the render says why)."""
        try:
            elements = build_inputs(self.app.settings, self.app.scene).elements
        except Exception:  # noqa: BLE001 - the view's own error is the render's to show
            return None
        return None if elements is None else float(elements.horizontal_illuminance())

    def clear(self) -> None:
        """Forget the grid: its dots leave the viewport, the read-out is cleared."""
        had = self.state is not None
        self.state = None
        self.pixels = None
        self.app.window.analysis_panel.clear_results()
        if had:
            self.app.scheduler.redisplay()

    def export(self, folder) -> bool:
        """``df.csv/df.vtp/df.png`` (or ``grid.*``) of the last grid into ``folder``: as ``--out DIR``."""
        state, w, scene = self.state, self.app.window, self.app.scene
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
            written.append(write_grid_csv(targets[0], scene, state.grid, arrays))
            written.append(write_grid_vtk(targets[1], scene, state.grid, arrays))
            title = f"{DF_SHORT} [%]" if state.daylight_factor else "illuminance [lx]"
            written.append(render_picture(targets[2], scene, state.grid, state.values, title=title,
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
            return self.app.scene.camera
        return Camera(np.asarray(c.position, float), np.asarray(c.target, float), np.asarray(c.up, float),
                      float(c.fov_deg))

    def _nearest_distance(self, position) -> float:
        """The renderer's near-plane distance for this eye position (the same view-projection)."""
        if self.app.renderer is not None:
            return self.app.renderer.nearest_distance(position)
        scene = self.app.scene
        return nearest_distance(scene.vertices[scene.faces], position)

    def project_points(self, points, settings: Settings, width: int, height: int):
        """Image pixel coordinates (col, row; row 0 at the top, pixel centres at +0.5) and an in-view mask of
        local points, with the view-projection the renderer uses for the settings' view."""
        scene = self.app.scene
        bounds = np.array([scene.vertices.min(0), scene.vertices.max(0)], dtype=np.float64)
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

    def draw(self, display: np.ndarray, result, settings: Settings, display_settings: Settings) -> np.ndarray:
        """The display image with the grid's sensors as dots, coloured by the Display settings' map and range.

        The dots use the image's legend [lx] (the sensors' illuminance; for the daylight factor, DF ×
        the view sky's unobstructed horizontal illuminance); a sensor behind the surface seen at
        its pixel is not drawn.
        """
        state = self.state
        self.pixels = None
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
        self.pixels = (ci[visible], ri[visible], np.flatnonzero(visible))
        return out
