"""Grid analysis for architects: illuminance and daylight factor on sensor grids, and their statistics.

The result files are in :mod:`render.analysis.grid_files` (CSV, VTK via pyvista), the off-screen
3D picture in :mod:`render.analysis.grid_picture`.

Daylight factor, honestly named (docs/design.md §2)
----------------------------------------------
``DF = E_inside / E_unobstructed-horizontal × 100 %`` under the CIE standard overcast sky
(CIE S 011 type 1). The denominator is the unobstructed horizontal illuminance *of the same
discretised sky* (``SkyElements.horizontal_illuminance()``), so a sensor on open ground is exactly
100 % whatever the discretisation. No reflected light is computed, so the ratio is the **sky
component** of the DF; every output calls it :data:`DF_NAME`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sky_models.errors import InputError

__all__ = [
    "DF_NAME",
    "DF_SHORT",
    "GridStatistics",
    "GridResult",
    "grid_statistics",
    "daylight_factor",
    "compute_grid",
    "format_statistics",
]


#: The honest name of the ratio computed without reflected light.
DF_NAME = "daylight factor (sky component only: no reflected light)"
#: Short label for columns and scalar bars.
DF_SHORT = "DF (sky component)"


# ------------------------------------------------------------------ statistics
@dataclass(frozen=True)
class GridStatistics:
    """Statistics of one quantity over a grid.

    Attributes
    ----------
    quantity : str
        What the values are (e.g. :data:`DF_NAME`, ``"illuminance"``).
    unit : str
        ``"%"`` or ``"lx"``.
    count : int
        Number of sensors.
    mean, minimum, median, maximum : float
        In ``unit``.
    uniformity : float
        minimum / mean [-] (NaN where the mean is 0).
    target : float or None
        Threshold in ``unit``.
    share_above : float or None
        Fraction of the sensors with a value >= ``target`` [-], 0..1.
    """

    quantity: str
    unit: str
    count: int
    mean: float
    minimum: float
    median: float
    maximum: float
    uniformity: float
    target: float | None = None
    share_above: float | None = None

    def rows(self) -> list[tuple[str, str]]:
        """(label, value with unit) rows for a table."""
        u = self.unit
        sep = "" if u == "%" else " "
        fmt = (lambda v: f"{v:.2f}{sep}{u}") if u == "%" else (lambda v: f"{v:.1f}{sep}{u}")
        rows = [("sensors", f"{self.count}"), ("mean", fmt(self.mean)), ("minimum", fmt(self.minimum)),
                ("median", fmt(self.median)), ("maximum", fmt(self.maximum)),
                ("uniformity (min/mean)", "n/a" if math.isnan(self.uniformity) else f"{self.uniformity:.3f}")]
        if self.target is not None:
            rows.append((f"share >= {fmt(self.target)}", f"{100.0 * self.share_above:.1f} %"))
        return rows


def illuminance_quantity(plan, with_sky: bool) -> str:
    """The statistics' name for an illuminance grid: what it summed, as the plan ran it
    ("illuminance (sky + sun)", or the sky or the sun alone)."""
    parts = [part for part, ran in (("sky", with_sky), ("sun", plan.includes("sun"))) if ran]
    return f"illuminance ({' + '.join(parts)})"


def grid_statistics(values, *, quantity: str = "illuminance", unit: str = "lx",
                    target: float | None = None) -> GridStatistics:
    """Mean, minimum, median, maximum, uniformity (min/mean) and share at or above ``target``.

    Raises
    ------
    InputError
        No values, a non-finite value, or a non-finite target.
    """
    v = np.asarray(values, dtype=np.float64).ravel()
    if v.size == 0:
        raise InputError("no sensor values to summarise")
    if not np.all(np.isfinite(v)):
        raise InputError(f"{int((~np.isfinite(v)).sum())} sensor values are not finite")
    mean = float(v.mean())
    minimum = float(v.min())
    share = None
    if target is not None:
        target = float(target)
        if not math.isfinite(target):
            raise InputError(f"target must be finite, got {target!r}")
        share = float(np.count_nonzero(v >= target) / v.size)
    return GridStatistics(quantity, unit, int(v.size), mean, minimum, float(np.median(v)), float(v.max()),
                          minimum / mean if mean > 0 else float("nan"), target, share)


def daylight_factor(illuminance, unobstructed_horizontal: float) -> np.ndarray:
    """E / E_unobstructed-horizontal × 100 [%] (the sky component when no reflection is computed)."""
    e0 = float(unobstructed_horizontal)
    if not math.isfinite(e0) or e0 <= 0.0:
        raise InputError(f"unobstructed horizontal illuminance must be > 0 lx, got {e0:g} lx")
    return 100.0 * np.asarray(illuminance, dtype=np.float64) / e0


def format_statistics(*stats: GridStatistics, title: str | None = None) -> str:
    """A plain-text table (one column per statistics object)."""
    lines = [title] if title else []
    for s in stats:
        lines.append(f"{s.quantity} [{s.unit}]")
        width = max(len(label) for label, _ in s.rows())
        lines.extend(f"  {label:<{width}}  {value:>12}" for label, value in s.rows())
    return "\n".join(lines)


# ------------------------------------------------------------------ computation
@dataclass
class GridResult:
    """Values on one grid.

    Attributes
    ----------
    grid : SensorGrid
    illuminance : ndarray (N,) [lx]
        Total (sky + sun) illuminance.
    sky_illuminance, sun_illuminance : ndarray (N,) [lx]
    unobstructed_horizontal : float or None
        Unobstructed horizontal illuminance of the discretised sky [lx] (None without a sky).
    daylight_factor : ndarray (N,) or None
        Sky illuminance / unobstructed horizontal × 100 [%] (sky component only).
    plan : EffectPlan
    """

    grid: object
    illuminance: np.ndarray
    sky_illuminance: np.ndarray
    sun_illuminance: np.ndarray
    unobstructed_horizontal: float | None
    daylight_factor: np.ndarray | None
    plan: object

    def arrays(self) -> dict[str, np.ndarray]:
        """Named value arrays for files: ``illuminance_lx`` (+ ``df_sky_component_pct``)."""
        out = {"illuminance_lx": np.asarray(self.illuminance, dtype=np.float64)}
        if self.daylight_factor is not None:
            out["df_sky_component_pct"] = np.asarray(self.daylight_factor, dtype=np.float64)
        return out


def compute_grid(renderer, grid, sky_elements, sun=None, settings=None, progress=None, cancel=None,
                 refined=None) -> GridResult:
    """Render the grid's sensors through the renderer's probe path.

    ``refined``: the skies at Δ/2, Δ/4, … (or one at Δ/2), for the edge refinement of the elements
    a sensor sees partly (``Renderer.render_probes``). The daylight factor column is computed from the sky part
    only, against ``sky_elements.horizontal_illuminance()`` (when the sky elements provide it).
    """
    result = renderer.render_probes(grid.points, grid.normals, sky_elements, sun, settings, progress, cancel,
                                    refined=refined)
    e0 = None
    df = None
    if sky_elements is not None and hasattr(sky_elements, "horizontal_illuminance"):
        e0 = float(sky_elements.horizontal_illuminance())
        if e0 > 0.0:
            df = daylight_factor(result.sky_illuminance, e0)
    return GridResult(grid, np.asarray(result.illuminance, float), np.asarray(result.sky_illuminance, float),
                      np.asarray(result.sun_illuminance, float), e0, df, result.plan)
