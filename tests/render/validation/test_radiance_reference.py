"""Sky models and the whole renderer against Radiance, an independent daylighting simulator.

Radiance's own sky generators (``gensky``, ``gendaylit``: independent C implementations of the CIE
clear and overcast skies and of the Perez all-weather sky) and its ray tracer (``rtrace``) give
the expected values; our code is only the thing under test. Radiance comes from the ``pyradiance``
wheel (its binaries and .cal files), a test dependency.

Radiance's ``skybright.cal``/``perezlum.cal`` blend the sky into the ground brightness near the
horizon (weight (Dz+1.01)^−10), which no standard prescribes: luminances are compared at
altitudes of 30° and above, where that blend changes the value by less than 3·10⁻⁴.
"""
from __future__ import annotations

import math
import re

import numpy as np
import pytest

from render.gpu.settings import RenderSettings
from render.scene import load_scene
from render.validation.radiance_compare import run_rtrace, run_sky_generator, sky_as_glow, sky_luminance
from sky_models.discretisation import discretise_sky
from sky_models.registry import create_sky_model
from sky_models.sun import SunPosition


def _directions(min_altitude_deg: float = 30.0) -> np.ndarray:
    """The zenith, then a grid of directions every 5° in altitude and 15° in azimuth."""
    alt, az = np.meshgrid(np.radians(np.arange(min_altitude_deg, 89.9, 5.0)), np.radians(np.arange(0.0, 360.0, 15.0)))
    d = np.stack([np.cos(alt) * np.sin(az), np.cos(alt) * np.cos(az), np.sin(alt)], axis=-1).reshape(-1, 3)
    return np.vstack([[0.0, 0.0, 1.0], d])


def _radiance_angle(azimuth_deg: float) -> str:
    """Our azimuth (clockwise from north) as Radiance's ``-ang`` azimuth (from south towards west)."""
    return f"{azimuth_deg - 180.0:g}"


def _modifier_arguments(sky_text: str, cal_file: str) -> list[float]:
    """The real arguments of the sky's ``brightfunc skyfunc`` (after its count)."""
    reals = sky_text.split(cal_file, 1)[1].split()
    return [float(x) for x in reals[2:2 + int(reals[1])]]


def _sun_from_vector(sky_text: str) -> SunPosition:
    """The sun of a ``gendaylit`` sky, from its source direction (6 decimals, not the rounded angles)."""
    x, y, z = (float(v) for v in sky_text.split("solar source sun", 1)[1].split()[3:6])
    return SunPosition(math.degrees(math.asin(z)), math.degrees(math.atan2(x, y)) % 360.0)


@pytest.mark.parametrize("altitude, azimuth", [(20.0, 135.0), (45.0, 180.0), (70.0, 250.0)])
def test_cie_clear_sky_is_gensky_clear_sky(altitude, azimuth):
    """CIE type 12 (the CIE standard clear sky) is Radiance's ``gensky -s`` at the same zenith luminance."""
    zenith = 3000.0
    text = run_sky_generator(["gensky", "-ang", f"{altitude:g}", _radiance_angle(azimuth), "-s", "-b", f"{zenith / 179.0:.9g}"])
    directions = _directions()
    expected = sky_luminance(sky_as_glow(text), directions)
    ours = create_sky_model("cie", cie_type=12, zenith_luminance=zenith,
                            sun=SunPosition(altitude, azimuth)).luminance(directions)
    # gensky prints its zenith brightness and normalisation to 4 digits: 10⁻³ on the level.
    np.testing.assert_allclose(ours / ours[0], expected / expected[0], rtol=1e-3)
    np.testing.assert_allclose(ours, expected, rtol=1e-3)
    # The distribution is not symmetric about the meridian: a wrong azimuth convention fails here.
    assert np.ptp(ours) > 0.5 * ours.max()


def test_uniform_glow_sky_on_the_courtyard_is_the_closed_form():
    """The benchmark's Radiance side (uniform glow sky, black court) against the court's closed-form view."""
    from render.validation.radiance_compare import closed_form_courtyard, radiance_uniform_sky, workplane_grid

    scene = load_scene("sample_scenes/courtyard/scene.toml")
    world = workplane_grid(4)
    normals = np.tile([0.0, 0.0, 1.0], (len(world), 1))
    luminance = 1000.0
    expected = closed_form_courtyard(world[:, :2], luminance)
    radiance, seconds = run_rtrace(scene.vertices[scene.faces], scene.points_to_local(world), normals,
                                   radiance_uniform_sky(luminance), 4096, repeatable=True)
    # The grid spans the court, so a constant answer (or the wrong one at the walls) cannot pass,
    # and Radiance's is its own: Monte Carlo noise, not a copy of the closed form.
    assert np.ptp(expected) > 0.2 * expected.max()
    np.testing.assert_allclose(radiance, expected, rtol=0.02)
    assert not np.allclose(radiance, expected, rtol=1e-6, atol=0.0)


def test_cie_overcast_sky_is_gensky_cloudy_sky():
    """The CIE standard overcast sky levelled by its horizontal illuminance is ``gensky -c -B``."""
    illuminance = 10000.0  # lx
    text = run_sky_generator(["gensky", "-ang", "40", "0", "-c", "-B", f"{illuminance / 179.0:.9g}"])
    directions = _directions()
    expected = sky_luminance(sky_as_glow(text), directions)
    ours = create_sky_model("cie-overcast", diffuse_illuminance=illuminance).luminance(directions)
    np.testing.assert_allclose(ours, expected, rtol=1e-3)


@pytest.mark.parametrize("epsilon, delta, altitude", [
    (1.03, 0.10, 30.0), (1.1, 0.30, 40.0), (1.4, 0.25, 25.0), (2.0, 0.30, 50.0),
    (3.5, 0.25, 35.0), (5.5, 0.15, 45.0), (7.0, 0.12, 55.0), (9.0, 0.10, 50.0)])  # one per clearness bin
def test_perez_coefficients_are_gendaylit_coefficients(epsilon, delta, altitude):
    """Perez 1993 a…e from our tables equal gendaylit's (``-P ε Δ``) in each of the 8 clearness bins."""
    text = run_sky_generator(["gendaylit", "-ang", f"{altitude:g}", "10", "-P", f"{epsilon:g}", f"{delta:g}"])
    theirs = _modifier_arguments(text, "perezlum.cal")[2:7]
    assert any(theirs), "gendaylit returned an empty sky"
    ours = create_sky_model("perez", epsilon=epsilon, delta=delta, sun=SunPosition(altitude, 190.0)).coefficients
    np.testing.assert_allclose(ours, theirs, rtol=1e-5, atol=2e-6)  # gendaylit prints 6 decimals


# (month, day, day of year, hour, DNI, DHI) at 45° N on the Greenwich meridian.
PEREZ_HOURS = [(6, 21, 172, 10.5, 700.0, 100.0), (3, 1, 60, 13.0, 0.0, 200.0),
               (12, 10, 344, 12.0, 700.0, 80.0), (9, 15, 258, 15.0, 200.0, 250.0)]


def _gendaylit_hour(month, day, hour, dni, dhi) -> str:
    return run_sky_generator(["gendaylit", str(month), str(day), f"{hour:g}", "-a", "45", "-o", "0", "-m", "0",
                              "-W", f"{dni:g}", f"{dhi:g}"])


@pytest.mark.parametrize("month, day, day_of_year, hour, dni, dhi", PEREZ_HOURS)
def test_perez_sky_and_sun_levels_match_gendaylit(month, day, day_of_year, hour, dni, dhi):
    """From measured irradiances (DNI, DHI) to luminance [cd/m²] and sun illuminance [lx], as gendaylit does.

    Both use Perez 1990 efficacies and normalise the sky to D_h × efficacy; the sun's direct normal
    illuminance is gendaylit's sun radiance × 179 × its disc's solid angle.
    """
    text = _gendaylit_hour(month, day, hour, dni, dhi)
    sun = _sun_from_vector(text) if dni > 0 else None
    if sun is None:  # no sun source printed: its angles from the header
        alt, az = (float(v) for v in re.search(r"Solar altitude and azimuth: (\S+) (\S+)", text).groups())
        sun = SunPosition(alt, az + 180.0)
    model = create_sky_model("perez", dhi=dhi, dni=dni, day_of_year=day_of_year, sun=sun)
    directions = _directions()
    away_from_sun = directions @ sun.direction < math.cos(math.radians(2.0))
    expected = sky_luminance(sky_as_glow(text), directions[away_from_sun])
    # Different air-mass and eccentricity formulas move ε, Δ in their 4th digit.
    np.testing.assert_allclose(model.luminance(directions[away_from_sun]), expected, rtol=0.01)
    if dni > 0:
        radiance = float(text.split("void light solar", 1)[1].split()[3])
        disc = 2.0 * math.pi * (1.0 - math.cos(math.radians(0.533 / 2.0)))
        assert model.sun.direct_normal_illuminance == pytest.approx(179.0 * radiance * disc, rel=2e-3)


# Work-plane points and facade points (1 cm in front of the four inner walls), their normals.
COURT_POINTS = np.array([[0, 0, 0.8], [6, -7, 0.8], [-8, 8, 0.8],
                         [0, -9.99, 3], [0, 9.99, 3], [9.99, 0, 3], [-9.99, 0, 3], [0, -9.99, 8], [5, 9.99, 1.5]], float)
COURT_NORMALS = np.array([[0, 0, 1], [0, 0, 1], [0, 0, 1],
                          [0, 1, 0], [0, -1, 0], [-1, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0]], float)


def _court_skies():
    yield "CIE overcast (gensky -c)", create_sky_model("cie-overcast", diffuse_illuminance=10000.0), \
        ["gensky", "-ang", "45", "0", "-c", "-B", f"{10000.0 / 179.0:.9g}"]
    yield "CIE clear, sun SE (gensky -s)", create_sky_model("cie", cie_type=12, zenith_luminance=3000.0,
                                                            sun=SunPosition(35.0, 135.0)), \
        ["gensky", "-ang", "35", _radiance_angle(135.0), "-s", "-b", f"{3000.0 / 179.0:.9g}"]


@pytest.mark.parametrize("label, model, generator", list(_court_skies()), ids=["overcast", "clear"])
def test_courtyard_sky_illuminance_matches_rtrace(courtyard, label, model, generator):
    """Work plane and all four facades of the court at Δ = 2° within 1.5 % of ``rtrace -ab 1`` (16 384 rays).

    Measured: within 0.7 % everywhere; at Δ = 5° the facades are 2–4 % low (binary visibility of
    coarse elements at the wall tops), which this tolerance would not pass.
    """
    scene, renderer = courtyard
    points = scene.points_to_local(COURT_POINTS)
    expected, _ = run_rtrace(scene.vertices[scene.faces], points, COURT_NORMALS, sky_as_glow(run_sky_generator(generator)), 16384, repeatable=True)
    result = renderer.render_probes(points, COURT_NORMALS, discretise_sky(model, 2.0, 2.0), None,
                                    RenderSettings(mode="float"))
    np.testing.assert_allclose(result.illuminance, expected, rtol=0.015, err_msg=label)


def test_courtyard_perez_sky_and_sun_match_rtrace(courtyard):
    """A clear June morning (gendaylit from DNI/DHI): sky plus direct sun on the floor and the facades.

    Measured: within 0.9 % (the shaded points, sky only), the sunlit ones within 0.2 %.
    """
    scene, renderer = courtyard
    month, day, day_of_year, hour, dni, dhi = PEREZ_HOURS[0]
    text = _gendaylit_hour(month, day, hour, dni, dhi)
    model = create_sky_model("perez", dhi=dhi, dni=dni, day_of_year=day_of_year, sun=_sun_from_vector(text))
    points = scene.points_to_local(COURT_POINTS)
    expected, _ = run_rtrace(scene.vertices[scene.faces], points, COURT_NORMALS, sky_as_glow(text), 16384, repeatable=True)
    result = renderer.render_probes(points, COURT_NORMALS, discretise_sky(model, 2.0, 2.0), model.sun,
                                    RenderSettings(mode="float"))
    sunlit = result.sun_illuminance > 0
    assert 2 <= sunlit.sum() < len(points)  # some points in the sun, some in the court's shadow
    np.testing.assert_allclose(result.illuminance, expected, rtol=0.015)
