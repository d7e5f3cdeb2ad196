"""False colour, contours, legend and shaded view (CPU only, no GL).

Expected values come from matplotlib's colour maps looked up by integer index, from the
mapping's definition (lo -> 0, hi -> 1, geometric midpoint -> 0.5 on a log scale) and from
where a ramp built in the test crosses each level.
"""
from __future__ import annotations

import math

import matplotlib
import numpy as np
import pytest

from render.output.colour_scale import (
    COLORMAPS,
    FalseColourSettings,
    auto_range,
    clipped_ends,
    lux_to_unit,
    resolve_range,
)
from render.output.false_colour import false_colour
from render.output.legend import legend_image, legend_width, with_legend
from render.output.nice_values import contour_levels
from render.output.shaded_view import shaded_view
from sky_models.errors import InputError


def ramp_x(values: np.ndarray, rows: int = 6) -> np.ndarray:
    """An image whose column j holds values[j] in every row."""
    return np.tile(np.asarray(values, dtype=np.float32), (rows, 1))


# --- lux_to_unit -------------------------------------------------------------------------------


def test_lux_to_unit_linear_known_points():
    u = lux_to_unit(np.array([100.0, 600.0, 1100.0, 0.0, 5000.0]), (100.0, 1100.0), log=False)
    np.testing.assert_allclose(u, [0.0, 0.5, 1.0, 0.0, 1.0], atol=1e-12)


def test_lux_to_unit_log_known_points():
    lo, hi = 20.0, 20000.0
    E = np.array([lo, math.sqrt(lo * hi), hi, 200.0, 2000.0, 1.0, 0.0, -5.0, 1e9])
    u = lux_to_unit(E, (lo, hi), log=True)
    np.testing.assert_allclose(u, [0, 0.5, 1, 1 / 3, 2 / 3, 0, 0, 0, 1], atol=1e-12)


def test_lux_to_unit_keeps_nan_and_shape():
    E = np.array([[np.nan, 1.0], [2.0, 3.0]])
    u = lux_to_unit(E, (1.0, 3.0), log=False)
    assert u.shape == (2, 2)
    assert np.isnan(u[0, 0])
    np.testing.assert_allclose(u[1], [0.5, 1.0])


@pytest.mark.parametrize("rng, log", [((5, 5), False), ((10, 1), False), ((0, 10), True),
                                      ((-1, 10), True), ((0, np.inf), False)])
def test_lux_to_unit_rejects_bad_range(rng, log):
    with pytest.raises(InputError):
        lux_to_unit(np.ones(3), rng, log)


# --- false colour of ramps ---------------------------------------------------------------------


@pytest.mark.parametrize("name", COLORMAPS)
def test_linear_ramp_equals_colormap_lut(name):
    # E = j + 0.5 over (0, 256) puts pixel j in the middle of LUT bin j (256 entries).
    E = ramp_x(np.arange(256) + 0.5)
    rgb = false_colour(E, np.ones(E.shape, bool), FalseColourSettings(name, lux_range=(0.0, 256.0)))
    cmap = matplotlib.colormaps[name]
    expected = np.array([cmap(j, bytes=True)[:3] for j in range(256)], dtype=np.uint8)
    assert rgb.dtype == np.uint8 and rgb.shape == E.shape + (3,)
    np.testing.assert_array_equal(rgb[0], expected)
    np.testing.assert_array_equal(rgb[-1], expected)


def test_log_ramp_equals_colormap_lut():
    lo, hi = 1.0, 1e4
    j = np.arange(256)
    E = ramp_x(10.0 ** (4.0 * (j + 0.5) / 256.0))  # log-spaced: middle of bin j on a log scale
    s = FalseColourSettings("magma", lux_range=(lo, hi), log=True)
    rgb = false_colour(E, np.ones(E.shape, bool), s)
    cmap = matplotlib.colormaps["magma"]
    expected = np.array([cmap(int(k), bytes=True)[:3] for k in j], dtype=np.uint8)
    np.testing.assert_array_equal(rgb[2], expected)


def test_values_outside_range_are_clipped_to_the_ends():
    E = ramp_x([-50.0, 0.0, 10.0, 1e6])
    rgb = false_colour(E, np.ones(E.shape, bool), FalseColourSettings(lux_range=(0.0, 10.0)))
    cmap = matplotlib.colormaps["viridis"]
    for col, idx in [(0, 0), (1, 0), (2, 255), (3, 255)]:
        np.testing.assert_array_equal(rgb[0, col], cmap(idx, bytes=True)[:3])


def test_background_where_mask_false_nan_or_inf():
    E = ramp_x(np.linspace(0, 100, 8), rows=4)
    E[1, 2] = np.nan
    E[2, 5] = np.inf
    mask = np.ones(E.shape, bool)
    mask[3, :] = False
    mask[0, 0] = False
    s = FalseColourSettings(lux_range=(0.0, 100.0), background=(1, 2, 3), contours=3)
    rgb = false_colour(E, mask, s)
    bg = np.array([1, 2, 3], np.uint8)
    for r, c in [(1, 2), (2, 5), (0, 0)] + [(3, k) for k in range(8)]:
        np.testing.assert_array_equal(rgb[r, c], bg)
    assert not np.all(rgb[0, 1:] == bg)


def test_auto_range_used_when_range_is_none():
    E = ramp_x(np.arange(0.0, 101.0))  # every value 0..100 once per row
    mask = np.ones(E.shape, bool)
    rgb_auto = false_colour(E, mask, FalseColourSettings())
    lo, hi = auto_range(E, mask)
    rgb_fixed = false_colour(E, mask, FalseColourSettings(lux_range=(lo, hi)))
    np.testing.assert_array_equal(rgb_auto, rgb_fixed)


# --- contours ----------------------------------------------------------------------------------


def test_contour_levels_are_nice_and_inside():
    np.testing.assert_allclose(contour_levels((0.0, 1000.0), False, 4), [200, 400, 600, 800])
    np.testing.assert_allclose(contour_levels((0.0, 1000.0), False, 3), [250, 500, 750])
    np.testing.assert_allclose(contour_levels((0.0, 1000.0), False, 9), [100 * k for k in range(1, 10)])
    np.testing.assert_allclose(
        contour_levels((10.0, 50000.0), True, 10),
        [20, 50, 100, 200, 500, 1000, 2000, 5000, 10000, 20000],
    )
    np.testing.assert_allclose(contour_levels((1.0, 1e8), True, 3), [1e2, 1e4, 1e6])
    assert contour_levels((0.0, 1000.0), False, 0).size == 0
    # nice values at any magnitude, no float artefacts such as 0.30000000000000004
    np.testing.assert_array_equal(contour_levels((0.0, 1.0), False, 9), [k / 10 for k in range(1, 10)])
    np.testing.assert_allclose(contour_levels((1e-14, 1e-13), False, 4), [2e-14, 4e-14, 6e-14, 8e-14])


@pytest.mark.parametrize("log", [False, True])
def test_contour_levels_never_exceed_count_and_stay_inside(log):
    rng = np.random.default_rng(7)
    for _ in range(300):
        lo = float(10 ** rng.uniform(-1, 3))
        hi = lo * float(10 ** rng.uniform(0.01, 5))
        count = int(rng.integers(1, 15))
        levels = contour_levels((lo, hi), log, count)
        assert levels.size <= count
        assert np.all((levels > lo) & (levels < hi))
        assert np.all(np.diff(levels) > 0)
        if count >= 2:
            assert levels.size >= 1  # some nice level always fits


def test_contour_levels_reject_negative_count():
    with pytest.raises(InputError, match="contour count"):
        contour_levels((0, 1), False, -1)


def _line_pixels(E, mask, settings):
    """Pixels that differ from the same image drawn without contours."""
    plain = false_colour(E, mask, FalseColourSettings(settings.colormap, settings.lux_range,
                                                      settings.log, 0, settings.background))
    drawn = false_colour(E, mask, settings)
    diff = np.any(plain != drawn, axis=2)
    return diff, drawn


def test_contours_on_increasing_ramp_at_first_pixel_at_or_above_level():
    E = ramp_x(10.0 * np.arange(100), rows=5)  # 0, 10, ..., 990 lx
    mask = np.ones(E.shape, bool)
    s = FalseColourSettings(lux_range=(0.0, 1000.0), contours=4)  # levels 200, 400, 600, 800
    diff, drawn = _line_pixels(E, mask, s)
    cols = np.flatnonzero(diff.any(axis=0))
    np.testing.assert_array_equal(cols, [20, 40, 60, 80])
    assert diff[:, cols].all()  # full-height lines
    line_colours = {tuple(c) for c in drawn[diff]}
    assert line_colours <= {(0, 0, 0), (255, 255, 255)}


def test_contours_on_decreasing_and_vertical_ramps():
    values = 10.0 * np.arange(100)[::-1] + 5.0  # 995 ... 5 lx
    s = FalseColourSettings(lux_range=(0.0, 1000.0), contours=4)
    E = ramp_x(values, rows=3)
    diff, _ = _line_pixels(E, np.ones(E.shape, bool), s)
    expected = [j for j in range(99) for L in (200, 400, 600, 800)
                if values[j] >= L > values[j + 1]]
    np.testing.assert_array_equal(np.flatnonzero(diff.any(axis=0)), expected)
    # the same ramp running down the image (row 0 = top) gives horizontal lines
    Ev = np.ascontiguousarray(E.T)
    diff_v, _ = _line_pixels(Ev, np.ones(Ev.shape, bool), s)
    np.testing.assert_array_equal(np.flatnonzero(diff_v.any(axis=1)), expected)


def test_contours_not_drawn_on_constant_image_or_at_mask_edges():
    E = np.full((10, 10), 500.0, np.float32)
    mask = np.zeros((10, 10), bool)
    mask[2:8, 2:8] = True
    E[~mask] = 0.0  # background below the level; mask edge must not draw a line
    s = FalseColourSettings(lux_range=(0.0, 1000.0), contours=4)
    diff, _ = _line_pixels(E, mask, s)
    assert not diff.any()


def test_contour_on_dark_colour_is_light():
    E = ramp_x(np.linspace(1.0, 1000.0, 300), rows=2)
    s = FalseColourSettings("inferno", lux_range=(1.0, 1000.0), log=True, contours=2)
    diff, drawn = _line_pixels(E, np.ones(E.shape, bool), s)
    assert diff.any()
    # inferno's low end is nearly black: the line at 10 lx must be white to be seen
    col10 = int(np.argmax(E[0] >= 10.0))
    assert diff[0, col10]
    np.testing.assert_array_equal(drawn[0, col10], [255, 255, 255])


# --- auto range --------------------------------------------------------------------------------


def test_auto_range_percentiles_ignore_mask_and_nan():
    E = np.arange(0.0, 101.0).reshape(1, -1).astype(np.float32)  # 0..100
    E = np.concatenate([E, np.full((1, 101), 1e6, np.float32)])  # masked-out outliers
    mask = np.zeros(E.shape, bool)
    mask[0] = True
    E[0, 50] = np.nan  # ignored; 100 values left
    lo, hi = auto_range(E, mask)
    vals = np.delete(np.arange(0.0, 101.0), 50)
    assert lo == pytest.approx(np.percentile(vals, 1)) and hi == pytest.approx(np.percentile(vals, 99))
    assert 0.5 < lo < 2.0 and 98.0 < hi < 100.0


def test_auto_range_degenerate_cases():
    ones = np.ones((4, 4), bool)
    assert auto_range(np.zeros((4, 4)), np.zeros((4, 4), bool)) == (0.0, 1.0)
    lo, hi = auto_range(np.full((4, 4), 300.0), ones)
    assert lo < 300.0 < hi
    lo, hi = auto_range(np.zeros((4, 4)), ones)
    assert lo < hi and lo <= 0.0 <= hi
    lo, hi = auto_range(np.full((4, 4), 300.0), ones, log=True)
    assert 0 < lo < 300.0 < hi
    lo, hi = auto_range(np.zeros((4, 4)), ones, log=True)  # nothing > 0
    assert 0 < lo < hi
    E = np.array([[0.0, -1.0, 10.0, 1000.0]])
    lo, hi = auto_range(E, np.ones(E.shape, bool), log=True)
    assert (lo, hi) == (10.0, 1000.0)


def test_log_auto_range_spans_the_shaded_few_and_at_most_four_decades():
    """Sunlit ground (60 klx, 99.5 % of the pixels) and a shaded wall (8 klx, 0.5 %): the linear
    auto range cuts the wall off at its 1st percentile; the log range keeps it, but not a speck at
    0.1 lx, which would stretch it over six decades (10^-4 · 60 klx = 6 lx instead)."""
    E = np.full((20, 100), 60000.0)
    E[0, :10] = 8000.0
    ones = np.ones(E.shape, bool)
    assert auto_range(E, ones)[0] > 8000.0
    assert auto_range(E, ones, log=True) == (8000.0, 60000.0)
    E[0, 0] = 0.1
    assert auto_range(E, ones, log=True) == pytest.approx((6.0, 60000.0))


def test_resolve_range_keeps_explicit_range():
    s = FalseColourSettings(lux_range=(1.0, 2.0))
    assert resolve_range(s, np.zeros((2, 2)), np.ones((2, 2), bool)) is s
    r = resolve_range(FalseColourSettings(), ramp_x(np.arange(101.0)), np.ones((6, 101), bool))
    assert r.lux_range is not None and r.lux_range[0] < r.lux_range[1]


# --- settings errors ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"colormap": "jet"}, "unknown colormap 'jet'"),
        ({"lux_range": (500.0, 500.0)}, "lo < hi"),
        ({"lux_range": (900.0, 100.0)}, "lo < hi"),
        ({"lux_range": (0.0, 100.0), "log": True}, "log scale needs lux_range lo > 0"),
        ({"lux_range": (np.nan, 100.0)}, "finite"),
        ({"lux_range": (1.0,)}, "two numbers"),
        ({"contours": -2}, "contours must be >= 0"),
        ({"contours": 2.5}, "whole number"),
        ({"background": (0, 0, 300)}, "background"),
        ({"background": ("a", 0, 0)}, "background"),
        ({"background": 7}, "background"),
        ({"contours": "3"}, "whole number"),
        ({"contours": True}, "whole number"),
    ],
)
def test_bad_settings_raise_input_error(kwargs, message):
    with pytest.raises(InputError, match=message):
        FalseColourSettings(**kwargs)


def test_settings_normalise_json_lists():
    s = FalseColourSettings(lux_range=[1, 10], background=[0, 0, 0])
    assert s.lux_range == (1.0, 10.0) and s.background == (0, 0, 0)


def test_false_colour_rejects_bad_inputs():
    s = FalseColourSettings(lux_range=(0.0, 1.0))
    with pytest.raises(InputError, match="mask shape"):
        false_colour(np.zeros((3, 4)), np.ones((4, 3), bool), s)
    with pytest.raises(InputError, match="boolean"):
        false_colour(np.zeros((3, 4)), np.ones((3, 4)), s)
    with pytest.raises(InputError, match="2-D"):
        false_colour(np.zeros(3), np.ones(3, bool), s)
    with pytest.raises(InputError, match="FalseColourSettings"):
        false_colour(np.zeros((3, 4)), np.ones((3, 4), bool), {"colormap": "viridis"})


# --- legend ------------------------------------------------------------------------------------


@pytest.mark.parametrize("height", [1, 12, 60, 240, 1080])
@pytest.mark.parametrize("log", [False, True])
def test_legend_has_requested_size_and_content(height, log):
    s = FalseColourSettings("plasma", lux_range=(10.0, 5000.0), log=log)
    img = legend_image(s, height)
    assert img.shape == (height, legend_width(height), 3) and img.dtype == np.uint8
    assert np.any(np.any(img != np.array(s.background, np.uint8), axis=2))


def test_legend_bar_spans_colormap_and_has_text():
    s = FalseColourSettings("viridis", lux_range=(0.0, 1000.0))
    img = legend_image(s, 400, width=130)
    assert img.shape == (400, 130, 3)
    cmap = matplotlib.colormaps["viridis"]
    colours = {tuple(int(v) for v in c) for c in img.reshape(-1, 3)}
    assert tuple(cmap(1.0, bytes=True)[:3]) in colours  # top of the bar: hi
    assert tuple(cmap(0.0, bytes=True)[:3]) in colours  # bottom: lo
    # light grey text (title, tick labels) to the right of the bar
    right = img[:, 40:]
    grey = (right[..., 0] == right[..., 1]) & (right[..., 1] == right[..., 2]) & (right[..., 0] > 150)
    assert grey.sum() > 100
    # the title row is above the bar
    top_rows = img[:20]
    assert np.any(np.all(top_rows > 150, axis=2))


def test_legend_top_row_is_hi_colour_in_bar_column():
    s = FalseColourSettings("cividis", lux_range=(1.0, 100.0), log=True)
    img = legend_image(s, 300)
    column = img[:, 10]
    cmap = matplotlib.colormaps["cividis"]
    hi_rgb = np.array(cmap(1.0, bytes=True)[:3])
    lo_rgb = np.array(cmap(0.0, bytes=True)[:3])
    rows_hi = np.flatnonzero(np.all(column == hi_rgb, axis=1))
    rows_lo = np.flatnonzero(np.all(column == lo_rgb, axis=1))
    assert rows_hi.size and rows_lo.size and rows_hi.max() < rows_lo.min()


def test_legend_needs_resolved_range_and_valid_size():
    with pytest.raises(InputError, match="resolved lux_range"):
        legend_image(FalseColourSettings(), 100)
    with pytest.raises(InputError, match="legend size"):
        legend_image(FalseColourSettings(lux_range=(0, 1)), 0)


def test_with_legend_appends_at_right_edge():
    E = ramp_x(np.linspace(0, 1000, 50), rows=80)
    mask = np.ones(E.shape, bool)
    s = resolve_range(FalseColourSettings(contours=3), E, mask)
    rgb = false_colour(E, mask, s)
    out = with_legend(rgb, s)
    assert out.shape == (80, 50 + legend_width(80), 3)
    np.testing.assert_array_equal(out[:, :50], rgb)
    np.testing.assert_array_equal(out[:, 50:], legend_image(s, 80))
    with pytest.raises(InputError, match="uint8"):
        with_legend(rgb.astype(np.float32), s)


def _text_rows(img, x0):
    """Rows with light-grey text pixels right of column x0."""
    right = img[:, x0:]
    grey = (right[..., 0] == right[..., 1]) & (right[..., 1] == right[..., 2]) & (right[..., 0] > 150)
    return grey


@pytest.mark.parametrize("height", [320, 480, 900])
def test_legend_text_scales_with_height_and_width_grows(height):
    s = FalseColourSettings("viridis", lux_range=(0.0, 1000.0))
    img = legend_image(s, height)
    # the title's cap height: at least ~2/3 of max(12, height / 30) px
    size = max(12, height / 30)
    title_rows = np.flatnonzero(_text_rows(img[: int(2 * size) + 4], 0).any(axis=1))
    assert title_rows.size and title_rows.max() - title_rows.min() + 1 >= 0.6 * size
    assert legend_width(height) >= legend_width(320)
    assert legend_width(900) > legend_width(320)


def test_legend_labels_both_ends_of_the_range():
    # a range whose ends are not nice values: the ends are labelled anyway
    s = FalseColourSettings("viridis", lux_range=(123.4, 5678.9))
    img = legend_image(s, 480)
    grey = _text_rows(img, 30)
    rows = np.flatnonzero(grey.any(axis=1))
    # the bar spans the rows with the end colours; text at both of its ends
    cmap = matplotlib.colormaps["viridis"]
    col = img[:, 10]
    hi_rows = np.flatnonzero(np.all(col == np.array(cmap(1.0, bytes=True)[:3]), axis=1))
    lo_rows = np.flatnonzero(np.all(col == np.array(cmap(0.0, bytes=True)[:3]), axis=1))
    assert np.any(np.abs(rows - hi_rows.min()) <= 3)
    assert np.any(np.abs(rows - lo_rows.max()) <= 3)


@pytest.mark.parametrize("height", [240, 480, 900])
def test_legend_ticks_stand_apart_from_their_labels(height):
    # every tick row: the 4-px tick, then at least 3 background columns before any text pixel
    s = FalseColourSettings("viridis", lux_range=(0.0, 10000.0))
    img = legend_image(s, height, clip=(True, False))
    background = np.all(img == np.array(s.background, np.uint8), axis=2)
    bar = np.flatnonzero(~background[height // 2])
    bar_right = bar[bar < 40].max()                      # the bar's last coloured column
    column = ~background[:, bar_right - 1]
    top, bottom = height // 2, height // 2
    while top > 0 and column[top - 1]:                   # the bar's rows: the run through the middle
        top -= 1                                         # (the title may reach this column above it)
    while bottom < height - 1 and column[bottom + 1]:
        bottom += 1
    bar_rows = np.arange(top, bottom + 1)
    tick = ~background[:, bar_right + 1] & ~background[:, bar_right + 4]
    tick_rows = [r for r in np.flatnonzero(tick) if bar_rows.min() <= r <= bar_rows.max()]   # not the title
    assert len(tick_rows) >= 4                           # the two ends and nice values between
    for row in tick_rows:
        text = np.flatnonzero(~background[row, bar_right + 5:])
        assert text.size and text.min() >= 3, (row, text[:3])


def test_legend_marks_clipped_ends():
    E = ramp_x(np.linspace(-100.0, 2000.0, 60), rows=4)
    mask = np.ones(E.shape, bool)
    s = FalseColourSettings("viridis", lux_range=(0.0, 1000.0))
    assert clipped_ends(E, mask, s) == (True, True)
    assert clipped_ends(np.clip(E, 0, 1000), mask, s) == (False, False)
    assert clipped_ends(E, np.zeros(E.shape, bool), s) == (False, False)
    plain = legend_image(s, 400)
    above = legend_image(s, 400, clip=(False, True))
    both = legend_image(s, 400, clip=(True, True))
    cmap = matplotlib.colormaps["viridis"]
    hi_rgb = np.array(cmap(1.0, bytes=True)[:3])
    lo_rgb = np.array(cmap(0.0, bytes=True)[:3])
    col = plain[:, 10]
    top = np.flatnonzero(np.all(col == hi_rgb, axis=1)).min()
    bottom = np.flatnonzero(np.all(col == lo_rgb, axis=1)).max()
    # a triangle in the end colour just beyond the clipped end, nothing where not clipped
    assert np.all(above[top - 3, 10] == hi_rgb) and not np.all(plain[top - 3, 10] == hi_rgb)
    assert np.array_equal(above[bottom + 1 :], plain[bottom + 1 :])
    assert np.all(both[bottom + 3, 10] == lo_rgb)
    # and the end labels change (the "> 1000" / "< 0" prefixes)
    assert not np.array_equal(above[top - 10 : top + 10, 20:], plain[top - 10 : top + 10, 20:])
    out = with_legend(np.zeros((400, 5, 3), np.uint8), s, clip=(True, True))
    np.testing.assert_array_equal(out[:, 5:], both)
    # false_colour's image carries the clipping to with_legend (what `skylight render` writes)
    E400 = ramp_x(np.linspace(-100.0, 2000.0, 60), rows=400)
    rgb = false_colour(E400, np.ones(E400.shape, bool), s)
    assert rgb.clipped == (True, True)
    np.testing.assert_array_equal(with_legend(rgb, s)[:, 60:], both)
    inside = false_colour(np.clip(E400, 0, 1000), np.ones(E400.shape, bool), s)
    assert inside.clipped == (False, False)
    np.testing.assert_array_equal(with_legend(inside, s)[:, 60:], plain)


# --- shaded view -------------------------------------------------------------------------------


def test_shaded_view_linear_is_albedo_over_pi_times_E():
    rng = np.random.default_rng(3)
    E = rng.uniform(0, 20000, (16, 24)).astype(np.float32)
    albedo = rng.uniform(0, 1, (16, 24)).astype(np.float32)
    mask = rng.uniform(size=(16, 24)) > 0.2
    E[0, 0] = np.nan
    mask[0, 0] = True
    display, linear = shaded_view(E, albedo, mask)
    assert display.shape == (16, 24, 3) and display.dtype == np.uint8
    assert linear.shape == (16, 24, 3) and linear.dtype == np.float32
    expected = albedo.astype(np.float64) * E.astype(np.float64) / math.pi
    valid = mask & np.isfinite(E)
    for c in range(3):
        np.testing.assert_allclose(linear[..., c][valid], expected[valid], rtol=1e-6)
        assert np.all(linear[..., c][~valid] == 0.0)
    assert np.all(display[~valid] == 40)
    assert np.all(display[..., 0] == display[..., 1])


def test_shaded_view_exposure_point_and_monotone():
    # With albedo 1 and E = exposure_lux the tone curve input is x = 1: the extended Reinhard
    # curve with white point 2 gives 1 * (1 + 1/4) / 2 = 0.625, then the sRGB transfer.
    expo = 800.0
    E = ramp_x([0.0, expo / 4, expo, 2 * expo, 10 * expo], rows=1)
    display, _ = shaded_view(E, np.ones(E.shape, np.float32), np.ones(E.shape, bool), expo)
    srgb = 1.055 * 0.625 ** (1 / 2.4) - 0.055
    assert display[0, 2, 0] == round(srgb * 255)
    assert display[0, 0, 0] == 0
    assert display[0, 3, 0] == 255 and display[0, 4, 0] == 255  # at and beyond the white point
    assert np.all(np.diff(display[0, :, 0].astype(int)) >= 0)


def test_shaded_view_auto_exposure_is_not_saturated():
    E = ramp_x(np.linspace(100, 100000, 200), rows=3)
    display, _ = shaded_view(E, np.full(E.shape, 0.5, np.float32), np.ones(E.shape, bool))
    grey = display[0, :, 0].astype(int)
    assert np.all(np.diff(grey) >= 0) and grey[0] < grey[-1]
    assert (grey == 255).mean() < 0.05
    # an empty mask gives the background only
    d, lin = shaded_view(E, 0.5, np.zeros(E.shape, bool))
    assert np.all(d == 40) and np.all(lin == 0)


@pytest.mark.parametrize("bad", [0.0, -5.0, np.nan, np.inf, "bright"])
def test_shaded_view_rejects_bad_exposure(bad):
    with pytest.raises(InputError, match="exposure_lux"):
        shaded_view(np.ones((2, 2)), np.ones((2, 2)), np.ones((2, 2), bool), bad)


def test_shaded_view_rejects_mismatched_albedo():
    with pytest.raises(InputError, match="albedo shape"):
        shaded_view(np.ones((2, 2)), np.ones((3, 2)), np.ones((2, 2), bool))


def test_caption_band_wraps_its_lines_to_the_image_width():
    """Text under a picture wraps at spaces; it never runs off the right edge; the picture's own rows
    stay as they were; no lines, no band."""
    from render.output.caption import CAPTION_MIN_WIDTH, with_caption

    text = " ".join(f"word{i}" for i in range(40))                 # ≈ 40 words of 6 characters
    narrow_view = np.full((100, 340, 3), 7, np.uint8)
    narrow = with_caption(narrow_view, [text, "sky: cie (cie_type 12) · Δθ 5° × Δφ 5° · 1024² texels"])
    wide = with_caption(np.full((100, 1600, 3), 7, np.uint8), [text])
    assert narrow.shape[1] == 340 and np.array_equal(narrow[:100], narrow_view)
    band, wide_band = narrow[100:], wide[100:]
    background = np.all(band == band[0, 0], axis=2)
    assert not background.all()
    assert background[:, -4:].all() and background[:, :3].all()     # margins clear: wrapped, not cut
    text_rows = np.flatnonzero(~background.all(axis=1))
    wide_rows = np.flatnonzero(~np.all(wide_band == wide_band[0, 0], axis=2).all(axis=1))
    assert text_rows.max() - text_rows.min() > 4 * (wide_rows.max() - wide_rows.min())   # many lines, not one or two
    assert with_caption(narrow_view, []) is narrow_view
    with pytest.raises(InputError, match="uint8"):
        with_caption(np.zeros((4, 4)), ["x"])
    # a picture narrower than the band's least width, and a word wider than a line: the picture is
    # padded on its right, the word broken between characters, nothing runs off the edge
    tiny = np.full((12, 16, 3), 200, np.uint8)
    word = "accumulation:bits(8slicesof2bits),skyelementsΔθ5°×Δφ5°,shadowmaps1024²texels" * 2
    captioned = with_caption(tiny, [word], background=(40, 40, 40))
    assert captioned.shape[1] == CAPTION_MIN_WIDTH and np.array_equal(captioned[:12, :16], tiny)
    assert np.all(captioned[:12, 16:] == 40)
    band = captioned[12:]
    background = np.all(band == 40, axis=2)
    assert background[:, -4:].all() and not background.all()
    assert (~background).any(axis=1).sum() > 3 * 12                 # broken over several lines
