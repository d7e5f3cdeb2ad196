"""A render request planned once: what it computes, what it reuses, and the effect plan it shows.

``plan_request`` decides, before any shadow map is drawn, which elements contribute, whether the
kept visibility bits or component sums serve (the keys they are kept under), the order the
summation visits the elements and the accumulation mode's slice plan in that order; the
renderer then runs exactly that plan (``Renderer.run``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from render.gpu.accumulation import SlicePlan, plan_accumulation
from render.gpu.kept_sums import KeptState
from render.gpu.memory import MemoryEstimate, default_budget_bytes, degraded_settings, request_items
from render.gpu.receivers import Receivers, contributing
from render.gpu.resources import Gpu, digest
from render.gpu.settings import RenderSettings
from render.gpu.shadow_maps import tiles_per_batch
from render.gpu.visibility import VisibilityPass, compact_order, segment_lengths, visibility_key
from render.plan import EffectPlan
from render.stages import current_rss_bytes, peak_rss_bytes
from sky_models.errors import InputError


@dataclass
class SkyPart:
    """The sky's share of a request."""

    directions: np.ndarray        # (K,3) element directions
    vectors: np.ndarray           # (K,3) V_k [lx]
    contributes: np.ndarray       # (K,) bool: some luminance, in front of some receiver
    resolution: int               # its shadow maps' [texels a side]
    spread: np.ndarray | None     # tan of each element's cone (the blocker search), or None
    visibility_key: str           # what its visibility bits depend on
    sum_key: str                  # what its sum depends on besides the V_k
    level: float | None           # the kept sky sum times this is this sky's (1: the same sky), or None
    order: np.ndarray             # elements in summation order
    slice_plan: SlicePlan


@dataclass
class SunPart:
    """The sun's share of a request."""

    direction: np.ndarray         # (3,) towards the sun
    vector: np.ndarray            # (1,3) direction × direct normal illuminance [lx]
    facing: np.ndarray            # (1,) bool: some receiver faces it
    resolution: int               # its shadow map's [texels a side]
    key: str                      # what its visibility and sum depend on besides its brightness
    level: float | None           # the kept sun sum times this is this sun's, or None


@dataclass
class RenderRequest:
    """One planned request; ``Renderer.run`` consumes it once."""

    receivers: Receivers
    settings: RenderSettings
    what: str                     # "camera view W×H" or "N probe points"
    effects: EffectPlan
    sky: SkyPart | None           # None: no sky in the request
    sun: SunPart | None           # None: no sun (``effects`` says why)
    sky_elements: object = None
    probes: int | None = None     # a probe request's probe count
    image_size: tuple[int, int] | None = None
    refined: list | None = None   # a probe request's finer skies (edge refinement)
    generation: int = 0           # the renderer's state it was planned against
    consumed: bool = False


def sky_arrays(sky_elements) -> tuple[np.ndarray, np.ndarray]:
    """(directions, V_k) of a discretised sky as float64, empty for none."""
    if sky_elements is None:
        return np.zeros((0, 3)), np.zeros((0, 3))
    return (np.asarray(sky_elements.directions, dtype=np.float64),
            np.asarray(sky_elements.irradiance_vectors, dtype=np.float64))


def sun_vector(sun) -> tuple[np.ndarray | None, str | None]:
    """(direction, None) of the sun, or (None, the reason it is skipped)."""
    if sun is None:
        return None, "no sun in these settings"
    altitude = sun.position.altitude_deg
    if altitude <= 0.0:
        return None, f"the sun is below the horizon (altitude {altitude:.2f}°)"
    e_dn = sun.direct_normal_illuminance
    if e_dn is None:
        return None, "no direct normal illuminance for the sun (give --sun-illuminance)"
    if e_dn <= 0.0:
        return None, "the sun's direct normal illuminance is 0 lx (no direct sun this hour, or as given)"
    return np.asarray(sun.position.direction, dtype=np.float64), None


def sky_sum_key(visibility: str, settings: RenderSettings) -> str:
    """What the sky's sum depends on besides its V_k: its visibility and the mode's arithmetic."""
    return digest(visibility, settings.mode, settings.bits, settings.slices)


def plan_request(gpu: Gpu, visibility: VisibilityPass, kept: KeptState, receivers: Receivers, sky_elements, sun,
                 settings: RenderSettings, what: str, spread: np.ndarray | None = None,
                 probes: bool = False) -> RenderRequest:
    """Plan a request on ``receivers`` against the renderer's ``kept`` state (no map is drawn;
    the light frames are fitted, and kept for the run)."""
    settings.validate()
    budget = default_budget_bytes() if settings.memory_budget_bytes is None else settings.memory_budget_bytes

    def plan(settings):
        effects = EffectPlan()
        effects.run("receiver buffer", 1, what)
        if probes:
            effects.skip("camera image", 1, "probe-only request")
        sky = _plan_sky(gpu, visibility, kept, receivers, sky_elements, settings, effects, spread)
        if sky_elements is None or not len(sky_elements.directions):
            effects.skip("sky", 1, "no sky in these settings (sun only)")
        sun_part = _plan_sun(kept, receivers, sun, settings, effects)
        effects.skip("ground-reflected light", 1, "not computed: these values hold no reflected light (a daylight "
                     "factor from them is its sky component)")
        effects.skip("interreflections", 1, "not computed")
        return settings, effects, sky, sun_part, _memory(gpu, visibility, receivers, sky, sun_part, effects,
                                                          settings, budget)

    planned, notes, step = plan(settings), [], 0
    trial = planned
    while not planned[4].fits:
        # Over the budget: each cheaper variant is tried in turn (from the last one tried); one that
        # lowers what the run adds is kept, with its note. ``run_bytes``, not the peak: the process's
        # memory now is measured again for each plan, and its noise must not hide a saving.
        cheaper, note = degraded_settings(trial[0], step)
        step += 1
        if cheaper is None:
            estimate = planned[4]
            raise InputError(f"this request would need about {(estimate.now_bytes + estimate.run_bytes) / 1e6:.0f} MB, "
                             "over the memory "
                             f"budget of {budget / 1e6:.0f} MB ({estimate.summary()}; "
                             f"{'made cheaper: ' + '; '.join(notes) if notes else 'nothing left to make cheaper'}): "
                             "give a smaller image or fewer probes, a coarser Δ, or a larger --memory-budget")
        trial = plan(cheaper)
        if trial[4].run_bytes < planned[4].run_bytes:
            planned = trial
            notes.append(note)
    settings, effects, sky, sun_part, estimate = planned
    effects.memory = estimate.summary()
    effects.memory_notes = notes
    effects.predicted_peak_bytes = estimate.peak_bytes
    return RenderRequest(receivers, settings, what, effects, sky, sun_part, sky_elements)


def _memory(gpu: Gpu, visibility: VisibilityPass, receivers: Receivers, sky: SkyPart | None, sun: SunPart | None,
            effects: EffectPlan, settings: RenderSettings, budget: int) -> MemoryEstimate:
    """The predicted peak of the request just planned (``render.gpu.memory``)."""
    mapped = effects.count("shadow map")
    sun_resolution = sun.resolution if sun is not None and sun.level is None else None
    items = request_items(receivers.texels, receivers.count, receivers.size, visibility.occluders.face_count,
                          mapped, sky.resolution if sky is not None else 0, sky is not None and sky.spread is not None,
                          sun_resolution, settings, gpu.groups_per_pass(settings.slices), visibility_kept=not mapped)
    return MemoryEstimate(current_rss_bytes(), items, budget, peak_so_far_bytes=peak_rss_bytes())


def _plan_sky(gpu: Gpu, visibility: VisibilityPass, kept: KeptState, receivers: Receivers, sky_elements,
              settings: RenderSettings, effects: EffectPlan, spread) -> SkyPart | None:
    directions, vectors = sky_arrays(sky_elements)
    if not len(directions):
        return None
    magnitude = np.linalg.norm(vectors, axis=1)
    contributes = contributing(receivers.normals, vectors)
    if (~contributes).any():
        effects.skip("sky element", int((~contributes).sum()),
                     "contributes nothing: zero luminance, or behind every receiver's surface")
    cached = kept.sky_visibility
    resolution = settings.map_resolution(settings.shadow_resolution, receivers.sparse)
    # The blocker search widens the maps (fit_light_frames): a searched sum is its own.
    key = visibility_key(directions, contributes, receivers, resolution, settings, spread=spread)
    sum_key = sky_sum_key(key, settings)
    level = kept.sky_sum.factor(sum_key, vectors) if kept.sky_sum is not None else None
    sum_reused = level is not None
    if cached is not None and cached.key == key:
        reused = len(cached.mapped)
        if reused:
            effects.skip("shadow map", reused,
                         "visibility unchanged since the last render (same geometry, receivers and discretisation): reused")
        mapped, unblockable = len(cached.mapped), len(cached.always_visible)
        order = cached.summation_order()
    else:
        _, needs = visibility.fit(directions, receivers, resolution, spread)
        # The order the visibility pass gives the elements: mapped ones first, then the rest.
        order = np.concatenate([compact_order(directions, np.nonzero(needs & contributes)[0]),
                                compact_order(directions, np.nonzero(~needs & contributes)[0])]).astype(np.int64)
        mapped = int((needs & contributes).sum())
        unblockable = int((~needs & contributes).sum())
        where = (f", rasterised only around the {receivers.count} probes" if receivers.sparse else "")
        if sum_reused:
            effects.skip("shadow map", mapped, "the sky's sum is reused: no visibility needed")
        else:
            effects.run("shadow map", mapped, f"sky elements some occluder can block ({resolution}² each{where})")
            tiles = tiles_per_batch(resolution, mapped, settings.atlas_bytes)
            effects.run("visibility pass", -(-mapped // tiles), f"one compute pass per atlas of {tiles} shadow maps")
    if unblockable:
        effects.skip("shadow map", unblockable, "no geometry can block these elements from any receiver (H = 1)")
    # Planned in summation order: the groups' 8-bit bounds must be those of the elements summed.
    slice_plan = plan_accumulation(settings.mode, magnitude[order], settings.bits, settings.slices,
                                   segment_lengths(mapped, unblockable, receivers.texels),
                                   gpu.groups_per_pass(settings.slices))
    effects.mode_summary = slice_plan.summary()
    effects.error_bound_lux = slice_plan.error_bound_lux
    effects.warning = slice_plan.warning
    if sum_reused and level == 1.0:
        effects.skip("sky summation", 1, "sky, receivers and mode unchanged since the last render: its sum reused")
    elif sum_reused:
        effects.skip("sky summation", 1, f"the last sky's distribution at {level:.6g}× its level (receivers and "
                     "mode unchanged): its sum scaled")
    elif settings.mode == "float":
        effects.run("sky summation", 1, "float32 compute loop over every contributing element")
    else:
        if settings.mode == "bits":
            effects.run("sky group pass", slice_plan.element_passes,
                        f"bits: {len(slice_plan.groups)} groups, up to {slice_plan.groups_per_pass} per pass, each "
                        f"group's slices summed into its own 8-bit RGBA target (no sum > 255)")
        else:
            effects.run("sky element pass", slice_plan.element_passes,
                        f"{settings.mode}: one 8-bit blended draw per element")
        if slice_plan.accumulations:
            effects.run("accumulation", slice_plan.accumulations, "8-bit targets added into the float32 buffer")
    return SkyPart(directions, vectors, contributes, resolution, spread, key, sum_key, level, order, slice_plan)


def _plan_sun(kept: KeptState, receivers: Receivers, sun, settings: RenderSettings,
              effects: EffectPlan) -> SunPart | None:
    direction, reason = sun_vector(sun)
    if reason:
        effects.skip("sun", 1, reason)
        return None
    resolution = settings.sun_map_resolution(receivers.clearance, receivers.sparse)
    facing = np.array([bool(len(receivers.normals)) and bool((receivers.normals @ direction > 0).any())])
    key = visibility_key(direction[None, :], facing, receivers, resolution, settings)
    vector = direction[None, :] * float(sun.direct_normal_illuminance)
    level = kept.sun_sum.factor(key, vector) if kept.sun_sum is not None else None
    if level == 1.0:
        effects.keep("sun", "sun and receivers unchanged since the last render: its sum reused")
    elif level is not None:
        effects.keep("sun", f"the same sun at {level:.6g}× its direct normal illuminance: its sum scaled")
    else:
        effects.run("sun", 1, f"direct sun, its own {resolution}² shadow map, added in float32")
    return SunPart(direction, vector, facing, resolution, key, level)
