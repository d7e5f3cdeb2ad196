"""Edge refinement of probes (render/gpu/refinement.py) on the real GL stack: equal to the finer
renders it stands for, its windows equal to whole maps, its pair limit, its kept correction, and
the blocker search that finds partly seen elements."""
from __future__ import annotations

import numpy as np
import pytest

from render.gpu.renderer import Renderer, RenderSettings
from render.scene import load_scene
from render.validation.cpu_reference import cpu_sky_illuminance
from sky_models.errors import InputError
from sky_models.sun import SunPosition
from tests.support.probes import courtyard_probes, courtyard_sensors

SAMPLES = "sample_scenes"
L = 10000.0 / np.pi  # cd/m²: unobstructed horizontal illuminance 10 000 lx


@pytest.mark.parametrize("probes, levels", [("sparse", 1), ("dense", 1), ("sparse", 2), ("dense", 2)])
@pytest.mark.slow
def test_edge_refinement_of_every_element_is_the_half_size_render(gl_context, monkeypatch, probes, levels):
    """With every element marked, the refined probes equal a render at Δ/2 (two levels: Δ/4): the
    children, their maps (rasterised only around the probes that need them) and the correction
    are right whatever the edge test picks, for a few probes and for more than the sparse limit.
    The windows are drawn one by one: all in one instanced draw they round a few depths otherwise
    (``test_windows_of_the_refined_pairs_equal_whole_tiles`` bounds that)."""
    import render.gpu.refinement as refinement_module
    from sky_models.discretisation import discretise_sky
    from sky_models.registry import create_sky_model

    scene, points, normals = courtyard_probes() if probes == "sparse" else courtyard_sensors()
    assert (len(points) <= RenderSettings().sparse_probe_limit) == (probes == "sparse")
    model = create_sky_model("cie", cie_type=12, zenith_luminance=3000.0, sun=SunPosition(35.0, 135.0))
    coarse = discretise_sky(model, 10.0, 10.0)
    finer = [discretise_sky(model, 10.0 / 2 ** level, 10.0 / 2 ** level) for level in range(1, levels + 1)]
    renderer = Renderer(gl_context, scene)
    renderer.occluders.use_windowed = False
    try:
        monkeypatch.setattr(refinement_module, "partial_view_elements", lambda state, dilation=1: np.ones_like(state))
        # the children at the maps' own resolution (not raised to refine_shadow_resolution): the
        # Δ/2 render's
        same = RenderSettings(mode="float", refine_shadow_resolution=16)
        refined = renderer.render_probes(points, normals, coarse, None, same, refined=finer)
        half = renderer.render_probes(points, normals, finer[-1], None, same)
    finally:
        renderer.release()
    np.testing.assert_allclose(refined.illuminance, half.illuminance, rtol=1e-5, atol=1e-3)
    assert "edge refinement" in refined.plan.format()
    assert ("2 levels deep" in refined.plan.format()) == (levels == 2)


@pytest.mark.parametrize("probes", ["sparse", "dense"])
@pytest.mark.slow
def test_windows_of_the_refined_pairs_equal_whole_tiles(gl_context, monkeypatch, probes):
    """A random half of the pairs marked: each child's map drawn only around the probes that
    refine its parent gives exactly what whole tiles give (no probe reads another's stale texels,
    and each child's probe list is its own)."""
    import render.gpu.refinement as refinement_module
    import render.gpu.visibility as visibility_module
    from sky_models.discretisation import discretise_sky
    from sky_models.registry import create_sky_model

    scene, points, normals = courtyard_probes() if probes == "sparse" else courtyard_sensors()
    model = create_sky_model("cie", cie_type=12, zenith_luminance=3000.0, sun=SunPosition(35.0, 135.0))
    coarse, fine = discretise_sky(model, 10.0, 10.0), discretise_sky(model, 5.0, 5.0)
    marks = {}

    def random_marks(state, dilation=1):
        if state.shape not in marks:
            marks[state.shape] = np.random.default_rng(7).random(state.shape) < 0.5
        return marks[state.shape].copy()

    monkeypatch.setattr(refinement_module, "partial_view_elements", random_marks)
    values = {}
    for label, limit, instanced in (("windows", float("inf"), True), ("windows, a draw each", float("inf"), False),
                                    ("tiles", 0.0, False)):
        monkeypatch.setattr(visibility_module, "window_limit", lambda triangles, resolution, limit=limit: limit)
        renderer = Renderer(gl_context, scene)
        if not instanced:
            renderer.occluders.use_windowed = False      # as on a GL without storage blocks in vertex shaders
        try:
            result = renderer.render_probes(points, normals, coarse, None, RenderSettings(
                mode="float", shadow_resolution=512, probe_shadow_resolution=512), refined=fine)
        finally:
            renderer.release()
        values[label] = result.illuminance
        assert "edge refinement" in result.plan.format()
    # A scissored draw per window keeps the tile's triangles: exactly the whole tiles' depths.
    np.testing.assert_array_equal(values["windows, a draw each"], values["tiles"])
    # All windows in one draw clip the triangles to each window: the same surfaces, their depths
    # rounded from other vertices. A receiver whose lookup ties with a surface to the last bit may
    # then see one child element differently, never more (a stale texel would cost far more).
    differs = values["windows"] != values["tiles"]
    assert differs.mean() <= 0.03, np.flatnonzero(differs)
    largest_child = float(np.linalg.norm(fine.irradiance_vectors, axis=1).max())
    assert np.abs(values["windows"] - values["tiles"]).max() <= largest_child


def test_refinement_is_left_out_when_the_visibility_is_not_kept(courtyard):
    """Visibility too large to keep (streamed): nothing to refine from; the plan says so."""
    from sky_models.discretisation import discretise_sky
    from sky_models.registry import create_sky_model

    _, renderer = courtyard
    _, points, normals = courtyard_sensors()
    model = create_sky_model("cie-overcast", diffuse_illuminance=10000.0)
    coarse, fine = discretise_sky(model, 10.0, 10.0), discretise_sky(model, 5.0, 5.0)
    small = RenderSettings(mode="float", visibility_cache_bytes=1024)
    plain = renderer.render_probes(points, normals, coarse, None, small)
    result = renderer.render_probes(points, normals, coarse, None, small, refined=fine)
    assert "exceeds visibility_cache_bytes" in result.plan.format()
    np.testing.assert_array_equal(result.illuminance, plain.illuminance)


def test_two_level_refinement_equals_an_independent_sum_over_whole_maps(gl_context, monkeypatch):
    """Random first-level marks, the real second-level marks: the correction equals one formed here
    from every element's visibility at Δ, Δ/2 and Δ/4 (whole maps, no windows, no pairs), with this
    test's own neighbour test and child layout (child (2i+a, 2j+b) of parent (i, j))."""
    import render.gpu.refinement as refinement_module
    from render.gpu.refinement import EDGE_DILATION, element_grid
    from sky_models.discretisation import discretise_sky
    from sky_models.registry import create_sky_model

    scene, points, normals = courtyard_probes()
    count = len(points)
    model = create_sky_model("cie", cie_type=12, zenith_luminance=3000.0, sun=SunPosition(35.0, 135.0))
    skies = [discretise_sky(model, d, d) for d in (10.0, 5.0, 2.5)]
    grids = [element_grid(sky) for sky in skies]
    first_marks = np.random.default_rng(3).random((count,) + grids[0].shape) < 0.3
    real = refinement_module.partial_view_elements

    def marks(state, dilation=EDGE_DILATION):
        return first_marks[:len(state)].copy() if state.shape[1:] == grids[0].shape else real(state, dilation)

    monkeypatch.setattr(refinement_module, "partial_view_elements", marks)
    # the first level's marks are these alone: a zero cone gives the blocker search nothing to find
    monkeypatch.setattr(refinement_module, "element_spread", lambda sky: np.zeros(len(sky.directions)))
    settings = RenderSettings(mode="float")
    renderer = Renderer(gl_context, scene)
    try:
        plain = renderer.render_probes(points, normals, skies[0], None, settings).sky_illuminance
        refined = renderer.render_probes(points, normals, skies[0], None, settings, refined=skies[1:]).sky_illuminance
        receivers = renderer.prepare_probes(points, normals, settings)
        visible = []
        resolution = settings.map_resolution(settings.shadow_resolution, True)
        for level, sky in enumerate(skies):   # every element's H at the probes, from whole maps (children finer)
            d = np.asarray(sky.directions, float)
            vis, _ = renderer.visibility.compute(
                d, np.ones(len(d), bool), receivers,
                resolution if level == 0 else max(resolution, settings.refine_shadow_resolution), settings,
                None, None, None)
            visible.append(vis.at_probes(len(d), count, receivers.texels))
            vis.release()
    finally:
        renderer.release()

    def differs(state):      # 4-neighbour state change, azimuth wraps
        out = (state != np.roll(state, 1, axis=2)) | (state != np.roll(state, -1, axis=2))
        out[:, 1:] |= state[:, 1:] != state[:, :-1]
        out[:, :-1] |= state[:, :-1] != state[:, 1:]
        return out

    dots = [normals @ np.asarray(sky.irradiance_vectors, float).T for sky in skies]
    state = [visible[level][:, grids[level]] & (dots[level][:, grids[level]] > 0.0) for level in range(3)]
    terms = [(visible[level] * np.maximum(0.0, dots[level]))[:, grids[level]] for level in range(3)]

    def children_sum(fine):  # (P, 2Nθ, 2Nφ) → (P, Nθ, Nφ): the four children of each parent
        return fine[:, 0::2, 0::2] + fine[:, 0::2, 1::2] + fine[:, 1::2, 0::2] + fine[:, 1::2, 1::2]

    drawn = first_marks.repeat(2, axis=1).repeat(2, axis=2)
    second_state = np.where(drawn, state[1], state[0].repeat(2, axis=1).repeat(2, axis=2))
    second_marks = differs(second_state) & drawn
    expected = (first_marks * (children_sum(terms[1]) - terms[0])).sum(axis=(1, 2)) \
        + (second_marks * (children_sum(terms[2]) - terms[1])).sum(axis=(1, 2))
    assert second_marks.any()
    np.testing.assert_allclose(refined - plain, expected, rtol=1e-6, atol=1e-3)


def test_a_second_level_too_large_to_keep_leaves_the_first(gl_context, monkeypatch):
    """The children's visibility of level 2 does not fit visibility_cache_bytes, level 1's does:
    level 1 stands (everything marked: the Δ/2 render) and the plan says level 2 was left out."""
    import render.gpu.refinement as refinement_module
    from sky_models.discretisation import discretise_sky
    from sky_models.registry import create_sky_model

    scene, points, normals = courtyard_probes()
    model = create_sky_model("cie-overcast", diffuse_illuminance=10000.0)
    skies = [discretise_sky(model, d, d) for d in (10.0, 5.0, 2.5)]   # 648, 2592, 10368 elements
    monkeypatch.setattr(refinement_module, "partial_view_elements", lambda state, dilation=1: np.ones_like(state))
    # 100 words per probe: the 648 and the 2592 elements' bits fit (21 and 81 words), 10368 do not (324)
    small = RenderSettings(mode="float", visibility_cache_bytes=4 * len(points) * 100, refine_shadow_resolution=16)
    renderer = Renderer(gl_context, scene)
    try:
        refined = renderer.render_probes(points, normals, skies[0], None, small, refined=skies[1:])
        half = renderer.render_probes(points, normals, skies[1], None, small)
    finally:
        renderer.release()
    assert "level 2 and deeper left out" in refined.plan.format()
    np.testing.assert_allclose(refined.illuminance, half.illuminance, rtol=1e-5, atol=1e-3)


@pytest.mark.slow
def test_refinement_over_the_pair_limit_refines_the_likeliest_pairs_first(gl_context, monkeypatch):
    """Past REFINE_PAIR_LIMIT the pairs likeliest to be wrong are refined first: the plan says so,
    and against a 1° CPU ray cast on the house's 1 m work plane grid a quarter of the pairs chosen
    by ``likeliest_pairs`` removes most of what all of them remove, far more than a random quarter
    (measured: 76 %; random quarters 19, 7 and 35 %). A random ranking fails this test."""
    import render.gpu.refinement as refinement_module
    from render.analysis.placement import work_plane_grid
    from sky_models.discretisation import discretise_sky
    from sky_models.registry import create_sky_model

    scene = load_scene(f"{SAMPLES}/house/scene.toml")
    grid = work_plane_grid(scene, 0.85, 1.0)
    points, normals = grid.points, grid.normals
    model = create_sky_model("cie-overcast", diffuse_illuminance=10000.0)
    reference_sky = discretise_sky(model, 1.0, 1.0)
    reference = cpu_sky_illuminance(scene, points, normals, reference_sky.directions, reference_sky.irradiance_vectors)
    coarse, fine = discretise_sky(model, 5.0, 5.0), discretise_sky(model, 2.5, 2.5)
    settings = RenderSettings(mode="float")
    ranked = refinement_module.likeliest_pairs
    renderer = Renderer(gl_context, scene)
    try:
        plain = renderer.render_probes(points, normals, coarse, None, settings).illuminance
        full = renderer.render_probes(points, normals, coarse, None, settings, refined=fine)
        pairs = int(full.plan.format().split(" probe × element pairs")[0].split()[-1])
        monkeypatch.setattr(refinement_module, "REFINE_PAIR_LIMIT", pairs // 4)
        limited = {}
        for label, choose in [("ranked", ranked)] + [
                (f"random {seed}", lambda weight, core, limit, rng=np.random.default_rng(seed):
                    np.sort(rng.choice(len(weight), limit, replace=False))) for seed in (1, 2)]:
            monkeypatch.setattr(refinement_module, "likeliest_pairs", choose)
            renderer.invalidate_visibility()          # the kept correction is the last ranking's
            limited[label] = renderer.render_probes(points, normals, coarse, None, settings, refined=fine)
    finally:
        renderer.release()
    assert f"the {pairs // 4} of {pairs} pairs likeliest to change" in limited["ranked"].plan.format()
    lit = reference > 100.0

    def error(values):
        return np.mean(np.abs(values[lit] / reference[lit] - 1.0))

    removed = {label: (error(plain) - error(result.illuminance)) / (error(plain) - error(full.illuminance))
               for label, result in limited.items()}
    assert error(full.illuminance) < error(limited["ranked"].illuminance) < error(plain), removed
    assert removed["ranked"] > 0.6, removed
    assert removed["ranked"] > max(removed["random 1"], removed["random 2"]) + 0.25, removed


@pytest.mark.slow
def test_edge_refinement_comes_close_to_the_finer_renders(gl_context):
    """5° probes in the courtyard against a 0.5° CPU ray cast: refining the elements a probe may see
    partly removes most of the coarse error, about as a 2.5° render does; a second level (the
    children still on an edge, at 1.25°) about as a 1.25° render does."""
    from sky_models.discretisation import discretise_sky
    from sky_models.registry import create_sky_model

    scene, points, normals = courtyard_probes()
    model = create_sky_model("cie-overcast", diffuse_illuminance=10000.0)
    reference_sky = discretise_sky(model, 0.5, 0.5)
    reference = cpu_sky_illuminance(scene, points, normals, reference_sky.directions, reference_sky.irradiance_vectors)
    coarse, fine, finer = (discretise_sky(model, d, d) for d in (5.0, 2.5, 1.25))
    float_mode = RenderSettings(mode="float")
    renderer = Renderer(gl_context, scene)
    try:
        values = {"plain": renderer.render_probes(points, normals, coarse, None, float_mode).illuminance,
                  "one level": renderer.render_probes(points, normals, coarse, None, float_mode, refined=fine).illuminance,
                  "two levels": renderer.render_probes(points, normals, coarse, None, float_mode,
                                                       refined=[fine, finer]).illuminance,
                  "2.5°": renderer.render_probes(points, normals, fine, None, float_mode).illuminance,
                  "1.25°": renderer.render_probes(points, normals, finer, None, float_mode).illuminance}
    finally:
        renderer.release()
    lit = reference > 100.0
    error = {name: np.mean(np.abs(v[lit] / reference[lit] - 1.0)) for name, v in values.items()}
    assert error["one level"] < 0.6 * error["plain"], error
    assert error["one level"] < 1.5 * error["2.5°"] + 1e-3, error
    assert error["two levels"] < error["one level"], error
    assert error["two levels"] < 1.5 * error["1.25°"] + 1e-3, error


def test_refinement_needs_half_size_elements():
    from render.gpu.refinement import nested_children
    from sky_models.discretisation import discretise_sky
    from sky_models.registry import create_sky_model

    model = create_sky_model("uniform", luminance=1000.0)
    with pytest.raises(InputError, match="Δθ/2 × Δφ/2"):
        nested_children(discretise_sky(model, 10.0, 10.0), discretise_sky(model, 2.0, 2.0))


def test_children_lie_inside_their_parents():
    from render.gpu.refinement import nested_children
    from sky_models.discretisation import discretise_sky
    from sky_models.registry import create_sky_model

    model = create_sky_model("uniform", luminance=1000.0)
    coarse, fine = discretise_sky(model, 10.0, 5.0), discretise_sky(model, 5.0, 2.5)
    children = nested_children(coarse, fine)
    assert sorted(children.ravel()) == list(range(len(fine.directions)))
    for bounds in ("theta_bounds", "phi_bounds"):
        parent, child = np.asarray(getattr(coarse, bounds)), np.asarray(getattr(fine, bounds))[children]
        assert np.all(child[..., 0] >= parent[:, None, 0] - 1e-12) and np.all(child[..., 1] <= parent[:, None, 1] + 1e-12)


def test_partial_view_elements_marks_both_sides_of_a_change_and_grows():
    from render.gpu.refinement import partial_view_elements

    state = np.zeros((1, 6, 12), dtype=bool)
    state[0, :3, :] = True                              # visible above ring 3 all around
    state[0, 4, 11] = True                               # one visible element across the azimuth seam
    plain = partial_view_elements(state, dilation=0)[0]
    assert plain[2].all() and plain[3].all() and not plain[0].any() and not plain[1].any()
    assert plain[4, 11] and plain[4, 0] and plain[4, 10] and plain[5, 11] and not plain[5, 5]
    grown = partial_view_elements(state, dilation=1)[0]
    assert grown[1].all() and grown[5, 0] and not grown[0].any()


def test_refinement_is_kept_for_a_sun_change_and_counts_its_maps(gl_context):
    from sky_models.discretisation import discretise_sky
    from sky_models.registry import create_sky_model
    from sky_models.sun import Sun

    scene, points, normals = courtyard_probes()
    model = create_sky_model("cie-overcast", diffuse_illuminance=10000.0)
    coarse, fine = discretise_sky(model, 10.0, 10.0), discretise_sky(model, 5.0, 5.0)
    renderer = Renderer(gl_context, scene)
    try:
        first = renderer.render_probes(points, normals, coarse, Sun(SunPosition(40.0, 180.0), 50000.0),
                                       RenderSettings(mode="float"), refined=fine)
        second = renderer.render_probes(points, normals, coarse, Sun(SunPosition(45.0, 180.0), 50000.0),
                                        RenderSettings(mode="float"), refined=fine)
    finally:
        renderer.release()
    assert first.stats.shadow_maps_drawn > 100             # the sky's, the sun's and the children's
    assert second.stats.shadow_maps_drawn == 1             # the new sun map only
    np.testing.assert_array_equal(first.sky_illuminance, second.sky_illuminance)
    assert "correction reused" in second.plan.format()


def _closed_hall_with_roof_hole(hole_y: float):
    """A 40 m × 40 m hall, walls and roof (0.02 m thick, at 5 m) closed but for a 1 m × 0.15 m hole."""
    from render.scene import scene_from_arrays
    from tests.support.meshes import box, merge

    top, t, a = 5.0, 0.02, 20.0
    hy0, hy1 = hole_y - 0.075, hole_y + 0.075
    parts = [box((-a - 0.2, -a - 0.2, -0.02), (a + 0.2, a + 0.2, 0.0)),                # floor
             box((-a - 0.2, -a - 0.2, 0.0), (-a, a + 0.2, top)), box((a, -a - 0.2, 0.0), (a + 0.2, a + 0.2, top)),
             box((-a, -a - 0.2, 0.0), (a, -a, top)), box((-a, a, 0.0), (a, a + 0.2, top)),
             box((-a - 0.2, -a - 0.2, top), (a + 0.2, hy0, top + t)), box((-a - 0.2, hy1, top), (a + 0.2, a + 0.2, top + t)),
             box((-a - 0.2, hy0, top), (-0.5, hy1, top + t)), box((0.5, hy0, top), (a + 0.2, hy1, top + t))]
    vertices, faces = merge(parts)
    return scene_from_arrays(vertices, faces, name="roof hole")


def _open_ground_with_beam(beam: bool = True):
    """Open ground, a 0.5 m high wall 20 m away, and a 0.5 m × 0.1 m beam 2 m up, 0.93 m off the
    probe's vertical."""
    from render.scene import scene_from_arrays
    from tests.support.meshes import box, merge

    ground = (np.array([[-30, -30, 0], [30, -30, 0], [30, 30, 0], [-30, 30, 0]], float), np.array([[0, 1, 2], [0, 2, 3]]))
    parts = [ground, box((20.0, -10.0, 0.0), (20.3, 10.0, 0.5))]
    if beam:
        parts.append(box((-0.25, 0.883, 2.0), (0.25, 0.983, 2.05)))
    vertices, faces = merge(parts)
    return scene_from_arrays(vertices, faces, name="beam")


@pytest.mark.parametrize("sampling", ["centres", "stratified"])
@pytest.mark.parametrize("case", ["hole", "beam"])
def test_blocker_search_finds_apertures_and_obstacles_between_element_centres(gl_context, monkeypatch, case, sampling):
    """Any one direction per element leaves gaps between the elements' samples; the case is built
    in the gaps of centre sampling. A 0.15 m roof hole 30° from the zenith seen through 5° elements
    lies between ring centres (27.5°, 32.5°): every element's centre and its neighbours' read
    hidden, so the state test refines nothing and the probe reads 0 lx. A 0.1 m beam seen 23–27°
    from the zenith is missed the same way on open ground. The blocker search in each element's
    map (at Δ and at Δ/2) finds both: two levels of refinement (1.25°: binary children across a
    1.6° hole) come within 40 % of what the hole lets in (the beam takes away) by a 0.25° CPU ray
    cast; with the search's cone set to zero, refinement leaves most of it missed. With the app's
    stratified samples the search's result is as good."""
    import render.gpu.refinement as refinement_module
    import sky_models.discretisation as discretisation
    from sky_models.discretisation import discretise_sky
    from sky_models.registry import create_sky_model

    reference_sky = discretise_sky(create_sky_model("uniform", luminance=L), 0.25, 0.25)
    if sampling == "centres":
        monkeypatch.setattr(discretisation, "stratified_offsets",
                            lambda rings, steps, stratify_zenith=False: (np.full(rings * steps, 0.5), np.full(rings * steps, 0.5)))

    model = create_sky_model("uniform", luminance=L)
    # the probe under test, and four more spread over the site: the maps span them all (a lone
    # probe's maps are a few centimetres wide, and its search as short)
    z = 0.8 if case == "hole" else 0.01
    points = np.array([[0.0, 0.0, z], [-15.0, -15.0, z], [15.0, -15.0, z], [-15.0, 15.0, z], [15.0, 15.0, z]])
    normals = np.tile([0.0, 0.0, 1.0], (len(points), 1))

    def ray_cast(scene):
        return cpu_sky_illuminance(scene, points[:1], normals[:1], reference_sky.directions,
                                   reference_sky.irradiance_vectors)[0]

    if case == "hole":
        scene, without = _closed_hall_with_roof_hole(4.2 * np.tan(np.radians(30.0))), 0.0
    else:
        scene, without = _open_ground_with_beam(), ray_cast(_open_ground_with_beam(beam=False))
    reference = ray_cast(scene)
    effect = abs(reference - without)          # the hole's light, or the beam's shadow [lx]
    assert effect > 5.0
    coarse, finer = discretise_sky(model, 5.0, 5.0), [discretise_sky(model, 2.5, 2.5), discretise_sky(model, 1.25, 1.25)]
    settings = RenderSettings(mode="float")
    values = {}
    for label in ("searched", "unsearched"):
        if label == "unsearched":
            monkeypatch.setattr(refinement_module, "element_spread", lambda sky: np.zeros(len(sky.directions)))
        renderer = Renderer(gl_context, scene)
        try:
            values["plain", label] = renderer.render_probes(points, normals, coarse, None, settings).illuminance[0]
            values[label] = renderer.render_probes(points, normals, coarse, None, settings, refined=finer).illuminance[0]
        finally:
            renderer.release()
    plain, searched, unsearched = values["plain", "searched"], values["searched"], values["unsearched"]
    if sampling == "centres":
        assert abs(plain - without) < 0.1 * effect, (plain, reference, without)        # the centres miss it
        assert abs(unsearched - without) < 0.5 * effect, (unsearched, reference, without)
    assert abs(searched - reference) < 0.4 * effect, (searched, reference, plain, unsearched)


def test_angular_radius_reaches_every_point_of_an_element():
    """The largest angle from an element's direction to a dense sampling of the element (its
    boundary and inside) equals the corner angle given, for elements at the zenith, mid-sky and
    the horizon."""
    from sky_models.discretisation import discretise_sky
    from sky_models.registry import create_sky_model

    sky = discretise_sky(create_sky_model("uniform", luminance=1000.0), 10.0, 15.0)
    radius = sky.angular_radius()
    s = np.linspace(0.0, 1.0, 41)
    for k in (0, 5, len(sky.directions) // 2, len(sky.directions) - 1):
        (t0, t1), (p0, p1) = sky.theta_bounds[k], sky.phi_bounds[k]
        theta, phi = np.meshgrid(t0 + s * (t1 - t0), p0 + s * (p1 - p0), indexing="ij")
        omega = np.stack([np.sin(theta) * np.sin(phi), np.sin(theta) * np.cos(phi), np.cos(theta)], -1).reshape(-1, 3)
        sampled = np.arccos(np.clip(omega @ sky.directions[k], -1.0, 1.0)).max()
        assert sampled == pytest.approx(radius[k], abs=1e-9)
        assert 0.0 < radius[k] < np.radians(15.0)
