"""Probe clicks on the viewport: the illuminance at the surface under a pixel, pinned to the
Probes panel and exported as CSV.

A click runs ``Renderer.render_probes`` with the settings' edge refinement, the same path as
``skylight probe`` (``app.commands.probe.probe_values``).
"""
from __future__ import annotations

import numpy as np
from PySide6.QtWidgets import QFileDialog

from app.pipeline import build_inputs
from render.output.csv_files import write_csv


class Probes:
    """The probe clicks of ``app`` (a ``GuiApp``): the last probe, its plan and the pinned rows."""

    def __init__(self, app):
        self.app = app
        self.last_probe = None               # (point_local, normal, E)
        self.last_plan = None                # its effect plan (edge refinement included)

    def probe_pixel(self, col: int, row: int):
        """Illuminance [lx] at the surface under image pixel (col, row): the same path as ``skylight probe``."""
        app = self.app
        result = app.scheduler.last_result
        if result is None or app.scene is None:
            return None
        if app.scheduler.busy:     # a render or grid is running on the renderers (events run in its progress)
            app.window.show_message("Busy: click again when the render has finished")
            return None
        if not result.mask[row, col]:
            self.missed()
            return None
        point = result.positions[row, col].astype(np.float64)
        normal = result.normals[row, col].astype(np.float64)
        normal /= np.linalg.norm(normal)
        try:
            inputs = build_inputs(app.settings, app.scene)
            app.viewport.make_current()
            renderer = app.ensure_probe_renderer()
            refined = app.settings.refined_sky_elements(inputs.model) if inputs.elements is not None else None
            probe = renderer.render_probes(point[None], normal[None], inputs.elements, inputs.sun,
                                           app.settings.render_settings(), refined=refined)
        except Exception as exc:  # noqa: BLE001
            self.last_probe = None
            app.window.show_error("Probe failed", str(exc), modal=False)
            return None
        finally:
            app.viewport.doneCurrent()
        value = float(probe.illuminance[0])
        self.last_probe = (point, normal, value)
        self.last_plan = probe.plan
        shown = app.scene.points_from_local(point[None])[0]
        how = (f" ± {float(probe.error_bounds[0]):.1f} lx (per-receiver maps)" if probe.method == "receivers"
               else " (per-element maps)")
        app.window.probe_label.setText(
            f"Probe ({shown[0]:.2f}, {shown[1]:.2f}, {shown[2]:.2f}) m, normal ({normal[0]:.2f}, {normal[1]:.2f}, "
            f"{normal[2]:.2f}): E = {value:.1f} lx{how}")
        return value

    def missed(self) -> None:
        """A click on no surface: say so, and leave nothing to pin (the previous probe is not it)."""
        self.last_probe = None
        self.app.window.probe_label.setText("No surface under the cursor")

    def pin_last(self) -> None:
        """Add the last probe to the Probes panel (in the scene's coordinates)."""
        w = self.app.window
        if self.last_probe is None:
            w.show_message("Nothing to pin: click a surface first")
            return
        point, normal, value = self.last_probe
        shown = self.app.scene.points_from_local(point[None])[0]
        w.probes_panel.add_row([*shown, *normal, value])

    def export(self, path) -> bool:
        """The pinned probes as CSV: x, y, z, nx, ny, nz, illuminance_lx."""
        w = self.app.window
        rows = np.array(w.probes_panel.rows, dtype=float).reshape(-1, 7)
        if not len(rows):
            w.show_error("Export failed", "no probes pinned: click a surface, then Pin", modal=False)
            return False
        try:
            write_csv(path, ["x", "y", "z", "nx", "ny", "nz", "illuminance_lx"], rows, float_format="%.6f")
        except Exception as exc:  # noqa: BLE001
            w.show_error("Export failed", str(exc))
            return False
        w.show_message(f"Wrote {len(rows)} probes to {path}")
        return True

    def export_dialog(self) -> None:
        path, _ = QFileDialog.getSaveFileName(self.app.window, "Export probes", "probes.csv", "CSV (*.csv)")
        if path:
            self.export(path)
