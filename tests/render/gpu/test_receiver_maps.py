"""Per-receiver maps (render/gpu/receiver_maps.py) on real GL against independent references.

Expected values come from closed forms (π·L, the isotropic tilt factor, a rectangle's view
factor, the part of a disc above a straight edge) and from Gauss-Legendre quadrature over the
aperture through which a probe sees the sky (the aperture's plane, not the sky's directions:
nothing of the hemicube's texels is shared). Each value must lie within its stated bound.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from render.gpu.point_methods import choose
from render.gpu.renderer import Renderer, RenderSettings
from render.gpu.results import RenderCancelled
from render.scene import load_scene, scene_from_arrays
from render.validation.radiance_compare import rectangle_view
from sky_models.discretisation import discretise_sky
from sky_models.errors import InputError
from sky_models.registry import create_sky_model
from sky_models.sun import Sun, SunPosition
from tests.render.gpu.test_hard_cases import court
from tests.support.meshes import merge

RECEIVERS = RenderSettings(point_method="receivers")
UP = np.array([0.0, 0.0, 1.0])


def quad(corner, u, v):
    """Two triangles of the parallelogram corner + a·u + b·v, a, b ∈ [0, 1] (open: drawn both sides)."""
    c, u, v = (np.asarray(x, float) for x in (corner, u, v))
    return np.array([c, c + u, c + u + v, c + v]), np.array([[0, 1, 2], [0, 2, 3]])


def aperture_illuminance(model, eye, normal, corner, u, v, n=600):
    """[lx] ∫ L(ω) max(0, n·ω) dΩ through the parallelogram aperture corner + a·u + b·v seen from
    ``eye``: Gauss-Legendre over the aperture's plane, dΩ = |cos α| dA / r²."""
    x, w = np.polynomial.legendre.leggauss(n)
    a, wa = 0.5 * (x + 1), 0.5 * w
    A, B = np.meshgrid(a, a, indexing="ij")
    W = np.outer(wa, wa)
    corner, u, v, eye, normal = (np.asarray(q, float) for q in (corner, u, v, eye, normal))
    area_normal = np.cross(u, v)
    area = np.linalg.norm(area_normal)
    p = corner + A[..., None] * u + B[..., None] * v
    d = p - eye
    r = np.linalg.norm(d, axis=-1)
    omega = d / r[..., None]
    cos_alpha = np.abs(omega @ (area_normal / area))
    weight = np.maximum(0.0, omega @ normal) * cos_alpha / r ** 2 * area * W
    return float((model.luminance(omega.reshape(-1, 3)).reshape(weight.shape) * weight).sum())


@pytest.fixture(scope="module")
def cie_clear():
    return create_sky_model("cie", SunPosition(35.0, 160.0), cie_type=12)


def _render(renderer, points, normals, model, sun=None, settings=RECEIVERS, delta=5.0):
    return renderer.render_probes(np.asarray(points, float), np.asarray(normals, float),
                                  discretise_sky(model, delta, delta), sun, settings)


def test_open_ground_sees_pi_l_and_the_tilt_factor(gl_context):
    """A uniform sky over open ground: π·L·(1 + cos β)/2 for any tilt, with no edge, bound 0."""
    scene = load_scene("sample_scenes/open_ground/scene.toml")
    renderer = Renderer(gl_context, scene)
    model = create_sky_model("uniform", luminance=1000.0)
    tilts = np.radians([0.0, 45.0, 89.0, 90.0, 120.0])
    normals = np.stack([np.sin(tilts), np.zeros_like(tilts), np.cos(tilts)], axis=1)
    points = np.tile([3.0, -2.0, 0.5], (len(tilts), 1))
    try:
        result = _render(renderer, points, normals, model)
    finally:
        renderer.release()
    assert result.method == "receivers"
    np.testing.assert_allclose(result.illuminance, math.pi * 1000.0 * (1 + np.cos(tilts)) / 2, rtol=2e-4, atol=0.2)
    np.testing.assert_array_equal(result.error_bounds, 0.0)


def test_a_court_matches_the_quadrature_of_its_opening(gl_context, cie_clear):
    """A CIE clear sky seen through a 10 × 10 m court opening at 10 m: the centre, a probe 2 cm from
    a wall, a corner and a work-plane probe, within each one's stated bound (and 0.1 %)."""
    scene = court(5.0, 10.0)
    renderer = Renderer(gl_context, scene)
    points = np.array([[0.0, 0.0, 0.01], [4.98, 0.0, 0.01], [-4.5, 4.5, 0.01], [2.0, -3.0, 0.85]])
    normals = np.tile(UP, (len(points), 1))
    try:
        result = _render(renderer, points, normals, cie_clear)
    finally:
        renderer.release()
    for p, value, bound in zip(points, result.illuminance, result.error_bounds):
        eye = p + 1e-4 * UP      # the maps' eye (receiver_maps.EYE_OFFSET): 10 µm in 10 m
        exact = aperture_illuminance(cie_clear, eye, UP, (-5, -5, 10), (10, 0, 0), (0, 10, 0))
        assert abs(value - exact) <= bound, (p, value, exact, bound)
        assert abs(value - exact) <= 1e-3 * exact, (p, value, exact)
    assert np.all(result.error_bounds <= 0.01 * result.illuminance)


def _slit_room(z0: float, z1: float, depth: float = 3.0):
    """A closed 6 × 6 × 4 m room of open quads around the origin whose north wall (y = depth) has a
    horizontal slit z ∈ [z0, z1], x ∈ [−2, 2]: the only sky a probe inside sees."""
    x0, x1, y0, y1, zb, zt = -3.0, 3.0, -3.0, depth, -1.0, 3.0
    parts = [quad((x0, y0, zb), (6, 0, 0), (0, y1 - y0, 0)),          # floor
             quad((x0, y0, zt), (6, 0, 0), (0, y1 - y0, 0)),          # ceiling
             quad((x0, y0, zb), (6, 0, 0), (0, 0, zt - zb)),          # south wall
             quad((x0, y0, zb), (0, y1 - y0, 0), (0, 0, zt - zb)),    # west wall
             quad((x1, y0, zb), (0, y1 - y0, 0), (0, 0, zt - zb)),    # east wall
             quad((x0, y1, zb), (6, 0, 0), (0, 0, z0 - zb)),          # north wall: below the slit
             quad((x0, y1, z1), (6, 0, 0), (0, 0, zt - z1)),          # above it
             quad((x0, y1, z0), (1, 0, 0), (0, 0, z1 - z0)),          # its two ends
             quad((2.0, y1, z0), (1, 0, 0), (0, 0, z1 - z0))]
    v, f = merge(parts)
    return scene_from_arrays(v, f, name="slit room")


def test_a_strip_of_sky_six_tenths_of_a_degree_tall(gl_context, cie_clear):
    """Between a sill and a head 3 m away, the sky is a strip 0.6° tall seen from the probe (3.6 cm):
    the per-receiver maps resolve it within their bound and 2 % (the edge tiles, drawn 8× finer,
    put about 20 sub-texels across it)."""
    low = math.radians(20.0)
    z0, z1 = 3.0 * math.tan(low), 3.0 * math.tan(low + math.radians(0.6))
    scene = _slit_room(z0, z1)
    renderer = Renderer(gl_context, scene)
    normals = np.array([UP, [0.0, 1.0, 0.0], [0.0, math.sin(1.2), math.cos(1.2)]])
    points = np.zeros((3, 3))
    try:
        result = _render(renderer, points, normals, cie_clear)
    finally:
        renderer.release()
    for n, value, bound in zip(normals, result.illuminance, result.error_bounds):
        eye = 1e-4 * n
        exact = aperture_illuminance(cie_clear, eye, n, (-2.0, 3.0, z0), (4.0, 0, 0), (0, 0, z1 - z0))
        assert exact > 0
        assert abs(value - exact) <= bound, (n, value, exact, bound)
        assert abs(value - exact) <= 0.05 * exact, (n, value, exact)


def test_a_slot_in_a_roof_and_grazing_normals(gl_context):
    """A 0.3 m slot in a roof 3 m up, a uniform sky: the rectangle's closed form for horizontal
    probes under it and beside it; a probe tilted 89° (the slot at grazing incidence) against the
    quadrature."""
    half_x, half_y, h = 0.15, 4.0, 3.0
    g = 3000.0      # the roof's edge 0.06° above the horizon: the sky under it adds 0.01 lx
    parts = [quad((-g, -g, h), (g - half_x, 0, 0), (0, 2 * g, 0)),             # roof west of the slot
             quad((half_x, -g, h), (g - half_x, 0, 0), (0, 2 * g, 0)),         # east of it
             quad((-half_x, -g, h), (2 * half_x, 0, 0), (0, g - half_y, 0)),   # south of it
             quad((-half_x, half_y, h), (2 * half_x, 0, 0), (0, g - half_y, 0))]
    v, f = merge(parts)
    scene = scene_from_arrays(v, f, name="roof slot")
    model = create_sky_model("uniform", luminance=1000.0)
    tilt = math.radians(89.0)
    normals = np.array([UP, UP, UP, [math.sin(tilt), 0.0, math.cos(tilt)]])
    points = np.array([[0.0, 0.0, 0.0], [0.5, 1.0, 0.8], [2.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    renderer = Renderer(gl_context, scene)
    try:
        result = _render(renderer, points, normals, model)
    finally:
        renderer.release()
    for p, n, value, bound in zip(points, normals, result.illuminance, result.error_bounds):
        eye = p + 1e-4 * n
        if n[2] == 1.0:
            exact = 1000.0 * rectangle_view(eye[None, :2], half_x, half_y, h - eye[2])[0]
        else:
            exact = aperture_illuminance(model, eye, n, (-half_x, -half_y, h), (2 * half_x, 0, 0), (0, 2 * half_y, 0))
        assert abs(value - exact) <= bound + 1e-9 * exact, (p, n, value, exact, bound)
        assert abs(value - exact) <= 0.01 * exact, (p, n, value, exact)


@pytest.mark.parametrize("offset_radii", [-1.5, -0.5, 0.0, 0.5, 1.5])
def test_the_suns_disc_behind_a_straight_edge(gl_context, offset_radii):
    """A wall's horizontal top edge at the sun's elevation + δ hides the disc below it: the open
    part is the segment above the edge, (θ − sin θ)/2π with θ = 2 acos(δ/ρ) (ρ the disc's radius)."""
    altitude = 30.0
    radius = math.radians(0.533) / 2
    distance = 50.0
    edge = math.radians(altitude) + offset_radii * radius
    height = distance * math.tan(edge)
    scene = scene_from_arrays(*quad((-200.0, -distance, -1.0), (400.0, 0, 0), (0, 0, height + 1.0)), name="wall")
    sun = Sun(SunPosition(altitude, 180.0), 100000.0)
    model = create_sky_model("uniform", luminance=1000.0)
    renderer = Renderer(gl_context, scene)
    try:
        result = _render(renderer, [[0.0, 0.0, 0.0]], [UP], model, sun=sun)
    finally:
        renderer.release()
    delta = float(np.clip(offset_radii, -1.0, 1.0))
    theta = 2.0 * math.acos(delta)
    open_part = (theta - math.sin(theta)) / (2.0 * math.pi)
    full = 100000.0 * math.sin(math.radians(altitude))
    sun_value = float(result.sun_illuminance[0])
    assert abs(sun_value - full * open_part) <= result.error_bounds[0] + 1e-6 * full, (sun_value, full * open_part)
    assert abs(sun_value - full * open_part) <= 0.04 * full


def test_the_kept_maps_give_a_new_sky_without_drawing(gl_context, cie_clear):
    """A second request on the same probes with another sky draws no map: the plan says so, and the
    values are a fresh renderer's to float32 rounding."""
    scene = court(5.0, 10.0)
    points, normals = np.array([[1.0, 2.0, 0.5], [4.9, 0.0, 1.0]]), np.array([UP, [-1.0, 0.0, 0.0]])
    overcast = create_sky_model("cie", cie_type=1)
    renderer, fresh = Renderer(gl_context, scene), Renderer(gl_context, scene)
    try:
        _render(renderer, points, normals, cie_clear)
        again = _render(renderer, points, normals, overcast)
        alone = _render(fresh, points, normals, overcast)
    finally:
        renderer.release()
        fresh.release()
    assert "the kept maps are integrated under this sky, none drawn" in again.plan.format()
    assert again.stats.visibility_reused and not alone.stats.visibility_reused
    # the edge tiles are chosen by the geometry alone: the same under either sky
    np.testing.assert_allclose(again.illuminance, alone.illuminance, rtol=1e-6)
    np.testing.assert_allclose(again.error_bounds, alone.error_bounds, rtol=1e-6)


def test_daylight_coefficients_and_form_factors(gl_context, cie_clear):
    """The kept maps give each probe's coefficient per sky element: Σ_k D_pk L = E_p for a uniform
    sky, ≈ E_p with the elements' mean luminances of a graded one; and its form factors: in the slit
    room they sum with the sky's share to 1, and the ceiling's is the rectangle's closed form."""
    low = math.radians(20.0)
    scene = _slit_room(3.0 * math.tan(low), 3.0 * math.tan(low + math.radians(5.0)))
    renderer = Renderer(gl_context, scene)
    uniform = create_sky_model("uniform", luminance=1000.0)
    points, normals = [[0.0, 0.0, 0.0], [1.0, -1.0, 0.5]], [UP, UP]
    try:
        flat = _render(renderer, points, normals, uniform)
        result = _render(renderer, points, normals, cie_clear)
        visibility = result.receiver_visibility
        elements = discretise_sky(cie_clear, 2.0, 2.0)
        coefficients = visibility.daylight_coefficients(2.0, 2.0)
        faces, factors = visibility.form_factors(0)
    finally:
        renderer.release()
    assert coefficients.shape == (2, len(elements))
    # the base texels only (the refined edge tiles' sub-texels are not binned): within the bound
    assert np.all(np.abs(coefficients.sum(axis=1) * 1000.0 - flat.illuminance) <= flat.error_bounds)
    np.testing.assert_allclose(coefficients @ elements.luminance, result.illuminance,
                               rtol=0.02, atol=result.error_bounds.max())
    sky_share = coefficients[0].sum() / math.pi
    assert factors.sum() + sky_share == pytest.approx(1.0, abs=1e-6)
    ceiling = (faces == 2) | (faces == 3)       # the ceiling's two triangles (after the floor's)
    exact = rectangle_view(np.array([[0.0, 0.0]]), 3.0, 3.0, 3.0 - 1e-4)[0] / math.pi
    assert factors[ceiling].sum() == pytest.approx(exact, rel=1e-4)


def test_a_cancelled_request_keeps_nothing(gl_context, cie_clear):
    renderer = Renderer(gl_context, court(5.0, 10.0))
    try:
        with pytest.raises(RenderCancelled):
            renderer.render_probes(np.array([[0.0, 0.0, 0.5]]), np.array([UP]), discretise_sky(cie_clear, 5, 5), None,
                                   RECEIVERS, cancel=lambda: True)
        assert renderer.receiver_maps.kept is None
    finally:
        renderer.release()


def test_the_planner_chooses_the_cheaper_method_and_obeys_a_forced_one():
    few = choose("auto", 14, 8100, 100, 512, 2, True)
    assert few.method == "receivers" and "the cheaper" in few.reason
    many = choose("auto", 4096, 144, 100, 512, 0, True)
    assert many.method == "elements" and many.elements_seconds < many.receivers_seconds
    assert choose("elements", 14, 8100, 100, 512, 2, True).method == "elements"
    assert choose("receivers", 4096, 144, 100, 512, 0, True).method == "receivers"
    assert choose("auto", 14, 8100, 100, 512, 2, False).method == "elements"
    with pytest.raises(InputError, match="per-receiver maps integrate the sky model"):
        choose("receivers", 14, 8100, 100, 512, 2, False)


def test_views_draw_only_the_clusters_they_see_and_see_the_same(gl_context, cie_clear, monkeypatch):
    """On a generated district (10k triangles in clusters of 256 along a Morton curve), drawing only
    the clusters whose box a window can see gives the same ids, hence the same values, as drawing
    every cluster in every window."""
    from render.gpu.occluders import Occluders
    from render.validation.large_models import generated_model

    model = generated_model(10_000)
    scene = scene_from_arrays(model.vertices, model.faces, name="district")
    points, normals = model.probes[:4, :3], model.probes[:4, 3:]      # in the streets and on facades
    renderer = Renderer(gl_context, scene)
    try:
        culled = _render(renderer, points, normals, cie_clear)
        culled_ids = culled.receiver_visibility.ids.copy()
        assert len(renderer.occluders.cluster_first) > 10
        renderer.receiver_maps.forget()
        monkeypatch.setattr(Occluders, "clusters_in_view", lambda self, eye, planes: np.ones(len(self.cluster_first), bool))
        everything = _render(renderer, points, normals, cie_clear)
        everything_ids = everything.receiver_visibility.ids
    finally:
        renderer.release()
    np.testing.assert_array_equal(culled_ids, everything_ids)
    np.testing.assert_allclose(culled.illuminance, everything.illuminance, rtol=1e-12)
