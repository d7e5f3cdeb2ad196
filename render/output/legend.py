"""The legend of a false-colour image (no GL): a vertical colour bar with the title
"Illuminance [lx]", both range ends and nice ticks labelled, clipped ends marked, appended at the
image's right edge; and what the legend and the caption share: the text font (matplotlib's DejaVu
Sans), the text colour for a background, the check of an image.
"""
from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path

import matplotlib
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from render.output.colour_scale import FalseColourSettings, is_whole_number, lux_to_unit, require_lux_range
from render.output.nice_values import nice_linear_values, nice_log_values
from sky_models.errors import InputError

__all__ = [
    "legend_image",
    "legend_width",
    "with_legend",
]


def _format_lux(v: float) -> str:
    if v == 0:
        return "0"
    if abs(v) >= 10000:
        return f"{v / 1000:g}k"
    return f"{v:g}"


#: The text font: matplotlib's DejaVu Sans (Greek, superscripts and × included; Pillow's default has none).
_FONT_FILE = Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSans.ttf"


@lru_cache(maxsize=32)
def legend_font(size: int):
    try:
        return ImageFont.truetype(str(_FONT_FILE), size)
    except OSError:   # no such file: Pillow's own font (Latin only)
        pass
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: bitmap font of fixed size
        return ImageFont.load_default()


def text_colour_for(background) -> tuple[int, int, int]:
    """Dark text on a light background (mean of its sRGB values above 128), light text on a dark one."""
    return (20, 20, 20) if sum(background) / 3 > 128 else (230, 230, 230)


def check_rgb_image(rgb: np.ndarray) -> None:
    """Refuse an image that is not uint8 (H, W, 3)."""
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise InputError(f"image must be uint8 (H, W, 3), got {rgb.dtype} {rgb.shape}")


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
    if not is_whole_number(height) or height < 1:
        raise InputError(f"legend size must be whole numbers >= 1 px, got height {height}")
    size = _legend_font_size(int(height))
    draw = ImageDraw.Draw(Image.new("RGB", (1, 1)))
    font = legend_font(size)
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
    lo, hi = require_lux_range(settings)
    if width is None and is_whole_number(height) and height >= 1:
        width = legend_width(int(height))
    if not (is_whole_number(height) and is_whole_number(width)) or height < 1 or width < 1:
        raise InputError(f"legend size must be whole numbers >= 1 px, got {height} x {width}")
    height, width = int(height), int(width)
    below, above = (bool(c) for c in clip)
    bg = tuple(settings.background)
    fg = text_colour_for(bg)
    img = Image.new("RGB", (width, height), bg)
    draw = ImageDraw.Draw(img)

    size = _legend_font_size(height)
    font = legend_font(size)
    while size > 6 and draw.textlength(_LEGEND_TITLE, font=font) > width - 4:
        size -= 1
        font = legend_font(size)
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
    ticks = (nice_log_values if settings.log else nice_linear_values)(lo, hi, max_ticks, inclusive=False)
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
    check_rgb_image(rgb)
    legend = legend_image(settings, rgb.shape[0], width, clip)
    return np.concatenate([rgb, legend], axis=1)
