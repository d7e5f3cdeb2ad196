"""CPU-side image products of the renderer: false colour, legend, isolux contours, shaded view.

Inputs are the renderer's read-back arrays, already flipped so that row 0 is the TOP of the image:

- ``E`` (H, W) float32 illuminance [lx],
- ``mask`` (H, W) bool, True where geometry was hit,
- ``albedo`` (H, W) float32 reflectance [-].

Nothing here imports Qt or GL; the GUI shows the uint8 arrays, the CLI and
:mod:`render.output.export` write them.
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path

import matplotlib
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from sky_models.errors import InputError

__all__ = [
    "COLORMAPS",
    "FalseColourImage",
    "FalseColourSettings",
    "auto_range",
    "clipped_ends",
    "contour_levels",
    "false_colour",
    "legend_image",
    "legend_width",
    "lux_to_unit",
    "resolve_range",
    "shaded_view",
    "with_legend",
]

#: Perceptually ordered colour maps the user can pick (names in ``matplotlib.colormaps``).
COLORMAPS: tuple[str, ...] = ("viridis", "turbo", "inferno", "magma", "cividis", "plasma")

#: Percentiles of the masked finite values that :func:`auto_range` spans [%].
AUTO_PERCENTILES: tuple[float, float] = (1.0, 99.0)
#: Decades below the largest value that :func:`auto_range` spans at most on a log scale.
LOG_AUTO_DECADES = 4

_DARK_LINE = np.array([0, 0, 0], dtype=np.uint8)
_LIGHT_LINE = np.array([255, 255, 255], dtype=np.uint8)
#: Below this Rec. 709 luma [0-255] a contour is drawn light instead of dark, so that it stays
#: visible on the black end of ``inferno`` / ``magma``.
_DARK_LUMA = 70.0


def _check_range(lux_range, log: bool) -> tuple[float, float]:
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
            object.__setattr__(self, "lux_range", _check_range(self.lux_range, bool(self.log)))
        object.__setattr__(self, "log", bool(self.log))
        if not _is_whole(self.contours):
            raise InputError(f"contours must be a whole number, got {self.contours!r}")
        if self.contours < 0:
            raise InputError(f"contours must be >= 0, got {self.contours}")
        object.__setattr__(self, "contours", int(self.contours))
        try:
            bg = tuple(self.background)
        except TypeError:
            bg = ()
        if len(bg) != 3 or not all(_is_whole(c) and 0 <= c <= 255 for c in bg):
            raise InputError(f"background must be three integers 0-255, got {self.background!r}")
        object.__setattr__(self, "background", tuple(int(c) for c in bg))


def _is_whole(v) -> bool:
    """A real number with an integer value (not bool, not str)."""
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Real):
        return False
    return math.isfinite(float(v)) and float(v) == int(v)


def _valid(E: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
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
    E, valid = _valid(E, mask)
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
    lo, hi = _check_range(lux_range, log)
    E = np.asarray(E, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        if log:
            u = (np.log10(E) - math.log10(lo)) / (math.log10(hi) - math.log10(lo))
            u = np.where(E <= 0.0, 0.0, u)
        else:
            u = (E - lo) / (hi - lo)
    return np.clip(u, 0.0, 1.0)


# --- nice values -------------------------------------------------------------------------------

_NICE_MANTISSAS = (1.0, 2.0, 2.5, 5.0)


def _clean(vals: np.ndarray) -> np.ndarray:
    """Round to 12 significant digits: 3 * 0.1 -> 0.3, whatever the magnitude."""
    return np.array([float(f"{v:.12g}") for v in np.asarray(vals, dtype=np.float64)])


def _nice_linear(lo: float, hi: float, max_count: int, inclusive: bool) -> np.ndarray:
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


def _nice_log(lo: float, hi: float, max_count: int, inclusive: bool) -> np.ndarray:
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
        lin = _nice_linear(lo, hi, max_count, inclusive)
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
    lo, hi = _check_range(lux_range, log)
    if not _is_whole(count) or count < 0:
        raise InputError(f"contour count must be a whole number >= 0, got {count!r}")
    if count == 0:
        return np.empty(0)
    if log:
        return _nice_log(lo, hi, int(count), inclusive=False)
    return _nice_linear(lo, hi, int(count), inclusive=False)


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
    E, valid = _valid(E, mask)
    settings = resolve_range(settings, E, mask)
    lo, hi = _check_range(settings.lux_range, settings.log)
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


# --- legend ------------------------------------------------------------------------------------


def _format_lux(v: float) -> str:
    if v == 0:
        return "0"
    if abs(v) >= 10000:
        return f"{v / 1000:g}k"
    return f"{v:g}"


#: The text font: matplotlib's DejaVu Sans (Greek, superscripts and × included; Pillow's default has none).
_FONT_FILE = Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSans.ttf"


@lru_cache(maxsize=32)
def _font(size: int):
    try:
        return ImageFont.truetype(str(_FONT_FILE), size)
    except OSError:   # no such file: Pillow's own font (Latin only)
        pass
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: bitmap font of fixed size
        return ImageFont.load_default()


def _require_range(settings: FalseColourSettings) -> tuple[float, float]:
    if not isinstance(settings, FalseColourSettings):
        raise InputError(f"settings must be FalseColourSettings, got {type(settings).__name__}")
    if settings.lux_range is None:
        raise InputError(
            "the legend needs a resolved lux_range; use resolve_range(settings, E, mask) first"
        )
    return _check_range(settings.lux_range, settings.log)


#: Legend font size relative to the legend height [px per px], and its least size [px].
LEGEND_FONT_PER_HEIGHT = 1.0 / 30.0
LEGEND_MIN_FONT = 12
_LEGEND_TITLE = "Illuminance [lx]"


#: From the bar's right edge to a label's left [px]: a 4-px tick, then a gap that keeps it off the text.
LEGEND_TEXT_OFFSET = 9


def _legend_font_size(height: int) -> int:
    """max(12, height / 30) px, or smaller where the legend is too short for four text lines."""
    size = max(LEGEND_MIN_FONT, int(round(height * LEGEND_FONT_PER_HEIGHT)))
    return max(6, min(size, height // 4)) if height < 4 * size else size


def legend_width(height: int) -> int:
    """The default width of a legend ``height`` px tall [px]: it grows with the font size."""
    if not _is_whole(height) or height < 1:
        raise InputError(f"legend size must be whole numbers >= 1 px, got height {height}")
    size = _legend_font_size(int(height))
    draw = ImageDraw.Draw(Image.new("RGB", (1, 1)))
    font = _font(size)
    title = draw.textlength(_LEGEND_TITLE, font=font)
    label = 6 + max(8, size) + LEGEND_TEXT_OFFSET + draw.textlength("> 99.9k", font=font)  # bar, tick, widest end label
    return int(math.ceil(max(title, label) + 8))


def _format_end(v: float) -> str:
    """A range end with 3 significant digits: 0.0123, 12.3, 123, 1235, 12.3k."""
    if v == 0:
        return "0"
    if abs(v) >= 10000:
        return f"{v / 1000:.3g}k"
    if abs(v) >= 100:
        return f"{v:.0f}"
    return f"{v:.3g}"


def clipped_ends(E: np.ndarray, mask: np.ndarray, settings: FalseColourSettings) -> tuple[bool, bool]:
    """(any valid value below lo, any above hi) of an image for the resolved range of ``settings``.

    On a log scale a value <= 0 counts as below lo. Pass the result to :func:`legend_image`
    / :func:`with_legend` as ``clip`` to mark the clipped ends.
    """
    lo, hi = _require_range(settings)
    E, valid = _valid(E, mask)
    values = E[valid]
    if values.size == 0:
        return False, False
    return bool(np.any(values < lo)), bool(np.any(values > hi))


def legend_image(settings: FalseColourSettings, height: int, width: int | None = None,
                 clip: tuple[bool, bool] = (False, False)) -> np.ndarray:
    """A vertical colour bar with tick labels, both range ends labelled, the title "Illuminance [lx]".

    Parameters
    ----------
    settings : FalseColourSettings
        With a resolved ``lux_range`` (see :func:`resolve_range`).
    height : int
        Height of the legend [px]; the top of the bar is ``hi``. The text is max(12, height/30) px
        (smaller only when the legend is too short for it).
    width : int, optional
        Width [px]; default :func:`legend_width` (height), which grows with the text.
    clip : (bool, bool)
        Values of the image lie below lo / above hi (see :func:`clipped_ends`): a triangle in the
        end colour is drawn beyond that end of the bar and its label reads "< lo" / "> hi".

    Returns
    -------
    ndarray of uint8, shape (height, width, 3)
        On ``settings.background``; ticks at nice round values (1-2-5 per decade on a log scale)
        plus the two range ends.

    Raises
    ------
    InputError
        For an unresolved or invalid range, or a size < 1 px.
    """
    lo, hi = _require_range(settings)
    if width is None and _is_whole(height) and height >= 1:
        width = legend_width(int(height))
    if not (_is_whole(height) and _is_whole(width)) or height < 1 or width < 1:
        raise InputError(f"legend size must be whole numbers >= 1 px, got {height} x {width}")
    height, width = int(height), int(width)
    below, above = (bool(c) for c in clip)
    bg = tuple(settings.background)
    fg = (20, 20, 20) if sum(bg) / 3 > 128 else (230, 230, 230)
    img = Image.new("RGB", (width, height), bg)
    draw = ImageDraw.Draw(img)

    size = _legend_font_size(height)
    font = _font(size)
    while size > 6 and draw.textlength(_LEGEND_TITLE, font=font) > width - 4:
        size -= 1
        font = _font(size)
    pad = max(2, size // 2)
    bar_w = max(8, min(size, width // 5))
    bar_x0 = 6
    bar_x1 = min(width - 1, bar_x0 + bar_w)
    tri = max(4, (bar_x1 - bar_x0 + 1) // 2)       # height of a clipping triangle [px]
    text_ok = height >= 4 * size
    if text_ok:   # below the title's lowest pixel (a bracket reaches below the text size)
        top = draw.textbbox((2, pad), _LEGEND_TITLE, font=font)[3] + pad + tri + 1
        bottom = height - 1 - max(pad, size // 2 + 1, tri + 1)
    if not text_ok or top >= bottom:
        top, bottom, text_ok = 0, height - 1, False
    else:
        draw.text((2, pad), _LEGEND_TITLE, fill=fg, font=font)

    # the bar: one colour per row, hi at the top
    cmap = matplotlib.colormaps[settings.colormap]
    n = bottom - top + 1
    t = np.linspace(1.0, 0.0, n) if n > 1 else np.array([0.5])
    colours = cmap(t, bytes=True)[:, :3]
    arr = np.asarray(img).copy()
    arr[top : bottom + 1, bar_x0 : bar_x1 + 1] = colours[:, None, :]
    img = Image.fromarray(arr)
    draw = ImageDraw.Draw(img)
    if not text_ok or n <= 1:
        return np.asarray(img, dtype=np.uint8).copy()

    # clipping: a triangle in the end colour beyond each clipped end of the bar
    hi_rgb = tuple(int(c) for c in cmap(1.0, bytes=True)[:3])
    lo_rgb = tuple(int(c) for c in cmap(0.0, bytes=True)[:3])
    if above:
        draw.polygon([(bar_x0, top - 1), (bar_x1, top - 1), ((bar_x0 + bar_x1) / 2, top - tri)],
                     fill=hi_rgb, outline=fg)
    if below:
        draw.polygon([(bar_x0, bottom + 1), (bar_x1, bottom + 1), ((bar_x0 + bar_x1) / 2, bottom + tri)],
                     fill=lo_rgb, outline=fg)

    def label(y: int, text: str) -> None:
        draw.line([(bar_x1 + 1, y), (bar_x1 + 4, y)], fill=fg)
        bbox = draw.textbbox((0, 0), text, font=font)
        ty = int(np.clip(y - (bbox[1] + bbox[3]) / 2, 0, max(0, height - bbox[3])))
        draw.text((bar_x1 + LEGEND_TEXT_OFFSET, ty), text, fill=fg, font=font)

    # the two ends, always labelled; nice ticks between them where they do not overlap
    gap = (3 * size) // 2 + 2   # a tick label keeps half a line clear of the end labels
    label(top, ("> " if above else "") + _format_end(hi))
    label(bottom, ("< " if below else "") + _format_end(lo))
    max_ticks = max(0, min(8, n // (2 * size)))
    ticks = (_nice_log if settings.log else _nice_linear)(lo, hi, max_ticks, inclusive=False)
    for v in ticks:
        u = float(lux_to_unit(v, (lo, hi), settings.log))
        y = int(round(bottom - u * (bottom - top)))
        if y - top >= gap and bottom - y >= gap:
            label(y, _format_lux(float(v)))
    return np.asarray(img, dtype=np.uint8).copy()


def with_legend(rgb: np.ndarray, settings: FalseColourSettings, width: int | None = None,
                clip: tuple[bool, bool] | None = None) -> np.ndarray:
    """The image with :func:`legend_image` appended at its right edge.

    Parameters
    ----------
    rgb : ndarray of uint8, shape (H, W, 3)
    settings : FalseColourSettings
        With a resolved ``lux_range``: the one the image was coloured with.
    width : int, optional
        Legend width [px]; default :func:`legend_width` (H).
    clip : (bool, bool), optional
        The image has values below lo / above hi (:func:`clipped_ends`). Default: the
        ``clipped`` attribute of an image from :func:`false_colour`, else (False, False).

    Returns
    -------
    ndarray of uint8, shape (H, W + legend width, 3)
    """
    if clip is None:
        clip = getattr(rgb, "clipped", (False, False))
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise InputError(f"image must be uint8 (H, W, 3), got {rgb.dtype} {rgb.shape}")
    legend = legend_image(settings, rgb.shape[0], width, clip)
    return np.concatenate([rgb, legend], axis=1)


def _wrap(text: str, font, draw, width: int) -> list[str]:
    """``text`` broken at spaces into lines no wider than ``width`` px; a word wider than that is
    broken between its characters."""
    def fits(t: str) -> bool:
        return draw.textlength(t, font=font) <= width

    lines, line = [], ""
    for word in text.split(" "):
        trial = f"{line} {word}" if line else word
        if fits(trial):
            line = trial
            continue
        if line:
            lines.append(line)
        line = ""
        for char in word:               # a word too wide for a line of its own
            if line and not fits(line + char):
                lines.append(line)
                line = ""
            line += char
    return lines + [line] if line else lines


#: The least width of a caption band [px]: a narrower image is padded on its right to it.
CAPTION_MIN_WIDTH = 320


def with_caption(rgb: np.ndarray, lines, background=(40, 40, 40), font_size: int | None = None) -> np.ndarray:
    """The image with a band of text below it: each of ``lines`` wrapped to the image's width.

    What a picture shows (sky, sun, date, accuracy, scale) travels with it into a report. The text
    is ``font_size`` px, by default the legend's size for the image's height (max(12, H/30) px).

    Returns
    -------
    ndarray of uint8, shape (H + band, max(W, CAPTION_MIN_WIDTH), 3)
        The image unchanged in its first H rows (an image narrower than ``CAPTION_MIN_WIDTH`` on
        ``background`` to its right); ``rgb`` itself where ``lines`` is empty.
    """
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise InputError(f"image must be uint8 (H, W, 3), got {rgb.dtype} {rgb.shape}")
    lines = [str(t) for t in lines if str(t)]
    if not lines:
        return rgb
    height, width = rgb.shape[0], max(rgb.shape[1], CAPTION_MIN_WIDTH)
    if width > rgb.shape[1]:
        wider = np.empty((height, width, 3), np.uint8)
        wider[:] = np.asarray(background, np.uint8)
        wider[:, :rgb.shape[1]] = rgb
        rgb = wider
    size = int(font_size) if font_size else max(LEGEND_MIN_FONT, int(round(height * LEGEND_FONT_PER_HEIGHT)))
    font = _font(size)
    draw = ImageDraw.Draw(Image.new("RGB", (1, 1)))
    pad = max(2, size // 2)
    rows = [row for text in lines for row in _wrap(text, font, draw, width - 2 * pad)]
    step = (size * 5) // 4
    band = Image.new("RGB", (width, 2 * pad + step * len(rows)), tuple(int(c) for c in background))
    draw = ImageDraw.Draw(band)
    fg = (20, 20, 20) if sum(background) / 3 > 128 else (230, 230, 230)
    for i, row in enumerate(rows):
        draw.text((pad, pad + i * step), row, fill=fg, font=font)
    return np.concatenate([rgb, np.asarray(band, dtype=np.uint8)], axis=0)


# --- shaded view -------------------------------------------------------------------------------

#: White point of the extended Reinhard curve, in units of the exposure luminance [-].
_REINHARD_WHITE = 2.0
#: Percentile of the masked luminance used as the exposure when none is given [%].
EXPOSURE_PERCENTILE = 99.0


def _srgb_encode(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


def shaded_view(
    E: np.ndarray,
    albedo: np.ndarray,
    mask: np.ndarray,
    exposure_lux: float | None = None,
    background: tuple[int, int, int] = (40, 40, 40),
) -> tuple[np.ndarray, np.ndarray]:
    """A grey Lambertian view: luminance ``albedo / π · E``, tone-mapped for display.

    Parameters
    ----------
    E : ndarray, shape (H, W)
        Illuminance [lx].
    albedo : array_like, shape (H, W) or broadcastable
        Diffuse reflectance [-].
    mask : ndarray of bool, shape (H, W)
    exposure_lux : float or None
        Illuminance on a white surface (albedo 1) that maps to the curve's mid-tone
        (Reinhard x = 1) [lx]. None: π × the 99th percentile of the masked luminance.
    background : tuple of int
        sRGB colour of pixels without geometry or with a non-finite value.

    Returns
    -------
    display : ndarray of uint8, shape (H, W, 3)
        Extended Reinhard curve (white at 2 × exposure), sRGB transfer.
    linear : ndarray of float32, shape (H, W, 3)
        ``albedo / π · E`` in each channel [cd/m²]; 0 outside the mask or for non-finite E.

    Raises
    ------
    InputError
        Mismatched shapes or an exposure that is not a finite number > 0.
    """
    E, valid = _valid(E, mask)
    albedo = np.asarray(albedo, dtype=np.float32)
    try:
        albedo = np.broadcast_to(albedo, E.shape)
    except ValueError as exc:
        raise InputError(f"albedo shape {albedo.shape} does not fit image shape {E.shape}") from exc
    with np.errstate(invalid="ignore"):
        valid = valid & np.isfinite(albedo)
    L = np.where(valid, albedo * np.float32(1.0 / math.pi) * E.astype(np.float32), np.float32(0))
    L = L.astype(np.float32)
    if exposure_lux is None:
        Lv = L[valid]
        ref = float(np.percentile(Lv, EXPOSURE_PERCENTILE)) if Lv.size else 0.0
        if not (ref > 0.0 and math.isfinite(ref)):
            ref = 1.0
    else:
        try:
            exposure = float(exposure_lux)
        except (TypeError, ValueError) as exc:
            raise InputError(f"exposure_lux must be a number [lx], got {exposure_lux!r}") from exc
        if not (math.isfinite(exposure) and exposure > 0.0):
            raise InputError(f"exposure_lux must be finite and > 0 [lx], got {exposure_lux!r}")
        ref = exposure / math.pi
    x = np.maximum(L.astype(np.float64) / ref, 0.0)
    w2 = _REINHARD_WHITE**2
    y = x * (1.0 + x / w2) / (1.0 + x)
    grey = np.round(_srgb_encode(y) * 255.0).astype(np.uint8)
    display = np.repeat(grey[..., None], 3, axis=2)
    display[~valid] = np.array(background, dtype=np.uint8)
    linear = np.repeat(L[..., None], 3, axis=2)
    return display, linear
