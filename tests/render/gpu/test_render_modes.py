"""The accumulation modes' numerical contracts (docs/design.md §3) and the effect plan (§6), on real GL."""
from __future__ import annotations


import numpy as np
import pytest

from render.gpu.accumulation import exact_bits_sum, plan_accumulation, slice_digit_bounds
from render.gpu.renderer import Renderer, RenderSettings
from render.gpu.summation import Summation, word_boxes
from render.scene import load_scene, scene_from_arrays
from tests.support.skies import gradient_sky, uniform_sky, vector_solid_angles

L = 10000.0 / np.pi


# Every packing of slices into bytes in element_pass.glsl (8-, 4-, 3- and 2-bit slices, one or two
# targets), through the tabulated slices (the view's few normals are all in the table).
@pytest.mark.parametrize("mode, slices, total_bits", [("bits", 4, 16), ("bits", 2, 16), ("bits", 8, 16), ("bits", 3, 24),
                                                      ("bits", 6, 24), ("bits", 4, 12), ("bits", 1, 8), ("accum", 1, 16)])
def test_quantised_modes_equal_the_exact_integer_sum(courtyard, mode, slices, total_bits):
    scene, renderer = courtyard
    sky = gradient_sky(10.0)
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
    sky = gradient_sky(delta)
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
    renderer.render_image(scene.camera, 64, 48, gradient_sky(2.5), None, RenderSettings(mode="float", shadow_resolution=256))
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
    sky = gradient_sky(5.0)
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
    sky = gradient_sky(1.0)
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
        sky = gradient_sky(5.0)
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
        sky = gradient_sky(5.0)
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
        result = renderer.render_probes(points, normals, gradient_sky(5.0), None,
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
    sky = gradient_sky(5.0)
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
