"""Perez all-weather sky (Perez, Seals, Michalsky 1993) and Perez 1990 luminous efficacy."""
from __future__ import annotations

import math

import numpy as np
import pytest

from sky_models import perez1993 as pz
from sky_models.discretisation import discretise_sky, horizontal_illuminance_quadrature
from sky_models.errors import InputError
from sky_models.registry import create_sky_model
from sky_models.sun import SunPosition
from sky_models.weather import read_weather_hour
from tests.support import DATA_DIR

DATA = DATA_DIR


def test_epsilon_bins_of_the_paper():
    # Perez 1993 / Perez 1990 Table 1: 1, 1.065, 1.230, 1.500, 1.950, 2.800, 4.500, 6.200, ∞
    cases = [(1.0, 0), (1.064, 0), (1.065, 1), (1.2, 1), (1.23, 2), (1.49, 2), (1.5, 3),
             (1.94, 3), (1.95, 4), (2.79, 4), (2.8, 5), (4.49, 5), (4.5, 6), (6.19, 6),
             (6.2, 7), (12.0, 7), (100.0, 7)]
    for eps, k in cases:
        assert pz.epsilon_bin(eps) == k, eps


def test_coefficient_table_entries():
    """Spot checks of Perez et al. 1993, Table 1 (bin, coefficient, x1..x4)."""
    table = pz.PEREZ_1993_COEFFICIENTS
    assert table.shape == (8, 5, 4)
    np.testing.assert_array_equal(table[0, 0], [1.3525, -0.2576, -0.2690, -1.4366])  # bin 1, a
    np.testing.assert_array_equal(table[0, 2], [2.8000, 0.6004, 1.2375, 1.0000])     # bin 1, c
    np.testing.assert_array_equal(table[2, 2], [24.7219, -13.0812, -37.7000, 34.8438])  # bin 3, c
    np.testing.assert_array_equal(table[3, 1], [0.7234, -0.6219, -5.6812, 2.6297])   # bin 4, b
    np.testing.assert_array_equal(table[6, 4], [1.0468, -0.3788, -2.4517, 1.4656])   # bin 7, e
    np.testing.assert_array_equal(table[7, 3], [-7.2312, 0.4050, 13.3500, 0.6234])   # bin 8, d
    # Perez 1990 Table 4, spot checks
    np.testing.assert_array_equal(pz.PEREZ_1990_DIFFUSE_EFFICACY[7], [152.23, 0.35, -45.27, -7.98])
    np.testing.assert_array_equal(pz.PEREZ_1990_DIRECT_EFFICACY[0], [57.20, -4.55, -2.98, 117.12])
    np.testing.assert_array_equal(pz.PEREZ_1990_GLOBAL_EFFICACY[3], [92.72, 0.56, 8.36, -8.31])


def test_coefficients_formula_bin_1_and_others():
    z = math.radians(40)
    # bin 1 special forms for c and d
    a, b, c, d, e = pz.perez_coefficients(1.02, 0.3, z)
    assert a == pytest.approx(1.3525 - 0.2576 * z + 0.3 * (-0.2690 - 1.4366 * z))
    assert c == pytest.approx(math.exp((0.3 * (2.8 + 0.6004 * z)) ** 1.2375) - 1.0)
    assert d == pytest.approx(-math.exp(0.3 * (1.8734 + 0.6297 * z)) + 0.9738 + 0.3 * 0.2809)
    # bin 8, linear forms
    a, b, c, d, e = pz.perez_coefficients(8.0, 0.12, z)
    assert c == pytest.approx(31.0625 - 14.5 * z + 0.12 * (-46.1148 + 55.375 * z))
    assert e == pytest.approx(1.5 - 0.6426 * z + 0.12 * (1.8564 + 0.5636 * z))


def test_clearness_brightness_and_inverse():
    zen, doy = 40.0, 80
    z = math.radians(zen)
    eps = pz.sky_clearness(120.0, 700.0, zen)
    assert eps == pytest.approx(((120 + 700) / 120 + 1.041 * z ** 3) / (1 + 1.041 * z ** 3))
    m = 1 / (math.cos(z) + 0.15 * (93.885 - zen) ** -1.253)  # Kasten 1966
    g = 2 * math.pi * (doy - 1) / 365
    i0 = 1367 * (1.00011 + 0.034221 * math.cos(g) + 0.00128 * math.sin(g)
                 + 0.000719 * math.cos(2 * g) + 0.000077 * math.sin(2 * g))  # Spencer 1971
    assert pz.sky_brightness(120.0, zen, doy) == pytest.approx(120 * m / i0, rel=1e-9)
    dhi, dni = pz.irradiances_from_clearness_brightness(eps, 120 * m / i0, zen, doy)
    assert (dhi, dni) == pytest.approx((120.0, 700.0), rel=1e-9)


def test_efficacies_of_perez_1990():
    eps, dlt, zen, w = 5.0, 0.15, 30.0, 2.0  # bin 7
    assert pz.diffuse_luminous_efficacy(eps, dlt, zen, w) == pytest.approx(
        141.88 + 1.90 * w - 53.24 * math.cos(math.radians(zen)) - 14.03 * math.log(dlt))
    assert pz.direct_luminous_efficacy(eps, dlt, zen, w) == pytest.approx(
        105.75 + 0.77 * w - 1.26 * math.exp(5.73 * math.radians(zen) - 5) - 34.44 * dlt)
    assert pz.precipitable_water_from_dew_point(10.0) == pytest.approx(math.exp(0.7 - 0.075))


def _l(m, z_deg, az_deg):
    z, az = math.radians(z_deg), math.radians(az_deg)
    return float(m.luminance([math.sin(z) * math.sin(az), math.sin(z) * math.cos(az), math.cos(z)]))


def test_clear_sky_shape_circumsolar_and_horizon_brightening():
    sun = SunPosition(40, 180)
    m = create_sky_model("perez", sun, dhi=80, dni=850, day_of_year=172)
    assert m.epsilon > 6.2  # clearest bin
    near_sun = _l(m, 55, 180)
    zenith = _l(m, 0, 0)
    opposite = _l(m, 50, 0)  # ~90° from the sun: the darkest region of a clear sky
    assert near_sun > 5 * zenith
    assert near_sun > 10 * opposite
    # horizon brightening: away from the sun the horizon is brighter than the zenith... region
    assert _l(m, 88, 0) > _l(m, 40, 0)
    assert m.sun.direct_normal_illuminance == pytest.approx(850 * m.direct_efficacy)


def test_overcast_sky_shape_zenith_brighter_than_horizon():
    sun = SunPosition(40, 180)
    m = create_sky_model("perez", sun, dhi=250, dni=0, day_of_year=172)
    assert m.epsilon == pytest.approx(1.0) and m.epsilon_bin == 1
    assert _l(m, 0, 0) > _l(m, 60, 0) > _l(m, 85, 0)
    # a far weaker circumsolar brightening than the clear sky's
    clear = create_sky_model("perez", sun, dhi=80, dni=850, day_of_year=172)
    assert _l(m, 50, 180) / _l(m, 50, 0) < 0.2 * _l(clear, 50, 180) / _l(clear, 50, 0)
    assert m.sun.direct_normal_illuminance == 0.0


@pytest.mark.parametrize("dhi,dni,alt", [(80, 850, 40), (250, 0, 40), (150, 300, 15),
                                         (200, 100, 70), (60, 600, 5)])
def test_normalised_distribution_integrates_to_diffuse_illuminance(dhi, dni, alt):
    sun = SunPosition(alt, 135)
    m = create_sky_model("perez", sun, dhi=dhi, dni=dni, day_of_year=100, precipitable_water=1.5)
    expected = dhi * pz.diffuse_luminous_efficacy(m.epsilon, m.delta, 90 - alt, 1.5)
    assert m.diffuse_illuminance == pytest.approx(expected)
    assert horizontal_illuminance_quadrature(m) == pytest.approx(expected, rel=1e-6)
    assert discretise_sky(m, 5, 5).horizontal_illuminance() == pytest.approx(expected, rel=2e-3)


def test_epsilon_delta_inputs_and_override():
    sun = SunPosition(30, 200)
    m = create_sky_model("perez", sun, epsilon=3.0, delta=0.2, diffuse_illuminance=20000)
    assert horizontal_illuminance_quadrature(m) == pytest.approx(20000, rel=1e-6)
    m2 = create_sky_model("perez", sun, sun_illuminance=55000, epsilon=3.0, delta=0.2)
    assert m2.sun.direct_normal_illuminance == 55000


@pytest.mark.parametrize("sun,params,msg", [
    (SunPosition(-1, 100), {"dhi": 100, "dni": 100}, "below the horizon"),
    (None, {"dhi": 100, "dni": 100}, "needs a sun"),
    (SunPosition(30, 100), {"dhi": 0, "dni": 100}, "dhi must be > 0"),
    (SunPosition(30, 100), {"dhi": float("nan"), "dni": 100}, "finite"),
    (SunPosition(30, 100), {"dhi": 100}, "both dhi and dni"),
    (SunPosition(30, 100), {}, "either dhi and dni"),
    (SunPosition(30, 100), {"dhi": 100, "dni": 10, "epsilon": 2}, "either"),
    (SunPosition(30, 100), {"epsilon": 0.5, "delta": 0.2}, "epsilon = 0.5 is outside"),
    (SunPosition(30, 100), {"dhi": 100, "dni": 10, "dew_point": 5, "precipitable_water": 1},
     "not both"),
])
def test_bad_perez_input(sun, params, msg):
    with pytest.raises(InputError, match=msg):
        create_sky_model("perez", sun, **params)


def test_weather_file_hour_drives_perez():
    h = read_weather_hour(DATA / "tiny_site.epw", "06-21", 12)
    assert (h.dhi, h.dni, h.dew_point) == (130.0, 840.0, 10.0)
    assert h.when.hour == 11 and h.when.minute == 30 and h.when.utcoffset().total_seconds() == -7 * 3600
    assert 60 < h.sun.altitude_deg < 80 and 120 < h.sun.azimuth_deg < 180
    m = create_sky_model("perez", h.sun, dhi=h.dhi, dni=h.dni, dew_point=h.dew_point,
                         day_of_year=h.day_of_year)
    assert horizontal_illuminance_quadrature(m) == pytest.approx(m.diffuse_illuminance, rel=1e-6)
    with pytest.raises(InputError, match="no record"):
        read_weather_hour(DATA / "tiny_site.epw", "06-22", 12)
    with pytest.raises(InputError, match="1..24"):
        read_weather_hour(DATA / "tiny_site.epw", "06-21", 25)
    with pytest.raises(InputError, match="not found"):
        read_weather_hour(DATA / "missing.epw", "06-21", 12)


def test_tmy3_hour_matches_epw_hour():
    a = read_weather_hour(DATA / "tiny_site.epw", "06-21", 12)
    b = read_weather_hour(DATA / "tiny_site_tmy3.csv", "06-21", 12)
    assert (a.dhi, a.dni, a.dew_point, a.when) == (b.dhi, b.dni, b.dew_point, b.when)
    assert a.sun == b.sun
    night = read_weather_hour(DATA / "tiny_site_tmy3.csv", "06-21", 24)
    assert night.sun.altitude_deg < 0
    with pytest.raises(InputError, match="below the horizon"):
        create_sky_model("perez", night.sun, dhi=1, dni=0)


def test_derived_values_reported():
    m = create_sky_model("perez", SunPosition(40, 180), dhi=80, dni=850)
    d = m.derived
    assert d["epsilon_bin"] == 8 and d["epsilon"] == m.epsilon
    assert m.parameters == {"dhi": 80.0, "dni": 850.0, "day_of_year": 172.0}


def test_irradiances_past_the_bsrn_physically_possible_limits_are_noted():
    """BSRN's limits (Long & Shi 2008): DNI ≤ S_a, DHI ≤ 0.95 S_a μ₀^1.2 + 50, GHI ≤ 1.5 S_a μ₀^1.2 + 100
    [W/m²], S_a from pvlib's Spencer extraterrestrial irradiance; inputs 1 % under each pass silently,
    1 % over are noted (the sky is still built)."""
    import pvlib

    from sky_models.perez1993 import irradiance_limit_notes

    day, zenith = 80, 60.0
    s_a = float(pvlib.irradiance.get_extra_radiation(day, solar_constant=1367.0, method="spencer"))
    mu = math.cos(math.radians(zenith))
    dhi_max, ghi_max = 0.95 * s_a * mu ** 1.2 + 50.0, 1.5 * s_a * mu ** 1.2 + 100.0
    assert irradiance_limit_notes(0.99 * dhi_max, 0.0, zenith, day) == []
    assert ["dhi" in n for n in irradiance_limit_notes(1.01 * dhi_max, 0.0, zenith, day)] == [True]
    dhi = 0.99 * dhi_max
    dni = (0.99 * ghi_max - dhi) / mu                         # under the GHI limit with DHI just under its own
    assert dni < s_a and irradiance_limit_notes(dhi, dni, zenith, day) == []
    over = irradiance_limit_notes(dhi, (1.01 * ghi_max - dhi) / mu, zenith, day)
    assert len(over) == 1 and over[0].startswith("the global horizontal irradiance")
    assert any(n.startswith(f"dni {1.01 * s_a:g} W/m² exceeds the extraterrestrial irradiance")
               for n in irradiance_limit_notes(50.0, 1.01 * s_a, 0.0, day))
    sky = create_sky_model("perez", sun=SunPosition(10.0, 180.0), dhi=900.0, dni=1300.0)
    assert sky.diffuse_illuminance > 0 and len(sky.notes) == 2          # built, and noted twice


def test_a_weather_hours_sun_is_dated_by_the_year_given():
    """The record is the file's (month, day, hour); the sun is placed in the year of --date where one
    is given (pvlib's SPA at that instant), else in 2001."""
    import pandas as pd
    import pvlib


    for date, year in (("2024-06-21", 2024), ("06-21", 2001)):
        hour = read_weather_hour(DATA / "tiny_site.epw", date, 13)
        assert hour.when.year == year and (hour.when.month, hour.when.day, hour.when.minute) == (6, 21, 30)
        spa = pvlib.solarposition.get_solarposition(pd.DatetimeIndex([pd.Timestamp(hour.when)]),
                                                    hour.latitude_deg, hour.longitude_deg, altitude=hour.elevation_m)
        assert hour.sun.altitude_deg == pytest.approx(90.0 - float(spa["apparent_zenith"].iloc[0]), abs=0.01)
