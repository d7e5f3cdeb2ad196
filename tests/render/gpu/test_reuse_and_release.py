"""What a render draws, reuses and releases, on real GL: the effect plan's skips, visibility and
sums kept across sky, sun and level changes (docs/design.md §6), streamed visibility, and cancels
that leave nothing allocated."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from render.gpu.accumulation import exact_bits_sum
from render.gpu.renderer import Renderer, RenderSettings
from render.gpu.visibility import VisibilityPass
from render.scene import load_scene, scene_from_arrays
from sky_models.sun import SunPosition
from tests.support.skies import gradient_sky, uniform_sky

L = 10000.0 / np.pi


# Every packing of slices into bytes in element_pass.glsl (8-, 4-, 3- and 2-bit slices, one or two
# targets), through the tabulated slices (the view's few normals are all in the table).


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
    second = gradient_sky(10.0)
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

    v = gradient_sky(10.0).irradiance_vectors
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
    sky = gradient_sky(10.0)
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
    sky = gradient_sky(10.0)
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
    sky, other_sky = uniform_sky(L, 10.0), gradient_sky(10.0)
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
