"""Hard cases that must stay stable: a finite, bounded result or a clear error, never NaN or a crash.

Real GL (the ``gl_context`` fixture). Expected values come from outside the renderer: closed
forms (π·L, the isotropic tilt factor (1 + cos β)/2, the view of a rectangular opening), the sky
models' adaptive quadrature, and the CPU ray cast with the same sky elements.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from render.gpu.accumulation import plan_accumulation
from render.gpu.renderer import Renderer, RenderSettings
from render.scene import load_scene, scene_from_arrays
from render.validation.cpu_reference import cpu_sky_illuminance
from render.validation.radiance_compare import rectangle_view
from sky_models.discretisation import discretise_sky, horizontal_illuminance_quadrature
from sky_models.errors import InputError
from sky_models.registry import create_sky_model
from sky_models.sun import Sun, SunPosition
from tests.support.meshes import box, merge
from tests.support.skies import uniform_sky

SAMPLES = "sample_scenes"
L = 10000.0 / np.pi
UP = np.array([0.0, 0.0, 1.0])


@pytest.fixture(scope="module")
def ground(gl_context):
    scene = load_scene(f"{SAMPLES}/open_ground/scene.toml")
    r = Renderer(gl_context, scene)
    yield r
    r.release()


def _probes(n=3, z=0.5):
    pts = np.array([[0.0, 0.0, z], [12.0, -7.0, z], [-20.0, 15.0, z]])[:n]
    return pts, np.tile(UP, (n, 1))


def _finite(values):
    values = np.asarray(values)
    assert np.all(np.isfinite(values)), values
    return values


def court(a: float, h: float, name="court"):
    """A square court of half-width a enclosed by four blocks of height h and depth a, with a ground."""
    g = 4 * a
    ground_v = np.array([[-g, -g, 0], [g, -g, 0], [g, g, 0], [-g, g, 0]], float)
    parts = [(ground_v, np.array([[0, 1, 2], [0, 2, 3]])),
             box((-2 * a, a, 0), (2 * a, 2 * a, h)), box((-2 * a, -2 * a, 0), (2 * a, -a, h)),
             box((a, -a, 0), (2 * a, a, h)), box((-2 * a, -a, 0), (-a, a, h))]
    v, f = merge(parts)
    return scene_from_arrays(v, f, name=name)


# ---------------------------------------------------------------- very fine discretisation
def test_one_degree_bits_no_saturation_no_underflow(ground):
    """Δ = 1° (32,400 elements): bits keeps every group ≤ 255, loses no small term, gives π·L."""
    sky = uniform_sky(L, 1.0)
    assert len(sky.directions) == 32400
    pts, nrm = _probes(2)
    bits = ground.render_probes(pts, nrm, sky, None, RenderSettings(mode="bits", bits=16, slices=4))
    plan = bits.slice_plan
    assert plan.max_group_sum <= 255
    # the smallest contribution (the ring at the horizon) is still many fixed-point units: no underflow
    smallest = float(np.min(sky.irradiance_vectors[:, 2]))
    assert smallest / plan.scale > 10.0
    exact = np.pi * L
    flt = ground.render_probes(pts, nrm, sky, None, RenderSettings(mode="float"))
    # float32 recursive summation: |error| ≤ (n − 1) · 2⁻²⁴ · Σ|f_k| (Higham, Accuracy and Stability, §4.2)
    float_bound = (len(sky.directions) - 1) * 2.0 ** -24 * exact
    assert np.all(np.abs(_finite(flt.illuminance) - exact) <= float_bound)
    assert np.all(np.abs(bits.illuminance - flt.illuminance) <= plan.error_bound_lux + float_bound)
    assert np.all(np.abs(_finite(bits.illuminance) - exact) <= plan.error_bound_lux)
    # naive8 in the same case loses light (the paper's problem): most contributions round to zero units
    naive = ground.render_probes(pts, nrm, sky, None, RenderSettings(mode="naive8"))
    assert np.all(naive.illuminance < 0.5 * exact), naive.illuminance
    assert naive.slice_plan.error_bound_lux > exact   # the planner says so before rendering


def test_float_plan_bound_holds_at_one_degree(ground):
    sky = uniform_sky(L, 1.0)
    pts, nrm = _probes(1)
    flt = ground.render_probes(pts, nrm, sky, None, RenderSettings(mode="float"))
    assert np.all(np.abs(flt.illuminance - np.pi * L) <= flt.slice_plan.error_bound_lux)


# ---------------------------------------------------------------- bright, concentrated skies
@pytest.mark.parametrize("cie_type, altitude", [(15, 5.0), (12, 90.0)])
def test_bright_concentrated_sky_scale_adapts(ground, cie_type, altitude):
    model = create_sky_model("cie", cie_type=cie_type, diffuse_illuminance=20000.0, sun=SunPosition(altitude, 180.0))
    sky = discretise_sky(model, 10.0, 10.0)
    pts, nrm = _probes(2)
    vertical = np.array([[0.0, -30.0, 1.0]]), np.array([[0.0, -1.0, 0.0]])  # facing the low sun (south)
    points = np.vstack([pts, vertical[0]])
    normals = np.vstack([nrm, vertical[1]])
    flt = ground.render_probes(points, normals, sky, None, RenderSettings(mode="float"))
    bits = ground.render_probes(points, normals, sky, None, RenderSettings(mode="bits"))
    plan = bits.slice_plan
    peak = float(np.linalg.norm(sky.irradiance_vectors, axis=1).max())
    # the fixed-point scale follows the brightest element: its contribution uses the full 16 bits
    assert plan.scale == pytest.approx(peak * (1 + 1e-5) / 65535, rel=1e-6)
    assert plan.max_group_sum <= 255
    _finite(bits.illuminance)
    float_bound = len(sky.directions) * 2.0 ** -24 * np.abs(flt.illuminance).max()
    assert np.all(np.abs(bits.illuminance - flt.illuminance) <= plan.error_bound_lux + float_bound)
    # horizontal receivers: the model's own adaptive quadrature (outside the renderer)
    quad = horizontal_illuminance_quadrature(model)
    np.testing.assert_allclose(bits.illuminance[:2], quad, rtol=5e-3)
    # vertical receiver: Σ max(0, n·F_k) in numpy
    np.testing.assert_allclose(bits.illuminance[2], sky.illuminance(normals[2:])[0], rtol=1e-4)


# ---------------------------------------------------------------- element boundaries
def test_sun_exactly_on_element_edge(ground):
    """Sun at altitude 60°, azimuth 180°: on a θ edge and a φ edge of the 10° grid."""
    model = create_sky_model("cie", cie_type=12, diffuse_illuminance=20000.0, sun=SunPosition(60.0, 180.0))
    sky = discretise_sky(model, 10.0, 10.0)
    pts, nrm = _probes(1)
    for mode in ("float", "bits"):
        res = ground.render_probes(pts, nrm, sky, None, RenderSettings(mode=mode))
        np.testing.assert_allclose(_finite(res.illuminance), horizontal_illuminance_quadrature(model), rtol=5e-3)


@pytest.mark.parametrize("dtheta, dphi", [(7.0, 7.0), (10.0, 7.0), (4.0, 10.0)])
def test_uneven_delta_refused(dtheta, dphi):
    model = create_sky_model("uniform", luminance=L)
    with pytest.raises(InputError, match="divide"):
        discretise_sky(model, dtheta, dphi)


# ---------------------------------------------------------------- grazing receivers
@pytest.mark.parametrize("tilt", [90.0, 89.5, 90.5, 179.0, 180.0])
def test_grazing_and_downward_receivers(ground, tilt):
    """Tilt β from horizontal (normal β from the zenith): E = π L (1 + cos β)/2 for the uniform sky."""
    sky = uniform_sky(L, 5.0)
    b = np.radians(tilt)
    n = np.array([[np.sin(b), 0.0, np.cos(b)]])
    p = np.array([[3.0, 4.0, 1.0]])
    discrete = np.maximum(0.0, n @ sky.irradiance_vectors.T).sum()
    closed = np.pi * L * (1 + np.cos(b)) / 2
    for mode in ("float", "bits"):
        res = ground.render_probes(p, n, sky, None, RenderSettings(mode=mode))
        e = _finite(res.illuminance)[0]
        assert e >= 0.0
        assert abs(e - discrete) <= 1e-3 * np.pi * L + (res.slice_plan.error_bound_lux if res.slice_plan else 0.0)
        assert abs(e - closed) <= 0.01 * np.pi * L   # discretisation of the plane's horizon
    if tilt == 180.0:
        assert e == 0.0


# ---------------------------------------------------------------- thin occluders, narrow apertures
def test_narrow_roof_slot_atrium(gl_context):
    """The atrium's 0.3 m slot 5 m up: GPU = CPU ray cast (same 2.5° elements); the closed form within 50 %
    (a 3.4°-wide slot seen through 2.5° elements is a discretisation, not a shadow-map, error)."""
    scene = load_scene(f"{SAMPLES}/atrium/scene.toml")
    world = np.array([[0.0, 0.0, 0.01], [0.0, 0.0, 0.8], [0.0, 2.0, 0.8]])
    pts = scene.points_to_local(world)
    nrm = np.tile(UP, (len(pts), 1))
    sky = uniform_sky(L, 2.5)
    r = Renderer(gl_context, scene)
    try:
        gpu = r.render_probes(pts, nrm, sky, None, RenderSettings(mode="bits", shadow_resolution=1024)).illuminance
    finally:
        r.release()
    cpu = cpu_sky_illuminance(scene, pts, nrm, sky.directions, sky.irradiance_vectors)
    largest = np.maximum(0.0, nrm @ sky.irradiance_vectors.T).max()
    assert np.all(cpu > 0) and np.all(gpu > 0)               # the slot is not lost
    assert np.all(np.abs(gpu - cpu) <= 0.02 * cpu + 2 * largest), (gpu, cpu)
    # the closed form of the slot's top opening (0.3 m × 12 m at 5.3 m) for the centre points
    exact = L * rectangle_view(world[:2, :2], 0.15, 6.0, 5.3 - world[:2, 2])
    assert np.all(np.abs(gpu[:2] - exact) <= 0.5 * exact), (gpu[:2], exact)


def test_thin_fin(gl_context):
    """A 0.1 m fin, 3 m tall: receivers at its foot on both sides and facing it."""
    gv = np.array([[-30, -30, 0], [30, -30, 0], [30, 30, 0], [-30, 30, 0]], float)
    v, f = merge([(gv, np.array([[0, 1, 2], [0, 2, 3]])), box((-0.05, -2.0, 0.0), (0.05, 2.0, 3.0))])
    scene = scene_from_arrays(v, f, name="fin")
    world = np.array([[0.3, 0.0, 0.01], [-0.3, 0.0, 0.01], [0.07, 0.0, 1.5], [1.0, 1.0, 0.01]])
    nrm = np.array([UP, UP, [1.0, 0.0, 0.0], UP])
    pts = scene.points_to_local(world)
    sky = uniform_sky(L, 5.0)
    r = Renderer(gl_context, scene)
    try:
        gpu = r.render_probes(pts, nrm, sky, None, RenderSettings(mode="float", shadow_resolution=1024)).illuminance
    finally:
        r.release()
    cpu = cpu_sky_illuminance(scene, pts, nrm, sky.directions, sky.irradiance_vectors)
    largest = np.maximum(0.0, nrm @ sky.irradiance_vectors.T).max(axis=1)
    assert np.all(_finite(gpu) >= 0)
    assert np.all(np.abs(gpu - cpu) <= 0.01 * cpu + 3 * largest + 1.0), (gpu, cpu)
    assert gpu[0] < 0.8 * np.pi * L   # the fin does block


def test_probes_between_thin_louvres_keep_their_place_among_distant_probes(gl_context):
    """Probes 9–15 cm from the 2 cm louvres in front of a facade, asked together with two probes
    90 m apart: the maps' texels are then 1.5 cm (512² probe maps), and a normal offset of half a
    texel would lift a probe towards the louvre above it (−7.7 % below the CPU ray cast). Probes
    clear of every surface take no offset: within 3 % of the ray cast with the same elements, and of
    the same probes asked alone."""
    gv = np.array([[-60, -60, 0], [60, -60, 0], [60, 60, 0], [-60, 60, 0]], float)
    parts = [(gv, np.array([[0, 1, 2], [0, 2, 3]])), box((0.0, 0.0, 0.0), (5.0, 0.2, 6.0))]
    parts += [box((0.0, -0.3, 0.3 * k), (5.0, 0.0, 0.3 * k + 0.02)) for k in range(1, 20)]
    v, f = merge(parts)
    scene = scene_from_arrays(v, f, name="louvres")
    world = np.array([[2.5, -0.2, 2.01], [2.5, -0.2, 2.01], [2.5, -0.1, 1.95], [45.0, -45.0, 0.5], [-45.0, -40.0, 0.5]])
    nrm = np.array([UP, [0.0, -1.0, 0.0], UP, UP, UP])
    pts = scene.points_to_local(world)
    sky = uniform_sky(L, 2.0)
    settings = RenderSettings(mode="float", shadow_resolution=512, probe_shadow_resolution=512)
    r = Renderer(gl_context, scene)
    try:
        together = r.render_probes(pts, nrm, sky, None, settings).illuminance[:3]
        assert r.last_max_texel_size > 0.01
        alone = r.render_probes(pts[:3], nrm[:3], sky, None, settings).illuminance
    finally:
        r.release()
    cpu = cpu_sky_illuminance(scene, pts[:3], nrm[:3], sky.directions, sky.irradiance_vectors)
    assert np.all(np.abs(_finite(together) - cpu) <= 0.03 * cpu), (together, cpu)
    assert np.all(np.abs(together - alone) <= 0.03 * cpu), (together, alone)


def test_clearance_is_the_distance_to_the_nearest_face_up_to_its_cap():
    """A unit cube: distances to its faces, edges and corners in closed form, capped."""
    import trimesh

    from render.scene.geometry import clearance_within

    v, f = box((0.0, 0.0, 0.0), (1.0, 1.0, 1.0))
    cube = trimesh.Trimesh(v, f, process=False)
    points = np.array([[0.5, 0.5, 1.02], [1.03, 1.04, 0.5], [1.03, 1.04, 1.12], [0.5, 0.5, 0.95], [0.5, 0.5, 1.5],
                       [0.5, 0.5, 1.0]])
    expected = [0.02, 0.05, 0.13, 0.05, 0.2, 0.0]
    assert clearance_within(cube, points, 0.2) == pytest.approx(expected, abs=1e-12)
    assert clearance_within(cube, points, 0.04) == pytest.approx(np.minimum(expected, 0.04), abs=1e-12)


# ---------------------------------------------------------------- scale and georeferenced offsets
@pytest.mark.parametrize("a, offset", [(0.125, None), (1250.0, None), (10.0, (3.0e6, 7.0e6, 0.0)),
                                       (10.0, (9.5e6, 1.2e6, 0.0))])
def test_scale_and_offsets_court_closed_form(gl_context, a, offset):
    """A square court (half-width a, walls a high): 0.5 m model, 5 km site, 10^6–10^7 m offsets."""
    scene = court(a, a)
    if offset is not None:
        scene = scene.translated(offset)
    world_xy = np.array([[0.0, 0.0], [0.5 * a, 0.0], [0.6 * a, -0.6 * a]])
    z = 0.08 * a
    world = np.column_stack([world_xy, np.full(3, z)])
    if offset is not None:
        world = world + np.asarray(offset)
    pts = scene.points_to_local(world)
    nrm = np.tile(UP, (3, 1))
    sky = uniform_sky(L, 5.0)
    r = Renderer(gl_context, scene)
    try:
        gpu = r.render_probes(pts, nrm, sky, None, RenderSettings(mode="bits", shadow_resolution=512)).illuminance
    finally:
        r.release()
    exact = L * rectangle_view(world_xy, a, a, a - z)
    # Δ = 5° discretisation of the opening's edge: within 2 % of the unobstructed horizontal
    assert np.all(np.abs(_finite(gpu) - exact) <= 0.02 * np.pi * L), (gpu, exact)


# ---------------------------------------------------------------- degenerate geometry
def test_degenerate_geometry(gl_context):
    """Zero-area faces, duplicate vertices, an open box (no top), flipped normals: loads, finite, = CPU."""
    v, f = box((-2.0, -2.0, 0.0), (2.0, 2.0, 3.0))
    f = f[[0, 1, 4, 5, 6, 7, 8, 9, 10, 11]]               # no roof: an open box
    f[2] = f[2][::-1]                                      # one flipped face
    v = np.vstack([v, v[:4]])                              # duplicate vertices
    extra = np.array([[8, 9, 9], [0, 0, 1], [10, 11, 2]])  # zero-area faces (repeated index, collinear)
    v = np.vstack([v, [[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [1.0, 0.0, 1.0]]])
    f = np.vstack([f, extra])
    scene = scene_from_arrays(v, f, name="degenerate")   # repaired with notes, not refused
    assert scene.report.zero_area_faces_dropped == 3 and scene.report.duplicate_vertices_merged == 4
    world = np.array([[0.0, 0.0, 0.01], [5.0, 0.0, 0.01], [0.0, 0.0, 1.5]])
    pts = scene.points_to_local(world)
    nrm = np.tile(UP, (3, 1))
    sky = uniform_sky(L, 10.0)
    r = Renderer(gl_context, scene)
    try:
        gpu = r.render_probes(pts, nrm, sky, None, RenderSettings(mode="bits", shadow_resolution=512)).illuminance
    finally:
        r.release()
    cpu = cpu_sky_illuminance(scene, pts, nrm, sky.directions, sky.irradiance_vectors)
    largest = np.maximum(0.0, nrm @ sky.irradiance_vectors.T).max(axis=1)
    assert np.all(np.abs(_finite(gpu) - cpu) <= 0.01 * cpu + 3 * largest + 1.0), (gpu, cpu)


# ---------------------------------------------------------------- sun, zero sky, empty scene
@pytest.mark.parametrize("altitude", [0.0, -5.0])
def test_sun_at_and_below_horizon(ground, altitude):
    sun = Sun(SunPosition(altitude, 180.0), 80000.0)
    pts, nrm = _probes(2)
    res = ground.render_probes(pts, nrm, uniform_sky(L, 15.0), sun, RenderSettings(mode="bits"))
    np.testing.assert_allclose(_finite(res.illuminance), np.pi * L, rtol=1e-3)
    assert np.all(res.sun_illuminance == 0.0)
    sun_skips = [p for p in res.plan.skipped if p.name == "sun"]
    assert len(sun_skips) == 1 and "below the horizon" in sun_skips[0].reason, res.plan.format()
    assert not res.plan.includes("sun")
    if altitude < 0.0:
        with pytest.raises(InputError, match="horizon"):
            create_sky_model("cie", cie_type=12, diffuse_illuminance=10000.0, sun=SunPosition(altitude, 180.0))
    else:   # the sun on the horizon: a valid sky, finite everywhere
        model = create_sky_model("cie", cie_type=12, diffuse_illuminance=10000.0, sun=SunPosition(altitude, 180.0))
        sky = discretise_sky(model, 10.0, 10.0)
        res = ground.render_probes(pts, nrm, sky, sun, RenderSettings(mode="bits"))
        np.testing.assert_allclose(_finite(res.illuminance), horizontal_illuminance_quadrature(model), rtol=5e-3)


def test_sun_just_above_horizon_is_finite(ground):
    sun = Sun(SunPosition(0.01, 90.0), 80000.0)
    pts, nrm = _probes(2)
    res = ground.render_probes(pts, nrm, None, sun, RenderSettings(mode="bits"))
    np.testing.assert_allclose(_finite(res.illuminance), 80000.0 * np.sin(np.radians(0.01)), rtol=1e-2, atol=0.5)


@pytest.mark.parametrize("mode", ["float", "naive8", "accum", "bits"])
def test_zero_luminance_sky(ground, mode):
    pts, nrm = _probes(3)
    res = ground.render_probes(pts, nrm, uniform_sky(0.0, 15.0), None, RenderSettings(mode=mode))
    assert np.all(_finite(res.illuminance) == 0.0)
    plan = plan_accumulation(mode, np.zeros(10))
    assert np.isfinite(plan.scale) and plan.error_bound_lux == 0.0


def test_scene_without_geometry_is_a_clear_error(gl_context):
    with pytest.raises(InputError):
        scene = scene_from_arrays(np.zeros((0, 3)), np.zeros((0, 3), int), name="empty")
        Renderer(gl_context, scene)


def test_probes_5_mm_either_side_of_a_sun_shadow_edge_among_distant_probes(gl_context):
    """A 20 m block casts the sun's shadow (altitude 35°, due south) to y = 5 + 20/tan 35° m (the
    closed form of its top edge's shadow). Probes 5 mm to 5 cm either side of that line, among 10
    more spread over 80 m (not a sparse request: the sun's map spans them all), are shaded or lit
    as the line says: the sun's probe map is fine enough (6 mm texels here; 2048² gave 2.4 cm and
    lit the 5 mm point inside the shadow)."""
    import trimesh

    box = trimesh.creation.box(bounds=[[-5, -5, 0], [5, 5, 20]])
    ground = np.array([[-100, -100, 0], [100, -100, 0], [100, 100, 0], [-100, 100, 0.0]])
    scene = scene_from_arrays(np.vstack([ground, box.vertices]), np.vstack([[[0, 1, 2], [0, 2, 3]], box.faces + 4]))
    edge = 5.0 + 20.0 / math.tan(math.radians(35.0))
    offsets = np.array([-0.05, -0.02, -0.01, -0.005, 0.005, 0.01, 0.02, 0.05])
    far = [[x, y, 0.0] for x in (-30, 30) for y in (-25, 0, 25)] + [[0, -25, 0], [0, 50, 0], [20, 50, 0], [-20, 50, 0]]
    points = np.array([[0.0, edge + o, 0.0] for o in offsets] + far)
    normals = np.tile([0.0, 0.0, 1.0], (len(points), 1))
    renderer = Renderer(gl_context, scene)
    try:
        result = renderer.render_probes(points, normals, None, Sun(SunPosition(35.0, 180.0), 70000.0),
                                        RenderSettings(mode="float"))
    finally:
        renderer.release()
    assert len(points) > RenderSettings().sparse_probe_limit
    lit = 70000.0 * math.sin(math.radians(35.0))
    expected = np.where(offsets > 0, lit, 0.0)
    np.testing.assert_allclose(result.sun_illuminance[:len(offsets)], expected, rtol=1e-4)
    assert "8192²" in result.plan.format()


def test_the_probes_sun_map_stays_within_the_atlas_budget():
    """8192² (256 MiB of depth) for probes by default; a smaller atlas budget lowers it to the
    largest power of two that fits, never below sun_resolution; images keep sun_resolution."""
    assert RenderSettings().sun_map_resolution(probes=True, sparse=False) == 8192
    assert RenderSettings().sun_map_resolution(probes=False, sparse=False) == 2048
    assert RenderSettings(atlas_bytes=100 << 20).sun_map_resolution(probes=True, sparse=False) == 4096
    assert RenderSettings(atlas_bytes=1 << 20, sun_resolution=1024).sun_map_resolution(probes=True, sparse=True) == 2048
