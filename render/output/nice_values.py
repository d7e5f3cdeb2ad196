"""Nice round values within an illuminance range (no GL): the isolux contour levels and the
legend's tick values, in steps of 1, 2, 2.5 or 5 × 10^k on a linear scale and 1-2-3-5, 1-2-5,
1-3 or 1 × 10^k per decade on a log scale.
"""
from __future__ import annotations

import math

import numpy as np

from render.output.colour_scale import check_lux_range, is_whole_number
from sky_models.errors import InputError

__all__ = [
    "contour_levels",
]


_NICE_MANTISSAS = (1.0, 2.0, 2.5, 5.0)


def _clean(vals: np.ndarray) -> np.ndarray:
    """Round to 12 significant digits: 3 * 0.1 -> 0.3, whatever the magnitude."""
    return np.array([float(f"{v:.12g}") for v in np.asarray(vals, dtype=np.float64)])


def nice_linear_values(lo: float, hi: float, max_count: int, inclusive: bool) -> np.ndarray:
    """Multiples of the finest nice step (1, 2, 2.5, 5 x 10^k) giving <= max_count values."""
    if max_count <= 0 or hi <= lo:
        return np.empty(0)
    span = hi - lo
    k0 = math.floor(math.log10(span / max_count)) - 1
    for k in range(k0, k0 + 4):
        for m in _NICE_MANTISSAS:
            step = m * 10.0**k
            first = math.ceil(lo / step)
            last = math.floor(hi / step)
            idx = np.arange(first, last + 1)
            vals = _clean(idx * step)
            if not inclusive:
                vals = vals[(vals > lo) & (vals < hi)]
            else:
                vals = vals[(vals >= lo) & (vals <= hi)]
            if vals.size <= max_count:
                return vals
    return np.empty(0)  # pragma: no cover - k0 + 3 always fits


def nice_log_values(lo: float, hi: float, max_count: int, inclusive: bool) -> np.ndarray:
    """1-2-5 (or coarser) values per decade; every n-th decade when even decades are too many."""
    if max_count <= 0 or hi <= lo or lo <= 0:
        return np.empty(0)
    d0 = math.floor(math.log10(lo))
    d1 = math.ceil(math.log10(hi))

    def pick(vals: np.ndarray) -> np.ndarray:
        vals = np.unique(_clean(vals))
        if inclusive:
            return vals[(vals >= lo * (1 - 1e-12)) & (vals <= hi * (1 + 1e-12))]
        return vals[(vals > lo) & (vals < hi)]

    best = np.empty(0)
    for mantissas in ((1.0, 2.0, 3.0, 5.0), (1.0, 2.0, 5.0), (1.0, 3.0), (1.0,)):
        vals = pick(np.array([m * 10.0**d for d in range(d0, d1 + 1) for m in mantissas]))
        if vals.size <= max_count:
            best = vals
            break
    else:
        n = 2
        while True:
            vals = pick(np.array([10.0**d for d in range(d0, d1 + 1) if d % n == 0]))
            if vals.size <= max_count:
                best = vals
                break
            n += 1
    if best.size < min(2, max_count):  # narrow range (under a decade): round linear values
        lin = nice_linear_values(lo, hi, max_count, inclusive)
        if lin.size > best.size:
            return lin
    return best


def contour_levels(lux_range: tuple[float, float], log: bool, count: int) -> np.ndarray:
    """Nice round isolux levels strictly inside the range.

    Parameters
    ----------
    lux_range : tuple of float
        (lo, hi) [lx].
    log : bool
        Logarithmic scale: levels at 1-2-3-5 / 1-2-5 / 1-3 / 1 x 10^k (the densest set that
        fits), or on linear nice values when the range spans less than a decade.
    count : int
        The most levels wanted; 0 gives none.

    Returns
    -------
    ndarray of float64
        Ascending levels [lx], at most ``count`` of them, as many as the nice steps allow.

    Raises
    ------
    InputError
        For an invalid range or a negative count.
    """
    lo, hi = check_lux_range(lux_range, log)
    if not is_whole_number(count) or count < 0:
        raise InputError(f"contour count must be a whole number >= 0, got {count!r}")
    if count == 0:
        return np.empty(0)
    if log:
        return nice_log_values(lo, hi, int(count), inclusive=False)
    return nice_linear_values(lo, hi, int(count), inclusive=False)
