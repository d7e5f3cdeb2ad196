"""Sky discretisation: exact solid angles, π·L for a uniform sky, bad Δ refused."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate

from sky_models.discretisation import SkyElements, discretise_sky, element_geometry
from sky_models.errors import InputError
from sky_models.registry import create_sky_model
from sky_models.sun import SunPosition
from sky_models.uniform import UniformSky

STEPS = [(90, 360), (45, 90), (30, 7.5), (10, 10), (5, 5), (6, 4), (2, 3), (1, 1), (0.5, 2.5)]


@pytest.mark.parametrize("dtheta,dphi", STEPS)
def test_uniform_sky_horizontal_illuminance_is_pi_l(dtheta, dphi):
    lum = 1234.5
    el = discretise_sky(UniformSky(lum), dtheta, dphi, subsamples=2)
    assert el.horizontal_illuminance() == pytest.approx(math.pi * lum, rel=1e-12)
    # the paper's product form L_k V_k is exact too for a uniform sky
    assert el.paper_irradiance_vectors[:, 2].sum() == pytest.approx(math.pi * lum, rel=1e-12)
    assert len(el) == round(90 / dtheta) * round(360 / dphi)


@pytest.mark.parametrize("dtheta,dphi", STEPS[:6])
def test_solid_angles_and_vector_solid_angles_are_exact(dtheta, dphi):
    tb, pb, solid, vec, dirs = element_geometry(dtheta, dphi)
    assert solid.sum() == pytest.approx(2 * math.pi, rel=1e-13)
    # a few elements against 2-D quadrature of ∫ ω dΩ, written here independently
    for k in np.linspace(0, len(solid) - 1, 5).astype(int):
        (t0, t1), (p0, p1) = tb[k], pb[k]
        omega = [
            lambda t, p: math.sin(t) ** 2 * math.sin(p),
            lambda t, p: math.sin(t) ** 2 * math.cos(p),
            lambda t, p: math.sin(t) * math.cos(t),
        ]
        expected = [integrate.dblquad(f, p0, p1, t0, t1, epsabs=1e-13)[0] for f in omega]
        np.testing.assert_allclose(vec[k], expected, atol=1e-12)
        area = integrate.dblquad(lambda t, p: math.sin(t), p0, p1, t0, t1)[0]
        assert solid[k] == pytest.approx(area, rel=1e-10)
        np.testing.assert_allclose(np.linalg.norm(dirs[k]), 1.0)


def test_uniform_sky_on_tilted_receivers():
    lum = 100.0
    el = discretise_sky(UniformSky(lum), 2, 2, subsamples=1)
    e = el.illuminance([[0, 0, 1], [1, 0, 0], [0, 0, -1]])
    # vertical receiver under a uniform upper hemisphere: π L / 2 (closed form); the max(0, n·V)
    # clipping is exact here because element boundaries lie on the receiver's plane for φ = 0, π.
    np.testing.assert_allclose(e, [math.pi * lum, math.pi * lum / 2, 0.0], rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("dtheta,dphi,msg", [
    (7, 5, "Δθ = 7° does not divide 90°"),
    (5, 7, "Δφ = 7° does not divide 360°"),
    (0, 5, "must be > 0"),
    (-5, 5, "must be > 0"),
    (float("nan"), 5, "finite"),
    (5, float("inf"), "finite"),
    (100, 5, "larger than 90"),
])
def test_bad_steps_are_refused(dtheta, dphi, msg):
    with pytest.raises(InputError, match=msg):
        discretise_sky(UniformSky(1.0), dtheta, dphi)


def test_bad_subsamples_are_refused():
    for s in (0, -1, 2.5, 1000):
        with pytest.raises(InputError):
            discretise_sky(UniformSky(1.0), 5, 5, subsamples=s)


def test_mean_luminance_is_solid_angle_average():
    # L = L0 (1 + 2 cos θ): the element mean over an equal-solid-angle grid is exact for a
    # function linear in cos θ: L0 (1 + (cos θ_lo + cos θ_hi)).
    class Linear(UniformSky):
        def _luminance_upper(self, d):
            return self.level * (1 + 2 * d[..., 2])

    el = discretise_sky(Linear(10.0), 10, 30, subsamples=3)
    c0, c1 = np.cos(el.theta_bounds[:, 0]), np.cos(el.theta_bounds[:, 1])
    np.testing.assert_allclose(el.luminance, 10 * (1 + (c0 + c1)), rtol=1e-12)
    # horizontal illuminance ∫ L0 (1 + 2 cos θ) cos θ dΩ = L0 (π + 4π/3)
    assert el.horizontal_illuminance() == pytest.approx(10 * (math.pi + 4 * math.pi / 3), rel=2e-3)


def test_elements_near_the_sun_get_more_subsamples():
    m = create_sky_model("cie", SunPosition(40, 120), cie_type=12)
    el = discretise_sky(m, 5, 5, subsamples=4)
    assert isinstance(el, SkyElements)
    near = el.directions @ m.sun.position.direction > math.cos(math.radians(15))
    assert np.all(el.subsamples[near] >= 16)
    assert np.all(el.subsamples[el.directions @ m.sun.position.direction < 0] == 4)


@pytest.mark.parametrize("dtheta,dphi", [(15.0, 15.0), (5.0, 5.0), (2.0, 2.0), (1.0, 1.0), (5.0, 2.5)])
def test_visibility_samples_lie_inside_their_elements_and_spread_down_columns(dtheta, dphi):
    """Each element's shadow-map direction is inside the element, off its bounds, at its ring's
    middle zenith angle; down every column (a line of constant azimuth, e.g. a window jamb) the
    azimuth offsets leave no gap wider than 2/n of the element (n rings; a constant offset, as
    centre sampling has, leaves half the element)."""
    tb, pb, _, _, dirs = element_geometry(dtheta, dphi)
    theta = np.arccos(np.clip(dirs[:, 2], -1.0, 1.0))
    phi = np.arctan2(dirs[:, 0], dirs[:, 1]) % (2 * math.pi)
    np.testing.assert_allclose(theta, tb.mean(axis=1), atol=1e-12)
    margin = 0.01 * math.radians(dphi)
    assert np.all((phi > pb[:, 0] + margin) & (phi < pb[:, 1] - margin))
    rings, steps = int(round(90 / dtheta)), int(round(360 / dphi))
    u_phi = ((phi - pb[:, 0]) / (pb[:, 1] - pb[:, 0])).reshape(rings, steps)
    for column in u_phi.T:  # gaps between neighbours, and from the 2 % margins kept off the bounds
        assert np.max(np.diff(np.concatenate([[0.02], np.sort(column), [0.98]]))) < 2.0 / rings


@pytest.mark.parametrize("dtheta,dphi", [(5.0, 5.0), (1.0, 1.0), (0.5, 0.5), (2.5, 1.25)])
def test_children_samples_spread_along_rings_too(dtheta, dphi):
    """With ``stratify_zenith`` (the refinement's children) the zenith offsets along every ring
    leave no gap wider than 2/n of the element, and every sample stays inside its element; the
    azimuth offsets are the same as without it."""
    tb, pb, _, _, dirs = element_geometry(dtheta, dphi, stratify_zenith=True)
    _, _, _, _, plain = element_geometry(dtheta, dphi)
    theta = np.arccos(np.clip(dirs[:, 2], -1.0, 1.0))
    margin = 0.01 * math.radians(dtheta)
    assert np.all((theta > tb[:, 0] + margin) & (theta < tb[:, 1] - margin))
    np.testing.assert_allclose(np.arctan2(dirs[:, 0], dirs[:, 1]), np.arctan2(plain[:, 0], plain[:, 1]), atol=1e-12)
    rings, steps = int(round(90 / dtheta)), int(round(360 / dphi))
    u_theta = ((theta - tb[:, 0]) / (tb[:, 1] - tb[:, 0])).reshape(rings, steps)
    for ring in u_theta:
        assert np.max(np.diff(np.concatenate([[0.02], np.sort(ring), [0.98]]))) < 2.0 / steps


@pytest.mark.parametrize("total", [90.0, 360.0])
def test_element_steps_are_every_two_decimal_step_that_divides_the_range(total):
    """The steps the GUI's arrows offer: exactly the Δ of two decimals in [0.5°, 45°] that divide
    90° (or 360°), by counting hundredths of a degree."""
    from sky_models.discretisation import element_steps

    hundredths = int(round(total * 100))
    expected = [v / 100 for v in range(50, 4501) if hundredths % v == 0]
    assert element_steps(total, 0.5, 45.0) == expected
    assert 11.25 in expected and 5.625 not in expected and 7.0 not in expected
    for step in expected:
        discretise_sky(create_sky_model("uniform", luminance=1.0), step if total == 90 else 45.0,
                       step if total == 360 else 45.0)        # each one is accepted
