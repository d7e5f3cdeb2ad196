"""CIE S 011 / ISO 15469 standard general sky, checked against the standard's formulas.

The Table 1 parameters and the formulas are typed here again, independently of the module.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate

from sky_models.cie_general_sky import CIE_STANDARD_SKY_TYPES, CIEGeneralSky
from sky_models.discretisation import discretise_sky, horizontal_illuminance_quadrature
from sky_models.errors import InputError
from sky_models.registry import create_sky_model
from sky_models.sun import Sun, SunPosition

# CIE S 011/E:2003, Table 1: type: (a, b, c, d, e)
TABLE_1 = {
    1: (4.0, -0.7, 0, -1.0, 0), 2: (4.0, -0.7, 2, -1.5, 0.15), 3: (1.1, -0.8, 0, -1.0, 0),
    4: (1.1, -0.8, 2, -1.5, 0.15), 5: (0, -1.0, 0, -1.0, 0), 6: (0, -1.0, 2, -1.5, 0.15),
    7: (0, -1.0, 5, -2.5, 0.3), 8: (0, -1.0, 10, -3.0, 0.45), 9: (-1.0, -0.55, 2, -1.5, 0.15),
    10: (-1.0, -0.55, 5, -2.5, 0.3), 11: (-1.0, -0.55, 10, -3.0, 0.45),
    12: (-1.0, -0.32, 10, -3.0, 0.45), 13: (-1.0, -0.32, 16, -3.0, 0.3),
    14: (-1.0, -0.15, 16, -3.0, 0.3), 15: (-1.0, -0.15, 24, -2.8, 0.15),
}

SUN = SunPosition(altitude_deg=35.0, azimuth_deg=200.0)


def ratio(t, z, zs, chi):
    """L/Lz of the standard, scalar, from Table 1."""
    a, b, c, d, e = TABLE_1[t]
    phi = lambda zz: 1 + a * math.exp(b / math.cos(zz)) if math.cos(zz) > 1e-12 else 1.0
    f = lambda x: 1 + c * (math.exp(d * x) - math.exp(d * math.pi / 2)) + e * math.cos(x) ** 2
    return f(chi) * phi(z) / (f(zs) * (1 + a * math.exp(b)))


def chi_of(z, az, zs, azs):
    cc = math.cos(zs) * math.cos(z) + math.sin(zs) * math.sin(z) * math.cos(az - azs)
    return math.acos(max(-1.0, min(1.0, cc)))


def reference_horizontal(t, sun: SunPosition, lz=1.0):
    """∫ L cos Z dΩ by scipy dblquad of the formula above, split at the sun."""
    zs, azs = math.radians(sun.zenith_deg), math.radians(sun.azimuth_deg)

    def g(z, az):
        return lz * ratio(t, z, zs, chi_of(z, az, zs, azs)) * math.cos(z) * math.sin(z)

    total = 0.0
    for a0, a1 in ((azs, azs + math.pi), (azs + math.pi, azs + 2 * math.pi)):
        for z0, z1 in ((0, zs), (zs, math.pi / 2)):
            total += integrate.dblquad(g, a0, a1, z0, z1, epsabs=0, epsrel=1e-9)[0]
    return total


def direction(z_deg, az_deg):
    z, az = math.radians(z_deg), math.radians(az_deg)
    return np.array([math.sin(z) * math.sin(az), math.sin(z) * math.cos(az), math.cos(z)])


def test_table_1_is_the_standard():
    assert set(CIE_STANDARD_SKY_TYPES) == set(range(1, 16))
    for t, abcde in TABLE_1.items():
        assert CIE_STANDARD_SKY_TYPES[t][:5] == pytest.approx(abcde, abs=0)


@pytest.mark.parametrize("t", range(1, 16))
def test_zenith_luminance_and_relative_distribution(t):
    m = create_sky_model("cie", SUN, cie_type=t, zenith_luminance=4321.0)
    assert m.luminance([0, 0, 1]) == pytest.approx(4321.0, rel=1e-12)
    zs, azs = math.radians(SUN.zenith_deg), math.radians(SUN.azimuth_deg)
    for z_deg, az_deg in ((10, 0), (45, 90), (70, 200), (89.9, 300), (90, 10), (54.99, 200.01)):
        exp = 4321.0 * ratio(t, math.radians(z_deg), zs, chi_of(math.radians(z_deg),
                                                              math.radians(az_deg), zs, azs))
        assert m.luminance(direction(z_deg, az_deg)) == pytest.approx(exp, rel=1e-9)
    assert m.luminance([0, 0.6, -0.8]) == 0.0


@pytest.mark.parametrize("t", range(1, 16))
def test_discretised_horizontal_illuminance_matches_adaptive_quadrature(t):
    m = create_sky_model("cie", SUN, cie_type=t, zenith_luminance=1000.0)
    ref = reference_horizontal(t, SUN, 1000.0)
    el = discretise_sky(m, 5, 5)
    assert el.horizontal_illuminance() == pytest.approx(ref, rel=2e-3)
    assert horizontal_illuminance_quadrature(m) == pytest.approx(ref, rel=1e-7)


@pytest.mark.parametrize("t,alt", [(1, 45), (8, 75), (12, 75), (12, 10), (15, 45)])
def test_discretisation_converges_at_second_order(t, alt):
    sun = SunPosition(alt, 160.0)
    m = create_sky_model("cie", sun, cie_type=t, zenith_luminance=1000.0)
    ref = reference_horizontal(t, sun, 1000.0)
    steps = np.array([6.0, 3.0, 1.5])
    err = np.array([abs(discretise_sky(m, s, s).horizontal_illuminance() / ref - 1) for s in steps])
    assert np.all(np.diff(err) < 0)
    order = np.polyfit(np.log(steps), np.log(err), 1)[0]
    assert 1.5 < order < 2.6, (order, err)


@pytest.mark.parametrize("t", [1, 5, 9, 12, 15])
def test_diffuse_illuminance_sets_the_level(t):
    m = create_sky_model("cie", SUN, cie_type=t, diffuse_illuminance=25000.0)
    lz = m.luminance([0, 0, 1])
    assert reference_horizontal(t, SUN, float(lz)) == pytest.approx(25000.0, rel=1e-7)


def test_type_12_is_the_cie_1973_clear_sky():
    """CIE 1973 clear sky (CIE Publ. 22): L/Lz = (0.91 + 10 e^{-3χ} + 0.45 cos²χ)(1 − e^{-0.32/cos Z})
    / ((0.91 + 10 e^{-3 Zs} + 0.45 cos² Zs)(1 − e^{-0.32})). The general sky's type 12 is the same
    function with 0.91 written exactly as 1 − 10 e^{-3π/2} = 0.91017…"""
    m = create_sky_model("cie", SUN, cie_type=12, zenith_luminance=1.0)
    zs = math.radians(SUN.zenith_deg)
    azs = math.radians(SUN.azimuth_deg)

    def clear_1973(z, chi, k):
        num = (k + 10 * math.exp(-3 * chi) + 0.45 * math.cos(chi) ** 2) * (1 - math.exp(-0.32 / math.cos(z)))
        den = (k + 10 * math.exp(-3 * zs) + 0.45 * math.cos(zs) ** 2) * (1 - math.exp(-0.32))
        return num / den

    k_exact = 1 - 10 * math.exp(-1.5 * math.pi)
    assert k_exact == pytest.approx(0.91, abs=2e-4)
    rng = np.random.default_rng(1)
    for z_deg, az_deg in zip(rng.uniform(0, 89, 50), rng.uniform(0, 360, 50)):
        z = math.radians(z_deg)
        chi = chi_of(z, math.radians(az_deg), zs, azs)
        got = float(m.luminance(direction(z_deg, az_deg)))
        assert got == pytest.approx(clear_1973(z, chi, k_exact), rel=1e-12)
        assert got == pytest.approx(clear_1973(z, chi, 0.91), rel=1e-3)


def test_sun_independent_types_need_no_sun():
    for t in (1, 3, 5):
        m = create_sky_model("cie", None, cie_type=t, zenith_luminance=10.0)
        assert m.requires_sun is False
    # type 1: L(Z)/Lz = (1 + 4 e^{-0.7/cos Z}) / (1 + 4 e^{-0.7}); horizon ≈ 1/3 of the zenith
    m = create_sky_model("cie", None, cie_type=1, zenith_luminance=1.0)
    assert m.luminance([1, 0, 0]) == pytest.approx(1 / (1 + 4 * math.exp(-0.7)), rel=1e-12)
    # type 5 is uniform: E = π Lz
    m = create_sky_model("cie", None, cie_type=5, zenith_luminance=7.0)
    assert discretise_sky(m, 15, 15).horizontal_illuminance() == pytest.approx(7 * math.pi, rel=1e-12)


@pytest.mark.parametrize("params,msg", [
    ({"cie_type": 16}, "1..15"),
    ({"cie_type": 0}, "1..15"),
    ({"cie_type": 2.5}, "1..15"),
    ({"cie_type": float("nan")}, "finite"),
    ({"cie_type": 12, "zenith_luminance": float("nan")}, "finite"),
    ({"cie_type": 12, "zenith_luminance": -1}, "outside the valid range 0.."),
    ({"cie_type": 12, "zenith_luminance": 10, "diffuse_illuminance": 10}, "not both"),
    ({"cie_type": 12, "turbidity": 3}, "unknown parameter"),
])
def test_bad_cie_parameters(params, msg):
    with pytest.raises(InputError, match=msg):
        create_sky_model("cie", SUN, **params)


def test_cie_sun_requirements():
    with pytest.raises(InputError, match="needs a sun"):
        create_sky_model("cie", None, cie_type=12)
    with pytest.raises(InputError, match="below the horizon"):
        create_sky_model("cie", SunPosition(-2, 100), cie_type=12)
    with pytest.raises(InputError, match="below the horizon"):
        CIEGeneralSky(12, Sun(SunPosition(-2, 100), None), zenith_luminance=1)
    # the sun on the horizon is allowed (Zs = 90° is inside the standard's domain)
    m = create_sky_model("cie", SunPosition(0, 100), cie_type=12, zenith_luminance=1)
    assert np.isfinite(m.luminance([0, 1, 0]))


def test_nan_directions_refused_and_vectorised_shapes():
    m = create_sky_model("cie", SUN, cie_type=12)
    with pytest.raises(InputError):
        m.luminance([[0, 0, np.nan]])
    with pytest.raises(InputError):
        m.luminance([[0, 0, np.inf]])
    with pytest.raises(InputError):
        m.luminance([0, 0])
    d = np.tile(np.array([0.0, 0.0, 1.0]), (2, 3, 1))
    assert m.luminance(d).shape == (2, 3)
    assert m.luminance([0, 0, 2.0]) == pytest.approx(m.luminance([0, 0, 1.0]))


def test_cie_overcast_sky_closed_forms():
    """Moon & Spencer: L = L_z (1 + 2 cos Z)/3, so L(horizon) = L_z/3 and E_h = 7π/9 · L_z."""
    from sky_models.discretisation import discretise_sky

    sky = create_sky_model("cie-overcast", zenith_luminance=900.0)
    d = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, -math.sqrt(0.75), 0.5], [0.0, 0.0, -1.0]])
    np.testing.assert_allclose(sky.luminance(d), [900.0, 300.0, 600.0, 0.0], rtol=1e-12)
    elements = discretise_sky(sky, 5.0, 5.0)
    horizontal = float(np.maximum(0.0, elements.irradiance_vectors[:, 2]).sum())
    assert horizontal == pytest.approx(7.0 * math.pi / 9.0 * 900.0, rel=1e-4)
    levelled = create_sky_model("cie-overcast", diffuse_illuminance=7000.0 * math.pi / 9.0)
    assert levelled.zenith_luminance == pytest.approx(1000.0, rel=1e-12)
    assert not levelled.requires_sun and levelled.sun is None
    with pytest.raises(InputError, match="not both"):
        create_sky_model("cie-overcast", zenith_luminance=1.0, diffuse_illuminance=1.0)
    with pytest.raises(InputError, match="outside the valid range 0..1e"):
        create_sky_model("cie-overcast", zenith_luminance=-1.0)
