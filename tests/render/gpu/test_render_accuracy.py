"""Renderer accuracy on the real GL stack, against closed forms and the CPU ray-cast reference."""
from __future__ import annotations

import numpy as np
import pytest

from render.gpu.renderer import Renderer, RenderSettings
from render.scene import load_probe_points, load_scene
from render.validation.cpu_reference import cpu_sky_illuminance
from sky_models.sun import SunPosition
from tests.support.skies import uniform_sky

SAMPLES = "sample_scenes"
L = 10000.0 / np.pi  # cd/m²: unobstructed horizontal illuminance 10 000 lx


@pytest.fixture(scope="module")
def open_ground_renderer(gl_context):
    scene = load_scene(f"{SAMPLES}/open_ground/scene.toml")
    renderer = Renderer(gl_context, scene)
    yield scene, renderer
    renderer.release()


@pytest.mark.parametrize("delta", [15.0, 5.0, 2.0])
@pytest.mark.parametrize("mode", ["float", "bits"])
def test_open_ground_receives_pi_L(open_ground_renderer, delta, mode):
    scene, renderer = open_ground_renderer
    sky = uniform_sky(L, delta)
    points = np.array([[0.0, 0.0, 0.01], [20.0, -13.0, 0.01], [-40.0, 35.0, 0.5]])
    normals = np.tile([0.0, 0.0, 1.0], (3, 1))
    probes = renderer.render_probes(points, normals, sky, None, RenderSettings(mode=mode))
    np.testing.assert_allclose(probes.illuminance, np.pi * L, rtol=5e-3)
    image = renderer.render_image(scene.camera, 96, 64, sky, None, RenderSettings(mode=mode))
    ground = image.illuminance[image.mask]
    assert ground.size > 1000
    np.testing.assert_allclose(ground, np.pi * L, rtol=5e-3)
    assert image.stats.shadow_maps_drawn == 0  # the plan: nothing can block open ground


def _edge_tolerance(scene, points, normals, sky, radius):
    """Σ f_k over elements whose visibility changes within ``radius`` of the point (CPU ray casts).

    Near a shadow edge the GPU's answer for those elements depends on the shadow map's texels;
    elsewhere GPU and CPU must agree closely.
    """
    offsets = radius * np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    from render.validation.cpu_reference import visible

    contributions = np.maximum(0.0, normals @ sky.irradiance_vectors.T)  # (N,K)
    ambiguous = np.zeros_like(contributions, dtype=bool)
    base = None
    for off in [np.zeros(3), *offsets]:
        shifted = points + off
        # Keep the shifted origins on the receiver's side of its surface.
        shifted = shifted + normals * max(0.0, -np.min(normals @ off)) * 1.0
        vis = np.stack([visible(scene, shifted + 1e-4 * normals, np.broadcast_to(d, shifted.shape)) for d in sky.directions], axis=1)
        base = vis if base is None else base
        ambiguous |= vis != base
    return (contributions * ambiguous).sum(axis=1)


@pytest.mark.parametrize("name", ["courtyard", "street_canyon", "pavilion", "atrium", "house"])
def test_sample_scene_probes_agree_with_cpu_ray_cast(gl_context, name):
    scene = load_scene(f"{SAMPLES}/{name}/scene.toml")
    points, normals = load_probe_points(scene, f"{SAMPLES}/{name}/probes.csv")
    sky = uniform_sky(L, 5.0)
    renderer = Renderer(gl_context, scene)
    try:
        gpu = renderer.render_probes(points, normals, sky, None, RenderSettings(mode="float", shadow_resolution=1024))
        texel = renderer.last_max_texel_size
    finally:
        renderer.release()
    cpu = cpu_sky_illuminance(scene, points, normals, sky.directions, sky.irradiance_vectors)
    edge = _edge_tolerance(scene, points, normals, sky, 2.0 * texel)
    error = np.abs(gpu.illuminance - cpu)
    clear = edge == 0.0
    # Away from shadow edges: 1 % (or 1 lx for points that see almost no sky).
    assert np.all(error[clear] <= 0.01 * cpu[clear] + 1.0), (name, error[clear], cpu[clear])
    # Near edges: bounded by the contributions of the elements whose visibility changes there.
    assert np.all(error <= 0.01 * cpu + edge + 1.0), (name, error, edge)


def test_translated_courtyard_gives_same_probes(gl_context):
    scene = load_scene(f"{SAMPLES}/courtyard/scene.toml")
    points, normals = load_probe_points(scene, f"{SAMPLES}/courtyard/probes.csv")
    far = scene.translated([500_000.0, 5_000_000.0, 0.0])
    world_points = scene.points_from_local(points)
    far_points = far.points_to_local(world_points + np.array([500_000.0, 5_000_000.0, 0.0]))
    sky = uniform_sky(L, 10.0)
    values = []
    for s, p in ((scene, points), (far, far_points)):
        r = Renderer(gl_context, s)
        values.append(r.render_probes(p, normals, sky, None, RenderSettings(mode="float")).illuminance)
        r.release()
    np.testing.assert_allclose(values[1], values[0], rtol=5e-3, atol=1.0)


def test_sparse_probe_windows_equal_full_maps(gl_context):
    """A few probes: maps rasterised only in windows around the probes give exactly the full maps'
    values at the same resolution, and the finer default probe maps agree with the ray cast."""
    scene = load_scene(f"{SAMPLES}/atrium/scene.toml")
    points, normals = load_probe_points(scene, f"{SAMPLES}/atrium/probes.csv")
    sky = uniform_sky(L, 10.0)
    values = {}
    for label, settings in (("full", RenderSettings(mode="float", sparse_probe_limit=0)),
                            ("windows", RenderSettings(mode="float", probe_shadow_resolution=1024)),
                            ("windows, a draw each", RenderSettings(mode="float", probe_shadow_resolution=1024)),
                            ("fine", RenderSettings(mode="float"))):
        renderer = Renderer(gl_context, scene, settings)
        if label == "windows, a draw each":
            renderer.occluders.use_windowed = False      # as on a GL without storage blocks in vertex shaders
        try:
            result = renderer.render_probes(points, normals, sky, None, settings)
        finally:
            renderer.release()
        values[label] = result.illuminance
        if label == "fine":
            assert "rasterised only around" in result.plan.format()
    np.testing.assert_array_equal(values["windows"], values["full"])
    np.testing.assert_array_equal(values["windows, a draw each"], values["full"])
    cpu = cpu_sky_illuminance(scene, points, normals, sky.directions, sky.irradiance_vectors)
    assert np.abs(values["fine"] - cpu).max() <= np.abs(values["full"] - cpu).max() + 1e-6
    np.testing.assert_allclose(values["fine"], cpu, atol=0.002 * np.pi * L)


@pytest.mark.parametrize("delta", [5.0, 2.0])
def test_open_vertical_facade_under_the_cie_overcast_sky_is_the_closed_form(open_ground_renderer, delta):
    """E_v = ∫ L_z (1 + 2 cos θ)/3 · sin θ cos φ dΩ over the half dome in front = (2/3)(π/4 + 2/3) L_z."""
    from sky_models.discretisation import discretise_sky
    from sky_models.registry import create_sky_model

    _, renderer = open_ground_renderer
    model = create_sky_model("cie-overcast", zenith_luminance=1000.0)
    points = np.array([[0.0, 0.0, 1.0]] * 4)
    normals = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    result = renderer.render_probes(points, normals, discretise_sky(model, delta, delta), None,
                                    RenderSettings(mode="float"))
    np.testing.assert_allclose(result.illuminance, 1000.0 * (2.0 / 3.0) * (np.pi / 4.0 + 2.0 / 3.0), rtol=2e-4)


# A room lit through one window: 6 m × 4 m × 3 m inside, walls 0.25 m thick, the window 2 m wide
# from 0.9 m to 2.1 m in the south wall (y = −2 m inside, −2.25 m outside).
ROOM_HALF, ROOM_HEIGHT, WALL = (3.0, 2.0), 3.0, 0.25
WINDOW_HALF_WIDTH, SILL, HEAD = 1.0, 0.9, 2.1


def _room_with_window():
    from render.scene import scene_from_arrays
    from tests.support.meshes import box, merge

    (hx, hy), h, t, w = ROOM_HALF, ROOM_HEIGHT, WALL, WINDOW_HALF_WIDTH
    parts = [box((-hx - t, -hy - t, -t), (hx + t, hy + t, 0.0)), box((-hx - t, -hy - t, h), (hx + t, hy + t, h + t)),
             box((-hx - t, hy, 0.0), (hx + t, hy + t, h)),
             box((-hx - t, -hy, 0.0), (-hx, hy, h)), box((hx, -hy, 0.0), (hx + t, hy, h)),
             box((-hx - t, -hy - t, 0.0), (-w, -hy, h)), box((w, -hy - t, 0.0), (hx + t, -hy, h)),
             box((-w, -hy - t, 0.0), (w, -hy, SILL)), box((-w, -hy - t, HEAD), (w, -hy, h))]
    vertices, faces = merge(parts)
    return scene_from_arrays(vertices, faces, name="room with a window")


def _polygon_view(point: np.ndarray, polygon: np.ndarray, normal=(0.0, 0.0, 1.0)) -> float:
    """∫ cosθ dΩ [sr] of a planar polygon in front of a receiver at ``point`` with ``normal``:
    Lambert's contour integral, ½ Σ_edges (angle subtended by the edge) × (unit normal of its plane
    through the point)·n (Lambert, Photometria, 1760; Baum, Rushmeier & Winget, SIGGRAPH '89, eq. 3)."""
    v = polygon - point
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    total = 0.0
    for a, b in zip(v, np.roll(v, -1, axis=0)):
        c = np.cross(a, b)
        total += np.arccos(np.clip(a @ b, -1.0, 1.0)) * (c @ np.asarray(normal)) / np.linalg.norm(c)
    return abs(total) / 2.0


def _window_view(point: np.ndarray, normal=(0.0, 0.0, 1.0)) -> float:
    """∫ cosθ dΩ [sr] of the sky a receiver facing the window sees through it (the sky is the
    upper hemisphere: the opening above the receiver's height).

    The wall is a tunnel: what is seen is the inner opening cut by the outer one projected from
    the point onto the inner plane, the intersection of two axis-aligned rectangles.
    """
    inner, outer = -ROOM_HALF[1], -ROOM_HALF[1] - WALL
    k = (inner - point[1]) / (outer - point[1])            # outer plane → inner plane, seen from the point
    x0 = max(-WINDOW_HALF_WIDTH, point[0] + (-WINDOW_HALF_WIDTH - point[0]) * k)
    x1 = min(WINDOW_HALF_WIDTH, point[0] + (WINDOW_HALF_WIDTH - point[0]) * k)
    z0 = max(SILL, point[2] + (SILL - point[2]) * k, point[2])
    z1 = min(HEAD, point[2] + (HEAD - point[2]) * k)
    if x1 <= x0 or z1 <= z0:
        return 0.0
    return _polygon_view(point, np.array([[x0, inner, z0], [x1, inner, z0], [x1, inner, z1], [x0, inner, z1]]), normal)


def test_polygon_view_is_the_rectangle_view_of_the_courtyard_form():
    from render.validation.radiance_compare import rectangle_view

    point = np.array([1.0, 2.0, 0.0])
    square = np.array([[-10.0, -10.0, 3.0], [10.0, -10.0, 3.0], [10.0, 10.0, 3.0], [-10.0, 10.0, 3.0]])
    assert _polygon_view(point, square) == pytest.approx(rectangle_view(point[None, :2], 10.0, 10.0, 3.0)[0], rel=1e-12)


@pytest.mark.slow
def test_a_window_lit_room_matches_the_closed_form_at_its_hardest_points(gl_context):
    """Work-plane probes (0.8 m) in a room lit by one window in a thick wall, uniform sky, at the
    analysis default (Δ = 2°, two refinement levels, the children as the app makes them): within
    0.4 % on average and 1 % at worst of the closed-form view through the window (measured:
    0.2 %, 0.6 %). The probes near the window wall and the side walls see the sky as a narrow
    sliver between the window's jambs, lines of constant azimuth: sampling every element at its
    centre put all of a column on the same side of a jamb (mean 0.6 %, worst 1.2 % on these
    probes). Probes on the back wall just below the window's head, facing it, see the sky as a
    1–2° sliver at the horizon, under a nearly constant-altitude edge: within 3 % (children at
    their rings' middle zenith angle put it 11 % high)."""
    from app.settings import halved_skies
    from sky_models.discretisation import discretise_sky
    from sky_models.registry import create_sky_model

    xs, ys = (-2.75, -2.25, -1.5, -0.75, 0.0, 2.25, 2.75), (-1.75, -1.4, -1.0, 0.0, 1.0)
    back_wall = np.array([[0.0, ROOM_HALF[1] - 0.01, 2.0], [0.6, ROOM_HALF[1] - 0.01, 1.98]])
    points = np.vstack([[[x, y, 0.8] for y in ys for x in xs], back_wall])
    normals = np.vstack([np.tile([0.0, 0.0, 1.0], (len(points) - len(back_wall), 1)),
                         np.tile([0.0, -1.0, 0.0], (len(back_wall), 1))])
    expected = L * np.array([_window_view(p, n) for p, n in zip(points, normals)])
    model = create_sky_model("uniform", luminance=L)
    coarse, finer = discretise_sky(model, 2.0, 2.0), halved_skies(model, 2.0, 2.0, 4, 2)
    renderer = Renderer(gl_context, _room_with_window())
    try:
        values = renderer.render_probes(points, normals, coarse, None, RenderSettings(mode="float"), refined=finer).illuminance
    finally:
        renderer.release()
    plane = slice(0, len(points) - len(back_wall))
    lit = expected[plane] > 50.0                           # ≥ 0.5 % of the open sky's 10 000 lx
    assert lit.sum() >= 25
    relative = np.abs(values[plane][lit] / expected[plane][lit] - 1.0)
    assert relative.mean() < 0.004 and relative.max() < 0.01, (relative.mean(), relative.max())
    assert np.all(values[plane][~lit] < 60.0)
    assert np.all(expected[-len(back_wall):] > 10.0)
    np.testing.assert_allclose(values[-len(back_wall):], expected[-len(back_wall):], rtol=0.03)


@pytest.mark.slow
def test_a_lone_probe_sees_a_windows_strip_of_sky_behind_its_overhang(gl_context):
    """Behind the house's SE window, on the floor, the sky shows only as a strip 0.6° high between
    the inner sill and the overhang, crossing each 2° element it meets diagonally (a third of it):
    every element's sample and its neighbours' read hidden, and no parallel ray of an element's
    map passes the strip. Asked alone (maps a few centimetres wide), it read 15 % low; the blocker
    search now reaches its cone, and the refinement takes
    in the neighbours of what it finds. Reference: a 0.25° CPU ray cast of the same sky."""
    from sky_models.discretisation import discretise_sky
    from sky_models.registry import create_sky_model

    scene = load_scene(f"{SAMPLES}/house/scene.toml")
    point = scene.points_to_local(np.array([[2.4, -2.2, 0.01]]))
    normal = np.array([[0.0, 0.0, 1.0]])
    model = create_sky_model("cie", cie_type=12, zenith_luminance=8000.0, sun=SunPosition(35.0, 160.0))
    fine = discretise_sky(model, 0.25, 0.25, stratify_zenith=True)
    reference = cpu_sky_illuminance(scene, point, normal, fine.directions, fine.irradiance_vectors)
    levels = [discretise_sky(model, 2.0 / 2 ** k, 2.0 / 2 ** k, stratify_zenith=k > 0) for k in range(3)]
    renderer = Renderer(gl_context, scene)
    try:
        value = renderer.render_probes(point, normal, levels[0], None, RenderSettings(mode="float"),
                                       refined=levels[1:]).sky_illuminance
    finally:
        renderer.release()
    np.testing.assert_allclose(value, reference, rtol=0.03)   # measured −2.2 %; was −15 %


def test_a_refined_and_a_plain_request_on_one_renderer_keep_their_own_sums(gl_context):
    """The blocker search widens a refined request's maps, so its coarse sum differs from a plain
    request's: neither may reuse the other's kept sum, in either order (the app's probe renderer
    serves both as the refinement setting changes)."""
    from sky_models.discretisation import discretise_sky
    from sky_models.registry import create_sky_model

    scene = load_scene(f"{SAMPLES}/house/scene.toml")
    point = scene.points_to_local(np.array([[2.4, -2.2, 0.01]]))
    normal = np.array([[0.0, 0.0, 1.0]])
    model = create_sky_model("cie", cie_type=12, zenith_luminance=8000.0, sun=SunPosition(35.0, 160.0))
    coarse, child = discretise_sky(model, 5.0, 5.0), discretise_sky(model, 2.5, 2.5, stratify_zenith=True)
    settings = RenderSettings(mode="float")

    def fresh(refined):
        renderer = Renderer(gl_context, scene)
        try:
            return renderer.render_probes(point, normal, coarse, None, settings, refined=refined).sky_illuminance
        finally:
            renderer.release()

    alone = {"plain": fresh(None), "refined": fresh([child])}
    assert not np.allclose(alone["plain"], alone["refined"])   # the case is one where they differ
    renderer = Renderer(gl_context, scene)
    try:
        for order in (("refined", "plain"), ("plain", "refined")):
            renderer.invalidate_visibility()
            for name in order:
                value = renderer.render_probes(point, normal, coarse, None, settings,
                                               refined=[child] if name == "refined" else None).sky_illuminance
                np.testing.assert_allclose(value, alone[name], rtol=1e-6, err_msg=f"{name} after {order[0]}")
    finally:
        renderer.release()
