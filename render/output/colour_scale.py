"""How illuminance maps to a colour map's [0, 1] (no GL): the settings of a false-colour image
(colour map, lux range, linear or log scale, contours, background), the automatic range, the
mapping itself, and which ends of the range an image's values pass.

Used by :mod:`render.output.false_colour` (the image), :mod:`render.output.legend` (its scale) and
:mod:`render.output.nice_values` (round levels within the range).
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, replace

import numpy as np

from sky_models.errors import InputError

__all__ = [
    "COLORMAPS",
    "FalseColourSettings",
    "auto_range",
    "clipped_ends",
    "lux_to_unit",
    "resolve_range",
]


#: Perceptually ordered colour maps the user can pick (names in ``matplotlib.colormaps``).
COLORMAPS: tuple[str, ...] = ("viridis", "turbo", "inferno", "magma", "cividis", "plasma")

#: Percentiles of the masked finite values that :func:`auto_range` spans [%].
AUTO_PERCENTILES: tuple[float, float] = (1.0, 99.0)
#: Decades below the largest value that :func:`auto_range` spans at most on a log scale.
LOG_AUTO_DECADES = 4


def check_lux_range(lux_range, log: bool) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in lux_range)
    except (TypeError, ValueError) as exc:
        raise InputError(f"lux_range must be two numbers (lo, hi) [lx], got {lux_range!r}") from exc
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise InputError(f"lux_range must be finite, got ({lo}, {hi}) [lx]")
    if lo >= hi:
        raise InputError(f"lux_range needs lo < hi, got lo={lo:g} lx >= hi={hi:g} lx")
    if log and lo <= 0.0:
        raise InputError(f"a log scale needs lux_range lo > 0, got lo={lo:g} lx")
    return lo, hi


@dataclass(frozen=True)
class FalseColourSettings:
    """How illuminance is mapped to colour.

    Parameters
    ----------
    colormap : str
        One of :data:`COLORMAPS`.
    lux_range : tuple of float or None
        (lo, hi) mapped to the two ends of the colour map [lx]; values outside are clipped.
        None: chosen from the image by :func:`auto_range`.
    log : bool
        Map log10(E) instead of E (needs lo > 0).
    contours : int
        Number of isolux lines to draw (at most; the levels are rounded to nice values),
        0 for none.
    background : tuple of int
        sRGB colour (0-255) of pixels without geometry, or with a non-finite value.

    Raises
    ------
    InputError
        Unknown colour map, lo >= hi, log scale with lo <= 0, negative contour count or a
        background outside 0-255.
    """

    colormap: str = "viridis"
    lux_range: tuple[float, float] | None = None
    log: bool = False
    contours: int = 0
    background: tuple[int, int, int] = (40, 40, 40)

    def __post_init__(self) -> None:
        if self.colormap not in COLORMAPS:
            raise InputError(
                f"unknown colormap {self.colormap!r}; choose one of {', '.join(COLORMAPS)}"
            )
        if self.lux_range is not None:
            object.__setattr__(self, "lux_range", check_lux_range(self.lux_range, bool(self.log)))
        object.__setattr__(self, "log", bool(self.log))
        if not is_whole_number(self.contours):
            raise InputError(f"contours must be a whole number, got {self.contours!r}")
        if self.contours < 0:
            raise InputError(f"contours must be >= 0, got {self.contours}")
        object.__setattr__(self, "contours", int(self.contours))
        try:
            bg = tuple(self.background)
        except TypeError:
            bg = ()
        if len(bg) != 3 or not all(is_whole_number(c) and 0 <= c <= 255 for c in bg):
            raise InputError(f"background must be three integers 0-255, got {self.background!r}")
        object.__setattr__(self, "background", tuple(int(c) for c in bg))


def is_whole_number(v) -> bool:
    """A real number with an integer value (not bool, not str)."""
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Real):
        return False
    return math.isfinite(float(v)) and float(v) == int(v)


def valid_pixels(E: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    E = np.asarray(E)
    mask = np.asarray(mask)
    if E.ndim != 2:
        raise InputError(f"illuminance image must be 2-D (H, W), got shape {E.shape}")
    if mask.shape != E.shape:
        raise InputError(f"mask shape {mask.shape} differs from illuminance shape {E.shape}")
    if mask.dtype != np.bool_:
        raise InputError(f"mask must be boolean, got dtype {mask.dtype}")
    with np.errstate(invalid="ignore"):
        return E, mask & np.isfinite(E)


def auto_range(E: np.ndarray, mask: np.ndarray, log: bool = False) -> tuple[float, float]:
    """A robust display range: the 1st to 99th percentile of the masked finite values; on a log
    scale, whose point is a wide range, the smallest to the largest value > 0, down to at most
    ``LOG_AUTO_DECADES`` below the largest (a shaded wall keeps its colour under a sunny sky).

    Parameters
    ----------
    E : ndarray, shape (H, W)
        Illuminance [lx].
    mask : ndarray of bool, shape (H, W)
        True where geometry was hit; other pixels are ignored, as are NaN and inf.
    log : bool
        The range is for a log scale: only values > 0 count, and lo > 0.

    Returns
    -------
    (lo, hi) : tuple of float
        Always lo < hi [lx]. A constant image is widened by 10 % around its value
        ((0, 1) for a constant 0). No usable pixel: (0, 1), or (1, 10) for a log scale.
    """
    E, valid = valid_pixels(E, mask)
    values = E[valid].astype(np.float64)
    if log:
        values = values[values > 0.0]
    if values.size == 0:
        return (1.0, 10.0) if log else (0.0, 1.0)
    lo, hi = (float(v) for v in np.percentile(values, AUTO_PERCENTILES))
    if log:
        hi = float(values.max())
        lo = max(float(values.min()), hi * 10.0 ** -LOG_AUTO_DECADES)
        if hi <= lo * (1.0 + 1e-6):
            v = math.sqrt(lo * hi)
            return v / 1.1, v * 1.1
        return lo, hi
    if hi - lo <= 1e-6 * max(abs(lo), abs(hi)) or hi <= lo:
        v = 0.5 * (lo + hi)
        if v == 0.0:
            return 0.0, 1.0
        d = 0.1 * abs(v)
        return v - d, v + d
    return lo, hi


def resolve_range(settings: FalseColourSettings, E: np.ndarray, mask: np.ndarray) -> FalseColourSettings:
    """The settings with ``lux_range`` filled in by :func:`auto_range` when it is None.

    Parameters
    ----------
    settings : FalseColourSettings
    E : ndarray, shape (H, W)
        Illuminance [lx].
    mask : ndarray of bool, shape (H, W)

    Returns
    -------
    FalseColourSettings
        ``settings`` itself if its range is set, else a copy with the automatic range.
    """
    if settings.lux_range is not None:
        return settings
    return replace(settings, lux_range=auto_range(E, mask, settings.log))


def lux_to_unit(E: np.ndarray, lux_range: tuple[float, float], log: bool) -> np.ndarray:
    """Map illuminance to [0, 1] along the colour map.

    .. math:: u = \\frac{E - lo}{hi - lo} \\quad\\text{or}\\quad
              u = \\frac{\\log_{10} E - \\log_{10} lo}{\\log_{10} hi - \\log_{10} lo}

    Parameters
    ----------
    E : array_like
        Illuminance [lx], any shape.
    lux_range : tuple of float
        (lo, hi) [lx], lo < hi (lo > 0 for log).
    log : bool
        Logarithmic mapping.

    Returns
    -------
    ndarray of float64
        u clipped to [0, 1]; NaN stays NaN. On a log scale E <= 0 maps to 0.

    Raises
    ------
    InputError
        For an invalid range.
    """
    lo, hi = check_lux_range(lux_range, log)
    E = np.asarray(E, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        if log:
            u = (np.log10(E) - math.log10(lo)) / (math.log10(hi) - math.log10(lo))
            u = np.where(E <= 0.0, 0.0, u)
        else:
            u = (E - lo) / (hi - lo)
    return np.clip(u, 0.0, 1.0)


def require_lux_range(settings: FalseColourSettings) -> tuple[float, float]:
    if not isinstance(settings, FalseColourSettings):
        raise InputError(f"settings must be FalseColourSettings, got {type(settings).__name__}")
    if settings.lux_range is None:
        raise InputError(
            "the legend needs a resolved lux_range; use resolve_range(settings, E, mask) first"
        )
    return check_lux_range(settings.lux_range, settings.log)


def clipped_ends(E: np.ndarray, mask: np.ndarray, settings: FalseColourSettings) -> tuple[bool, bool]:
    """(any valid value below lo, any above hi) of an image for the resolved range of ``settings``.

    On a log scale a value <= 0 counts as below lo. Pass the result to :func:`legend_image`
    / :func:`with_legend` as ``clip`` to mark the clipped ends.
    """
    lo, hi = require_lux_range(settings)
    E, valid = valid_pixels(E, mask)
    values = E[valid]
    if values.size == 0:
        return False, False
    return bool(np.any(values < lo)), bool(np.any(values > hi))
