"""False colour of an illuminance image, with isolux contour lines (no GL).

Inputs are the renderer's read-back arrays, already flipped so that row 0 is the TOP of the image:

- ``E`` (H, W) float32 illuminance [lx],
- ``mask`` (H, W) bool, True where geometry was hit,
- ``albedo`` (H, W) float32 reflectance [-] (for :mod:`render.output.shaded_view`).

The other image products: :mod:`render.output.colour_scale` (settings, range, mapping),
:mod:`render.output.legend`, :mod:`render.output.caption`, :mod:`render.output.shaded_view`.
Nothing here imports Qt or GL; the GUI shows the uint8 arrays, the CLI and
:mod:`render.output.image_files` write them. A contour's light or dark colour follows the map
colour's Rec. 709 luma (ITU-R BT.709 weights 0.2126, 0.7152, 0.0722).
"""
from __future__ import annotations

import matplotlib
import numpy as np

from render.output.colour_scale import (
    FalseColourSettings,
    check_lux_range,
    clipped_ends,
    lux_to_unit,
    resolve_range,
    valid_pixels,
)
from render.output.nice_values import contour_levels
from sky_models.errors import InputError

__all__ = [
    "FalseColourImage",
    "false_colour",
]


_DARK_LINE = np.array([0, 0, 0], dtype=np.uint8)
_LIGHT_LINE = np.array([255, 255, 255], dtype=np.uint8)
#: Below this Rec. 709 luma [0-255] a contour is drawn light instead of dark, so that it stays
#: visible on the black end of ``inferno`` / ``magma``.
_DARK_LUMA = 70.0


def _contour_pixels(E: np.ndarray, valid: np.ndarray, levels: np.ndarray) -> np.ndarray:
    """Pixels at or above a level whose 4-neighbour (valid too) is below it: one-pixel lines."""
    with np.errstate(invalid="ignore"):
        idx = np.searchsorted(levels, np.where(valid, E, -np.inf), side="right")
    line = np.zeros(E.shape, dtype=bool)
    # horizontal neighbours
    both = valid[:, 1:] & valid[:, :-1]
    d = idx[:, 1:] - idx[:, :-1]
    line[:, 1:] |= both & (d > 0)
    line[:, :-1] |= both & (d < 0)
    # vertical neighbours
    both = valid[1:, :] & valid[:-1, :]
    d = idx[1:, :] - idx[:-1, :]
    line[1:, :] |= both & (d > 0)
    line[:-1, :] |= both & (d < 0)
    return line


class FalseColourImage(np.ndarray):
    """The uint8 (H, W, 3) array of :func:`false_colour`, with ``clipped``: (any value below lo,
    any above hi), which :func:`with_legend` marks on the legend. Views and copies made from it
    are plain (``clipped`` (False, False)) unless :func:`false_colour` set it."""

    clipped: tuple[bool, bool] = (False, False)


def false_colour(E: np.ndarray, mask: np.ndarray, settings: FalseColourSettings) -> np.ndarray:
    """Colour-map an illuminance image.

    Parameters
    ----------
    E : ndarray, shape (H, W)
        Illuminance [lx], row 0 at the top.
    mask : ndarray of bool, shape (H, W)
        True where geometry was hit.
    settings : FalseColourSettings
        A None ``lux_range`` is resolved with :func:`auto_range`.

    Returns
    -------
    ndarray of uint8, shape (H, W, 3)
        ``matplotlib.colormaps[colormap](lux_to_unit(E), bytes=True)`` where the mask is set and
        E is finite, ``settings.background`` elsewhere. With ``contours > 0``, a pixel at or
        above a level whose valid 4-neighbour is below it is drawn as a line: black, or white
        where the map colour is dark. A :class:`FalseColourImage`: its ``clipped`` attribute
        (:func:`clipped_ends`) lets :func:`with_legend` mark values outside the range.

    Raises
    ------
    InputError
        For mismatched shapes, a non-boolean mask or invalid settings.
    """
    if not isinstance(settings, FalseColourSettings):
        raise InputError(f"settings must be FalseColourSettings, got {type(settings).__name__}")
    E, valid = valid_pixels(E, mask)
    settings = resolve_range(settings, E, mask)
    lo, hi = check_lux_range(settings.lux_range, settings.log)
    u = lux_to_unit(np.where(valid, E, lo), (lo, hi), settings.log)
    cmap = matplotlib.colormaps[settings.colormap]
    rgb = np.ascontiguousarray(cmap(u, bytes=True)[..., :3])
    if settings.contours > 0:
        levels = contour_levels((lo, hi), settings.log, settings.contours)
        if levels.size:
            line = _contour_pixels(E, valid, levels)
            luma = rgb[line].astype(np.float64) @ np.array([0.2126, 0.7152, 0.0722])
            rgb[line] = np.where((luma < _DARK_LUMA)[:, None], _LIGHT_LINE, _DARK_LINE)
    rgb[~valid] = np.array(settings.background, dtype=np.uint8)
    out = rgb.view(FalseColourImage)
    out.clipped = clipped_ends(E, mask, settings)
    return out
