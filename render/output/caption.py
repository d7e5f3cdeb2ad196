"""A caption band under an image (no GL): lines of text, wrapped to the image's width, saying
what the picture shows (sky, sun, date, accuracy, scale), so that it travels with it into a report.
"""
from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw

from render.output.legend import LEGEND_FONT_PER_HEIGHT, LEGEND_MIN_FONT, check_rgb_image, legend_font, text_colour_for

__all__ = [
    "CAPTION_MIN_WIDTH",
    "with_caption",
]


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
    check_rgb_image(rgb)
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
    font = legend_font(size)
    draw = ImageDraw.Draw(Image.new("RGB", (1, 1)))
    pad = max(2, size // 2)
    rows = [row for text in lines for row in _wrap(text, font, draw, width - 2 * pad)]
    step = (size * 5) // 4
    band = Image.new("RGB", (width, 2 * pad + step * len(rows)), tuple(int(c) for c in background))
    draw = ImageDraw.Draw(band)
    fg = text_colour_for(background)
    for i, row in enumerate(rows):
        draw.text((pad, pad + i * step), row, fill=fg, font=font)
    return np.concatenate([rgb, np.asarray(band, dtype=np.uint8)], axis=0)
