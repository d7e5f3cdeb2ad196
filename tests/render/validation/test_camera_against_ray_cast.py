"""The camera image against the CPU ray cast, pixel by pixel, where the sky or the sun is blocked
(issue 23, item 8).

``Renderer.render_image`` of each sample scene's own camera (160 × 120, default settings: bits
accumulation, 1024² sky maps, a 2048² sun map) under a CIE clear sky (S 011 type 12, 10 000 lx
diffuse horizontal) cut into 5° elements, with a direct sun of 80 000 lx at the sky's sun
position. The reference is render/validation/cpu_reference.py's ray cast (trimesh/Embree, nothing
shared with the GPU path) at each sampled pixel's own position and normal (``result.positions``,
``result.normals``: the G-buffer's receiver) with the SAME sky elements (directions and irradiance
vectors), so that only visibility is compared, not the discretisation of the sky.

Pixels are drawn with a seeded generator, so the sample and the measured numbers are fixed.
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from render.gpu.context import ensure_current
from render.gpu.renderer import Renderer
from render.scene import load_scene
from render.validation.cpu_reference import cpu_sky_illuminance, cpu_sun_illuminance, visible
from sky_models.discretisation import discretise_sky
from sky_models.registry import create_sky_model
from sky_models.sun import Sun, SunPosition

SAMPLES = "sample_scenes"
WIDTH, HEIGHT = 160, 120
DELTA_DEG = 5.0
DIFFUSE_LX = 10000.0
SUN_LX = 80000.0
#: Per scene: a sun (altitude, azimuth [°]) whose shadows fall in the default camera's view (the
#: courtyard's blocks on the courtyard floor and the ground east of them; the house's overhang on
#: its south wall and the house on the ground), and the RNG seed of the pixel sample.
CASES = {"courtyard": ((25.0, 240.0), 2301), "house": ((30.0, 220.0), 2302)}

#: Sky: candidate pixels drawn, and the shadowed ones among them that are compared.
SKY_CANDIDATES = 2500
SKY_COMPARED = 400
#: "Shadowed": the ray cast's or the render's sky illuminance below this share of the
#: unobstructed value for the pixel's normal.
SHADOWED_BELOW = 0.95
#: Bounds on |E_sky,GPU − E_sky,CPU| over the compared pixels [lx] (see the sky test's docstring).
SKY_MEDIAN_BOUND_LX = 1.0
SKY_P90_BOUND_LX = 25.0
SKY_MEAN_BOUND_LX = 8.0

#: Sun: pixels drawn from those the ray cast finds sunlit, and as many from those it finds shaded.
SUN_PER_CLASS = 300
#: Only pixels facing the sun at least this much (cos of the incidence angle): at grazing
#: incidence a texel's footprint on the surface grows as 1/cos.
SUN_MIN_COS = 0.2
#: A pixel is "away from the shadow edge" when its ray-cast sun visibility is the same at 8 points
#: this many sun-map texels around it in its own plane, stretched by 1/cos(incidence).
EDGE_TEXELS = 2.0
SUN_AGREEMENT = 0.99


@pytest.fixture(scope="module", params=sorted(CASES))
def view(request, gl_context):
    """One render per scene: the result, its sky elements and sun, and the sun map's texel [m]."""
    name = request.param
    (altitude, azimuth), seed = CASES[name]
    ensure_current(gl_context)
    scene = load_scene(f"{SAMPLES}/{name}/scene.toml")
    position = SunPosition(altitude, azimuth)
    sky = discretise_sky(create_sky_model("cie", sun=position, cie_type=12, diffuse_illuminance=DIFFUSE_LX),
                         DELTA_DEG, DELTA_DEG)
    sun = Sun(position, SUN_LX)
    renderer = Renderer(gl_context, scene)
    try:
        result = renderer.render_image(scene.camera, WIDTH, HEIGHT, sky, sun)
        # the last visibility pass is the sun's (Renderer.run: sky, then sun)
        sun_texel = renderer.last_max_texel_size
    finally:
        renderer.release()
    hit = np.flatnonzero(result.mask.ravel())
    normals = result.normals.reshape(-1, 3)[hit].astype(np.float64)
    return SimpleNamespace(name=name, scene=scene, sky=sky, sun=sun, result=result, sun_texel=sun_texel, seed=seed,
                           hit=hit, points=result.positions.reshape(-1, 3)[hit].astype(np.float64),
                           normals=normals / np.linalg.norm(normals, axis=1, keepdims=True))


def test_sky_in_shadowed_pixels_matches_the_ray_cast(ctx, view):
    """Sky illuminance at 400 pixels whose sky is partly blocked agrees with the ray cast of the
    same elements: median |error| ≤ 1 lx, 90th percentile ≤ 25 lx, mean ≤ 8 lx (0.01 %, 0.25 %
    and 0.08 % of the 10 000 lx unobstructed horizontal illuminance).

    Selection: 2500 pixels drawn (seeded) from those that hit geometry; kept where the ray cast's
    OR the render's value is below 95 % of the unobstructed value Σ max(0, n·V_k) for the pixel's
    normal (either side may be the one in error), the first 400 compared. No pixel is excluded
    near an edge: the statistics carry the edges.

    Discretisation argument: with the same elements the two differ only where an element's shadow
    edge passes within about a texel of the pixel (1024² maps fitted to the view: texels up to
    5.5 cm over the courtyard, 1.1 cm over the house, ``Renderer.last_max_texel_size`` of a sky-only
    render), and there by that element's n·V_k (|V_k| up to 156 lx for this sky's 5° elements, next
    to the sun; the worst pixels measured, 91–131 lx, are single elements). Most shadowed pixels
    are not that near any element's edge, so the median is ~0.

    Measured (llvmpipe), with the test's sample: courtyard median 0.01 lx, p90 15.6 lx, mean
    4.2 lx, worst 91 lx; house median 0.01 lx, p90 9.9 lx, mean 4.1 lx, worst 91 lx (other seeds:
    p90 9–15 lx, mean 3.2–4.4 lx, worst up to 131 lx). The render is biased towards seeing the sky
    (signed mean +3.9 lx courtyard, +1.9 lx house; of the pixels differing by > 1 lx, ~5:1 and ~2:1
    are brighter): the
    receivers' normal offset and depth bias (0.5 texel each) lift them towards the lit side of an
    edge. The bounds hold the measured values with a margin of ≥ 1.6× (p90) and ≥ 1.8× (mean).
    They fail with 256² sky maps (median 6.7 / 5.8 lx, p90 46 / 44 lx, mean 16.6 / 15.9 lx;
    courtyard / house) and with a normal offset of 2 texels (median 4.4 / 3.0 lx, p90 46 / 41 lx,
    mean 13.4 / 13.1 lx); compared with the unobstructed value instead of the ray cast the median error is
    ~1200 lx.
    """
    scene, sky, result = view.scene, view.sky, view.result
    rng = np.random.default_rng(view.seed)
    pool = rng.permutation(len(view.hit))[:SKY_CANDIDATES]
    points, normals = view.points[pool], view.normals[pool]
    cpu = cpu_sky_illuminance(scene, points, normals, sky.directions, sky.irradiance_vectors)
    gpu = result.sky_illuminance.ravel()[view.hit[pool]].astype(np.float64)
    free = sky.illuminance(normals)
    shadowed = np.flatnonzero((cpu < SHADOWED_BELOW * free) | (gpu < SHADOWED_BELOW * free))
    assert len(shadowed) >= SKY_COMPARED, (view.name, len(shadowed))
    chosen = shadowed[:SKY_COMPARED]
    error = np.abs(gpu[chosen] - cpu[chosen])
    summary = (f"{view.name}: median {np.median(error):.2f} lx, p90 {np.percentile(error, 90):.2f} lx, "
               f"mean {error.mean():.2f} lx, worst {error.max():.1f} lx, signed mean "
               f"{np.mean(gpu[chosen] - cpu[chosen]):+.2f} lx over {len(chosen)} shadowed pixels")
    assert np.median(error) <= SKY_MEDIAN_BOUND_LX, summary
    assert np.percentile(error, 90) <= SKY_P90_BOUND_LX, summary
    assert error.mean() <= SKY_MEAN_BOUND_LX, summary
    # they are shadowed: the ray cast sees well below the open sky at most of them
    assert np.median(cpu[chosen] / free[chosen]) < 0.9, summary


def _edge_free(scene, points, normals, sun_direction, lit, radius):
    """True where the ray-cast sun visibility at 8 points ``radius`` [m] (per point) around each
    point, in the plane of its normal, equals ``lit`` (the visibility at the point)."""
    helper = np.where(np.abs(normals[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    a = np.cross(normals, helper)
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b = np.cross(normals, a)
    same = np.ones(len(points), dtype=bool)
    for angle in np.radians(np.arange(0.0, 360.0, 45.0)):
        moved = points + radius[:, None] * (np.cos(angle) * a + np.sin(angle) * b)
        same &= visible(scene, moved + 1e-4 * normals, np.broadcast_to(sun_direction, moved.shape)) == lit
    return same


def test_sun_shadow_classification_matches_the_ray_cast(ctx, view):
    """Sunlit or in the sun's shadow: the render and the ray cast agree at ≥ 99 % of pixels away
    from a shadow edge, with 300 ray-cast-lit and 300 ray-cast-shaded pixels drawn; where both say
    lit, the render's value is E_dn · n·s.

    Selection: pixels facing the sun with n·s ≥ 0.2 (at grazing incidence a texel's footprint
    grows as 1/(n·s)); one ray each (``visible``) splits them into lit and shaded, 300 of each are
    drawn (seeded). A pixel is kept when the ray cast gives the same visibility at 8 points
    2 texels / (n·s) around it in its own plane (the sun map's texel t from the render,
    ``Renderer.last_max_texel_size``: 2.7 cm over the courtyard, 0.55 cm over the house; checked
    below the bound a 2048² map over the scene's bounding box can have, diagonal / 2048): within
    that reach a hard edge may fall on either side of a texel's sample and of the normal offset.
    The render calls a pixel lit where its sun illuminance exceeds half of E_dn · n·s.

    Measured: 100 % agreement over the kept pixels in both scenes (595 of 600 kept in each:
    courtyard 300 lit + 295 shaded, house the same), and 99.8 % (courtyard: one edge pixel) and
    100 % (house) over all 600 drawn; lit values match E_dn · n·s to 3e-8 (float32), bound 1e-5.
    It fails with the ray cast's sun 10° round in azimuth (agreement 92.5 % courtyard, 90.1 %
    house) and where the render's shadow test is dropped (every facing pixel lit: 50 %).
    """
    scene, result = view.scene, view.result
    s = view.sun.position.direction
    bound = np.linalg.norm(np.ptp(scene.vertices, axis=0)) / 2048
    assert 0.0 < view.sun_texel <= bound, (view.sun_texel, bound)
    cos = view.normals @ s
    facing = np.flatnonzero(cos >= SUN_MIN_COS)
    lit_all = visible(scene, view.points[facing] + 1e-4 * view.normals[facing], np.broadcast_to(s, (len(facing), 3)))
    rng = np.random.default_rng(view.seed + 1)
    lit_pick, shaded_pick = (rng.permutation(facing[which])[:SUN_PER_CLASS] for which in (lit_all, ~lit_all))
    assert len(lit_pick) == len(shaded_pick) == SUN_PER_CLASS, (view.name, len(lit_pick), len(shaded_pick))
    chosen = np.concatenate([lit_pick, shaded_pick])
    points, normals, cos = view.points[chosen], view.normals[chosen], cos[chosen]
    cpu = cpu_sun_illuminance(scene, points, normals, s, SUN_LX)
    cpu_lit = cpu > 0.0
    assert cpu_lit.sum() == SUN_PER_CLASS   # the same rays as the split above
    kept = _edge_free(scene, points, normals, s, cpu_lit, EDGE_TEXELS * view.sun_texel / cos)
    gpu = result.sun_illuminance.ravel()[view.hit[chosen]].astype(np.float64)
    gpu_lit = gpu > 0.5 * SUN_LX * cos
    agree = gpu_lit == cpu_lit
    summary = (f"{view.name}: agree {agree[kept].mean():.4f} over {kept.sum()} kept ({(kept & cpu_lit).sum()} lit, "
               f"{(kept & ~cpu_lit).sum()} shaded); {agree.mean():.4f} over all {len(chosen)}")
    assert (kept & cpu_lit).sum() >= 0.8 * SUN_PER_CLASS and (kept & ~cpu_lit).sum() >= 0.5 * SUN_PER_CLASS, summary
    assert agree[kept].mean() >= SUN_AGREEMENT, summary
    both = kept & cpu_lit & gpu_lit
    np.testing.assert_allclose(gpu[both], cpu[both], rtol=1e-5, err_msg=summary)
