"""The CPU ray-cast reference against closed forms and independent quadrature.

Sky elements are generated here (not taken from sky_models) for a uniform sky of luminance L:
element k spans θ ∈ [θ0, θ1], φ ∈ [φ0, φ1] and V_k = L ∫ ω dΩ in closed form.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh
from scipy.integrate import quad

from render.scene import load_scene, scene_from_arrays
from render.validation.cpu_reference import cpu_sky_illuminance, cpu_sun_illuminance, ray_backend, visible
from tests.support import REPO_ROOT

L = 1000.0  # uniform sky luminance [cd/m²]


def uniform_sky_elements(d_theta_deg, d_phi_deg, luminance=L):
    """(directions (K,3), V (K,3)) for a uniform sky on a θ × φ grid (exact element integrals)."""
    nt, nph = round(90 / d_theta_deg), round(360 / d_phi_deg)
    t = np.radians(np.linspace(0, 90, nt + 1))
    p = np.radians(np.linspace(0, 360, nph + 1))
    t0, p0 = np.meshgrid(t[:-1], p[:-1], indexing="ij")
    t1, p1 = np.meshgrid(t[1:], p[1:], indexing="ij")
    # ∫ sin²θ dθ = θ/2 − sin2θ/4 ; ∫ sinθ cosθ dθ = sin²θ/2
    s2 = (t1 - t0) / 2 - (np.sin(2 * t1) - np.sin(2 * t0)) / 4
    vx = (np.sin(p1) - np.sin(p0)) * s2
    vy = (np.cos(p0) - np.cos(p1)) * s2
    vz = (p1 - p0) * (np.sin(t1) ** 2 - np.sin(t0) ** 2) / 2
    v = luminance * np.stack([vx, vy, vz], axis=-1).reshape(-1, 3)
    d = v / np.linalg.norm(v, axis=1, keepdims=True)
    return d, v


def box_mesh(lo, hi):
    return trimesh.creation.box(bounds=[lo, hi])


def scene_of(*meshes):
    m = trimesh.util.concatenate(list(meshes))
    return scene_from_arrays(m.vertices, m.faces)


GROUND = trimesh.Trimesh([[-100, -100, 0], [100, -100, 0], [100, 100, 0], [-100, 100, 0]],
                         [[0, 1, 2], [0, 2, 3]], process=False)


def test_element_set_is_exact():
    d, v = uniform_sky_elements(5, 5)
    assert math.isclose(v[:, 2].sum(), math.pi * L, rel_tol=1e-13)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    assert np.all(d[:, 2] > 0)


def test_open_ground_is_the_unobstructed_sum():
    scene = scene_of(GROUND)
    d, v = uniform_sky_elements(3, 3)  # 90° is an element edge: vertical sums are exact
    normals = np.array([[0, 0, 1], [1, 0, 0], [0, -1, 0], [0.6, 0, 0.8], [0, 0, -1]], float)
    points = np.array([[0, 0, 0.0], [5, 5, 1.0], [-20, 3, 1.5], [10, -10, 0.3], [0, 0, 2.0]])
    E = cpu_sky_illuminance(scene, points, normals, d, v)
    expected = np.maximum(normals @ v.T, 0).sum(axis=1)
    np.testing.assert_allclose(E, expected, rtol=1e-12)
    assert math.isclose(E[0], math.pi * L, rel_tol=1e-12)  # closed form π·L
    assert math.isclose(E[1], math.pi * L / 2, rel_tol=1e-12)  # vertical: half of it
    assert math.isclose(E[2], math.pi * L / 2, rel_tol=1e-12)
    assert E[4] == 0.0  # facing the ground: no sky


def test_inside_closed_box_is_dark():
    scene = scene_of(GROUND, box_mesh([-5, -5, 0], [5, 5, 3]))
    d, v = uniform_sky_elements(5, 5)
    E = cpu_sky_illuminance(scene, [[0, 0, 0.01], [4.9, 4.9, 1.0]], [[0, 0, 1], [1, 0, 0]], d, v)
    assert np.all(E == 0.0)
    assert ray_backend(scene) in ("embree", "rtree")


def canyon_closed_form(w, h):
    """Horizontal sky illuminance at the floor centre line of an infinite canyon [lx].

    In the cross-section (XZ) the walls block directions whose projection makes an angle
    ψ < β = atan(h / (w/2)) with the horizon. With ω = (cosα cosψ, sinα, cosα sinψ),
    dΩ = cosα dα dψ: E = L ∫_β^{π−β} sinψ dψ ∫_{−π/2}^{π/2} cos²α dα = π L cos β.
    """
    return math.pi * L * math.cos(math.atan2(h, w / 2))


def canyon_quadrature(w, h):
    """The same by quadrature in (θ, φ): visible iff cotθ ≥ tanβ |cosφ|."""
    tb = h / (w / 2)
    theta_max = lambda phi: math.atan2(1.0, tb * abs(math.cos(phi)))  # noqa: E731
    val, _ = quad(lambda phi: 0.5 * math.sin(theta_max(phi)) ** 2, 0, 2 * math.pi,
                  epsabs=1e-12, limit=200, points=[math.pi / 2, 3 * math.pi / 2])
    return L * val


@pytest.mark.parametrize("w, h", [(12.0, 15.0), (20.0, 5.0)])
def test_long_canyon_floor_centre(w, h):
    assert math.isclose(canyon_closed_form(w, h), canyon_quadrature(w, h), rel_tol=1e-9)
    half_len = 2000.0
    scene = scene_of(GROUND, box_mesh([-w / 2 - 10, -half_len, 0], [-w / 2, half_len, h]),
                     box_mesh([w / 2, -half_len, 0], [w / 2 + 10, half_len, h]))
    d, v = uniform_sky_elements(1, 1)
    E = cpu_sky_illuminance(scene, [[0, 0, 0.0]], [[0, 0, 1]], d, v)[0]
    # 1) ray casting = the analytic visibility of each element's mean direction
    beta = math.atan2(h, w / 2)
    psi = np.arctan2(d[:, 2], d[:, 0])
    h_analytic = (psi >= beta) & (psi <= math.pi - beta)
    E_elements = v[h_analytic, 2].sum()
    assert math.isclose(E, E_elements, rel_tol=1e-9)
    # 2) and the closed form, within the 1° discretisation of the blocking edge
    assert math.isclose(E, canyon_closed_form(w, h), rel_tol=3e-3)


def test_sun_illuminance():
    roof = box_mesh([-3, -3, 3], [3, 3, 3.3])
    scene = scene_of(GROUND, roof)
    alt = math.radians(60.0)  # under the roof centre the roof edge is at 45°: shaded
    s = np.array([0.0, -math.cos(alt), math.sin(alt)])  # sun due south
    pts = np.array([[0, 0, 0.01], [30, 30, 0.01], [30, 30, 1.0], [30, 30, 1.0], [0, 0, 3.31]])
    nrm = np.array([[0, 0, 1], [0, 0, 1], [0, -1, 0], [0, 1, 0], [0, 0, 1]], float)
    E = cpu_sun_illuminance(scene, pts, nrm, s, 80_000.0)
    np.testing.assert_allclose(E, [0, 80_000 * math.sin(alt), 80_000 * math.cos(alt), 0,
                                   80_000 * math.sin(alt)], rtol=1e-12)
    assert np.all(cpu_sun_illuminance(scene, pts, nrm, [0, -1, -0.1], 80_000.0) == 0)


def test_visible_rays():
    scene = scene_of(box_mesh([-1, -1, 1], [1, 1, 2]))
    o = np.zeros((3, 3))
    d = np.array([[0, 0, 1], [1, 0, 0], [0, 0.6, 0.8]])
    np.testing.assert_array_equal(visible(scene, o, d), [False, True, False])


SAMPLES = REPO_ROOT / "sample_scenes"


def test_atrium_is_lit_only_through_the_slot():
    scene = load_scene(SAMPLES / "atrium")
    d, v = uniform_sky_elements(2, 2)
    pts = scene.points_to_local([[0, 0, 0.01], [-9, -9, 0.01], [5, 0, 0.01], [40, 40, 0.01]])
    n = np.array([[0, 0, 1]] * 4, float)
    E = cpu_sky_illuminance(scene, pts, n, d, v)
    assert 0 < E[0] < 0.1 * math.pi * L  # a narrow slot: some sky, far less than open
    assert E[1] == 0.0  # the deep corner sees no sky through a 0.3 m slot in a 0.3 m roof
    assert E[2] < E[0]
    assert 0.99 * math.pi * L < E[3] < math.pi * L  # open ground, the building low on the horizon


def test_rtree_backend_agrees_with_default():
    scene = load_scene(SAMPLES / "house")
    d, v = uniform_sky_elements(10, 10)
    # off-grid points: a ray grazing a box edge exactly may go either way in either backend
    pts = scene.points_to_local([[0.13, 0.07, 0.8], [-2.4, -2.03, 0.8], [4.02, 2.01, 1.5]])
    n = [[0, 0, 1], [0, 0, 1], [1, 0, 0]]
    E_rtree = cpu_sky_illuminance(scene, pts, n, d, v, backend="rtree")
    assert ray_backend(scene, "rtree") == "rtree"
    np.testing.assert_allclose(cpu_sky_illuminance(scene, pts, n, d, v), E_rtree, rtol=1e-9)
    assert np.all(E_rtree > 0)
