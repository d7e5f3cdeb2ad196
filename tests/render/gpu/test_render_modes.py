"""The accumulation modes' numerical contracts (docs/design.md §3) and the effect plan (§6), on real GL."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from render.gpu.accumulation import exact_bits_sum, plan_accumulation, slice_digit_bounds
from render.gpu.renderer import Renderer, RenderSettings
from render.gpu.summation import Summation, word_boxes
from render.gpu.visibility import VisibilityPass
from render.scene import load_scene, scene_from_arrays
from sky_models.sun import SunPosition
from tests.support.skies import uniform_sky, vector_solid_angles

L = 10000.0 / np.pi


def _gradient_sky(delta):
    """A sky whose luminance varies 50× over the dome, so contributions span many magnitudes."""
    sky = uniform_sky(L, delta)
    weight = 0.1 + 4.9 * np.clip(sky.directions[:, 2], 0, 1) ** 2 * (1 + sky.directions[:, 0]) / 2
    sky.irradiance_vectors = sky.irradiance_vectors * weight[:, None]
    return sky


# Every packing of slices into bytes in element_pass.glsl (8-, 4-, 3- and 2-bit slices, one or two
# targets), through the tabulated slices (the view's few normals are all in the table).
@pytest.mark.parametrize("mode, slices, total_bits", [("bits", 4, 16), ("bits", 2, 16), ("bits", 8, 16), ("bits", 3, 24),
                                                      ("bits", 6, 24), ("bits", 4, 12), ("bits", 1, 8), ("accum", 1, 16)])
def test_quantised_modes_equal_the_exact_integer_sum(courtyard, mode, slices, total_bits):
    scene, renderer = courtyard
    sky = _gradient_sky(10.0)
    settings = RenderSettings(mode=mode, slices=slices, bits=total_bits, shadow_resolution=256)
    result = renderer.render_image(scene.camera, 48, 40, sky, None, settings)
    ids, contributions = renderer.element_contributions()
    plan = result.slice_plan
    # The planner's arithmetic on the CPU, from the GPU's own float32 f_k (read back per element).
    expected = exact_bits_sum(contributions, plan).reshape(40, 48)[::-1]
    np.testing.assert_array_equal(result.sky_illuminance.astype(np.float64), expected.astype(np.float32))
    # And within the stated bound of the float-mode sum.
    exact = contributions.astype(np.float64).sum(axis=0).reshape(40, 48)[::-1]
    assert np.max(np.abs(result.sky_illuminance - exact)) <= plan.error_bound_lux + 1e-3


@pytest.mark.parametrize("delta", [10.0, 5.0, 2.5])
def test_float_mode_is_the_sum_of_the_gpus_own_contributions_within_its_bound(courtyard, delta):
    """Roofs (every word visible and in front), court floor and walls (words cut by shadows and by
    the walls' horizon): the word shortcut of sum_float.glsl stays within the stated float bound."""
    scene, renderer = courtyard
    sky = _gradient_sky(delta)
    result = renderer.render_image(scene.camera, 64, 48, sky, None, RenderSettings(mode="float", shadow_resolution=256))
    _, contributions = renderer.element_contributions()
    exact = contributions.astype(np.float64).sum(axis=0).reshape(48, 64)[::-1]
    error = np.abs(result.sky_illuminance - exact)
    assert np.max(error) <= result.slice_plan.error_bound_lux
    walls = result.mask & (np.abs(result.normals[..., 2]) < 0.5)
    assert np.count_nonzero(walls) > 100 and np.count_nonzero(result.mask & ~walls) > 100
    assert np.count_nonzero(exact[result.mask] < 0.5 * exact.max()) > 100  # shadowed receivers too


def test_hidden_word_flags_mark_exactly_the_words_with_a_hidden_element(courtyard):
    """The summations read only the flagged words of a receiver with a table normal (sum_float.glsl,
    element_pass.glsl), so a word left unflagged would count its hidden elements as seen: at 2.5°
    (a chunk of 128 words and one of 34, so flags in four entries and in two) every receiver's flag
    of word w is set exactly when word w holds a bit not set."""
    scene, renderer = courtyard
    renderer.render_image(scene.camera, 64, 48, _gradient_sky(2.5), None, RenderSettings(mode="float", shadow_resolution=256))
    texels = 64 * 48
    chunks = renderer.sky_visibility.chunks
    assert [len(c.elements) for c in chunks] == [4096, 1088]
    flagged_words = 0
    for chunk in chunks:
        words = -(-len(chunk.elements) // 32)
        bits = np.frombuffer(chunk.buffer.read(), dtype=np.uint32).reshape(words, texels)
        flags = np.frombuffer(chunk.hidden_words.read(), dtype=np.uint32).reshape(-(-words // 32), texels)
        size = np.minimum(32, len(chunk.elements) - 32 * np.arange(words))
        all_bits = np.where(size == 32, 0xFFFFFFFF, (1 << size) - 1).astype(np.uint32)
        has_hidden = (bits & all_bits[:, None]) != all_bits[:, None]
        w = np.arange(words)
        flag = (flags[w // 32] >> (w % 32).astype(np.uint32)[:, None]) & 1
        np.testing.assert_array_equal(flag.astype(bool), has_hidden)
        unused = np.arange(flags.shape[0] * 32) >= words      # bits of no word stay clear
        assert not np.any((flags[:, None, :] >> np.arange(32, dtype=np.uint32)[None, :, None]) & 1
                          & unused.reshape(-1, 32)[:, :, None])
        flagged_words += int(has_hidden.sum())
    assert 0.02 * texels * 162 < flagged_words < 0.5 * texels * 162     # shadows there, most words seen


def test_word_boxes_keep_every_vector_in_front():
    """A receiver that passes a word's box test has n·V_k ≥ 0 for every element of the word; the
    test is exact for axis-aligned normals (floors, roofs, walls facing N/E/S/W)."""
    sky = _gradient_sky(5.0)
    sums, low, high = word_boxes(sky.irradiance_vectors, np.arange(len(sky.irradiance_vectors)))
    rng = np.random.default_rng(7)
    random_normals = rng.normal(size=(4000, 3))
    axis_normals = np.array([[0, 0, 1], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, -1]], float)
    v = np.zeros((len(sums) * 32, 3))
    v[:len(sky.irradiance_vectors)] = sky.irradiance_vectors
    v = v.reshape(-1, 32, 3)
    np.testing.assert_allclose(sums, v.sum(axis=1))
    for normals, exact in [(random_normals / np.linalg.norm(random_normals, axis=1, keepdims=True), False),
                           (axis_normals, True)]:
        bound = np.minimum(normals[:, None] * low, normals[:, None] * high).sum(axis=2)  # (normals, words)
        passed = bound >= 1e-6
        length = np.linalg.norm(v, axis=2)
        cosines = np.einsum("nc,wkc->nwk", normals, v / np.where(length > 0, length, 1.0)[..., None])
        cosines = np.where(length > 0, cosines, np.inf)  # padding of the last word: no element
        assert passed.any() and not passed.all()
        assert np.all(cosines.min(axis=2)[passed] >= 0.0)
        if exact:
            np.testing.assert_array_equal(passed, cosines.min(axis=2) >= 1e-6)


@pytest.mark.parametrize("delta", [15.0, 10.0, 5.0, 2.0, 1.0])
def test_compact_order_makes_each_word_a_small_patch(delta):
    """Runs of 32 elements in the summation order span at most 8Δ × 8Δ (4 rings × 8 steps, or 8 × 4)
    wherever whole bands of rings fill them; in ring order they span up to 32 azimuth steps."""
    from render.gpu.visibility import compact_order

    sky = uniform_sky(L, delta)
    every = np.arange(len(sky.directions))
    order = compact_order(sky.directions, every)
    np.testing.assert_array_equal(np.sort(order), every)
    d = sky.directions[order]
    spreads = np.array([np.degrees(np.arccos(np.clip(w @ w.T, -1.0, 1.0))).max()
                        for w in (d[i:i + 32] for i in range(0, len(d) - 31, 32))])
    ring_size, rings = round(360 / delta), round(90 / delta)
    band = 32 // next(s for s in (8, 4, 16, 2, 32) if ring_size % s == 0)
    in_whole_bands = (rings // band) * band * ring_size // 32
    assert np.count_nonzero(spreads <= np.hypot(8 * delta, 8 * delta)) >= in_whole_bands >= 0.6 * len(spreads)


def test_naive8_loses_light_growing_with_the_element_count(gl_context):
    ground = scene_from_arrays(np.array([[-50, -50, 0], [50, -50, 0], [50, 50, 0], [-50, 50, 0.0]]),
                               np.array([[0, 1, 2], [0, 2, 3]]))
    renderer = Renderer(gl_context, ground)
    points = np.array([[0.0, 0.0, 0.01]])
    normals = np.array([[0.0, 0.0, 1.0]])
    losses = []
    try:
        for delta in (30.0, 10.0, 5.0):
            sky = uniform_sky(L, delta)
            naive = renderer.render_probes(points, normals, sky, None, RenderSettings(mode="naive8")).illuminance[0]
            bits = renderer.render_probes(points, normals, sky, None, RenderSettings(mode="bits")).illuminance[0]
            assert bits == pytest.approx(np.pi * L, rel=1e-4)
            losses.append(abs(np.pi * L - naive) / (np.pi * L))
    finally:
        renderer.release()
    # Each element's write rounds to the 8-bit unit: the error grows with the number of elements.
    assert all(b > a for a, b in zip(losses, losses[1:])), losses
    assert losses[-1] > 0.5  # at 5° most of the light is gone: the paper's problem


@pytest.mark.parametrize("elements, all_lost", [(100, False), (510, False), (511, True), (32400, True)])
def test_naive8_warns_what_it_loses(elements, all_lost):
    """n equal terms at s = Σ/255: each is 255/n units, rounded to 0 from n = 511 on (under half a
    unit): then the warning says the result is 0 lx; below, that small terms are lost."""
    plan = plan_accumulation("naive8", np.full(elements, 7.0))
    assert plan.warning.startswith(f"naive8 with {elements} elements")
    assert f"the largest is {255 / elements:.{2 if all_lost else 1}f} units" in plan.warning
    assert ("the result is 0 lx: all the light is lost" in plan.warning) == all_lost
    assert ("loses light" in plan.warning) == (not all_lost)
    assert plan_accumulation("bits", np.full(elements, 7.0)).warning == ""


def test_planner_never_lets_an_8bit_sum_saturate_at_one_degree():
    w = vector_solid_angles(1.0, 1.0)
    assert len(w) == 32400
    bounds = L * np.linalg.norm(w, axis=1)
    plan = plan_accumulation("bits", bounds, total_bits=16, slices=4)
    assert plan.max_group_sum <= 255
    # Independent re-check of every group from the digit bounds.
    q_max = np.floor(bounds * (1 + 1e-5) / plan.scale + 0.5).astype(np.int64) + 1
    digits = slice_digit_bounds(np.minimum(q_max, 65535), 4, 4)
    covered = 0
    for start, stop in plan.groups:
        assert start == covered
        assert digits[start:stop].sum(axis=0).max() <= 255
        covered = stop
    assert covered == 32400
    # Half a unit per element, plus the float32 rounding of f·(1/s) near 2^16 (2^(16−24) units).
    assert plan.error_bound_lux == pytest.approx(32400 * plan.scale * (0.5 + 2.0 ** -8))


def test_bits_at_one_degree_stays_within_bound_of_float(gl_context):
    ground = scene_from_arrays(np.array([[-50, -50, 0], [50, -50, 0], [50, 50, 0], [-50, 50, 0.0]]),
                               np.array([[0, 1, 2], [0, 2, 3]]))
    renderer = Renderer(gl_context, ground)
    sky = _gradient_sky(1.0)
    points = np.array([[0.0, 0.0, 0.01], [1.0, 2.0, 1.0]])
    normals = np.array([[0.0, 0.0, 1.0], [0.6, 0.0, 0.8]])
    try:
        exact = np.maximum(0.0, normals @ sky.irradiance_vectors.T).sum(axis=1)
        bits = renderer.render_probes(points, normals, sky, None, RenderSettings(mode="bits"))
        naive = renderer.render_probes(points, normals, sky, None, RenderSettings(mode="naive8"))
    finally:
        renderer.release()
    assert np.all(np.abs(bits.illuminance - exact) <= bits.slice_plan.error_bound_lux)
    assert np.all(naive.illuminance < 0.5 * exact)


def test_scene_without_occluders_draws_no_shadow_map(gl_context):
    scene = load_scene("sample_scenes/open_ground/scene.toml")
    renderer = Renderer(gl_context, scene)
    try:
        sky = uniform_sky(L, 5.0)
        plan = renderer.plan_image(scene.camera, 64, 48, sky, None)
        assert plan.count("shadow map") == 0
        assert plan.skipped_count("shadow map") == 1296
        result = renderer.render_image(scene.camera, 64, 48, sky, None, RenderSettings(mode="float"))
        assert result.stats.shadow_maps_drawn == 0
        np.testing.assert_allclose(result.illuminance[result.mask], np.pi * L, rtol=5e-3)
    finally:
        renderer.release()


def test_sky_only_change_reuses_visibility_and_equals_a_fresh_render(gl_context, courtyard):
    scene, renderer = courtyard
    first = uniform_sky(L, 10.0)
    second = _gradient_sky(10.0)
    settings = RenderSettings(mode="float", shadow_resolution=256)
    renderer.invalidate_visibility()
    full = renderer.render_image(scene.camera, 64, 48, first, None, settings)
    assert full.stats.shadow_maps_drawn > 0
    plan = renderer.plan_image(scene.camera, 64, 48, second, None, settings)
    assert plan.count("shadow map") == 0
    changed = renderer.render_image(scene.camera, 64, 48, second, None, settings)
    assert changed.stats.shadow_maps_drawn == 0 and changed.stats.visibility_reused
    fresh_renderer = Renderer(gl_context, scene)
    try:
        fresh = fresh_renderer.render_image(scene.camera, 64, 48, second, None, settings)
    finally:
        fresh_renderer.release()
    assert fresh.stats.shadow_maps_drawn > 0
    np.testing.assert_array_equal(changed.illuminance, fresh.illuminance)


def test_level_factor_finds_only_a_positive_common_factor():
    from render.gpu.kept_sums import level_factor

    v = _gradient_sky(10.0).irradiance_vectors
    assert level_factor(v, v) == 1.0
    assert level_factor(0.37 * v, v) == pytest.approx(0.37, rel=1e-14)
    other = v.copy()
    other[5] *= 1.001          # one element 0.1 % brighter: another distribution
    assert level_factor(other, v) is None
    assert level_factor(-v, v) is None and level_factor(0.0 * v, v) is None
    assert level_factor(v[:-1], v[1:]) is None and level_factor(v[:-1], v) is None


def test_plan_reports_sun_skips(courtyard):
    scene, renderer = courtyard
    sky = uniform_sky(L, 15.0)
    plan = renderer.plan_image(scene.camera, 32, 32, sky, None)
    assert any(s.name == "sun" and "no sun" in s.reason for s in plan.skipped)
    assert plan.error_bound_lux > 0


@pytest.mark.parametrize("bits, slices", [(16, 2), (12, 2), (8, 1), (16, 4)])
def test_bits_groups_are_planned_in_summation_order(gl_context, bits, slices):
    """Shadow-mapped and unblockable elements interleave in index order but are summed mapped
    first: the planner's 8-bit bounds must follow the summation order, or sums saturate."""
    vertices = np.array([[-50, -50, 0], [50, -50, 0], [50, 50, 0], [-50, 50, 0],
                         [2, -5, 0], [2, 5, 0], [2, 5, 10], [2, -5, 10]], float)
    faces = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    renderer = Renderer(gl_context, scene_from_arrays(vertices, faces))
    points = np.array([[0.0, 0.0, 0.01], [0.5, 0.3, 0.01]])
    normals = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    sky = uniform_sky(1000.0, 10.0)
    try:
        # Bright where the wall can block (the shadow-mapped elements), faint elsewhere.
        _, mapped = renderer.visibility.fit(sky.directions, renderer.prepare_probes(points, normals), 256)
        assert 0 < mapped.sum() < len(mapped)
        sky.irradiance_vectors = sky.irradiance_vectors * np.where(mapped, 1.0, 5e-4)[:, None]
        result = renderer.render_probes(points, normals, sky, None,
                                        RenderSettings(mode="bits", bits=bits, slices=slices, shadow_resolution=256))
        _, contributions = renderer.element_contributions()
        exact = exact_bits_sum(contributions, result.slice_plan)[:2]
        flt = renderer.render_probes(points, normals, sky, None, RenderSettings(mode="float", shadow_resolution=256))
    finally:
        renderer.release()
    assert result.stats.shadow_maps_drawn > 0 or result.stats.visibility_reused
    np.testing.assert_array_equal(result.sky_illuminance, exact)
    assert np.all(np.abs(result.sky_illuminance - flt.illuminance) <= result.slice_plan.error_bound_lux + 1e-3)


def test_downward_wound_ground_is_not_an_occluder(gl_context):
    ground = scene_from_arrays(np.array([[-50, -50, 0], [50, -50, 0], [50, 50, 0], [-50, 50, 0.0]]),
                               np.array([[0, 2, 1], [0, 3, 2]]))  # normals facing down
    assert ground.face_normals[0, 2] < 0
    renderer = Renderer(gl_context, ground)
    try:
        sky = uniform_sky(L, 10.0)
        plan = renderer.plan_probes(np.array([[1.0, 2.0, 0.01]]), np.array([[0.0, 0.0, 1.0]]), sky, None)
        assert plan.count("shadow map") == 0
    finally:
        renderer.release()


@pytest.mark.parametrize("mode", ["float", "bits"])
def test_streamed_visibility_equals_cached(gl_context, courtyard, mode, monkeypatch):
    """Visibility too large for the cache is streamed chunk by chunk into the summation: the same
    result, nothing kept (the next render draws its shadow maps again)."""
    import render.gpu.visibility as visibility_module

    monkeypatch.setattr(visibility_module, "SSBO_LIMIT_BYTES", 4 * 40 * 32)   # chunks of 32 elements: 11 at 10°
    scene, renderer = courtyard
    sky = _gradient_sky(10.0)
    cached = RenderSettings(mode=mode, shadow_resolution=256)
    streamed = RenderSettings(mode=mode, shadow_resolution=256, visibility_cache_bytes=0)
    renderer.invalidate_visibility()
    reference = renderer.render_image(scene.camera, 40, 32, sky, None, cached)
    other = uniform_sky(L, 10.0)   # another distribution: its sum cannot be scaled from the first's
    renderer.invalidate_visibility()
    other_reference = renderer.render_image(scene.camera, 40, 32, other, None, cached)
    renderer.invalidate_visibility()
    first = renderer.render_image(scene.camera, 40, 32, sky, None, streamed)
    second = renderer.render_image(scene.camera, 40, 32, other, None, streamed)
    assert first.stats.shadow_maps_drawn > 0 and second.stats.shadow_maps_drawn > 0
    assert not second.stats.visibility_reused
    np.testing.assert_array_equal(first.illuminance, reference.illuminance)
    np.testing.assert_array_equal(second.illuminance, other_reference.illuminance)
    # The same request again: the sum is kept (not the bits), so nothing is drawn.
    third = renderer.render_image(scene.camera, 40, 32, other, None, streamed)
    assert third.stats.sky_reused and third.stats.shadow_maps_drawn == 0
    np.testing.assert_array_equal(third.illuminance, second.illuminance)
    # The same distribution at twice its level: the kept sum is scaled (×2 is exact), nothing drawn.
    brighter = SimpleNamespace(directions=other.directions, irradiance_vectors=2.0 * other.irradiance_vectors)
    fourth = renderer.render_image(scene.camera, 40, 32, brighter, None, streamed)
    assert fourth.stats.sky_rescaled and fourth.stats.shadow_maps_drawn == 0
    np.testing.assert_array_equal(fourth.illuminance, 2.0 * second.illuminance)


@pytest.mark.parametrize("mode", ["float", "bits", "accum", "naive8"])
def test_a_sky_level_change_scales_the_sum_without_drawing(gl_context, courtyard, mode):
    """The same distribution at 2.5× its level (a diffuse-illuminance change) draws no pass and no
    map: the sum is scaled. The last sum was within the mode's bound of the exact sum, so the
    scaled one is within 2.5× that bound (the bound of the brighter sky's plan) of the brighter
    sky's exact sum: here a fresh renderer's float sum. (Against a fresh sum in the same mode it may
    differ by one unit s at a few pixels: the GPU's float32 products round differently at 2.5×.)
    On open ground it is π·L at the new level (the closed form)."""
    scene, renderer = courtyard
    sky = _gradient_sky(10.0)
    brighter = SimpleNamespace(directions=sky.directions, irradiance_vectors=2.5 * sky.irradiance_vectors)
    settings = RenderSettings(mode=mode, shadow_resolution=256)
    renderer.invalidate_visibility()
    renderer.render_image(scene.camera, 48, 40, sky, None, settings)
    plan = renderer.plan_image(scene.camera, 48, 40, brighter, None, settings)
    assert plan.count("shadow map") == plan.count("sky group pass") == plan.count("sky element pass") == 0
    assert any(s.name == "sky summation" and "2.5× its level" in s.reason for s in plan.skipped)
    scaled = renderer.render_image(scene.camera, 48, 40, brighter, None, settings)
    assert scaled.stats.sky_rescaled and scaled.stats.shadow_maps_drawn == scaled.stats.element_passes == 0
    # The same sky once more: its sum is now the kept one, reused as it is.
    again = renderer.render_image(scene.camera, 48, 40, brighter, None, settings)
    assert again.stats.sky_reused and not again.stats.sky_rescaled
    np.testing.assert_array_equal(again.illuminance, scaled.illuminance)
    fresh_renderer = Renderer(gl_context, scene)
    try:
        exact = fresh_renderer.render_image(scene.camera, 48, 40, brighter, None,
                                            RenderSettings(mode="float", shadow_resolution=256))
        fresh = fresh_renderer.render_image(scene.camera, 48, 40, brighter, None, settings)
    finally:
        fresh_renderer.release()
    assert not fresh.stats.sky_rescaled and fresh.stats.shadow_maps_drawn == 0 and fresh.stats.visibility_reused
    bound = fresh.slice_plan.error_bound_lux
    assert scaled.slice_plan.scale == pytest.approx(fresh.slice_plan.scale, rel=1e-12)
    assert np.max(np.abs(scaled.illuminance - exact.illuminance)) <= bound + 1e-4 * exact.illuminance.max()
    if mode != "naive8":   # naive8's bound is most of the light
        np.testing.assert_allclose(scaled.illuminance, fresh.illuminance, rtol=1e-4, atol=2.0 * bound)
    # Another distribution is summed again, not scaled.
    other = renderer.render_image(scene.camera, 48, 40, uniform_sky(L, 10.0), None, settings)
    assert not other.stats.sky_rescaled and other.stats.element_passes == fresh.stats.element_passes

    ground = Renderer(gl_context, scene_from_arrays(np.array([[-50, -50, 0], [50, -50, 0], [50, 50, 0], [-50, 50, 0.0]]),
                                                    np.array([[0, 1, 2], [0, 2, 3]])))
    try:
        point, up = np.array([[1.0, 2.0, 0.0]]), np.array([[0.0, 0.0, 1.0]])
        ground.render_probes(point, up, uniform_sky(L, 10.0), None, settings)
        level = ground.render_probes(point, up, uniform_sky(3.0 * L, 10.0), None, settings)
    finally:
        ground.release()
    assert level.stats.sky_rescaled
    np.testing.assert_allclose(level.illuminance, np.pi * 3.0 * L, rtol=1e-5, atol=level.slice_plan.error_bound_lux)


def test_a_sky_level_change_scales_the_edge_refinement_too(gl_context):
    """Probes with two levels of edge refinement: the sky at 1.7× its level draws no map at all,
    the correction is scaled (the plan says so), and the values are 1.7× the first ones."""
    from sky_models.discretisation import discretise_sky
    from sky_models.registry import create_sky_model
    from tests.support.probes import courtyard_probes

    scene, points, normals = courtyard_probes()
    skies = {}
    for level in (1.0, 1.7):
        model = create_sky_model("cie", cie_type=12, zenith_luminance=3000.0 * level, sun=SunPosition(35.0, 135.0))
        skies[level] = [discretise_sky(model, d, d) for d in (10.0, 5.0, 2.5)]
    settings = RenderSettings(mode="float")
    renderer = Renderer(gl_context, scene)
    try:
        first = renderer.render_probes(points, normals, skies[1.0][0], None, settings, refined=skies[1.0][1:])
        scaled = renderer.render_probes(points, normals, skies[1.7][0], None, settings, refined=skies[1.7][1:])
    finally:
        renderer.release()
    assert first.stats.shadow_maps_drawn > 0 and first.plan.count("edge refinement") > 0
    assert scaled.stats.shadow_maps_drawn == 0 and scaled.stats.sky_rescaled
    assert any(s.name == "edge refinement" and "1.7× its level, correction scaled" in s.reason
               for s in scaled.plan.skipped)
    np.testing.assert_allclose(scaled.illuminance, 1.7 * first.illuminance, rtol=1e-9)


def test_a_sun_change_keeps_the_sky_sum_and_a_sky_change_the_sun_sum(gl_context, courtyard):
    """Only the component that changed is recomputed (docs/design.md §6); each result equals a fresh
    renderer's, and the kept component is bit for bit what it was."""
    from sky_models.sun import Sun, SunPosition

    scene, renderer = courtyard
    sky, other_sky = uniform_sky(L, 10.0), _gradient_sky(10.0)
    sun, other_sun = Sun(SunPosition(40.0, 200.0), 60000.0), Sun(SunPosition(45.0, 200.0), 30000.0)
    settings = RenderSettings(mode="bits", shadow_resolution=256, sun_resolution=256)
    renderer.invalidate_visibility()
    first = renderer.render_image(scene.camera, 48, 40, sky, sun, settings)
    assert not first.stats.sky_reused and not first.stats.sun_reused
    plan = renderer.plan_image(scene.camera, 48, 40, sky, other_sun, settings)
    assert plan.count("sky group pass") == 0 and any(s.name == "sky summation" for s in plan.skipped)
    sun_changed = renderer.render_image(scene.camera, 48, 40, sky, other_sun, settings)
    assert sun_changed.stats.sky_reused and not sun_changed.stats.sun_reused
    assert sun_changed.stats.element_passes == 0 and sun_changed.stats.shadow_maps_drawn == 1   # the sun's map
    np.testing.assert_array_equal(sun_changed.sky_illuminance, first.sky_illuminance)
    sky_changed = renderer.render_image(scene.camera, 48, 40, other_sky, other_sun, settings)
    assert sky_changed.stats.sun_reused and not sky_changed.stats.sky_reused
    np.testing.assert_array_equal(sky_changed.sun_illuminance, sun_changed.sun_illuminance)
    fresh_renderer = Renderer(gl_context, scene)
    try:
        for result, (s, u) in ((sun_changed, (sky, other_sun)), (sky_changed, (other_sky, other_sun))):
            fresh = fresh_renderer.render_image(scene.camera, 48, 40, s, u, settings)
            np.testing.assert_array_equal(result.illuminance, fresh.illuminance)
    finally:
        fresh_renderer.release()
    # The same sun at half its brightness: its sum is scaled (×0.5 is exact), no map drawn, and it
    # equals a fresh renderer's to float32 rounding.
    dimmer = Sun(other_sun.position, 15000.0)
    plan = renderer.plan_image(scene.camera, 48, 40, other_sky, dimmer, settings)
    assert any(s.name == "sun" and "0.5× its direct normal illuminance" in s.reason for s in plan.skipped)
    dimmed = renderer.render_image(scene.camera, 48, 40, other_sky, dimmer, settings)
    assert dimmed.stats.sun_rescaled and dimmed.stats.shadow_maps_drawn == 0
    np.testing.assert_array_equal(dimmed.sun_illuminance, 0.5 * sky_changed.sun_illuminance)
    fresh_renderer = Renderer(gl_context, scene)
    try:
        fresh = fresh_renderer.render_image(scene.camera, 48, 40, other_sky, dimmer, settings)
    finally:
        fresh_renderer.release()
    np.testing.assert_allclose(dimmed.sun_illuminance, fresh.sun_illuminance, rtol=1e-6, atol=1e-3)
    assert dimmed.sun_illuminance.max() > 1000.0   # some receivers are in the sun
    # A kept or scaled sun sum is still the sun in these values: labels and captions say so.
    from render.analysis.results import illuminance_quantity

    assert dimmed.plan.count("sun") == 0 and dimmed.plan.includes("sun")
    assert illuminance_quantity(dimmed.plan, with_sky=True) == "illuminance (sky + sun)"
    again = renderer.render_image(scene.camera, 48, 40, other_sky, dimmer, settings)
    assert again.stats.sun_reused and not again.stats.sun_rescaled and again.plan.includes("sun")
    no_sun = renderer.render_image(scene.camera, 48, 40, other_sky, None, settings)
    assert not no_sun.plan.includes("sun")


def test_a_cancelled_rebuild_does_not_leave_released_visibility_behind(gl_context, courtyard):
    """Cancelling the visibility of new elements releases the old bits; a later render of the old
    elements must draw them again, not sum a released (empty) cache."""
    from render.gpu.renderer import RenderCancelled

    scene, renderer = courtyard
    settings = RenderSettings(mode="float", shadow_resolution=256)
    renderer.invalidate_visibility()
    first = renderer.render_image(scene.camera, 40, 32, uniform_sky(L, 15.0), None, settings)
    calls = []
    with pytest.raises(RenderCancelled):
        renderer.render_image(scene.camera, 40, 32, uniform_sky(L, 10.0), None, settings,
                              cancel=lambda: calls.append(1) or len(calls) > 2)
    again = renderer.render_image(scene.camera, 40, 32, uniform_sky(L, 15.0), None, settings)
    assert again.stats.shadow_maps_drawn > 0
    np.testing.assert_array_equal(again.illuminance, first.illuminance)


def test_cancel_releases_everything(gl_context, courtyard, monkeypatch):
    """A cancel at any point (while maps are drawn, or while a segment is summed) leaves no
    visibility chunk allocated but the renderer's cache of complete bits: streamed chunks are
    released with the summation, a cancelled rebuild's with the rebuild."""
    import moderngl

    import render.gpu.visibility as visibility_module
    from render.gpu.renderer import RenderCancelled

    monkeypatch.setattr(visibility_module, "SSBO_LIMIT_BYTES", 4 * 40 * 32 * 2)   # chunks of 64 elements
    made = []
    chunks_of = VisibilityPass.chunks

    def recorded(self, *args, **kwargs):
        for chunk in chunks_of(self, *args, **kwargs):
            made.append(chunk)
            yield chunk

    monkeypatch.setattr(VisibilityPass, "chunks", recorded)
    scene, renderer = courtyard
    calls = []

    def cancel_after(n):
        def cancel():
            calls.append(1)
            return len(calls) > n
        return cancel

    for mode in ("bits", "float"):
        for budget in (0, 768 << 20):  # streamed and cached
            settings = RenderSettings(mode=mode, shadow_resolution=256, visibility_cache_bytes=budget)
            renderer.invalidate_visibility()
            calls.clear()
            renderer.render_image(scene.camera, 40, 32, uniform_sky(L, 5.0), None, settings,
                                  cancel=cancel_after(10 ** 9))
            checks = len(calls)
            held = 0
            for after in (checks // 4, checks // 2, 3 * checks // 4, checks - 1):
                renderer.invalidate_visibility()
                calls.clear()
                made.clear()
                with pytest.raises(RenderCancelled):
                    renderer.render_image(scene.camera, 40, 32, uniform_sky(L, 5.0), None, settings,
                                          cancel=cancel_after(after))
                held += bool(made)
                # Only complete bits stay, as the renderer's cache (a cancel in the summation keeps them).
                cache = renderer.sky_visibility
                cached = [id(c) for c in cache.chunks] if cache is not None and cache.key is not None else []
                left = [c for c in made if not isinstance(c.buffer.mglo, moderngl.InvalidObject) and id(c) not in cached]
                assert not left, f"{mode}, {budget} B cache, cancel #{after + 1} of {checks}: {len(left)} chunks leaked"
            assert held >= 2, f"{mode}, {budget} B cache: the cancels came before any chunk was made"
    # The renderer still works afterwards.
    ok = renderer.render_image(scene.camera, 40, 32, uniform_sky(L, 15.0), None, RenderSettings(mode="float"))
    assert np.isfinite(ok.illuminance).all() and ok.illuminance.max() > 0


def test_changing_atlas_size_leaves_no_gl_error(ctx, courtyard):
    """Sky maps then the sun's finer map in one render: the old atlas's framebuffer is released
    while bound unless framebuffer 0 is bound first (moderngl rebinds the last framebuffer)."""
    from sky_models.sun import Sun, SunPosition

    scene, _ = courtyard
    renderer = Renderer(ctx, scene)
    try:
        points = scene.points_to_local(np.array([[0.0, 0.0, 0.8], [0.0, -9.99, 3.0]]))
        normals = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
        sun = Sun(SunPosition(60.0, 130.0), 80000.0)
        result = renderer.render_probes(points, normals, uniform_sky(L, 15.0), sun,
                                        RenderSettings(mode="float", shadow_resolution=256))
        assert ctx.error == "GL_NO_ERROR"
        assert result.sun_illuminance[0] > 0
    finally:
        renderer.release()


def test_bits_groups_end_at_segment_boundaries_and_share_passes():
    """Groups never cross a segment; a pass sums up to groups_per_pass groups of one segment."""
    from render.gpu.accumulation import passes_for

    bounds = np.full(300, 1000.0)
    segments = [128, 128, 44]
    plan = plan_accumulation("bits", bounds, total_bits=16, slices=4, segments=segments, groups_per_pass=8)
    ends = set(np.cumsum(segments).tolist())
    edges = {stop for _, stop in plan.groups} | {start for start, _ in plan.groups}
    assert ends <= edges | {0}
    for start, stop in plan.groups:
        assert not any(start < e < stop for e in ends)
    # 4-bit slices of full-scale q: 17 elements per group, so ⌈128/17⌉ = 8 groups per full segment.
    per_segment = [8, 8, 3]
    assert len(plan.groups) == sum(per_segment)
    assert plan.element_passes == plan.accumulations == 3 == passes_for(plan.groups, segments, 8)
    assert passes_for(plan.groups, segments, 1) == len(plan.groups)
    assert plan_accumulation("bits", bounds, 16, 4).element_passes == -(-300 // 17)


def test_bits_over_several_segments_equals_the_exact_integer_sum(gl_context, monkeypatch):
    """A 256² image at 5° in chunks of 128 elements (as a 512² image's limit would be if SSBOs
    held 16 MiB): several visibility segments, groups summed 8 per pass, still bit-exact."""
    import render.gpu.visibility as visibility_module
    from render.gpu.visibility import segment_lengths

    monkeypatch.setattr(visibility_module, "SSBO_LIMIT_BYTES", 4 * 4 * 256 * 256)   # 4 words per texel

    scene = load_scene("sample_scenes/courtyard/scene.toml")
    renderer = Renderer(gl_context, scene)
    try:
        sky = _gradient_sky(5.0)
        settings = RenderSettings(mode="bits", slices=4, bits=16, shadow_resolution=128)
        result = renderer.render_image(scene.camera, 256, 256, sky, None, settings)
        vis = renderer.sky_visibility
        segments = segment_lengths(len(vis.mapped), len(vis.always_visible), 256 * 256)
        assert len(segments) >= 3
        plan = result.slice_plan
        assert plan.groups_per_pass > 1 and result.stats.element_passes == plan.element_passes < len(plan.groups)
        _, contributions = renderer.element_contributions()
        expected = exact_bits_sum(contributions, plan).reshape(256, 256)[::-1]
        np.testing.assert_array_equal(result.sky_illuminance.astype(np.float64), expected.astype(np.float32))
    finally:
        renderer.release()


def test_normal_classes_tabulate_the_commonest_normals_bit_for_bit():
    from render.gpu.receivers import normal_classes

    up, tilted = [0.0, 0.0, 1.0], [0.6, 0.0, 0.8]
    next_to_up = [0.0, np.nextafter(np.float32(0), np.float32(1)), 1.0]   # one ulp away: its own class
    normals = np.array([up, up, up, tilted, tilted, next_to_up, up, [1.0, 0.0, 0.0]], np.float32)
    hit = np.array([1, 1, 1, 1, 1, 1, 0, 1], np.float32)          # texel 6 holds no receiver
    host_normal = np.zeros((2, 4, 4), np.float32)
    host_position = np.zeros((2, 4, 4), np.float32)
    host_normal[..., :3] = normals.reshape(2, 4, 3)
    host_position[..., 3] = hit.reshape(2, 4)
    table, classes = normal_classes(host_position, host_normal, limit=3)
    np.testing.assert_array_equal(table[:2], np.array([up, tilted], np.float32))
    assert table.shape == (3, 3)
    assert list(classes[:6]) == [0, 0, 0, 1, 1, classes[5]] and classes[6] == -1
    assert sorted([classes[5], classes[7]]) == [-1, 2]   # one of the two single normals fits the table
    assert np.array_equal(table[classes[5]], normals[5]) if classes[5] >= 0 else np.array_equal(table[2], normals[7])


def _mixed_normal_probes(scene, count=200):
    """Probes around the court's walls with 120 distinct random normals and 80 facing up."""
    rng = np.random.default_rng(5)
    points = scene.points_to_local(np.column_stack([rng.uniform(-9.5, 9.5, count), rng.uniform(-9.5, 9.5, count),
                                                    rng.uniform(0.2, 6.0, count)]))
    normals = rng.normal(size=(count, 3))
    normals[120:] = [0.0, 0.0, 1.0]                      # the commonest normal: in the table
    return points, normals


@pytest.mark.parametrize("slices", [4, 8])
def test_bits_with_table_and_loop_normals_equals_the_exact_integer_sum(gl_context, slices):
    """Probes with 120 distinct normals (more than the table's 64) around the court's walls: those
    in the table read tabulated slices, the rest form theirs in the loop; every value is the
    planner's integer sum of the GPU's own f_k."""
    from render.gpu.receivers import normal_classes
    from render.gpu.resources import TABLE_NORMALS

    scene = load_scene("sample_scenes/courtyard/scene.toml")
    renderer = Renderer(gl_context, scene)
    count = 200
    points, normals = _mixed_normal_probes(scene, count)
    try:
        sky = _gradient_sky(5.0)
        result = renderer.render_probes(points, normals, sky, None,
                                        RenderSettings(mode="bits", bits=16, slices=slices, shadow_resolution=256))
        receivers = renderer.receivers
        _, classes = normal_classes(receivers.host_position, receivers.host_normal)
        _, contributions = renderer.element_contributions()
    finally:
        renderer.release()
    # The up normal and 63 of the random ones are tabulated; 57 random ones are summed in the loop.
    assert len(np.unique(classes[classes >= 0])) == TABLE_NORMALS and (classes[:count] < 0).sum() == 120 - 63
    # Partly hidden skies: the word runs are neither all visible nor all hidden.
    visible = (contributions > 0).sum(axis=0)[:count]
    assert np.any((visible > 0) & (visible < np.median(visible)))
    expected = exact_bits_sum(contributions, result.slice_plan)[:count]
    np.testing.assert_array_equal(result.sky_illuminance, expected)


def test_tabulated_normals_are_summed_from_the_table(gl_context, monkeypatch):
    """With the table zeroed, the tabulated probes read 0 and the others still get the exact sum:
    the table path is the one that runs for them (both paths give the same integers otherwise)."""
    from render.gpu.receivers import normal_classes

    scene = load_scene("sample_scenes/courtyard/scene.toml")
    renderer = Renderer(gl_context, scene)
    points, normals = _mixed_normal_probes(scene)
    real_table = Summation.slice_table

    def zeroed_table(self, table_normals, count, groups, plan):
        table = real_table(self, table_normals, count, groups, plan)
        if table is not None:
            table.write(bytes(16 * table.width * table.height))   # RGBA32UI texels
        return table

    monkeypatch.setattr(Summation, "slice_table", zeroed_table)
    try:
        result = renderer.render_probes(points, normals, _gradient_sky(5.0), None,
                                        RenderSettings(mode="bits", bits=16, slices=4, shadow_resolution=256))
        receivers = renderer.receivers
        _, classes = normal_classes(receivers.host_position, receivers.host_normal)
        _, contributions = renderer.element_contributions()
    finally:
        renderer.release()
    tabulated = classes[:len(points)] >= 0
    expected = exact_bits_sum(contributions, result.slice_plan)[:len(points)]
    assert (expected[tabulated] > 0).sum() >= 100          # lit: a zero there is the table's
    assert np.all(result.sky_illuminance[tabulated] == 0.0)
    np.testing.assert_array_equal(result.sky_illuminance[~tabulated], expected[~tabulated])


def test_float_bound_holds_over_many_segments(gl_context, monkeypatch):
    """Chunks of 32 elements (the smallest: an SSBO limit of one word per texel): 254 segments at 2°. The Kahan compensation is
    carried from segment to segment, so the stated bound still holds."""
    import render.gpu.visibility as visibility_module

    monkeypatch.setattr(visibility_module, "SSBO_LIMIT_BYTES", 4 * 64 * 48)   # one word per texel
    scene = load_scene("sample_scenes/pavilion/scene.toml")
    renderer = Renderer(gl_context, scene)
    try:
        result = renderer.render_image(scene.camera, 64, 48, uniform_sky(L, 2.0), None,
                                       RenderSettings(mode="float", shadow_resolution=128))
        vis = renderer.sky_visibility
        assert len(vis.chunks) > 100
        _, contributions = renderer.element_contributions()
        exact = contributions.astype(np.float64).sum(axis=0).reshape(48, 64)[::-1]
        assert np.max(np.abs(result.sky_illuminance - exact)) <= result.slice_plan.error_bound_lux
    finally:
        renderer.release()


def test_float_with_table_and_loop_normals_is_within_its_bound_and_reads_the_table(gl_context, monkeypatch):
    """The same probes in `float`: 64 normals in the table take each word's Σ max(0, n·V_k) from
    it (a wall's words that straddle its plane included), the rest loop; all are the sum of the
    GPU's own f_k within the float bound. With 1000 lx added to every tabulated word sum (and so
    to the whole-segment sums made of them), exactly the tabulated probes rise, by 1000 lx per word
    the table counts as seen: all the segment's words, less the flagged ones mostly hidden, which
    take their (raised) word sum off again — an integer ≥ 0, ≥ 1 for most probes."""
    import render.gpu.summation as summation_module
    from render.gpu.receivers import normal_classes

    scene = load_scene("sample_scenes/courtyard/scene.toml")
    points, normals = _mixed_normal_probes(scene)
    sky = _gradient_sky(5.0)
    settings = RenderSettings(mode="float", shadow_resolution=256)
    renderer = Renderer(gl_context, scene)
    try:
        result = renderer.render_probes(points, normals, sky, None, settings)
        _, contributions = renderer.element_contributions()
        receivers = renderer.receivers
        _, classes = normal_classes(receivers.host_position, receivers.host_normal)
        real = summation_module.class_word_sums
        monkeypatch.setattr(summation_module, "class_word_sums", lambda *a: real(*a) + 1000.0)
        renderer.invalidate_visibility()
        raised = renderer.render_probes(points, normals, sky, None, settings)
    finally:
        renderer.release()
    exact = contributions.astype(np.float64).sum(axis=0)[:len(points)]
    assert np.max(np.abs(result.sky_illuminance - exact)) <= result.slice_plan.error_bound_lux
    tabulated = classes[:len(points)] >= 0
    assert 100 <= tabulated.sum() < len(points)
    shift = raised.sky_illuminance - result.sky_illuminance
    np.testing.assert_allclose(shift[~tabulated], 0.0, atol=1e-3)
    words = shift[tabulated] / 1000.0
    assert np.all(words >= -1e-4) and np.allclose(words, np.round(words), atol=1e-3)
    assert np.mean(words >= 1.0 - 1e-4) > 0.5
