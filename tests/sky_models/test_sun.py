"""Sun position: the NREL SPA worked example, conventions, bad input."""
from __future__ import annotations

import math
from datetime import datetime, timedelta, timezone

import numpy as np
import pytest

from sky_models.errors import InputError
from sky_models.sun import Sun, SunPosition, in_time_zone, parse_time, sun_position_from_site


def test_nrel_spa_worked_example():
    """Reda & Andreas (2004), NREL/TP-560-34302 Table A4.1: Golden, CO, 2003-10-17 12:30:30 −07:00,
    39.742476 N, 105.1786 W, 1830.14 m, 820 mbar, 11 °C, ΔT = 67 s: topocentric zenith 50.11162°,
    azimuth 194.34024°."""
    when = datetime(2003, 10, 17, 12, 30, 30, tzinfo=timezone(timedelta(hours=-7)))
    p = sun_position_from_site(39.742476, -105.1786, 1830.14, when, pressure_pa=82000,
                               temperature_c=11.0, delta_t_s=67.0)
    assert p.zenith_deg == pytest.approx(50.1116, abs=1e-4)
    assert p.azimuth_deg == pytest.approx(194.3402, abs=1e-4)


def test_same_instant_in_another_zone_gives_same_sun():
    a = datetime(2003, 10, 17, 12, 30, 30, tzinfo=timezone(timedelta(hours=-7)))
    b = a.astimezone(timezone.utc)
    pa = sun_position_from_site(39.742476, -105.1786, 1830.14, a)
    pb = sun_position_from_site(39.742476, -105.1786, 1830.14, b)
    assert pa == pb


def test_naive_time_refused():
    with pytest.raises(InputError, match="time-zone"):
        sun_position_from_site(40, -105, 0, datetime(2003, 10, 17, 12, 30))
    with pytest.raises(InputError, match="offset"):
        parse_time("2003-10-17T12:30")
    with pytest.raises(InputError, match="ISO 8601"):
        parse_time("yesterday")
    assert parse_time("2003-10-17T12:30:30-07:00").utcoffset() == timedelta(hours=-7)


@pytest.mark.parametrize("text, expected", [
    ("2024-06-21T13:00", "2024-06-21T13:00:00+02:00"),        # Copenhagen in summer: CEST
    ("2024-01-15T13:00", "2024-01-15T13:00:00+01:00"),        # and in winter: CET
    ("2024-10-27T02:30", "2024-10-27T02:30:00+02:00"),        # the repeated hour: the first (CEST)
    ("2024-06-21T13:00-05:00", "2024-06-21T13:00-05:00"),     # an offset given stands
])
def test_a_clock_time_takes_the_offset_of_its_time_zone(text, expected):
    assert in_time_zone(text, "Europe/Copenhagen") == expected


def test_a_clock_time_the_zone_skips_is_refused():
    with pytest.raises(InputError, match="does not exist in Europe/Copenhagen"):
        in_time_zone("2024-03-31T02:30", "Europe/Copenhagen")    # clocks go 02:00 → 03:00
    with pytest.raises(InputError, match="ISO 8601"):
        in_time_zone("noon", "Europe/Copenhagen")


@pytest.mark.parametrize("lat,lon,elev", [(float("nan"), 0, 0), (0, float("inf"), 0), (91, 0, 0),
                                          (0, 0, float("nan"))])
def test_bad_site_refused(lat, lon, elev):
    with pytest.raises(InputError):
        sun_position_from_site(lat, lon, elev, datetime(2020, 1, 1, tzinfo=timezone.utc))


def test_direction_convention():
    # world frame +X east, +Y north, +Z up; azimuth clockwise from north
    np.testing.assert_allclose(SunPosition(0, 0).direction, [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(SunPosition(0, 90).direction, [1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(SunPosition(0, 180).direction, [0, -1, 0], atol=1e-15)
    np.testing.assert_allclose(SunPosition(0, 270).direction, [-1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(SunPosition(90, 123).direction[2], 1.0)
    p = SunPosition(30, 135)
    c = math.cos(math.radians(30))
    np.testing.assert_allclose(p.direction, [c * math.sin(math.radians(135)),
                                             c * math.cos(math.radians(135)), 0.5])
    assert p.zenith_deg == 60
    assert SunPosition(10, -90).azimuth_deg == 270


def test_bad_positions_and_sun():
    for alt, az in ((float("nan"), 0), (10, float("inf")), (91, 0), (-91, 0)):
        with pytest.raises(InputError):
            SunPosition(alt, az)
    with pytest.raises(InputError):
        Sun(SunPosition(10, 10), -5.0)
    with pytest.raises(InputError):
        Sun(SunPosition(10, 10), float("nan"))
    s = Sun(SunPosition(10, 10), None)
    assert s.angular_diameter_deg == 0.533 and s.direct_normal_illuminance is None


@pytest.mark.parametrize("longitude, offset, gap", [
    (151.21, 10.0, None),    # Sydney, winter
    (151.21, 1.0, "9.1"),    # Sydney at London's summer offset: 1 − 151.21/15 = −9.08 h
    (-3.7, 2.0, None),       # Madrid in summer: 2.25 h ahead of the sun, a real zone
    (75.99, 8.0, None),      # Kashgar on Beijing time: 2.93 h
    (-165.4, -8.0, None),    # Nome in summer (Alaska daylight time): 3.03 h
    (-157.4, 14.0, None),    # Kiritimati, UTC+14 at 157° W: 0.5 h modulo a day
    (-74.0, 5.0, "9.9"),     # New York with the sign flipped: 5 + 74/15 = 9.93 h
])
def test_utc_offset_note_flags_offsets_far_from_mean_solar_time(longitude, offset, gap):
    from sky_models.sun import utc_offset_note

    note = utc_offset_note(longitude, offset)
    if gap is None:
        assert note is None
    else:
        assert f"is {gap} h from mean solar time" in note and "check the offset" in note
        assert "meant in UTC" not in note


def test_a_utc_time_far_from_greenwich_is_noted_as_possibly_meant():
    from sky_models.sun import utc_offset_note

    note = utc_offset_note(100.5, 0.0)       # Bangkok's longitude, a time in UTC: 6.7 h from the sun
    assert "is 6.7 h from mean solar time" in note and "right if the time is meant in UTC" in note


def test_distance_between_places_on_the_sphere():
    """Closed forms on a sphere of 6371 km: a degree of the equator is 2πR/360, pole to equator
    πR/2; Copenhagen–Denver by the spherical law of cosines."""
    from sky_models.sun import distance_km, place_note

    R = 6371.0
    assert distance_km(0.0, 10.0, 0.0, 11.0) == pytest.approx(2 * math.pi * R / 360, rel=1e-12)
    assert distance_km(90.0, 0.0, 0.0, 123.0) == pytest.approx(math.pi * R / 2, rel=1e-12)
    a, b = (math.radians(55.6761), math.radians(12.5683)), (math.radians(39.742), math.radians(-105.179))
    cosines = R * math.acos(math.sin(a[0]) * math.sin(b[0]) + math.cos(a[0]) * math.cos(b[0]) * math.cos(a[1] - b[1]))
    assert distance_km(55.6761, 12.5683, 39.742, -105.179) == pytest.approx(cosines, rel=1e-9)
    assert place_note(55.70, 12.60, 55.6761, 12.5683, "weather file x.epw") is None          # 3.6 km
    note = place_note(39.742, -105.179, 55.6761, 12.5683, "weather file x.epw")
    assert note.startswith("the place of the weather file x.epw (latitude 39.7420°") and f"{cosines:,.0f} km" in note
