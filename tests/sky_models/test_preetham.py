"""Preetham, Shirley, Smits 1999: zenith luminance and chromaticity, distribution, colour, range."""
from __future__ import annotations

import math

import numpy as np
import pytest

from sky_models.discretisation import discretise_sky, horizontal_illuminance_quadrature
from sky_models.errors import InputError
from sky_models.preetham1999 import zenith_chromaticity_preetham, zenith_luminance_preetham
from sky_models.registry import SKY_MODELS, create_sky_model
from sky_models.sun import SunPosition


def paper_zenith(T, ths):
    """The paper's Appendix A.2 formulas, typed here in expanded form (θs [rad]); Y in kcd/m²."""
    chi = (4 / 9 - T / 120) * (math.pi - 2 * ths)
    yz = (4.0453 * T - 4.9710) * math.tan(chi) - 0.2155 * T + 2.4192
    t = ths
    xz = (T ** 2 * (0.00166 * t ** 3 - 0.00375 * t ** 2 + 0.00209 * t)
          + T * (-0.02903 * t ** 3 + 0.06377 * t ** 2 - 0.03202 * t + 0.00394)
          + (0.11693 * t ** 3 - 0.21196 * t ** 2 + 0.06052 * t + 0.25886))
    yzc = (T ** 2 * (0.00275 * t ** 3 - 0.00610 * t ** 2 + 0.00317 * t)
           + T * (-0.04214 * t ** 3 + 0.08970 * t ** 2 - 0.04153 * t + 0.00516)
           + (0.15346 * t ** 3 - 0.26756 * t ** 2 + 0.06670 * t + 0.26688))
    return yz, xz, yzc


def test_zenith_values_at_closed_form_points():
    # Sun at the zenith, T = 2: x_z = 2·0.00394 + 0.25886, y_z = 2·0.00516 + 0.26688 (only the
    # constant terms survive); Y_z = 3.1196 tan((4/9 − 1/60) π) − 0.431 + 2.4192 [kcd/m²].
    x, y = zenith_chromaticity_preetham(2.0, 0.0)
    assert (x, y) == pytest.approx((0.26674, 0.27720), abs=1e-12)
    assert zenith_luminance_preetham(2.0, 0.0) == pytest.approx(
        1000 * (3.1196 * math.tan((4 / 9 - 1 / 60) * math.pi) + 1.9882), rel=1e-12)
    # Sun on the horizon: χ = 0, so Y_z = −0.2155 T + 2.4192 [kcd/m²]; T = 3 → 1.7727 kcd/m²
    assert zenith_luminance_preetham(3.0, math.pi / 2) == pytest.approx(1772.7, rel=1e-12)


@pytest.mark.parametrize("T,alt", [(2.0, 60.0), (3.0, 50.0), (5.5, 20.0), (10.0, 5.0)])
def test_zenith_values_against_paper_formulas(T, alt):
    ths = math.radians(90 - alt)
    yz, xz, yc = paper_zenith(T, ths)
    m = create_sky_model("preetham", SunPosition(alt, 100), turbidity=T)
    assert m.luminance([0, 0, 1]) == pytest.approx(1000 * yz, rel=1e-12)
    np.testing.assert_allclose(m.chromaticity([0, 0, 1]), [xz, yc], rtol=1e-12)


def test_distribution_follows_the_perez_function():
    T, alt, az = 3.0, 35.0, 150.0
    m = create_sky_model("preetham", SunPosition(alt, az), turbidity=T)
    ths = math.radians(90 - alt)
    coef = [0.1787 * T - 1.4630, -0.3554 * T + 0.4275, -0.0227 * T + 5.3251,
            0.1206 * T - 2.5771, -0.0670 * T + 0.3703]
    F = lambda th, g: ((1 + coef[0] * math.exp(coef[1] / math.cos(th)))
                       * (1 + coef[2] * math.exp(coef[3] * g) + coef[4] * math.cos(g) ** 2))
    s = m.sun.position.direction
    for th_deg, ph_deg in ((20, 0), (60, 150), (80, 300), (45, 200)):
        th, ph = math.radians(th_deg), math.radians(ph_deg)
        d = np.array([math.sin(th) * math.sin(ph), math.sin(th) * math.cos(ph), math.cos(th)])
        g = math.acos(np.clip(d @ s, -1, 1))
        exp = 1000 * paper_zenith(T, ths)[0] * F(th, g) / F(0.0, ths)
        assert m.luminance(d) == pytest.approx(exp, rel=1e-9)


def test_rgb_is_srgb_of_xyy():
    m = create_sky_model("preetham", SunPosition(40, 180), turbidity=3)
    d = np.array([[0, 0, 1.0], [0.3, -0.5, 0.6], [0, 0, -1.0]])
    rgb = m.rgb(d)
    assert rgb.shape == (3, 3)
    x, y = m.chromaticity(d[:2]).T
    Y = m.luminance(d[:2])
    xyz = np.stack([x * Y / y, Y, (1 - x - y) * Y / y], axis=-1)
    # IEC 61966-2-1 (sRGB) XYZ → linear RGB matrix
    M = np.array([[3.2406, -1.5372, -0.4986], [-0.9689, 1.8758, 0.0415], [0.0557, -0.2040, 1.0570]])
    np.testing.assert_allclose(rgb[:2], xyz @ M.T, rtol=1e-3)
    assert np.all(rgb[2] == 0)
    assert rgb[0, 2] > rgb[0, 0]  # the zenith of a clear sky is blue


def test_horizontal_illuminance_consistent():
    m = create_sky_model("preetham", SunPosition(45, 180), turbidity=2.5)
    q = horizontal_illuminance_quadrature(m)
    assert discretise_sky(m, 5, 5).horizontal_illuminance() == pytest.approx(q, rel=2e-3)


@pytest.mark.parametrize("T,alt,msg", [(1.9, 30, "valid range 2..10"), (10.5, 30, "valid range"),
                                       (float("nan"), 30, "finite"), (3, -0.5, "below the horizon")])
def test_out_of_range_refused(T, alt, msg):
    with pytest.raises(InputError, match=msg):
        create_sky_model("preetham", SunPosition(alt, 0), turbidity=T)
    with pytest.raises(InputError, match="needs a sun"):
        create_sky_model("preetham", None, turbidity=3)


def test_schema_states_unreliability():
    spec = SKY_MODELS["preetham"]
    note = spec.reliability_note.lower()
    assert "low sun" in note and "turbidity" in note
    p = spec.parameter("turbidity")
    assert (p.minimum, p.maximum) == (2.0, 10.0)
