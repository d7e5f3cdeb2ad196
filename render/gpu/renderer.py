"""Skylight illuminance on the GPU: shadow-map summation with bit decomposition.

E(P, n) = Σ_k H_k(P) · max(0, n·V_k) [lx]   (docs/design.md §2; Takada, Dobashi, Yamamoto eq. 3)

with V_k = L_k ∫_k ω dΩ the irradiance vector of sky element k. :class:`Renderer` plans a request
once (``request.plan_request``) and runs its passes, each handed its inputs:

1. receivers (``receivers``): a G-buffer of the camera view, or the probe points;
2. visibility (``visibility``): per batch of elements, shadow maps into an atlas
   (``shadow_maps``), then a compute pass storing H_k as one bit per element and receiver, kept
   while geometry, receivers and discretisation are unchanged (docs/design.md §6);
3. summation (``summation``) in the chosen accumulation mode: a float32 compute loop, or the
   paper's per-element passes into 8-bit targets with additive blending;
4. the sun: one directional light with its own finer shadow map, added in float32;
5. for probes, the edge refinement (``refinement``) of the elements they see partly.
"""
from __future__ import annotations

import time

import moderngl
import numpy as np

from render.gpu.context import ensure_current
from render.gpu.kept_sums import KeptState, KeptSum
from render.gpu.occluders import Occluders
from render.gpu.point_methods import choose as choose_point_method
from render.gpu.receiver_maps import ReceiverMaps, ReceiverRequest, plan_receivers
from render.gpu.receivers import ReceiverBuffers, Receivers, SceneMesh
from render.gpu.refinement import EdgeRefinement, Refinement
from render.gpu.request import RenderRequest, plan_request, sun_vector
from render.gpu.resources import Gpu
from render.gpu.results import CancelCallback, ProgressCallback, RenderCancelled, RenderResult, RenderStats
from render.gpu.settings import RenderSettings
from render.gpu.shadow_maps import ShadowAtlas
from render.gpu.summation import Summation
from render.gpu.visibility import Visibility, VisibilityPass
from render.plan import EffectPlan, PlannedPass
from render.scene.model import Simplification
from sky_models.errors import InputError

__all__ = ["Renderer", "RenderSettings", "RenderResult", "RenderStats", "RenderCancelled", "RenderRequest"]


class Renderer:
    """The GPU pipeline for one scene on one moderngl context (headless or a Qt widget's).

    Each request's settings are its own (``settings`` given to a call, else the renderer's); what
    is kept between requests (visibility bits, component sums, the refinement's correction) is
    keyed by everything it depends on.
    """

    def __init__(self, ctx: moderngl.Context, scene, settings: RenderSettings | None = None):
        if ctx.version_code < 430:
            raise InputError(f"the renderer needs OpenGL 4.3 (compute shaders); this context has {ctx.version_code}")
        if len(scene.faces) == 0:
            raise InputError(f"scene {scene.name!r} has no faces to render")
        ensure_current(ctx)
        self.ctx = ctx
        self.scene = scene
        self.settings = settings or RenderSettings()
        self.settings.validate()
        self.gpu = Gpu(ctx)
        self.mesh = SceneMesh(self.gpu, scene)
        self.receiver_buffers = ReceiverBuffers(self.gpu, self.mesh)
        self.occluders = Occluders(self.gpu, scene, self.mesh.triangles)
        self.atlas = ShadowAtlas(self.gpu, self.occluders)
        self.visibility = VisibilityPass(self.gpu, self.occluders, self.atlas, self.receiver_buffers)
        self.summation = Summation(self.gpu)
        self.refinement = EdgeRefinement(self.visibility)
        self.receiver_maps = ReceiverMaps(self.gpu, self.occluders)
        self.kept = KeptState()
        self._generation = 0          # counts changes of the kept state: a request is planned against one
        self._running = False         # a request is running (its progress callback may run events)

    # ---------------------------------------------------------------- state
    @property
    def sky_visibility(self) -> Visibility | None:
        """The kept visibility bits of the last sky (None when streamed or not rendered yet)."""
        return self.kept.sky_visibility

    @property
    def receivers(self) -> Receivers | None:
        """The last request's receivers."""
        return self.receiver_buffers.current

    @property
    def last_max_texel_size(self) -> float:
        """[m] the largest shadow-map texel of the last visibility pass."""
        return self.visibility.last_max_texel_size

    def nearest_distance(self, position) -> float:
        """Distance [m] from ``position`` to the closest face of the scene."""
        return self.mesh.nearest_distance(position)

    def invalidate_visibility(self) -> None:
        """Forget cached visibility (the next render redraws every shadow map)."""
        ensure_current(self.ctx)
        self.kept.forget()
        self.receiver_maps.forget()
        self._generation += 1

    def release(self) -> None:
        """Release every GL object this renderer owns."""
        ensure_current(self.ctx)
        self.gpu.park()
        self.kept.forget()
        self.receiver_maps.release()
        self.receiver_buffers.release()
        self.occluders.release()
        self.atlas.release()
        self.mesh.release()
        self.gpu.release()
        self._generation += 1

    # ---------------------------------------------------------------- requests
    def prepare_probes(self, points, normals, settings: RenderSettings | None = None) -> Receivers:
        """The receivers of probe points (local metres) with their normals, on the GPU."""
        ensure_current(self.ctx)
        settings = settings or self.settings
        return self.receiver_buffers.probes(points, normals, settings.sparse_probe_limit)

    def image_request(self, camera, width: int, height: int, sky_elements, sun,
                      settings: RenderSettings | None = None) -> RenderRequest:
        """Plan a render of the camera view (no shadow map is drawn)."""
        ensure_current(self.ctx)
        settings = settings or self.settings
        receivers = self.receiver_buffers.image(camera, width, height)
        request = plan_request(self.gpu, self.visibility, self.kept, receivers, sky_elements, sun, settings,
                               f"camera view {width}×{height}")
        request.image_size = (width, height)
        request.generation = self._generation
        _note_simplifications(request.effects, self.scene)
        return request

    def probe_request(self, points, normals, sky_elements, sun, settings: RenderSettings | None = None,
                      refined=None) -> RenderRequest | ReceiverRequest:
        """Plan a render of probe points (``refined``: see ``render_probes``) with the cheaper of
        the two methods (``point_methods.choose``), or the one ``settings.point_method`` forces."""
        settings = settings or self.settings
        settings.validate()
        refine = refined is not None and sky_elements is not None and len(sky_elements.directions)
        elements = len(sky_elements.directions) if sky_elements is not None else 0
        levels = (len(refined) if isinstance(refined, (list, tuple)) else 1) if refine else 0
        has_sky = elements > 0
        model = getattr(sky_elements, "model", None) if has_sky else None
        choice = choose_point_method(settings.point_method, len(points), elements, len(self.scene.faces),
                                     settings.receiver_map_resolution, levels, not has_sky or model is not None,
                                     warm=self.receiver_maps.warm(model, settings.receiver_map_resolution))
        if choice.method == "receivers":
            ensure_current(self.ctx)
            points = np.asarray(points, dtype=np.float64)
            normals = np.asarray(normals, dtype=np.float64)
            self.occluders.prepare(points)
            effects = EffectPlan()
            effects.method = choice.reason
            _, sun_skip = sun_vector(sun)
            request = plan_receivers(self.receiver_maps, points, normals, sky_elements, sun, settings, effects,
                                     sun_skip, bool(refine))
            request.generation = self._generation
            _note_simplifications(request.effects, self.scene)
            return request
        receivers = self.prepare_probes(points, normals, settings)
        spread = self.refinement.search_spread(sky_elements) if refine else None
        request = plan_request(self.gpu, self.visibility, self.kept, receivers, sky_elements, sun, settings,
                               f"{len(points)} probe points", spread, probes=True)
        request.effects.method = choice.reason
        request.probes = len(points)
        if refine:
            request.refined = list(refined) if isinstance(refined, (list, tuple)) else [refined]
        request.generation = self._generation
        _note_simplifications(request.effects, self.scene)
        return request

    def plan_image(self, camera, width, height, sky_elements, sun, settings: RenderSettings | None = None) -> EffectPlan:
        """The effect plan of an image render, without rendering any shadow map."""
        return self.image_request(camera, width, height, sky_elements, sun, settings).effects

    def plan_probes(self, points, normals, sky_elements, sun, settings: RenderSettings | None = None,
                    refine: bool = False) -> EffectPlan:
        """The effect plan of a probe render (``refine``: with the edge refinement's blocker search)."""
        return self.probe_request(points, normals, sky_elements, sun, settings,
                                  refined=[] if refine else None).effects

    def render_image(self, camera, width: int, height: int, sky_elements, sun, settings: RenderSettings | None = None,
                     progress: ProgressCallback | None = None, cancel: CancelCallback | None = None) -> RenderResult:
        """Illuminance image [lx] of the camera view, (height, width) float32, row 0 at the top."""
        t0 = time.perf_counter()
        return self.run(self.image_request(camera, width, height, sky_elements, sun, settings), progress, cancel, t0)

    def render_probes(self, points, normals, sky_elements, sun, settings: RenderSettings | None = None,
                      progress: ProgressCallback | None = None, cancel: CancelCallback | None = None,
                      refined=None) -> RenderResult:
        """Illuminance [lx] at probe points (local metres) with unit normals: (N,) float64.

        ``refined``: the same sky cut into Δθ/2 × Δφ/2 elements (nested in ``sky_elements``' grid),
        or a list of them at Δ/2, Δ/4, … for more levels: the edge refinement
        (``refinement.EdgeRefinement``) replaces the term of each element a probe may see partly by
        its four children's, each with its own shadow map rasterised only around the probes that
        refine its parent, and adds the correction in float64.
        """
        t0 = time.perf_counter()
        request = self.probe_request(points, normals, sky_elements, sun, settings, refined)
        return self.run(request, progress, cancel, t0)

    # ---------------------------------------------------------------- running a plan
    def run(self, request: RenderRequest, progress: ProgressCallback | None = None,
            cancel: CancelCallback | None = None, started: float | None = None) -> RenderResult:
        """Run a planned request (once, and before any other request runs on this renderer)."""
        if request.consumed:
            raise RuntimeError("this render request has already run: plan another")
        if self._running:
            raise RuntimeError("a render request is already running on this renderer")
        receivers_planned = isinstance(request, ReceiverRequest) or request.receivers is self.receivers
        if request.generation != self._generation or not receivers_planned:
            raise RuntimeError("this render request was planned before another request ran, or before the "
                               "renderer's kept state was invalidated or released: plan it again")
        request.consumed = True
        self._running = True
        try:
            if isinstance(request, ReceiverRequest):
                return self._run_receivers(request, progress, cancel, started)
            return self._run(request, progress, cancel, started)
        finally:
            self._running = False

    def _run(self, request: RenderRequest, progress, cancel, started) -> RenderResult:
        ensure_current(self.ctx)
        t0 = time.perf_counter() if started is None else started
        self._generation += 1
        main_progress = progress
        if request.refined is not None and progress is not None:  # the render, then the refinement: one bar
            main_progress = lambda f, message: progress(0.7 * f, message)  # noqa: E731
        result = self._components(request, main_progress, cancel)
        if request.probes is not None:
            n = request.probes
            result.illuminance = result.illuminance[:n]
            result.sky_illuminance = result.sky_illuminance[:n]
            result.sun_illuminance = result.sun_illuminance[:n]
            if request.refined is not None:
                self._refine(request, result, progress, cancel)
        else:
            self._as_image(request, result)
        result.stats.seconds["total"] = time.perf_counter() - t0
        return result

    def _run_receivers(self, request: ReceiverRequest, progress, cancel, started) -> RenderResult:
        """A probe request by per-receiver maps (``receiver_maps``): sky and sun per probe, each
        probe's stated bound."""
        ensure_current(self.ctx)
        t0 = time.perf_counter() if started is None else started
        self._generation += 1
        maps = self.receiver_maps.run(request.points, request.normals, request.model, request.sun,
                                      request.settings.receiver_map_resolution, progress, cancel)
        stats = RenderStats()
        stats.seconds.update(maps.seconds)
        stats.visibility_reused = maps.reused
        bounds = maps.sky_bound + maps.sun_bound
        request.effects.error_bound_lux = float(bounds.max(initial=0.0))
        result = RenderResult(maps.sky + maps.sun, maps.sky, maps.sun, request.effects, stats, None,
                              method="receivers", error_bounds=bounds, receiver_visibility=maps.visibility)
        if progress is not None:
            progress(1.0, "done")
        stats.seconds["total"] = time.perf_counter() - t0
        return result

    def _components(self, request: RenderRequest, progress, cancel) -> RenderResult:
        """The sky's and the sun's E [lx] per receiver texel, each formed, reused or scaled as planned."""
        receivers, stats = request.receivers, RenderStats()
        sky = np.zeros(receivers.texels)
        slice_plan = request.sky.slice_plan if request.sky is not None else None
        part = request.sky
        if part is not None and part.contributes.any():
            self.kept.sky_vectors = part.vectors     # the last render's sky (element_contributions)
            kept = self.kept
            if part.level == 1.0:
                sky, slice_plan = kept.sky_sum.values.copy(), kept.sky_sum.slice_plan
                stats.sky_reused = stats.visibility_reused = True
            elif part.level is not None:
                # The slice plan is this sky's (planned at the scale α·s); the integers summed are
                # the last sky's. Kept as this sky's sum from now on.
                sky = kept.sky_sum.values * part.level
                kept.sky_sum = KeptSum(part.sum_key, part.vectors.copy(), sky.copy(), slice_plan)
                stats.sky_reused = stats.sky_rescaled = stats.visibility_reused = True
            else:
                kept.sky_sum = None
                sky = self._sky_sum(request, stats, progress, cancel)
                kept.sky_sum = KeptSum(part.sum_key, part.vectors.copy(), sky.copy(), slice_plan)
        sun = np.zeros(receivers.texels)
        if request.sun is not None:
            sun = self._sun_sum(request, stats, cancel)
        if progress is not None:
            progress(1.0, "done")
        return RenderResult(sky + sun, sky, sun, request.effects, stats, slice_plan)

    def _sky_sum(self, request: RenderRequest, stats: RenderStats, progress, cancel) -> np.ndarray:
        """The sky's E [lx]: its visibility (drawn or reused), then the mode's summation."""
        part, receivers, settings = request.sky, request.receivers, request.settings
        t = time.perf_counter()
        vis, reused = self.visibility.compute(part.directions, part.contributes, receivers, part.resolution, settings,
                                              self.kept.sky_visibility, progress, cancel, spread=part.spread,
                                              key=part.visibility_key)
        stats.visibility_reused = reused
        stats.shadow_maps_drawn += 0 if reused else vis.maps_drawn
        self.kept.keep_sky_visibility(vis)   # streamed bits are consumed by this summation
        stats.seconds["visibility"] = time.perf_counter() - t
        if not np.array_equal(vis.summation_order(), part.order):
            raise RuntimeError("the visibility pass ordered the elements otherwise than the request plan")
        t = time.perf_counter()
        try:
            if settings.mode == "float":
                sky = self.summation.float_sum(vis, part.vectors, receivers)
            else:
                sky = self.summation.quantised_sum(vis, part.vectors, receivers, part.slice_plan, stats, cancel)
        finally:
            if not vis.cacheable:
                vis.release()
        stats.seconds["summation"] = time.perf_counter() - t
        if not reused:
            stats.visibility_lookups, stats.visibility_pairs, stats.maps_not_needed, batches = vis.lookups
            stats.shadow_maps_drawn -= stats.maps_not_needed
            _note_maps_not_needed(request.effects, stats.maps_not_needed, batches)
        if not vis.cacheable:
            stats.seconds["visibility"] = stats.seconds["summation"]  # interleaved with the summation
        return sky

    def _sun_sum(self, request: RenderRequest, stats: RenderStats, cancel) -> np.ndarray:
        """The sun's E [lx]: its own shadow map and a float32 sum, or the kept sum (scaled)."""
        part, kept = request.sun, self.kept
        t = time.perf_counter()
        if part.level is not None:
            values = kept.sun_sum.values * part.level
            stats.sun_reused = True
            stats.sun_rescaled = part.level != 1.0
        else:
            vis, reused = self.visibility.compute(part.direction[None, :], part.facing, request.receivers,
                                                  part.resolution, request.settings, kept.sun_visibility, None,
                                                  cancel, key=part.key)
            stats.shadow_maps_drawn += 0 if reused else vis.maps_drawn
            kept.sun_visibility = vis
            values = self.summation.float_sum(vis, part.vector, request.receivers)
        kept.sun_sum = KeptSum(part.key, part.vector.copy(), values.copy(), None)
        stats.seconds["sun"] = time.perf_counter() - t
        return values

    def _refine(self, request: RenderRequest, result: RenderResult, progress, cancel) -> None:
        """Add the edge refinement's correction to a probe result and say so in its plan."""
        t = time.perf_counter()
        report = None if progress is None else (
            lambda f, message: progress(0.7 + 0.3 * f, f"edge refinement: {message}"))
        refinement = self.refinement.correct(self.kept, request.receivers, request.probes, request.sky_elements,
                                             request.refined, request.settings, report, cancel,
                                             visibility_key=request.sky.visibility_key)
        _describe_refinement(result.plan, refinement)
        result.sky_illuminance = result.sky_illuminance + refinement.correction
        result.illuminance = result.illuminance + refinement.correction
        result.stats.shadow_maps_drawn += refinement.maps
        result.stats.seconds["refinement"] = time.perf_counter() - t
        if progress is not None:
            progress(1.0, "done")

    def _as_image(self, request: RenderRequest, result: RenderResult) -> None:
        """Reshape a camera request's per-texel values into images, row 0 at the top."""
        width, height = request.image_size
        receivers = request.receivers
        flip = lambda a: np.ascontiguousarray(a.reshape(height, width, *a.shape[1:])[::-1])  # noqa: E731
        result.illuminance = flip(result.illuminance).astype(np.float32)
        result.sky_illuminance = flip(result.sky_illuminance).astype(np.float32)
        result.sun_illuminance = flip(result.sun_illuminance).astype(np.float32)
        pos, nrm = receivers.host_position[::-1], receivers.host_normal[::-1]
        result.mask = np.ascontiguousarray(pos[..., 3] > 0.5)
        result.positions = np.ascontiguousarray(pos[..., :3])
        result.normals = np.ascontiguousarray(nrm[..., :3])
        result.albedo = np.ascontiguousarray(nrm[..., 3])

    # ---------------------------------------------------------------- for tests and tools
    def occluder_ceilings(self, points: np.ndarray, normals: np.ndarray, arcs=None, offset: float = 0.0,
                          clear_beyond: float | None = None) -> np.ndarray:
        """Occluder ceilings (sine of the highest elevation at which an occluder may be seen) of
        probe receivers: (N,) over the whole circle, or (len(arcs), N) within each azimuth arc
        [start, end] [rad] (atan2(x, y), less than half a turn; at most 64). The visibility pass
        skips the elements above them; this is how the tests check it. Seen from ``offset`` [m]
        along the normals; with ``clear_beyond`` [m], the probes farther than that from every
        face are seen from themselves with the boxes grown by ``offset`` instead (as the
        visibility pass does for probes whose offset may shrink)."""
        receivers = self.prepare_probes(points, normals)
        self.occluders.prepare(receivers.points)
        if clear_beyond is not None:
            self.receiver_buffers.set_clearance(receivers, 2.0 * clear_beyond)
        rows = self.occluders.ceilings(receivers, np.arange(receivers.count, dtype=np.uint32), offset, 0.0,
                                       [] if arcs is None else [tuple(a) for a in arcs], clear_beyond=clear_beyond)
        return rows[-1] if arcs is None else rows[:-1]

    def element_contributions(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-element float32 f_k of the last render's sky, as the GPU computes them.

        Returns (element ids in summation order, (K, texels) float32). For tests of the planner's
        arithmetic (``accumulation.exact_bits_sum``); uses the cached visibility and receivers.
        """
        ensure_current(self.ctx)
        vis, receivers = self.kept.sky_visibility, self.receivers
        if vis is None or vis.key is None or receivers is None or not vis.cacheable:
            raise RuntimeError("render first: no cached visibility")
        return self.summation.element_contributions(vis, self.kept.sky_vectors, receivers)


def _note_simplifications(effects, scene) -> None:
    """List in the plan what of the model is not simulated as it is (the loader's ``Simplification``
    notes: textures, mirrors, glass transmission, parts left out)."""
    for note in getattr(getattr(scene, "report", None), "notes", ()):
        if isinstance(note, Simplification):
            effects.skip("model feature", 1, str(note))


def _note_maps_not_needed(effects, count: int, batches: int) -> None:
    """Move the planned maps that no receiver needed (found by the occluder ceilings), and their
    batches' visibility passes, to the skips."""
    if not count:
        return
    less = {"shadow map": count, "visibility pass": batches}
    effects.passes = [PlannedPass(p.name, p.count - less[p.name], p.reason) if p.name in less else p
                      for p in effects.passes]
    effects.skip("shadow map", count, "no receiver's occluder ceiling reaches these elements (found as the maps "
                 "were drawn): not drawn, every receiver sees them (H = 1)")


def _describe_refinement(plan: EffectPlan, refinement: Refinement) -> None:
    """The edge refinement's line in a probe request's effect plan."""
    what = (f"{refinement.pairs} probe × element pairs seen partly (visibility or facing differs from a "
            "neighbour's, or a blocker search in the element's map finds part of it open or blocked), each "
            "element replaced by its 4 half-size children"
            + (f", {refinement.levels} levels deep" if refinement.levels > 1 else "") + ", added in float64")
    if refinement.limited:
        what += f"; refined: {refinement.limited}"
    if refinement.skipped:
        plan.skip("edge refinement", 1, refinement.skipped)
    elif refinement.reused and refinement.level != 1.0:
        plan.skip("edge refinement", refinement.pairs,
                  what + f": the same sky at {refinement.level:.6g}× its level, correction scaled")
    elif refinement.reused:
        plan.skip("edge refinement", refinement.pairs, what + ": sky and probes unchanged, correction reused")
    else:
        plan.run("edge refinement", refinement.maps,
                 f"shadow maps of children, each only around the probes refining its parent: {what}")
