"""Skylight illuminance on the GPU: shadow-map summation with bit decomposition.

E(P, n) = Σ_k H_k(P) · max(0, n·V_k) [lx]   (docs/design.md §2; Takada, Dobashi, Yamamoto eq. 3)

with V_k = L_k ∫_k ω dΩ the irradiance vector of sky element k. A render runs in stages:

1. receivers: a G-buffer of the camera view (world position, normal facing the camera, albedo),
   or the probe points uploaded into the same kind of buffer;
2. visibility: for each batch of elements, orthographic shadow maps into the tiles of an atlas
   (``shadow_maps``), then a compute pass storing H_k as one bit per element and receiver. The
   bits are kept while geometry, receivers and discretisation are unchanged, so a change of sky or
   sun brightness redraws no shadow map (docs/design.md §6);
3. summation in the chosen accumulation mode (``accumulation``): a float32 compute loop, or the
   paper's per-element passes into 8-bit targets with additive blending;
4. the sun: one directional light with its own finer shadow map, added in float32.
"""
from __future__ import annotations

import hashlib
import math
import time
from contextlib import closing
from dataclasses import dataclass, field, replace
from typing import Callable

import moderngl
import numpy as np
import trimesh

from render.gpu.accumulation import MODES, SlicePlan, plan_accumulation, validate_bits
from render.gpu.camera import gl_matrix_bytes, nearest_distance, view_projection
from render.gpu.context import ensure_current
from render.gpu.light_frames import (
    FRAME_BYTES,
    OCCLUDER_BOXES,
    SEARCH_TEXEL_MOST,
    LightFrames,
    azimuth_arc,
    element_lowest,
    fit_light_frames,
    occluder_boxes,
    occluder_face_mask,
    pack_frames,
)
from render.gpu.programs import load_compute, load_program
from render.plan import EffectPlan
from render.scene.geometry import clearance_within
from sky_models.errors import InputError

MIB = 1 << 20
SSBO_LIMIT_BYTES = 128 * MIB          # GL_MAX_SHADER_STORAGE_BLOCK_SIZE on llvmpipe
MAX_TEXTURE = 16384
LOCAL_SIZE = 8
MAX_BATCH = 128                       # shadow maps per atlas (light frames in one uniform block)
MAX_ELEMENTS = 4096                   # elements per summation segment (one 64 KiB uniform block)
SLICE_TABLE_UNIT = 12                 # texture units of element_pass.glsl's slice table and classes (after the 8-bit sources)
TABLE_NORMALS = 64                    # receiver normals whose `bits` slices are tabulated (element_pass.glsl)
GL_CLIP_DISTANCE0 = 0x3000

ProgressCallback = Callable[[float, str], None]
CancelCallback = Callable[[], bool]


class RenderCancelled(Exception):
    """The user cancelled a render; nothing partial is returned."""


@dataclass(frozen=True)
class RenderSettings:
    """How the sum is formed (docs/design.md §3) and the shadow-map parameters."""

    mode: str = "bits"
    slices: int = 8     # the same s·Σq_k as the paper's 4 slices, in fewer passes (docs/design.md §3)
    bits: int = 16
    shadow_resolution: int = 1024
    sun_resolution: int = 2048
    # Receiver offset along its normal and slope-scaled depth bias, in texels of each map: chosen
    # with tests/render/gpu/test_render_bias.py (no acne on roofs and facades, receivers 1 cm from a 0.3 m wall).
    normal_offset_texels: float = 0.5
    depth_bias_texels: float = 0.5
    atlas_bytes: int = 256 * MIB
    visibility_cache_bytes: int = 768 * MIB
    # Up to this many probes, each map is rasterised only in small windows around the probes'
    # projections, at probe_shadow_resolution at least: finer maps at a fraction of the cost. Each
    # window draws every occluder again, so past a dozen or two probes whole maps are cheaper: with
    # two levels of edge refinement at 2° (llvmpipe, 2026-12-18) windows took 17 s and whole maps
    # 20 s for 16 courtyard sensors, 22 s / 41 s for 12 of the house's, 115 s / 40 s for 24 of
    # them, 133 s / 50 s for 48 (the same values to 0.2 % against a 0.25° ray cast either way).
    sparse_probe_limit: int = 16
    probe_shadow_resolution: int = 2048
    # The sun's map for probes and grids, at least: one map fitted to the probes' spread, so its
    # texels set how near a sun-shadow edge a probe is still on its right side (2.4 cm at 2048²
    # over 50 m, 6 mm at 8192²; checked against Radiance). One map costs no measurable time on
    # llvmpipe (14 400 sensors: 5.04 s at 2048², 5.05 s at 8192²); its 256 MiB atlas is the size of
    # the probes' sky atlas (16 maps of 2048²), and it is kept within atlas_bytes.
    probe_sun_resolution: int = 8192
    # The edge refinement's children, at least: their maps are rasterised only in windows around the
    # probes that refine their parents, so finer texels cost little, and a window's strip of sky
    # seen at a grazing angle (0.6° between a sill and an overhang) keeps its width. House DF grid
    # (165 sensors, 2°, llvmpipe, 2026-12-22) against a 0.25° ray cast, mean / worst error, children
    # at the maps' 1024²: 0.22 % / 1.2 %, 70 s; at 2048²: 0.13 % / 0.63 %, 72 s; at 4096²: 0.11 % /
    # 0.80 %, 89 s (measured with a search rule since dropped; 4096² without it: 0.10 % / 0.82 %,
    # 83 s). Behind the house's SE window among 66 probes, against Radiance (with that rule): +5.0 %
    # at 2048², −1.5 % at 4096² (CIE 15). At levels that search, the search's reach sets the texels
    # (fit_light_frames): the finer resolution pays at the last level.
    refine_shadow_resolution: int = 4096

    def map_resolution(self, base: int, sparse: bool) -> int:
        """The shadow-map resolution used: ``base``, raised for sparse probe requests."""
        return max(base, self.probe_shadow_resolution) if sparse else base

    def sun_map_resolution(self, probes: bool, sparse: bool) -> int:
        """The sun's shadow-map resolution: ``sun_resolution``, raised for probe requests to
        ``probe_sun_resolution`` as far as one map fits ``atlas_bytes``."""
        base = self.map_resolution(self.sun_resolution, sparse)
        if not probes:
            return base
        fits = 1 << int(math.floor(math.log2(math.sqrt(max(self.atlas_bytes, 4 * 16 * 16) / 4.0))))
        return max(base, min(self.probe_sun_resolution, fits))

    def validate(self) -> None:
        if self.mode not in MODES:
            raise InputError(f"unknown accumulation mode {self.mode!r}; choose one of {', '.join(MODES)}")
        if self.mode == "bits":
            validate_bits(self.bits, self.slices)
        for name in ("shadow_resolution", "sun_resolution", "probe_shadow_resolution", "probe_sun_resolution",
                     "refine_shadow_resolution"):
            res = getattr(self, name)
            if not (16 <= res <= 8192) or res & (res - 1):
                raise InputError(f"{name.replace('_', ' ')} must be a power of two from 16 to 8192, got {res}")


@dataclass
class RenderStats:
    shadow_maps_drawn: int = 0
    element_passes: int = 0
    accumulations: int = 0
    visibility_reused: bool = False
    # The component's sum itself was reused: nothing it depends on changed since the last render
    # (a sun change leaves the sky's sum as it was, a sky change the sun's; docs/design.md §6).
    sky_reused: bool = False
    # The sky is the last one's distribution at another level (V_k = α·V_k,last): its sum was
    # scaled by α instead of formed again (every mode's integers are the same at the scale α·s).
    sky_rescaled: bool = False
    sun_reused: bool = False
    sun_rescaled: bool = False   # the same sun at another brightness: its sum scaled
    # Receiver × sky element pairs the visibility pass ran for (at most these read a shadow map),
    # of all pairs of valid receivers and mapped elements: for the others the element lies above
    # the receiver's occluder ceiling (occluder_ceiling.glsl).
    visibility_lookups: int = 0
    visibility_pairs: int = 0
    seconds: dict = field(default_factory=dict)


@dataclass
class RenderResult:
    """Illuminance [lx]: an (H,W) float32 image (row 0 at the top) or (N,) float64 probe values."""

    illuminance: np.ndarray
    sky_illuminance: np.ndarray
    sun_illuminance: np.ndarray
    plan: EffectPlan
    stats: RenderStats
    slice_plan: SlicePlan | None
    mask: np.ndarray | None = None       # image: True where geometry was hit
    normals: np.ndarray | None = None    # image: (H,W,3) normal facing the camera
    positions: np.ndarray | None = None  # image: (H,W,3) local world position [m]
    albedo: np.ndarray | None = None     # image: (H,W) reflectance


@dataclass
class _Receivers:
    position: moderngl.Texture
    normal: moderngl.Texture
    size: tuple[int, int]
    key: str
    points: np.ndarray        # (M,3) receiver positions used to fit the maps
    normals: np.ndarray       # (M,3) their normals
    count: int                # valid receivers
    host_position: np.ndarray  # (H,W,4)
    host_normal: np.ndarray    # (H,W,4)
    sparse: bool = False       # a few probes: maps are rasterised only around them
    clearance: bool = False    # probes: normal.w is each one's distance to the nearest face [m], up to clearance_cap
    clearance_cap: float = 0.0  # [m] (0: not known yet; all 0: the full normal offset)
    _classes: tuple | None = None

    def normal_classes(self) -> tuple[np.ndarray, moderngl.Texture]:
        """The ``TABLE_NORMALS`` commonest receiver normals (float32, bit for bit) and, per texel,
        the index of its normal among them (−1: another normal, or no receiver) in an int32
        texture (on llvmpipe a texel fetch costs less than a storage-buffer read at a per-pixel
        index)."""
        if self._classes is None:
            normals, classes = normal_classes(self.host_position, self.host_normal)
            texture = self.position.ctx.texture(self.size, 1, classes.tobytes(), dtype="i4")
            texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self._classes = normals, texture
        return self._classes

    @property
    def texels(self) -> int:
        return self.size[0] * self.size[1]

    def bind(self, program) -> None:
        """Bind the receiver textures to units 1 and 2 and set the program's receiver uniforms."""
        self.position.use(location=1)
        self.normal.use(location=2)
        _set_uniforms(program, receiver_position=1, receiver_normal=2, receiver_size=self.size)

    def release(self) -> None:
        self.position.release()
        self.normal.release()
        if self._classes is not None:
            self._classes[1].release()


@dataclass
class _Chunk:
    """Visibility bits of some elements: ``elements[i]`` has bit slot i in ``buffer``."""

    elements: np.ndarray
    buffer: moderngl.Buffer | None
    partial: moderngl.Buffer | None = None   # bits of the elements a receiver may see partly (a search)
    # Per receiver, a bit per word of ``buffer`` that is not all seen (visibility.glsl's
    # hidden_words): the float summation of a table normal reads only those words.
    hidden_words: moderngl.Buffer | None = None

    def release(self) -> None:
        for buffer in (self.buffer, self.partial, self.hidden_words):
            if buffer is not None:
                buffer.release()


class _ReceiverQueue:
    """The valid receivers of a request as the visibility shader's ``Queue`` (texel index,
    occluder ceiling), ordered so that the receivers a run of elements needs come first.

    A run of elements (≤ 32, within one word) whose lowest direction has sine L needs the
    receivers whose ceiling over the run's azimuths (``occluder_ceiling.glsl``) is at least L.
    Runs with the same arc share a segment of the queue: its receivers sorted by how many of those
    runs' thresholds their ceiling reaches, most first, and within that in texel order (neighbours
    stay together for the texture caches); receivers that reach none are left out. Each run takes
    a prefix of its segment: ``runs[i]`` = (first record, receivers). Segments start on 256-byte
    boundaries, so that a run's records can be bound as a window of the buffer
    (GL_SHADER_STORAGE_BUFFER_OFFSET_ALIGNMENT ≤ 256).
    """

    SEGMENT_BYTES = 64 * MIB   # all arcs' segments together; runs beyond share the full circle's
    MAX_WEDGES = 64            # distinct arcs at most (occluder_ceiling.glsl's uniform array)
    ALIGN = 32                 # records (8 bytes each) per 256 bytes
    BLOCK_BYTES = SSBO_LIMIT_BYTES   # what one dispatch binds: a run's window, a slice of ceilings

    #: Grids [°] the arcs are widened to: runs of elements sampled at different azimuths within
    #: their elements (stratified samples) then share the arc of their elements' columns.
    ARC_STEPS_DEG = (1.0, 2.5, 5.0, 10.0, 22.5, 45.0)
    #: Arcs are widened to the coarsest grid that makes them at most this much wider in all.
    ARC_GROWTH_MOST = 1.15

    @classmethod
    def wedges(cls, arcs: list, receivers: int) -> tuple[list, list]:
        """The distinct arcs that get a segment of their own (as many as memory allows) and, per
        run, its segment: an index into them, or len(them) for the full circle.

        Each distinct arc costs every receiver a pass over the occluder boxes
        (``occluder_ceiling.glsl``), so the arcs are widened to the coarsest grid of
        ARC_STEPS_DEG that leaves them at most ARC_GROWTH_MOST times as wide in all (the arcs of
        runs of the same columns then coincide: at Δφ = 5°, 13 arcs instead of 41), and further
        where still more are distinct than get a segment. A wider arc only raises its receivers'
        ceilings: more lookups, never a wrong bit."""
        most = min(cls.MAX_WEDGES, max(0, cls.SEGMENT_BYTES // max(1, 8 * receivers) - 1))

        def width(of):   # of the arcs given (not the full circle), a full circle where widened to one
            return sum(2.0 * math.pi if a is None else a[1] - a[0] for a, given in zip(of, arcs) if given is not None)

        grids = [[widened_arc(a, math.radians(step)) for a in arcs] for step in cls.ARC_STEPS_DEG]
        coarsest = max((i for i, g in enumerate(grids) if width(g) <= cls.ARC_GROWTH_MOST * width(arcs)), default=None)
        options = [arcs, *grids] if coarsest is None else grids[coarsest:]
        for tried in options:
            distinct = list(dict.fromkeys(a for a in tried if a is not None))
            if len(distinct) <= most:
                arcs = tried
                break
        else:   # none fits: the first arcs as given get segments, the others the full circle
            distinct = list(dict.fromkeys(a for a in arcs if a is not None))[:most]
        return distinct, [distinct.index(a) if a in distinct else len(distinct) for a in arcs]

    def __init__(self, ctx: moderngl.Context, texel: np.ndarray, ceilings: np.ndarray, wedge: list,
                 thresholds: np.ndarray):
        """``texel``: the valid receivers' texel indices; ``ceilings``: (arcs + 1, receivers) their
        ceilings (``Renderer._occluder_ceilings``, the last row the full circle); ``wedge``: per
        run, its row (``wedges``); ``thresholds``: per run, the float32 sine of its lowest element
        direction."""
        thresholds = np.asarray(thresholds, dtype=np.float32)
        wedge = np.asarray(wedge, dtype=np.int64)
        self.runs, records, start = [None] * len(wedge), [], 0
        for w in np.unique(wedge):
            mine = np.nonzero(wedge == w)[0]
            levels = np.unique(thresholds[mine])
            # Levels ≤ ceiling + a margin for float32 rounding; a receiver that reaches none is
            # needed by no run of the segment and is left out of it.
            ceiling = ceilings[w] + np.float32(1e-6)
            reached = np.searchsorted(levels, ceiling, side="right").astype(np.uint16)
            needed = np.flatnonzero(reached)
            order = needed[np.argsort(len(levels) - reached[needed], kind="stable")]   # a radix sort
            # receivers reaching more than r levels, for r = 0 .. len(levels)
            beyond = len(needed) - np.cumsum(np.bincount(reached[needed], minlength=len(levels) + 1))
            ranks = np.searchsorted(levels, thresholds[mine], side="left")
            for i, rank in zip(mine.tolist(), ranks.tolist()):
                self.runs[i] = (start, int(beyond[rank]))
            padded = -(-len(order) // self.ALIGN) * self.ALIGN
            record = np.zeros((padded, 2), dtype=np.uint32)
            record[:len(order), 0] = texel[order]
            record[:len(order), 1] = ceiling[order].view(np.uint32)
            records.append(record)
            start += padded
        self.receivers = len(texel)
        data = np.concatenate(records) if records and start else np.zeros((self.ALIGN, 2), np.uint32)
        self.buffer = ctx.buffer(data)

    def windows(self, run: int):
        """(byte offset, records) windows of run ``run``'s receivers, each within one storage block."""
        first, count = self.runs[run]
        most = self.BLOCK_BYTES // 8 // self.ALIGN * self.ALIGN
        for start in range(0, count, most):
            yield 8 * (first + start), min(most, count - start)

    def release(self) -> None:
        self.buffer.release()


@dataclass
class _Visibility:
    key: str
    chunks: list[_Chunk]         # computed and kept (empty when streamed)
    always_visible: np.ndarray   # elements no occluder can block (H = 1, no map)
    maps_drawn: int
    mapped: np.ndarray           # elements with a shadow map, in summation order
    stream: object = None        # generator of chunks, computed as the summation reaches them
    lookups: list = field(default_factory=lambda: [0, 0])   # receiver × element pairs: read, all

    @property
    def cacheable(self) -> bool:
        return self.stream is None

    def release(self) -> None:
        for chunk in self.chunks:
            chunk.release()
        self.chunks = []
        if self.stream is not None:
            self.stream.close()
        self.key = None     # released bits match no request (a cancelled rebuild leaves it referenced)


@dataclass
class _Refinement:
    """An edge refinement's outcome (``Renderer._edge_correction``)."""

    key: str
    correction: np.ndarray          # (probes,) [lx], added in float64
    pairs: int                      # probe × element pairs seen partly
    maps: int = 0                   # children's maps drawn now
    reused: bool = False            # the correction of the same sky and probes, kept
    limited: str | None = None      # which pairs were refined, when not all
    skipped: str | None = None      # why nothing was refined
    levels: int = 0                 # levels of children drawn (1: Δ/2; 2: Δ/2 then Δ/4)
    vectors: np.ndarray | None = field(default=None, repr=False)  # every level's V_k, stacked [lx]
    level: float = 1.0              # reused: the correction scaled by this (the sky at another level)


@dataclass
class _KeptSum:
    """A component's last sum (the sky's or the sun's), what it depends on, and the V_k it was
    formed from."""

    key: str                 # visibility and the mode's arithmetic (not the V_k)
    vectors: np.ndarray      # (K,3) float64 V_k [lx] (the sun: its direction × direct normal illuminance)
    values: np.ndarray       # E per receiver [lx]
    slice_plan: SlicePlan | None

    def factor(self, key: str, vectors: np.ndarray) -> float | None:
        """α with ``vectors`` = α·(these V_k), if the sum can be scaled to theirs; else None."""
        return level_factor(vectors, self.vectors) if key == self.key else None


#: Largest |V_new − α·V_old| relative to max |V_new| at which a sky counts as the last one's
#: distribution at another level: float64 rounding of a model evaluated at two levels is ~1e-16.
LEVEL_TOLERANCE = 1e-12


def level_factor(new: np.ndarray, old: np.ndarray) -> float | None:
    """α > 0 with ``new`` = α·``old`` (to LEVEL_TOLERANCE), else None.

    Every mode's sum is linear in the V_k at a scale proportional to them (``plan_accumulation``:
    s ∝ max_k |V_k| or Σ_k |V_k|), so a sky that changes only its level needs no new sum: the
    integers q_k = round(f_k / s) are those of α·V_k at α·s (in exact arithmetic; the GPU's float32
    products may round a few of them the other way), and α times the last result is within α times
    its bound, the new plan's bound, of the new exact sum.
    """
    new, old = np.asarray(new, dtype=np.float64), np.asarray(old, dtype=np.float64)
    if new.shape != old.shape or not new.size:
        return None
    norm = float(np.vdot(old, old))
    if not np.isfinite(norm) or norm <= 0.0:
        return None
    alpha = float(np.vdot(new, old)) / norm
    peak = float(np.abs(new).max())
    if not (np.isfinite(alpha) and alpha > 0.0) or np.abs(new - alpha * old).max() > LEVEL_TOLERANCE * peak:
        return None
    return alpha


def _digest(*arrays) -> str:
    h = hashlib.sha1()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes() if isinstance(a, np.ndarray) else repr(a).encode())
    return h.hexdigest()


class Renderer:
    """The GPU pipeline for one scene on one moderngl context (headless or a Qt widget's)."""

    def __init__(self, ctx: moderngl.Context, scene, settings: RenderSettings | None = None):
        if ctx.version_code < 430:
            raise InputError(f"the renderer needs OpenGL 4.3 (compute shaders); this context has {ctx.version_code}")
        if len(scene.faces) == 0:
            raise InputError(f"scene {scene.name!r} has no faces to render")
        self.ctx = ctx
        ensure_current(ctx)
        self.scene = scene
        self.settings = settings or RenderSettings()
        self.settings.validate()
        self._programs: dict = {}
        tri = scene.vertices[scene.faces]                                  # (F,3,3) local metres
        self._triangles = tri
        self._proximity_mesh = None      # the scene as a trimesh, for the probes' clearance
        normals = np.repeat(scene.face_normals, 3, axis=0)
        albedo = np.repeat(np.asarray(scene.face_albedo, dtype=np.float64), 3)[:, None]
        data = np.hstack([tri.reshape(-1, 3), normals, albedo]).astype("f4")
        self._mesh_buffer = ctx.buffer(data.tobytes())
        self._mesh_vao = ctx.vertex_array(
            self._program("gbuffer.glsl"), [(self._mesh_buffer, "3f 3f 1f", "in_position", "in_normal", "in_albedo")]
        )
        self._occluders: tuple[str, moderngl.Buffer, moderngl.VertexArray, np.ndarray] | None = None
        self._atlas: tuple[tuple, moderngl.Texture, moderngl.Framebuffer] | None = None
        self._sky_visibility: _Visibility | None = None
        self._sun_visibility: _Visibility | None = None
        self._receivers: _Receivers | None = None
        # The last sky and sun sums: a render that changes only one component recomputes only that
        # one, and a sky that only changes its level scales the sky's.
        self._sky_sum: _KeptSum | None = None
        self._refinement: _Refinement | None = None   # the last edge refinement (kept, or scaled with the sky)
        self._sun_sum: _KeptSum | None = None
        self._last_fit: tuple | None = None
        self._solid_vertices = 0
        self._nearest: tuple | None = None
        self.last_max_texel_size = 0.0   # [m] largest shadow-map texel of the last visibility pass
        self._parking = None
        self._windowed = None            # shadow_depth.glsl's windowed programs (False: unsupported)

    # ---------------------------------------------------------------- resources
    def _program(self, name: str, **defines):
        key = (name, tuple(sorted(defines.items())))
        if key not in self._programs:
            if name in ("visibility.glsl", "shadow_depth.glsl"):
                defines = {"MAX_BATCH": MAX_BATCH, **defines}
            if name == "visibility.glsl":
                defines = {"OFFSET_FULL_TEXELS": repr(float(OFFSET_FULL_TEXELS)),
                           "OFFSET_NONE_TEXELS": repr(float(OFFSET_NONE_TEXELS)), **defines}
            if name in ("sum_float.glsl", "element_pass.glsl"):
                defines = {"MAX_ELEMENTS": MAX_ELEMENTS, **defines}
            if name == "sum_float.glsl":
                defines = {"TABLE_NORMALS": TABLE_NORMALS, **defines}
            if name == "occluder_ceiling.glsl":
                defines = {"MAX_OCCLUDER_BOXES": OCCLUDER_BOXES, "MAX_WEDGES": _ReceiverQueue.MAX_WEDGES, **defines}
            if name in ("visibility.glsl", "sum_float.glsl", "occluder_ceiling.glsl"):
                self._programs[key] = load_compute(self.ctx, name, defines)
            else:
                self._programs[key] = load_program(self.ctx, name, defines)
        return self._programs[key]

    def _park(self) -> None:
        """Bind framebuffer 0 before releasing a bound framebuffer.

        moderngl rebinds the last bound framebuffer after creating another; binding a deleted
        framebuffer is GL_INVALID_OPERATION.
        """
        if self._parking is None:
            self._parking = self.ctx.detect_framebuffer(0)
        self._parking.use()

    def release(self) -> None:
        """Release every GL object this renderer owns."""
        ensure_current(self.ctx)
        self._park()
        for vis in (self._sky_visibility, self._sun_visibility):
            if vis is not None:
                vis.release()
        if self._receivers is not None:
            self._receivers.release()
        if self._occluders is not None:
            self._release_occluders()
        if self._atlas is not None:
            self._atlas[2].release()
            self._atlas[1].release()
        self._mesh_vao.release()
        self._mesh_buffer.release()
        for prog in self._programs.values():
            prog.release()
        self._programs.clear()
        self._windowed = None
        self._sky_visibility = self._sun_visibility = self._receivers = None
        self._sky_sum = self._sun_sum = None
        self._occluders = self._atlas = None

    def invalidate_visibility(self) -> None:
        """Forget cached visibility (the next render redraws every shadow map)."""
        ensure_current(self.ctx)
        for vis in (self._sky_visibility, self._sun_visibility):
            if vis is not None:
                vis.release()
        self._sky_visibility = self._sun_visibility = None
        self._sky_sum = self._sun_sum = None
        self._refinement = None

    # ---------------------------------------------------------------- receivers
    def _set_receivers(self, receivers: _Receivers) -> _Receivers:
        if self._receivers is not None and self._receivers.key == receivers.key:
            receivers.release()
            return self._receivers
        if self._receivers is not None:
            self._receivers.release()
        self._receivers = receivers
        return receivers

    def _image_receivers(self, camera, width: int, height: int) -> _Receivers:
        if width < 1 or height < 1 or width > MAX_TEXTURE or height > MAX_TEXTURE:
            raise InputError(f"image size must be 1..{MAX_TEXTURE} pixels a side, got {width}×{height}")
        bounds = np.array([self.scene.vertices.min(0), self.scene.vertices.max(0)])
        vp = view_projection(camera, width, height, bounds, self.nearest_distance(camera.position))
        key = _digest("image", vp, width, height, self.scene.vertices, self.scene.faces)
        if self._receivers is not None and self._receivers.key == key:
            return self._receivers
        ctx = self.ctx
        position = ctx.texture((width, height), 4, dtype="f4")
        normal = ctx.texture((width, height), 4, dtype="f4")
        for tex in (position, normal):
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        depth = ctx.depth_renderbuffer((width, height))
        fbo = ctx.framebuffer(color_attachments=[position, normal], depth_attachment=depth)
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
        prog = self._program("gbuffer.glsl")
        prog["view_projection"].write(gl_matrix_bytes(vp))
        prog["camera_position"].value = tuple(float(x) for x in camera.position)
        self._mesh_vao.render(moderngl.TRIANGLES)
        host_pos = np.frombuffer(position.read(), dtype="f4").reshape(height, width, 4).copy()
        host_nrm = np.frombuffer(normal.read(), dtype="f4").reshape(height, width, 4).copy()
        self._park()
        fbo.release()
        depth.release()
        ctx.disable(moderngl.DEPTH_TEST)
        hit = host_pos[..., 3] > 0.5
        points = host_pos[hit][:, :3].astype(np.float64)
        normals = host_nrm[hit][:, :3].astype(np.float64)
        return self._set_receivers(_Receivers(position, normal, (width, height), key,
                                              _fit_points(points), _distinct_normals(normals),
                                              int(hit.sum()), host_pos, host_nrm))

    def nearest_distance(self, position) -> float:
        """Distance [m] from ``position`` to the closest face of the scene (kept for the last
        position: O(faces) to compute, and every render of an unchanged view asks again)."""
        key = tuple(float(x) for x in np.asarray(position, dtype=np.float64))
        if self._nearest is None or self._nearest[0] != key:
            self._nearest = (key, nearest_distance(self._triangles, key))
        return self._nearest[1]

    def _probe_receivers(self, points: np.ndarray, normals: np.ndarray) -> _Receivers:
        points = np.asarray(points, dtype=np.float64)
        normals = np.asarray(normals, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 3 or normals.shape != points.shape:
            raise InputError("probe points and normals must both be (N, 3) arrays")
        if len(points) == 0:
            raise InputError("no probe points given")
        if not (np.isfinite(points).all() and np.isfinite(normals).all()):
            raise InputError("probe points and normals must be finite (NaN or inf found)")
        lengths = np.linalg.norm(normals, axis=1)
        if np.any(lengths < 1e-12):
            raise InputError(f"probe {int(np.argmin(lengths))} has a zero normal")
        normals = normals / lengths[:, None]
        key = _digest("probes", points, normals, self.settings.sparse_probe_limit)
        if self._receivers is not None and self._receivers.key == key:
            return self._receivers
        n = len(points)
        width = min(n, 1024)
        height = -(-n // width)
        pos = np.zeros((height * width, 4), dtype="f4")
        nrm = np.zeros((height * width, 4), dtype="f4")
        pos[:n, :3], pos[:n, 3] = points, 1.0
        nrm[:n, :3] = normals
        position = self.ctx.texture((width, height), 4, data=pos.tobytes(), dtype="f4")
        normal = self.ctx.texture((width, height), 4, data=nrm.tobytes(), dtype="f4")
        for tex in (position, normal):
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        return self._set_receivers(_Receivers(position, normal, (width, height), key, points, normals, n,
                                              pos.reshape(height, width, 4), nrm.reshape(height, width, 4),
                                              sparse=n <= self.settings.sparse_probe_limit, clearance=True))

    def _set_clearance(self, receivers: _Receivers, cap: float) -> None:
        """Write each probe's clearance, up to ``cap`` [m], into its normal's w (visibility.glsl):
        a map whose texels are at least cap / OFFSET_NONE_TEXELS cannot tell a larger one apart."""
        if not receivers.clearance or cap <= receivers.clearance_cap:
            return
        if self._proximity_mesh is None:
            self._proximity_mesh = trimesh.Trimesh(vertices=np.asarray(self.scene.vertices, dtype=np.float64),
                                                   faces=np.asarray(self.scene.faces), process=False)
        host = receivers.host_normal.reshape(-1, 4)
        host[:receivers.count, 3] = clearance_within(self._proximity_mesh, receivers.points, cap)
        receivers.normal.write(receivers.host_normal.tobytes())   # float32 already
        receivers.clearance_cap = cap

    # ---------------------------------------------------------------- visibility
    def _occluder_vao(self, receiver_points: np.ndarray):
        """(vao, triangles) of the faces that can occlude these receivers: faces of solids first
        (``self._solid_vertices`` vertices), then the others."""
        scene = self.scene
        mask = occluder_face_mask(scene.vertices, scene.faces, scene.face_normals, receiver_points)
        key = _digest(mask)
        if self._occluders is None or self._occluders[0] != key:
            if self._occluders is not None:
                self._release_occluders()
            solid = scene.face_closed if scene.face_closed is not None else np.zeros(len(scene.faces), bool)
            order = np.concatenate([np.nonzero(mask & solid)[0], np.nonzero(mask & ~solid)[0]])
            self._solid_vertices = 3 * int((mask & solid).sum())
            tri = self._triangles[order].reshape(-1, 3).astype("f4")
            buffer = self.ctx.buffer(tri.tobytes() if len(tri) else np.zeros(9, "f4").tobytes())
            vao = self.ctx.vertex_array(self._program("shadow_depth.glsl"), [(buffer, "3f", "in_position")])
            windowed = self._windowed_programs()
            windowed_vao = None if windowed is None else \
                self.ctx.vertex_array(windowed[1], [(buffer, "3f", "in_position")])
            occluders = self._triangles[mask]
            self._occluders = (key, buffer, vao, occluders.reshape(-1, 3), occluder_boxes(occluders), windowed_vao)
        return self._occluders[2], self._occluders[3]

    def _release_occluders(self) -> None:
        for obj in (self._occluders[5], self._occluders[2], self._occluders[1]):
            if obj is not None:
                obj.release()

    def _windowed_programs(self):
        """(clear, draw) programs of shadow_depth.glsl's windowed variant, or None where the GL
        has no storage blocks in vertex shaders (GL 4.3 allows none): then a draw per window."""
        if self._windowed is None:
            try:
                self._windowed = (self._program("shadow_depth.glsl", WINDOWED=1, CLEAR_WINDOWS=1),
                                  self._program("shadow_depth.glsl", WINDOWED=1))
            except Exception:  # noqa: BLE001 - moderngl raises a plain Error for a failed compile or link
                self._windowed = False
        return self._windowed or None

    def _render_occluders(self, vao, instances: int) -> None:
        """Draw the occluders into the bound atlas: of a solid only the faces looking towards the
        light, every other face from both sides. Along any ray from the sky the first surface of
        a closed solid is a face looking at the sky, so the depth stored is the same as drawing
        both sides (a map of the faces looking away would sit nearer the receiver and leak light
        at the foot of a wall), for half the fill.
        """
        ctx = self.ctx
        total = self._occluders[1].size // 12
        solid = self._solid_vertices
        if solid:
            ctx.enable(moderngl.CULL_FACE)
            ctx.cull_face = "back"
            vao.render(moderngl.TRIANGLES, vertices=solid, first=0, instances=instances)
            ctx.disable(moderngl.CULL_FACE)
        if total > solid:
            vao.render(moderngl.TRIANGLES, vertices=total - solid, first=solid, instances=instances)

    def _atlas_for(self, tiles: int, resolution: int):
        cols = 1  # tiles stacked vertically: each tile is contiguous in memory (cache- and TLB-friendly)
        rows = -(-tiles // cols)
        key = (cols, rows, resolution)
        if self._atlas is None or self._atlas[0] != key:
            if self._atlas is not None:
                self._park()  # the old atlas's framebuffer may be the bound one
                self._atlas[2].release()
                self._atlas[1].release()
            tex = self.ctx.depth_texture((cols * resolution, rows * resolution))
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
            tex.compare_func = ""
            fbo = self.ctx.framebuffer(depth_attachment=tex)
            self._atlas = (key, tex, fbo)
        return self._atlas

    def _fit(self, directions: np.ndarray, receivers: _Receivers, resolution: int,
             spread: np.ndarray | None = None) -> tuple[LightFrames, np.ndarray]:
        """The light frames of ``directions`` fitted to these receivers (the last fit is kept: the
        plan and the render of one request fit the same maps); ``spread``: with room for the
        blocker search (``fit_light_frames``)."""
        key = _digest(directions, receivers.key, resolution, spread)
        if self._last_fit is not None and self._last_fit[0] == key:
            return self._last_fit[1], self._last_fit[1].needs_map
        _, occluder_points = self._occluder_vao(receivers.points)
        frames = []
        for start in range(0, len(directions), 256):
            frames.append(fit_light_frames(directions[start:start + 256], occluder_points, receivers.points, resolution,
                                           None if spread is None else spread[start:start + 256], SEARCH_TEXELS))
        merged = LightFrames(*(np.concatenate([getattr(f, name) for f in frames]) for name in LightFrames.__dataclass_fields__))
        self._last_fit = (key, merged)
        return merged, merged.needs_map

    @staticmethod
    def _visibility_key(directions, contributes, receivers: _Receivers, resolution: int, settings: RenderSettings,
                        wanted: list | None = None, spread: np.ndarray | None = None) -> str:
        """What the visibility bits depend on: elements, receivers, map resolution and bias (and the
        points each map is drawn around, and the blocker search's cones)."""
        key = _digest(directions, contributes, receivers.key, resolution, settings.normal_offset_texels,
                      settings.depth_bias_texels)
        if wanted is not None:
            key = _digest(key, "wanted", np.array([len(w) for w in wanted]), *wanted)
        if spread is not None:
            key = _digest(key, "search", spread, SEARCH_STEPS, SEARCH_TEXELS, SEARCH_TEXEL_MOST)
        return key

    def _visibility(self, directions: np.ndarray, contributes: np.ndarray, receivers: _Receivers, resolution: int,
                    cached: _Visibility | None, progress, cancel, progress_span=(0.0, 0.8),
                    wanted: list | None = None, spread: np.ndarray | None = None) -> tuple[_Visibility, bool]:
        """Visibility bits for the contributing elements; reuses ``cached`` when nothing changed.

        Bits that fit ``visibility_cache_bytes`` are computed now and kept; larger ones are
        streamed: each chunk is computed when the summation reaches it and released after, so
        memory stays at one chunk (≤ 128 MiB) whatever the image size and Δ.

        ``wanted``: per element, the indices of the receiver points whose bits are needed; each map
        is then rasterised only in windows around those points, and every other bit is undefined.
        ``spread``: per element, tan of its angular radius about its direction: each chunk then also
        holds the bits of the elements a receiver may see partly (``visibility.glsl``'s blocker
        search), for the edge refinement; an element whose cone can reach an occluder gets a map
        (``fit_light_frames``).
        """
        key = self._visibility_key(directions, contributes, receivers, resolution, self.settings, wanted, spread)
        if cached is not None and cached.key == key:
            return cached, True
        if cached is not None:
            cached.release()
        frames, needs_map = self._fit(directions, receivers, resolution, spread)
        mapped = compact_order(directions, np.nonzero(needs_map & contributes)[0])
        if len(mapped):
            self.last_max_texel_size = float(frames.texel_size(resolution)[mapped].max())
        always = compact_order(directions, np.nonzero(~needs_map & contributes)[0])
        lookups = [0, 0]
        chunks = self._visibility_chunks(frames, mapped, receivers, resolution, progress, cancel, progress_span, wanted,
                                         spread, lookups)
        total_bytes = _visibility_bytes(receivers.texels, len(mapped), spread is not None)
        if total_bytes <= self.settings.visibility_cache_bytes:
            built: list[_Chunk] = []
            try:
                built.extend(chunks)
            except BaseException:  # cancelled part-way: release what was built
                _Visibility(None, built, always, 0, mapped).release()
                raise
            return _Visibility(key, built, always, len(mapped), mapped, lookups=lookups), False
        return _Visibility(key, [], always, len(mapped), mapped, stream=chunks, lookups=lookups), False

    def _visibility_chunks(self, frames: LightFrames, mapped: np.ndarray, receivers: _Receivers, resolution: int,
                           progress, cancel, progress_span, wanted: list | None = None,
                           spread: np.ndarray | None = None, lookups: list | None = None):
        """Yield the visibility chunks of ``mapped``, one SSBO of ≤ MAX_ELEMENTS elements each (and
        one of the elements seen partly, with ``spread``).

        Each run of a word's elements is computed only for the receivers that may see an occluder
        at the height of one of its elements within its azimuths (their occluder ceiling,
        ``_occluder_ceilings``): a prefix of its segment of the ``_ReceiverQueue``. The other
        receivers keep the buffer's fill: all seen, none seen partly.
        ``lookups`` ([read, all] receiver × element pairs) is counted up as the chunks are made.
        """
        if not len(mapped):
            return
        lookups = [0, 0] if lookups is None else lookups
        texels = receivers.texels
        per_chunk = _chunk_size(texels)
        tiles = _tiles_per_batch(resolution, len(mapped), self.settings.atlas_bytes)
        vao, occluders = self._occluder_vao(receivers.points)
        most = window_limit(len(occluders) // 3, resolution)
        search = spread is not None
        vis_prog = self._program("visibility.glsl", **({"PARTIAL_SEARCH": 1} if search else {}))
        window = PROBE_WINDOW_TEXELS + (int(np.ceil(SEARCH_TEXELS)) + 2 if search else 0)
        matrices = frames.matrices()
        lowest = element_lowest(frames, spread)
        # The lookups offset a receiver by half a texel of each map along its normal: the ceiling is
        # taken from the smallest offset, the boxes grown by the spread up to the largest.
        texel_size = frames.texel_size(resolution, mapped)
        offset = self.settings.normal_offset_texels * float(texel_size.min())
        grow = self.settings.normal_offset_texels * float(texel_size.max() - texel_size.min())
        clear_beyond = None
        if receivers.clearance:
            # A probe farther than a texel of the finest map from every surface may have less than
            # its full offset, down to none (visibility.glsl): its ceiling is taken from the probe
            # itself with the boxes grown to the largest offset; the others keep offset and grow.
            self._set_clearance(receivers, OFFSET_NONE_TEXELS * float(texel_size.max()))
            clear_beyond = OFFSET_FULL_TEXELS * float(texel_size.min()) * (1.0 - 1e-6)   # rounding: clear
        runs = [mapped[c0 + s0:c0 + s1]
                for c0 in range(0, len(mapped), per_chunk)
                for b0 in range(0, min(per_chunk, len(mapped) - c0), tiles)
                for s0, s1 in _word_runs(b0, min(b0 + tiles, len(mapped) - c0, per_chunk))]
        # The blocker search's cones reach beyond their centres' azimuths (and behind the
        # receiver's plane): no arcs with it, and boxes behind the plane count.
        valid = np.nonzero(receivers.host_position[..., 3].reshape(-1) > 0.5)[0].astype(np.uint32)
        arcs, wedge = _ReceiverQueue.wedges([None if search else azimuth_arc(frames.d[run]) for run in runs],
                                            len(valid))
        ceilings = self._occluder_ceilings(receivers, valid, offset, grow, arcs, keep_behind=search,
                                           clear_beyond=clear_beyond)
        queue = _ReceiverQueue(self.ctx, valid, ceilings, wedge, np.array([lowest[run].min() for run in runs]))
        next_run = 0
        t_lo, t_hi = progress_span
        try:
            for c0 in range(0, len(mapped), per_chunk):
                elements = mapped[c0:c0 + per_chunk]
                words = -(-len(elements) // 32)
                # Filled with "seen" (an upload: 3× faster than glClearBufferData's pattern on llvmpipe).
                buffer = self.ctx.buffer(np.full(words * texels, 0xFFFFFFFF, dtype=np.uint32))
                partial = self.ctx.buffer(reserve=4 * words * texels) if search else None
                if partial is not None:
                    partial.clear()
                hidden_words = self.ctx.buffer(reserve=4 * _flag_words(words) * texels)
                hidden_words.clear()
                try:
                    for b0 in range(0, len(elements), tiles):
                        if cancel is not None and cancel():
                            raise RenderCancelled()
                        batch = elements[b0:b0 + tiles]
                        _, atlas, fbo = self._atlas_for(tiles, resolution)
                        cols = atlas.size[0] // resolution
                        origins = np.array([[(i % cols) * resolution, (i // cols) * resolution] for i in range(len(batch))],
                                           dtype=np.float64)
                        windows = None
                        if wanted is not None or receivers.sparse:
                            windows = _probe_windows(frames, batch, origins, receivers.points, resolution,
                                                     None if wanted is None else [wanted[k] for k in batch], most,
                                                     window)
                        self._draw_shadow_maps(fbo, vao, matrices, batch, origins, resolution, windows)
                        packed = pack_frames(frames, batch, resolution, origins, None if spread is None else spread[batch],
                                             lowest[batch])
                        frame_buffer = self.ctx.buffer(packed + bytes(FRAME_BYTES * MAX_BATCH - len(packed)))
                        try:
                            frame_buffer.bind_to_uniform_block(0)
                            buffer.bind_to_storage_buffer(1)
                            hidden_words.bind_to_storage_buffer(4)
                            if search:
                                partial.bind_to_storage_buffer(2)
                                _set_uniforms(vis_prog, search_steps=SEARCH_STEPS, search_texels=SEARCH_TEXELS)
                            atlas.use(location=0)
                            receivers.bind(vis_prog)
                            _set_uniforms(vis_prog, shadow_atlas=0,
                                          normal_offset_texels=self.settings.normal_offset_texels,
                                          depth_bias_texels=self.settings.depth_bias_texels,
                                          probe_clearance=receivers.clearance)
                            for s0, s1 in _word_runs(b0, b0 + len(batch)):
                                lookups[0] += queue.runs[next_run][1] * (s1 - s0)
                                lookups[1] += queue.receivers * (s1 - s0)
                                for at, count in queue.windows(next_run):
                                    queue.buffer.bind_to_storage_buffer(3, offset=at, size=8 * count)
                                    _set_uniforms(vis_prog, queue_length=count, slot_count=s1 - s0, first_slot=s0,
                                                  first_frame=s0 - b0)
                                    self._dispatch_linear(vis_prog, count)
                                next_run += 1
                        finally:
                            frame_buffer.release()
                        if progress is not None:
                            done = (c0 + b0 + len(batch)) / len(mapped)
                            progress(t_lo + (t_hi - t_lo) * done, f"shadow maps {c0 + b0 + len(batch)}/{len(mapped)}")
                except BaseException:
                    _Chunk(elements, buffer, partial, hidden_words).release()
                    raise
                yield _Chunk(elements, buffer, partial, hidden_words)
            assert next_run == len(runs), "every run of elements was dispatched"
        finally:
            queue.release()   # also when the stream is closed part-way (GeneratorExit at the yield)

    def _draw_shadow_maps(self, fbo, vao, matrices: np.ndarray, batch: np.ndarray, origins: np.ndarray, resolution: int,
                          windows: list | None = None):
        """Depth of the occluders for each element of the batch into its tile.

        One instanced draw for the batch: the vertex shader places instance i in tile i and clips
        it to that tile (``shadow_depth.glsl``). With ``windows`` (a list per element of
        (x, y, w, h) atlas rectangles), only those rectangles are cleared and rasterised: the
        texels that sparse probes will read.
        """
        ctx = self.ctx
        width, height = fbo.size
        n = len(batch)
        light = np.zeros((MAX_BATCH, 4, 4), dtype="f4")
        light[:n] = np.transpose(matrices[batch], (0, 2, 1))          # column-major mat4 (std140)
        tiles = np.zeros((MAX_BATCH, 4), dtype="f4")
        tiles[:n, 0] = origins[:, 0] / width * 2.0 - 1.0
        tiles[:n, 1] = origins[:, 1] / height * 2.0 - 1.0
        tiles[:n, 2] = 2.0 * resolution / width
        tiles[:n, 3] = 2.0 * resolution / height
        light_buffer, tile_buffer = ctx.buffer(light.tobytes()), ctx.buffer(tiles.tobytes())
        light_buffer.bind_to_uniform_block(0)
        tile_buffer.bind_to_uniform_block(1)
        prog = self._program("shadow_depth.glsl")
        fbo.use()
        fbo.viewport = (0, 0, width, height)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
        for plane in range(4):
            ctx.enable_direct(GL_CLIP_DISTANCE0 + plane)
        try:
            if windows is None:
                fbo.clear(depth=1.0)
                prog["first_tile"].value = 0
                self._render_occluders(vao, n)
            elif self._occluders[5] is not None:
                self._draw_windows(windows, width, height)
            else:
                for i in range(n):
                    prog["first_tile"].value = i
                    for rect in windows[i]:
                        fbo.clear(depth=1.0, viewport=rect)
                        fbo.scissor = rect
                        self._render_occluders(vao, 1)
                fbo.scissor = None
        finally:
            for plane in range(4):
                ctx.disable_direct(GL_CLIP_DISTANCE0 + plane)
            ctx.disable(moderngl.DEPTH_TEST)
            light_buffer.release()
            tile_buffer.release()

    def _draw_windows(self, windows: list, width: int, height: int) -> None:
        """Every window of the batch in two instanced draws: its depth cleared (the far-plane
        rectangle, depth test "always"), then the occluders clipped to it. The same depths as a
        scissored clear and draw per window, for two draw calls instead of two per window."""
        ctx = self.ctx
        rects = np.array([r for per in windows for r in per], dtype=np.float64).reshape(-1, 4)
        if not len(rects):
            return
        tile = np.repeat(np.arange(len(windows), dtype=np.int32), [len(per) for per in windows])
        ndc = np.empty((len(rects), 4), dtype="f4")      # x0, y0, x1, y1 in atlas NDC
        ndc[:, 0] = rects[:, 0] / width * 2.0 - 1.0
        ndc[:, 1] = rects[:, 1] / height * 2.0 - 1.0
        ndc[:, 2] = (rects[:, 0] + rects[:, 2]) / width * 2.0 - 1.0
        ndc[:, 3] = (rects[:, 1] + rects[:, 3]) / height * 2.0 - 1.0
        rect_buffer, tile_buffer = ctx.buffer(ndc.tobytes()), ctx.buffer(tile.tobytes())
        clear_prog, _ = self._windowed_programs()
        clear_vao = ctx.vertex_array(clear_prog, [])
        try:
            rect_buffer.bind_to_storage_buffer(2)
            tile_buffer.bind_to_storage_buffer(3)
            ctx.depth_func = "1"                          # always: the rectangles' depth is written
            clear_vao.render(moderngl.TRIANGLES, vertices=6, instances=len(rects))
            ctx.depth_func = "<"
            self._render_occluders(self._occluders[5], len(rects))
        finally:
            ctx.depth_func = "<"
            clear_vao.release()
            rect_buffer.release()
            tile_buffer.release()

    # ---------------------------------------------------------------- summation
    def _dispatch(self, program, size: tuple[int, int]) -> None:
        """Run a compute shader over the receivers, then make its storage writes visible.

        The next pass reads them (visibility bits, running sums) in a shader, and buffer reads
        follow: GL needs glMemoryBarrier for both (llvmpipe is synchronous; a GPU is not).
        """
        program.run(*_groups(size))
        self.ctx.memory_barrier(moderngl.SHADER_STORAGE_BARRIER_BIT | moderngl.BUFFER_UPDATE_BARRIER_BIT)

    def _occluder_ceilings(self, receivers: _Receivers, texel: np.ndarray, offset: float, grow: float, arcs: list,
                           keep_behind: bool = False, clear_beyond: float | None = None) -> np.ndarray:
        """(len(arcs) + 1, len(texel)) float32 occluder ceilings (``occluder_ceiling.glsl``) of
        the receivers at ``texel`` within each azimuth arc [start, end] [rad], the last row over the
        whole circle: for any normal offset from ``offset`` to ``offset + grow`` [m] (each box is
        grown towards −n by ``grow``: seen from the smallest offset, it then holds what the larger
        ones can see); ``keep_behind``: boxes behind a receiver's plane count too.
        ``clear_beyond`` [m]: probes whose clearance (``_set_clearance``) exceeds it, for any
        offset from none to ``offset + grow``."""
        if len(arcs) > _ReceiverQueue.MAX_WEDGES:
            raise ValueError(f"at most {_ReceiverQueue.MAX_WEDGES} arcs, got {len(arcs)}")
        # The shader grows each box towards −n by the receiver's spread of offsets; the wedges'
        # footprint reach is taken from the boxes grown by the largest spread every way.
        most = grow + (offset if clear_beyond is not None else 0.0)
        boxes = self._occluders[4] + np.array([-most, most])[None, :, None]
        prog = self._program("occluder_ceiling.glsl")
        packed = np.zeros((2 * OCCLUDER_BOXES, 4), dtype="f4")
        packed[:2 * len(boxes), :3] = self._occluders[4].reshape(-1, 3)
        prog["box"].write(packed.tobytes())
        edges = np.zeros((_ReceiverQueue.MAX_WEDGES, 4))
        reach = np.zeros((_ReceiverQueue.MAX_WEDGES, OCCLUDER_BOXES, 4), dtype="f4")
        if arcs:
            a = np.asarray(arcs, dtype=np.float64)
            # widened by a microradian each side
            edges[:len(a)] = np.stack([np.sin(a[:, 0] - 1e-6), np.cos(a[:, 0] - 1e-6),
                                       np.sin(a[:, 1] + 1e-6), np.cos(a[:, 1] + 1e-6)], axis=1)
            reach[:len(a), :len(boxes), :2] = _footprint_reach(edges[:len(a)], boxes)
        if "wedge" in prog:
            prog["wedge"].write(edges.astype("f4").tobytes())
        scale = float(max(np.abs(boxes).max(initial=0.0), np.abs(receivers.points).max(initial=0.0)))
        receivers.bind(prog)
        _set_uniforms(prog, box_count=len(boxes), wedge_count=len(arcs), offset=offset, keep_behind=keep_behind,
                      slack=1e-4 + 4e-7 * scale,   # [m] the float32 rounding of the edge tests
                      probe_clearance=clear_beyond is not None, clear_beyond=clear_beyond or 0.0, grow=grow)
        rows = len(arcs) + 1
        out = np.empty((rows, len(texel)), dtype=np.float32)
        step = max(1, _ReceiverQueue.BLOCK_BYTES // (4 * rows))   # receivers per dispatch: one storage block
        wedge_boxes = self.ctx.buffer(reach.tobytes())
        try:
            wedge_boxes.bind_to_uniform_block(1)
            for start in range(0, len(texel), step):
                part = np.ascontiguousarray(texel[start:start + step], dtype=np.uint32)
                texels, ceilings = self.ctx.buffer(part), self.ctx.buffer(reserve=4 * rows * len(part))
                try:
                    texels.bind_to_storage_buffer(2)
                    ceilings.bind_to_storage_buffer(0)
                    _set_uniforms(prog, count=len(part))
                    self._dispatch_linear(prog, len(part))
                    out[:, start:start + len(part)] = np.frombuffer(ceilings.read(), dtype=np.float32).reshape(rows, -1)
                finally:
                    texels.release()
                    ceilings.release()
        finally:
            wedge_boxes.release()
        return out

    def occluder_ceilings(self, points: np.ndarray, normals: np.ndarray, arcs=None, offset: float = 0.0,
                          clear_beyond: float | None = None) -> np.ndarray:
        """Occluder ceilings (sine of the highest elevation at which an occluder may be seen) of
        probe receivers: (N,) over the whole circle, or (len(arcs), N) within each azimuth arc
        [start, end] [rad] (atan2(x, y), less than half a turn; at most 64). The visibility pass
        skips the elements above them; this is how the tests check it. Seen from ``offset`` [m]
        along the normals; with ``clear_beyond`` [m], the probes farther than that from every
        face are seen from themselves with the boxes grown by ``offset`` instead (as the
        visibility pass does for probes whose offset may shrink)."""
        receivers = self._probe_receivers(points, normals)
        self._occluder_vao(receivers.points)
        if clear_beyond is not None:
            self._set_clearance(receivers, 2.0 * clear_beyond)
        rows = self._occluder_ceilings(receivers, np.arange(receivers.count, dtype=np.uint32), offset, 0.0,
                                       [] if arcs is None else [tuple(a) for a in arcs], clear_beyond=clear_beyond)
        return rows[-1] if arcs is None else rows[:-1]

    def _dispatch_linear(self, program, count: int) -> None:
        """Run a compute shader over ``count`` items (64 per group, in rows of at most 65 535
        groups; the shader forms its index from gl_NumWorkGroups)."""
        groups = -(-count // 64)
        width = min(groups, 65535)
        program.run(width, -(-groups // width), 1)
        self.ctx.memory_barrier(moderngl.SHADER_STORAGE_BARRIER_BIT | moderngl.BUFFER_UPDATE_BARRIER_BIT)

    def _groups_per_pass(self, slices: int) -> int:
        """`bits` groups one pass can sum: each takes ⌈S/4⌉ RGBA8 targets of the ≤ 8 draw buffers."""
        draw_buffers = min(8, int(self.ctx.info.get("GL_MAX_DRAW_BUFFERS", 8)))
        return max(1, draw_buffers // -(-slices // 4))

    def _element_table(self, vectors: np.ndarray, elements: np.ndarray, with_slots: bool) -> moderngl.Buffer:
        """The uniform block of a segment: (V_k, visibility slot or −1) per element, std140."""
        table = np.zeros((MAX_ELEMENTS, 4), dtype="f4")
        table[:len(elements), :3] = vectors[elements]
        table[:len(elements), 3] = np.arange(len(elements)) if with_slots else -1.0
        buffer = self.ctx.buffer(table.tobytes())
        buffer.bind_to_uniform_block(0)
        return buffer

    @staticmethod
    def _word_boxes(vectors: np.ndarray, elements: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per word of 32 elements: Σ V_k (W,3), and the box [low, high] (W,3) around its unit directions.

        Σ_i min(n_i·low_i, n_i·high_i) ≤ n·V_k/|V_k| for every non-zero V_k of the word, so a
        receiver for which that bound is ≥ 0 has n·V_k ≥ 0 for all of them (exact for the axis-aligned
        normals of most buildings). A word of zero vectors only gets the box {0}: no receiver passes
        (the bound is 0, below the shader's margin), and its elements add nothing anyway.
        """
        v = np.zeros((-(-len(elements) // 32) * 32, 3))
        v[:len(elements)] = vectors[elements]
        v = v.reshape(-1, 32, 3)
        length = np.linalg.norm(v, axis=2, keepdims=True)
        unit = np.divide(v, length, out=np.zeros_like(v), where=length > 0)
        present = np.broadcast_to(length > 0, v.shape)
        low = np.where(present, unit, np.inf).min(axis=1)
        high = np.where(present, unit, -np.inf).max(axis=1)
        empty = ~np.isfinite(low)
        low[empty], high[empty] = 0.0, 0.0
        return v.sum(axis=1), low, high

    def _word_table(self, vectors: np.ndarray, elements: np.ndarray) -> moderngl.Buffer:
        """The word block of a segment for sum_float.glsl (std140: sums, lows, highs), bound at 3."""
        words = MAX_ELEMENTS // 32
        table = np.zeros((3, words, 4), dtype="f4")
        for i, part in enumerate(self._word_boxes(vectors, elements)):
            table[i, :len(part), :3] = part
        buffer = self.ctx.buffer(table.tobytes())
        buffer.bind_to_uniform_block(3)
        return buffer

    def _segments(self, vis: _Visibility):
        """Yield (elements, visibility buffer or None, slotted, hidden-word flags or None) in the
        summation order.

        A streamed chunk is released once its segment is summed, or when the summation stops
        while holding it (a cancel or an error: the caller closes this generator)."""
        for chunk in (vis.stream if vis.stream is not None else vis.chunks):
            try:
                yield chunk.elements, chunk.buffer, True, chunk.hidden_words
            finally:
                if vis.stream is not None:  # streamed: one chunk in memory at a time
                    chunk.release()
        for start in range(0, len(vis.always_visible), MAX_ELEMENTS):
            yield vis.always_visible[start:start + MAX_ELEMENTS], None, False, None

    def _sum_float(self, vis: _Visibility, vectors: np.ndarray, receivers: _Receivers) -> np.ndarray:
        texels = receivers.texels
        out = self.ctx.buffer(reserve=4 * texels)
        out.clear()
        compensation = self.ctx.buffer(reserve=4 * texels)
        compensation.clear()
        dummy = self.ctx.buffer(reserve=4)
        prog = self._program("sum_float.glsl")
        table_normals, class_texture = receivers.normal_classes()
        try:
            with closing(self._segments(vis)) as segments:
                for elements, buffer, slotted, hidden_words in segments:
                    receivers.bind(prog)  # again after a streamed segment's own passes
                    table = self._element_table(vectors, elements, slotted)
                    words = self._word_table(vectors, elements)
                    sums = class_word_sums(vectors, elements, table_normals)
                    packed = np.zeros(MAX_ELEMENTS // 32 * TABLE_NORMALS, dtype="f4")
                    packed[:sums.size] = sums.ravel()
                    class_sums = self.ctx.buffer(packed.tobytes())
                    totals = np.zeros(TABLE_NORMALS, dtype="f4")
                    totals[:len(sums)] = sums.sum(axis=1)
                    prog["class_total"].write(totals.tobytes())
                    try:
                        (buffer or dummy).bind_to_storage_buffer(1)
                        (hidden_words or dummy).bind_to_storage_buffer(5)   # every slotted segment has flags
                        out.bind_to_storage_buffer(2)
                        compensation.bind_to_storage_buffer(4)
                        class_sums.bind_to_uniform_block(2)
                        class_texture.use(location=3)
                        _set_uniforms(prog, element_count=len(elements), slotted=bool(slotted), word_count=sums.shape[1],
                                      receiver_class=3)
                        self._dispatch(prog, receivers.size)
                    finally:
                        table.release()
                        words.release()
                        class_sums.release()
            # E ≥ 0: a receiver that sees no sky sums to its whole-segment sum less its words' sums,
            # a rounding away from 0 that may fall below it (≈ 1e-7 of the unobstructed value).
            return np.maximum(np.frombuffer(out.read(), dtype="f4").astype(np.float64), 0.0)
        finally:
            # Also on a cancel or an error in a streamed chunk: nothing of this sum stays allocated.
            for buffer in (out, compensation, dummy):
                buffer.release()

    def _sum_quantised(self, vis: _Visibility, vectors: np.ndarray, receivers: _Receivers, plan: SlicePlan,
                       stats: RenderStats, cancel) -> np.ndarray:
        ctx = self.ctx
        w, h = receivers.size
        mode = plan.mode
        targets = 1 if mode != "bits" else -(-plan.slices // 4)
        per_pass = plan.groups_per_pass if mode == "bits" else 1
        output_mode = {"naive8": 1, "accum": 2, "bits": 3}[mode]
        prog = self._program("element_pass.glsl", OUTPUT_MODE=output_mode, SLICE_BITS=plan.slice_bits,
                             SLICE_TARGETS=targets, GROUPS_PER_PASS=per_pass)
        eight = [ctx.texture((w, h), 4, dtype="f1") for _ in range(per_pass * targets)]
        wide = [ctx.texture((w, h), 4, dtype="f4") for _ in range(targets)]
        for tex in eight + wide:
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        eight_fbo = ctx.framebuffer(color_attachments=eight)
        wide_fbo = ctx.framebuffer(color_attachments=wide)
        wide_fbo.clear(0.0, 0.0, 0.0, 0.0)
        eight_fbo.clear(0.0, 0.0, 0.0, 0.0)
        accumulate = self._program("accumulate.glsl", SLICE_TARGETS=targets, GROUPS_PER_PASS=per_pass)
        empty_vao = ctx.vertex_array(prog, [])
        acc_vao = ctx.vertex_array(accumulate, [])
        dummy = ctx.buffer(reserve=16)
        receivers.bind(prog)
        prog["inv_scale"].value = plan.inv_scale
        table_normals, classes = receivers.normal_classes() if mode == "bits" else (None, None)
        no_table = ctx.texture((1, 1), 4, bytes(16), dtype="u4")
        units = [3 + i for i in range(len(eight))]
        accumulate["sources"].value = units if len(units) > 1 else units[0]  # a 1-array is a plain uniform
        ctx.blend_func = moderngl.ONE, moderngl.ONE
        ctx.blend_equation = moderngl.FUNC_ADD

        def add_eight_into_wide():
            wide_fbo.use()
            ctx.enable(moderngl.BLEND)
            for j, tex in enumerate(eight):
                tex.use(location=3 + j)
            acc_vao.render(moderngl.TRIANGLES, vertices=3)
            stats.accumulations += 1

        position = 0      # index of the segment's first element in the summation order
        next_group = 0
        segments = self._segments(vis)
        try:
            for elements, buffer, slotted, hidden_words in segments:
                # A streamed segment was just computed (shadow maps, compute pass): restore our state.
                ctx.blend_func = moderngl.ONE, moderngl.ONE
                ctx.blend_equation = moderngl.FUNC_ADD
                receivers.bind(prog)
                table = self._element_table(vectors, elements, slotted)
                slices = None
                try:
                    (buffer or dummy).bind_to_storage_buffer(1)
                    (hidden_words or dummy).bind_to_storage_buffer(5)   # every slotted segment has flags
                    if mode == "bits":
                        # The planner ended every group at this segment's end: its groups, per_pass at a
                        # time, each summed into its own 8-bit targets (written, not blended), then one
                        # accumulation adds them all into the float32 totals.
                        end = position + len(elements)
                        mine = []
                        while next_group < len(plan.groups) and plan.groups[next_group][0] < end:
                            start, stop = plan.groups[next_group]
                            if stop > end:
                                raise RuntimeError("a bits group crosses a summation segment: plan with the "
                                                   "renderer's segments")
                            mine.append((start - position, stop - start))
                            next_group += 1
                        slices = self._slice_table(table_normals, len(elements), mine, plan)
                        # Units above the accumulation's sources (3 …): both samplers on units of their own.
                        (slices or no_table).use(location=SLICE_TABLE_UNIT)
                        classes.use(location=SLICE_TABLE_UNIT + 1)
                        _set_uniforms(prog, slotted=bool(slotted), slice_table=SLICE_TABLE_UNIT,
                                      receiver_class=SLICE_TABLE_UNIT + 1)
                        for i in range(0, len(mine), per_pass):
                            if cancel is not None and cancel():
                                raise RenderCancelled()
                            part = mine[i:i + per_pass] + [(0, 0)] * (per_pass - len(mine[i:i + per_pass]))
                            firsts, counts = [first for first, _ in part], [count for _, count in part]
                            prog["group_first"].value = firsts if per_pass > 1 else firsts[0]
                            prog["group_count"].value = counts if per_pass > 1 else counts[0]
                            eight_fbo.use()
                            ctx.disable(moderngl.BLEND)
                            empty_vao.render(moderngl.TRIANGLES, vertices=3)
                            stats.element_passes += 1
                            add_eight_into_wide()
                        position = end
                        continue
                    for i in range(len(elements)):
                        if cancel is not None and position % 64 == 0 and cancel():
                            raise RenderCancelled()
                        eight_fbo.use()
                        ctx.enable(moderngl.BLEND)
                        if mode == "accum":
                            eight_fbo.clear(0.0, 0.0, 0.0, 0.0)
                        prog["element_index"].value = i
                        empty_vao.render(moderngl.TRIANGLES, vertices=3)
                        stats.element_passes += 1
                        if mode == "accum":
                            add_eight_into_wide()
                        position += 1
                finally:
                    table.release()
                    if slices is not None:
                        slices.release()
            if mode == "naive8":
                units = np.frombuffer(eight[0].read(), dtype=np.uint8).reshape(-1, 4)[:, 0].astype(np.float64)
                return plan.scale * units
            totals = [np.frombuffer(t.read(), dtype="f4").reshape(-1, 4).astype(np.int64) for t in wide]
            totals = np.concatenate(totals, axis=1)[:, : (plan.slices if mode == "bits" else 1)]
            weights = (1 << (plan.slice_bits * np.arange(totals.shape[1]))).astype(np.float64)
            return plan.scale * (totals.astype(np.float64) @ weights)
        finally:
            # Also on a cancel or an error: nothing of this summation stays allocated.
            segments.close()
            ctx.disable(moderngl.BLEND)
            self._park()
            for obj in [empty_vao, acc_vao, eight_fbo, wide_fbo, dummy, no_table, *eight, *wide]:
                obj.release()

    def _slice_table(self, table_normals: np.ndarray, count: int, groups, plan: SlicePlan) -> moderngl.Texture | None:
        """``slice_table`` of element_pass.glsl for a segment of ``count`` elements (its uniform
        block bound): a (count, table normals) RGBA32UI texture, or None without table normals.

        q_k(n_m) is drawn by the pass itself (OUTPUT_MODE 4: the slice loop's own arithmetic), then
        sliced, summed within each of ``groups`` ((first, count), segment-local) and packed a slice
        per byte, with each q_k's own slices beside the sums.
        """
        rows = len(table_normals)
        if rows == 0 or count == 0:
            return None
        ctx = self.ctx
        prog = self._program("element_pass.glsl", OUTPUT_MODE=4, TABLE_NORMALS=TABLE_NORMALS)
        padded = np.zeros((TABLE_NORMALS, 4), dtype="f4")
        padded[:rows, :3] = table_normals
        prog["table_normal"].write(padded.tobytes())
        prog["inv_scale"].value = plan.inv_scale
        target = ctx.texture((count, rows), 1, dtype="u4")
        fbo = ctx.framebuffer(color_attachments=[target])
        vao = ctx.vertex_array(prog, [])
        fbo.use()
        ctx.disable(moderngl.BLEND)
        vao.render(moderngl.TRIANGLES, vertices=3)
        q = np.frombuffer(target.read(), dtype=np.uint32).reshape(rows, count).astype(np.int64)
        self._park()
        for obj in (vao, fbo, target):
            obj.release()
        shifts = plan.slice_bits * np.arange(plan.slices)
        digits = (q[:, :, None] >> shifts) & ((1 << plan.slice_bits) - 1)       # (rows, count, S)
        running = np.cumsum(digits, axis=1)
        first = np.zeros(count, dtype=np.int64)
        for start, length in groups:
            first[start:start + length] = start
        before = np.where(first[None, :, None] > 0, running[:, np.maximum(first - 1, 0), :], 0)
        sums = running - before
        if sums.max(initial=0) > 255:
            raise RuntimeError("a bits group's slice sum exceeds 255: the plan does not bound these elements")
        # (rows, count, 4) uint32: the sums' slices 0-3 and 4-7, the element's own, a byte each.
        bytes_ = np.zeros((rows, count, 2, 8), dtype=np.int64)
        bytes_[:, :, 0, :plan.slices], bytes_[:, :, 1, :plan.slices] = sums, digits
        table = (bytes_.reshape(rows, count, 4, 4) << (8 * np.arange(4))).sum(axis=3).astype(np.uint32)
        texture = ctx.texture((count, rows), 4, table.tobytes(), dtype="u4")
        texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
        return texture

    def element_contributions(self, vis_elements: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Per-element float32 f_k of the last render's sky, as the GPU computes them.

        Returns (element ids in summation order, (K, texels) float32). For tests of the planner's
        arithmetic (``accumulation.exact_bits_sum``); uses the cached visibility and receivers.
        """
        ensure_current(self.ctx)
        vis, receivers, vectors = self._sky_visibility, self._receivers, self._last_vectors
        if vis is None or receivers is None or not vis.cacheable:
            raise RuntimeError("render first: no cached visibility")
        ctx = self.ctx
        w, h = receivers.size
        prog = self._program("element_pass.glsl", OUTPUT_MODE=0, SLICE_BITS=8, SLICE_TARGETS=1)
        target = ctx.texture((w, h), 4, dtype="f4")
        fbo = ctx.framebuffer(color_attachments=[target])
        vao = ctx.vertex_array(prog, [])
        dummy = ctx.buffer(reserve=4)
        receivers.bind(prog)
        ids, images = [], []
        for elements, buffer, slotted, _ in self._segments(vis):
            table = self._element_table(vectors, elements, slotted)
            (buffer or dummy).bind_to_storage_buffer(1)
            for i, k in enumerate(elements):
                fbo.use()
                fbo.clear(0.0, 0.0, 0.0, 0.0)
                prog["element_index"].value = i
                vao.render(moderngl.TRIANGLES, vertices=3)
                images.append(np.frombuffer(target.read(), dtype="f4").reshape(-1, 4)[:, 0].copy())
                ids.append(k)
            table.release()
        self._park()
        for obj in (vao, fbo, target, dummy):
            obj.release()
        return np.array(ids), np.array(images)

    # ---------------------------------------------------------------- public API
    def plan_image(self, camera, width, height, sky_elements, sun, settings: RenderSettings | None = None) -> EffectPlan:
        """The effect plan of an image render, without rendering any shadow map."""
        ensure_current(self.ctx)
        receivers = self._image_receivers(camera, width, height)
        return self._plan(receivers, sky_elements, sun, settings or self.settings, f"camera view {width}×{height}")[0]

    def plan_probes(self, points, normals, sky_elements, sun, settings: RenderSettings | None = None,
                    refine: bool = False) -> EffectPlan:
        """The effect plan of a probe render (``refine``: with the edge refinement's blocker search)."""
        ensure_current(self.ctx)
        receivers = self._probe_receivers(points, normals)
        return self._plan(receivers, sky_elements, sun, settings or self.settings, f"{len(points)} probe points",
                          element_spread(sky_elements) if refine else None)[0]

    def render_image(self, camera, width: int, height: int, sky_elements, sun, settings: RenderSettings | None = None,
                     progress: ProgressCallback | None = None, cancel: CancelCallback | None = None) -> RenderResult:
        """Illuminance image [lx] of the camera view, (height, width) float32, row 0 at the top."""
        ensure_current(self.ctx)
        t0 = time.perf_counter()
        receivers = self._image_receivers(camera, width, height)
        result = self._render(receivers, sky_elements, sun, settings, progress, cancel, f"camera view {width}×{height}")
        flip = lambda a: np.ascontiguousarray(a.reshape(height, width, *a.shape[1:])[::-1])  # noqa: E731
        result.illuminance = flip(result.illuminance).astype(np.float32)
        result.sky_illuminance = flip(result.sky_illuminance).astype(np.float32)
        result.sun_illuminance = flip(result.sun_illuminance).astype(np.float32)
        pos, nrm = receivers.host_position[::-1], receivers.host_normal[::-1]
        result.mask = np.ascontiguousarray(pos[..., 3] > 0.5)
        result.positions = np.ascontiguousarray(pos[..., :3])
        result.normals = np.ascontiguousarray(nrm[..., :3])
        result.albedo = np.ascontiguousarray(nrm[..., 3])
        result.stats.seconds["total"] = time.perf_counter() - t0
        return result

    def render_probes(self, points, normals, sky_elements, sun, settings: RenderSettings | None = None,
                      progress: ProgressCallback | None = None, cancel: CancelCallback | None = None,
                      refined=None) -> RenderResult:
        """Illuminance [lx] at probe points (local metres) with unit normals: (N,) float64.

        ``refined``: the same sky cut into Δθ/2 × Δφ/2 elements (nested in ``sky_elements``' grid),
        or a list of them at Δ/2, Δ/4, … for more levels (children still on an edge refined again).
        Where a probe's view of an element may be partial — its visibility, or whether it lies in
        front of the receiver, differs from one of its four neighbours', or a blocker search in the
        element's map (``visibility.glsl``) finds a surface across part of its cone where the centre
        is open, or an opening where it is blocked: a thin slot or fin between the elements' samples —
        that element's term is
        replaced by the sum of its four children's, each with its own shadow map rasterised only
        around the probes that refine its parent (an edge refinement: binary visibility per
        element is the discretisation's main error indoors). The correction is added in float64;
        at most REFINE_PAIR_LIMIT probe × element pairs are refined per level, the likeliest to
        change first.
        """
        ensure_current(self.ctx)
        t0 = time.perf_counter()
        receivers = self._probe_receivers(points, normals)
        n = len(points)
        settings = settings or self.settings
        refine = refined is not None and sky_elements is not None and len(sky_elements.directions)
        main_progress = progress
        if refine and progress is not None:  # the render, then the refinement: one bar from 0 to 1
            main_progress = lambda f, message: progress(0.7 * f, message)  # noqa: E731
        result = self._render(receivers, sky_elements, sun, settings, main_progress, cancel, f"{n} probe points",
                              search=bool(refine))
        result.illuminance = result.illuminance[:n]
        result.sky_illuminance = result.sky_illuminance[:n]
        result.sun_illuminance = result.sun_illuminance[:n]
        if refine:
            t = time.perf_counter()
            old_settings, self.settings = self.settings, settings
            try:
                report = None if progress is None else (
                    lambda f, message: progress(0.7 + 0.3 * f, f"edge refinement: {message}"))
                finer = list(refined) if isinstance(refined, (list, tuple)) else [refined]
                refinement = self._edge_correction(receivers, n, sky_elements, finer, settings, report, cancel)
            finally:
                self.settings = old_settings
            what = (f"{refinement.pairs} probe × element pairs seen partly (visibility or facing differs from a "
                    "neighbour's, or a blocker search in the element's map finds part of it open or blocked), each "
                    "element replaced by its 4 half-size children"
                    + (f", {refinement.levels} levels deep" if refinement.levels > 1 else "") + ", added in float64")
            if refinement.limited:
                what += f"; refined: {refinement.limited}"
            if refinement.skipped:
                result.plan.skip("edge refinement", 1, refinement.skipped)
            elif refinement.reused and refinement.level != 1.0:
                result.plan.skip("edge refinement", refinement.pairs,
                                 what + f": the same sky at {refinement.level:.6g}× its level, correction scaled")
            elif refinement.reused:
                result.plan.skip("edge refinement", refinement.pairs, what + ": sky and probes unchanged, correction reused")
            else:
                result.plan.run("edge refinement", refinement.maps,
                                f"shadow maps of children, each only around the probes refining its parent: {what}")
            result.sky_illuminance = result.sky_illuminance + refinement.correction
            result.illuminance = result.illuminance + refinement.correction
            result.stats.shadow_maps_drawn += refinement.maps
            result.stats.seconds["refinement"] = time.perf_counter() - t
            if progress is not None:
                progress(1.0, "done")
        result.stats.seconds["total"] = time.perf_counter() - t0
        return result

    def _probe_visibility(self, vis: _Visibility, count: int, probes: int, texels: int,
                          partial: bool = False) -> np.ndarray:
        """(probes, count) H of every element of ``vis`` at the probes (always-visible ones: True);
        ``partial``: whether the blocker search found the element seen partly (always-visible: no)."""
        visible = np.zeros((probes, count), dtype=bool)
        visible[:, vis.always_visible] = not partial
        shifts = np.arange(32, dtype=np.uint32)
        for chunk in vis.chunks:
            buffer = chunk.partial if partial else chunk.buffer
            words = np.frombuffer(buffer.read(), dtype=np.uint32).reshape(-1, texels)[:, :probes]
            bits = ((words[:, None, :] >> shifts[None, :, None]) & 1).reshape(-1, probes)[:len(chunk.elements)]
            visible[:, chunk.elements] = bits.T.astype(bool)
        return visible

    @staticmethod
    def _pair_visibility(vis: _Visibility, probe: np.ndarray, element: np.ndarray, texels: int,
                         partial: bool = False) -> np.ndarray:
        """H at (probe, element) pairs of ``vis`` (elements as indexed in its directions): (pairs,) bool;
        ``partial``: whether the blocker search found the element seen partly instead."""
        out = np.zeros(len(probe), dtype=bool)
        out[np.isin(element, vis.always_visible)] = not partial
        for chunk in vis.chunks:
            position = np.full(int(max(element.max(), chunk.elements.max())) + 1, -1, dtype=np.int64)
            position[chunk.elements] = np.arange(len(chunk.elements))
            at = position[element]
            hit = at >= 0
            if hit.any():
                buffer = chunk.partial if partial else chunk.buffer
                words = np.frombuffer(buffer.read(), dtype=np.uint32).reshape(-1, texels)
                bits = words[at[hit] >> 5, probe[hit]] >> (at[hit] & 31).astype(np.uint32)
                out[hit] = (bits & 1).astype(bool)
        return out

    def _edge_correction(self, receivers: _Receivers, probes: int, coarse, finer: list, settings: RenderSettings,
                         progress, cancel) -> _Refinement:
        """Σ over each probe's edge elements of (its children's terms − its own term) [lx], level by level.

        ``finer``: the sky at Δ/2, Δ/4, …: level 1 replaces each edge element of the coarse sky by
        its four children; each further level replaces the children that still lie on an edge
        (their state differs from a neighbour's at their own size) by theirs. Each child's map is
        rasterised only around the probes that refine its parent, so the cost grows with the
        probe × element pairs refined (at most REFINE_PAIR_LIMIT per level, the likeliest to
        change), not with probes × the union of their edges. The correction is kept for the same
        sky and probes (a sun change redraws no map).
        """
        levels = [coarse, *finer]
        resolution = settings.map_resolution(settings.shadow_resolution, receivers.sparse)
        child_resolution = max(resolution, settings.refine_shadow_resolution)
        arrays = [self._sky_arrays(sky) for sky in levels]  # (directions, vectors) per level
        vectors = [v for _, v in arrays]
        stacked = np.vstack(vectors)
        # The V_k are not in the key: the correction is linear in them, and the pairs refined are
        # chosen by their relative weights, so a sky at another level scales the kept correction.
        key = _digest("refine", *(d for d, _ in arrays), receivers.key, resolution, child_resolution,
                      settings.normal_offset_texels, settings.depth_bias_texels, REFINE_PAIR_LIMIT,
                      REFINE_LEVEL_DILATION)
        kept = self._refinement
        level = level_factor(stacked, kept.vectors) if kept is not None and kept.key == key and \
            kept.vectors is not None else None
        if level is not None:
            self._refinement = replace(kept, correction=kept.correction * level, vectors=stacked.copy())
            return replace(self._refinement, correction=self._refinement.correction.copy(), maps=0, reused=True,
                           level=level)
        grids = [element_grid(sky) for sky in levels]        # (Nθ, Nφ) element indices per level
        normals = receivers.normals[:probes]
        coarse_d, coarse_v = arrays[0]
        contributes = _contributing(receivers.normals, coarse_v)
        too_big = (f"the probes' visibility exceeds visibility_cache_bytes ({settings.visibility_cache_bytes >> 20} MiB) "
                   "and is not kept: render at a finer Δ instead")
        if _visibility_bytes(receivers.texels, int(contributes.sum()), True) > settings.visibility_cache_bytes:
            return _Refinement(key, np.zeros(probes), 0, skipped=too_big)
        # The render just kept these bits (or drew nothing because its sum was kept: drawn now).
        vis, _ = self._visibility(coarse_d, contributes, receivers, resolution, self._sky_visibility, None, cancel,
                                  spread=element_spread(coarse))
        self._sky_visibility = vis if vis.cacheable else None
        if not vis.cacheable:
            vis.release()
            return _Refinement(key, np.zeros(probes), 0, skipped=too_big)
        visible = self._probe_visibility(vis, len(coarse_v), probes, receivers.texels)
        searched = self._probe_visibility(vis, len(coarse_v), probes, receivers.texels, partial=True)
        refined_levels: list[tuple] = []    # per level: (pair probe, child, child visible, child found partly seen)

        def state_at(level: int, rows: slice) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            """(state, refined, found) on level ``level``'s grid for probes ``rows``: visible and in
            front, the parents' state where a cell was not refined; refined: cells drawn at this
            level; found: cells in front that the blocker search found seen partly."""
            in_front = normals[rows] @ coarse_v.T > 0.0
            state = (visible[rows] & in_front)[:, grids[0]]
            found = (searched[rows] & in_front)[:, grids[0]]
            drawn = np.zeros_like(state)
            for done, (probe, child, child_visible, child_found) in enumerate(refined_levels[:level], start=1):
                state = state.repeat(2, axis=1).repeat(2, axis=2)
                drawn, found = np.zeros_like(state), np.zeros_like(state)
                inside = (probe >= rows.start) & (probe < rows.stop)
                ring, step = np.divmod(cell_of[done][child[inside]], grids[done].shape[1])
                facing = np.einsum("pj,pj->p", normals[probe[inside]], vectors[done][child[inside]]) > 0.0
                state[probe[inside] - rows.start, ring, step] = child_visible[inside] & facing
                found[probe[inside] - rows.start, ring, step] = child_found[inside] & facing
                drawn[probe[inside] - rows.start, ring, step] = True
            return state, drawn, found

        cell_of = [np.argsort(grid.ravel()) for grid in grids]   # element index → flat cell index
        correction, seen, maps, limited = np.zeros(probes), 0, 0, []
        for level in range(len(finer)):
            parent_v = vectors[level]
            pair_probe, pair_element, pair_core = [], [], []
            rows_per_slice = max(8, 256 >> (2 * level))     # (probes, cells) temporaries: ≤ 256 × 8100 × 4^level
            for p0 in range(0, probes, rows_per_slice):
                rows = slice(p0, min(probes, p0 + rows_per_slice))
                state, drawn, found = state_at(level, rows)
                # state changes between neighbours, and what the blocker search found
                if level == 0:
                    # A strip of sky (a window seen at a grazing angle) crosses several elements,
                    # and the search finds it in some: their neighbours are refined too.
                    edge = partial_view_elements(state) | grown(found, FOUND_DILATION)
                    core = partial_view_elements(state, dilation=0) | found
                else:
                    edge = core = (partial_view_elements(state, dilation=REFINE_LEVEL_DILATION) | found) & drawn
                p, ring, step = np.nonzero(edge)
                pair_probe.append(p + p0)
                pair_element.append(grids[level][ring, step])
                pair_core.append(core[edge])
            pair_probe, pair_element = np.concatenate(pair_probe), np.concatenate(pair_element)
            pair_core = np.concatenate(pair_core)
            seen += len(pair_probe)
            if not len(pair_probe):
                break
            if len(pair_probe) > REFINE_PAIR_LIMIT:
                # Keep the pairs whose element could be most wrong: where the state changes first (the
                # grown ring after), each by its bound |children − element| ≤ n·V_k.
                weight = np.einsum("pj,pj->p", normals[pair_probe], parent_v[pair_element])
                keep = likeliest_pairs(weight, pair_core, REFINE_PAIR_LIMIT)
                limited.append(f"level {level + 1}: the {REFINE_PAIR_LIMIT} of {len(pair_probe)} pairs likeliest to "
                               "change (" + ("where the state changes, then the grown ring; " if level == 0 else "")
                               + "larger terms first)")
                pair_probe, pair_element = pair_probe[keep], pair_element[keep]
            if level == 0:
                parent_visible = visible[pair_probe, pair_element]
            else:  # the parents are the previous level's children: their visibility was drawn
                probe, child, child_visible, _ = refined_levels[-1]
                known = probe * len(parent_v) + child
                order = np.argsort(known)
                query = pair_probe * len(parent_v) + pair_element
                at = np.searchsorted(known[order], query)
                assert np.array_equal(known[order][np.minimum(at, len(known) - 1)], query), "a marked cell was not drawn"
                parent_visible = child_visible[order][at]
            span = (level / len(finer), (level + 1) / len(finer))
            report = None if progress is None else (
                lambda f, message, span=span, level=level: progress(span[0] + (span[1] - span[0]) * f,
                                                                   f"level {level + 1}: {message}"))
            outcome = self._children_visibility(receivers, probes, levels[level], levels[level + 1], pair_probe,
                                                pair_element, child_resolution, settings, report, cancel,
                                                search=level + 1 < len(finer))
            if isinstance(outcome, str):
                if level == 0:
                    return _Refinement(key, np.zeros(probes), seen, skipped=outcome)
                limited.append(f"level {level + 1} and deeper left out: {outcome}")   # keep the levels above
                break
            child, child_visible, child_found, drawn_maps = outcome      # (pairs, 4) each
            maps += drawn_maps
            n = normals[pair_probe]
            child_v = vectors[level + 1]
            child_terms = (child_visible * np.maximum(0.0, np.einsum("pj,pcj->pc", n, child_v[child]))).sum(axis=1)
            parent_terms = parent_visible * np.maximum(0.0, np.einsum("pj,pj->p", n, parent_v[pair_element]))
            correction += np.bincount(pair_probe, weights=child_terms - parent_terms, minlength=probes)
            refined_levels.append((np.repeat(pair_probe, 4), child.ravel(), child_visible.ravel(), child_found.ravel()))
        note = "; ".join(limited) + " (render at a finer Δ for the rest)" if limited else None
        self._refinement = _Refinement(key, correction.copy(), seen, limited=note, levels=len(refined_levels),
                                       vectors=stacked.copy())
        return _Refinement(key, correction, seen, int(maps), limited=note, levels=len(refined_levels))

    def _children_visibility(self, receivers: _Receivers, probes: int, parent, child_sky, pair_probe: np.ndarray,
                             pair_element: np.ndarray, resolution: int, settings: RenderSettings, progress, cancel,
                             search: bool = True):
        """H of the four children of each (probe, element) pair: (children (pairs, 4), visible
        (pairs, 4), found partly seen by the blocker search (pairs, 4; all False without
        ``search``), maps drawn), each child's map drawn only around its pairs' probes; or why not."""
        children = nested_children(parent, child_sky)         # (K, 4) child indices of each parent element
        order = np.lexsort((pair_probe, pair_element))        # pairs grouped by element
        needed, first = np.unique(pair_element[order], return_index=True)
        wanted = [w for w in np.split(pair_probe[order], first[1:]) for _ in range(4)]
        sub = children[needed].ravel()                        # child elements to draw: 4 per needed
        child_d, child_v = self._sky_arrays(child_sky)
        contributes = _contributing(_distinct_normals(receivers.normals[:probes]), child_v[sub])
        if _visibility_bytes(receivers.texels, int(contributes.sum()), search) > settings.visibility_cache_bytes:
            return (f"the children's visibility would exceed visibility_cache_bytes "
                    f"({settings.visibility_cache_bytes >> 20} MiB): render at a finer Δ instead")
        fine_vis, _ = self._visibility(child_d[sub], contributes, receivers, resolution, None, progress, cancel,
                                       (0.0, 1.0), wanted=wanted, spread=element_spread(child_sky)[sub] if search else None)
        try:
            slot = np.searchsorted(needed, pair_element)      # the pair's element among ``needed``
            at = (4 * slot)[:, None] + np.arange(4)[None, :]  # (pairs, 4) positions in ``sub``
            visible = self._pair_visibility(fine_vis, np.repeat(pair_probe, 4), at.ravel(),
                                            receivers.texels).reshape(-1, 4)
            found = np.zeros_like(visible) if not search else self._pair_visibility(
                fine_vis, np.repeat(pair_probe, 4), at.ravel(), receivers.texels, partial=True).reshape(-1, 4)
            return sub[at], visible, found, fine_vis.maps_drawn
        finally:
            fine_vis.release()

    # ---------------------------------------------------------------- internals
    def _sky_arrays(self, sky_elements):
        if sky_elements is None:
            return np.zeros((0, 3)), np.zeros((0, 3))
        return (np.asarray(sky_elements.directions, dtype=np.float64),
                np.asarray(sky_elements.irradiance_vectors, dtype=np.float64))

    @staticmethod
    def _sun_vector(sun):
        """(direction, V) of the sun, or a reason it is skipped."""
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
        d = np.asarray(sun.position.direction, dtype=np.float64)
        return d, None

    def _plan(self, receivers: _Receivers, sky_elements, sun, settings: RenderSettings, what: str, spread=None):
        settings.validate()
        plan = EffectPlan()
        plan.run("receiver buffer", 1, what)
        plan.skip("camera image", 1, "probe-only request") if "probe" in what else None
        directions, vectors = self._sky_arrays(sky_elements)
        slice_plan = None
        contributes = np.zeros(len(directions), dtype=bool)
        if len(directions):
            magnitude = np.linalg.norm(vectors, axis=1)
            contributes = _contributing(receivers.normals, vectors)
            if (~contributes).any():
                plan.skip("sky element", int((~contributes).sum()),
                          "contributes nothing: zero luminance, or behind every receiver's surface")
            cached = self._sky_visibility
            resolution = settings.map_resolution(settings.shadow_resolution, receivers.sparse)
            key = self._visibility_key(directions, contributes, receivers, resolution, settings, spread=spread)
            sky_key = self._sky_key(key, settings)
            level = self._sky_sum.factor(sky_key, vectors) if self._sky_sum is not None else None
            sum_reused = level is not None
            if cached is not None and cached.key == key:
                reused = len(cached.mapped)
                if reused:
                    plan.skip("shadow map", reused,
                              "visibility unchanged since the last render (same geometry, receivers and discretisation): reused")
                mapped, unblockable = len(cached.mapped), len(cached.always_visible)
                order = _summation_order(cached)
            else:
                _, needs = self._fit(directions, receivers, resolution, spread)
                # The order _visibility will give the elements: mapped ones first, then the rest.
                order = np.concatenate([compact_order(directions, np.nonzero(needs & contributes)[0]),
                                        compact_order(directions, np.nonzero(~needs & contributes)[0])])
                mapped = int((needs & contributes).sum())
                unblockable = int((~needs & contributes).sum())
                where = (f", rasterised only around the {receivers.count} probes" if receivers.sparse else "")
                if sum_reused:
                    plan.skip("shadow map", mapped, "the sky's sum is reused: no visibility needed")
                else:
                    plan.run("shadow map", mapped, f"sky elements some occluder can block ({resolution}² each{where})")
                    tiles = _tiles_per_batch(resolution, mapped, settings.atlas_bytes)
                    plan.run("visibility pass", -(-mapped // tiles), f"one compute pass per atlas of {tiles} shadow maps")
            if unblockable:
                plan.skip("shadow map", unblockable, "no geometry can block these elements from any receiver (H = 1)")
            # Planned in summation order: the groups' 8-bit bounds must be those of the elements summed.
            slice_plan = plan_accumulation(settings.mode, magnitude[order], settings.bits, settings.slices,
                                           segment_lengths(mapped, unblockable, receivers.texels),
                                           self._groups_per_pass(settings.slices))
            plan.mode_summary = slice_plan.summary()
            plan.error_bound_lux = slice_plan.error_bound_lux
            plan.warning = slice_plan.warning
            if sum_reused and level == 1.0:
                plan.skip("sky summation", 1, "sky, receivers and mode unchanged since the last render: its sum reused")
            elif sum_reused:
                plan.skip("sky summation", 1, f"the last sky's distribution at {level:.6g}× its level (receivers and "
                          "mode unchanged): its sum scaled")
            elif settings.mode == "float":
                plan.run("sky summation", 1, "float32 compute loop over every contributing element")
            else:
                if settings.mode == "bits":
                    plan.run("sky group pass", slice_plan.element_passes,
                             f"bits: {len(slice_plan.groups)} groups, up to {slice_plan.groups_per_pass} per pass, each "
                             f"group's slices summed into its own 8-bit RGBA target (no sum > 255)")
                else:
                    plan.run("sky element pass", slice_plan.element_passes,
                             f"{settings.mode}: one 8-bit blended draw per element")
                if slice_plan.accumulations:
                    plan.run("accumulation", slice_plan.accumulations, "8-bit targets added into the float32 buffer")
        else:
            plan.skip("sky", 1, "no sky in these settings (sun only)")
        _, reason = self._sun_vector(sun)
        if reason:
            plan.skip("sun", 1, reason)
        else:
            sun_res = settings.sun_map_resolution(receivers.clearance, receivers.sparse)
            level = self._sun_level(sun, receivers, settings)
            if level == 1.0:
                plan.keep("sun", "sun and receivers unchanged since the last render: its sum reused")
            elif level is not None:
                plan.keep("sun", f"the same sun at {level:.6g}× its direct normal illuminance: its sum scaled")
            else:
                plan.run("sun", 1, f"direct sun, its own {sun_res}² shadow map, added in float32")
        plan.skip("ground-reflected light", 1, "not computed: these values hold no reflected light (a daylight "
                  "factor from them is its sky component)")
        plan.skip("interreflections", 1, "not computed")
        return plan, slice_plan, contributes

    @staticmethod
    def _sky_key(visibility_key: str, settings: RenderSettings) -> str:
        """What the sky's sum depends on besides its V_k: its visibility and the mode's arithmetic."""
        return _digest(visibility_key, settings.mode, settings.bits, settings.slices)

    @staticmethod
    def _sun_facing(sun_direction: np.ndarray, receivers: _Receivers) -> np.ndarray:
        """(1,) bool: some receiver faces the sun."""
        return np.array([bool(len(receivers.normals)) and bool((receivers.normals @ sun_direction > 0).any())])

    def _sun_key(self, sun, receivers: _Receivers, settings: RenderSettings) -> str:
        """What the sun's sum depends on besides its brightness: its direction, receivers, map and bias."""
        d, _ = self._sun_vector(sun)
        resolution = settings.sun_map_resolution(receivers.clearance, receivers.sparse)
        return self._visibility_key(d[None, :], self._sun_facing(d, receivers), receivers, resolution, settings)

    def _sun_level(self, sun, receivers: _Receivers, settings: RenderSettings) -> float | None:
        """α where the kept sun sum is this sun's at 1/α its brightness (1: the same sun), else None."""
        if self._sun_sum is None:
            return None
        d, _ = self._sun_vector(sun)
        return self._sun_sum.factor(self._sun_key(sun, receivers, settings),
                                    d[None, :] * float(sun.direct_normal_illuminance))

    def _sky_component(self, directions, vectors, contributes, receivers: _Receivers, resolution: int,
                       settings: RenderSettings, stats: RenderStats, progress, cancel, spread=None):
        """The sky's E [lx] per receiver: visibility (drawn or reused), then the mode's summation."""
        t = time.perf_counter()
        vis, reused = self._visibility(directions, contributes, receivers, resolution, self._sky_visibility,
                                       progress, cancel, spread=spread)
        stats.visibility_reused = reused
        stats.shadow_maps_drawn += 0 if reused else vis.maps_drawn
        # Streamed visibility is consumed by this summation and never kept.
        self._sky_visibility = vis if vis.cacheable else None
        stats.seconds["visibility"] = time.perf_counter() - t
        order = _summation_order(vis)
        slice_plan = plan_accumulation(settings.mode, np.linalg.norm(vectors[order], axis=1),
                                       settings.bits, settings.slices,
                                       segment_lengths(len(vis.mapped), len(vis.always_visible), receivers.texels),
                                       self._groups_per_pass(settings.slices))
        t = time.perf_counter()
        try:
            if settings.mode == "float":
                sky = self._sum_float(vis, vectors, receivers)
            else:
                sky = self._sum_quantised(vis, vectors, receivers, slice_plan, stats, cancel)
        finally:
            if not vis.cacheable:
                vis.release()
        stats.seconds["summation"] = time.perf_counter() - t
        if not reused:
            stats.visibility_lookups, stats.visibility_pairs = vis.lookups
        if not vis.cacheable:
            stats.seconds["visibility"] = stats.seconds["summation"]  # interleaved with the summation
        return sky, slice_plan

    def _render(self, receivers, sky_elements, sun, settings, progress, cancel, what,
                search: bool = False) -> RenderResult:
        """``search``: also find the elements each receiver may see partly (for the edge refinement)."""
        settings = settings or self.settings
        old_settings = self.settings
        self.settings = settings
        try:
            spread = element_spread(sky_elements) if search else None
            plan, slice_plan, contributes = self._plan(receivers, sky_elements, sun, settings, what, spread)
            stats = RenderStats()
            texels = receivers.texels
            directions, vectors = self._sky_arrays(sky_elements)
            self._last_vectors = vectors
            sky = np.zeros(texels)
            if len(directions) and contributes.any():
                resolution = settings.map_resolution(settings.shadow_resolution, receivers.sparse)
                # The blocker search widens the maps (fit_light_frames): a searched sum is its own.
                sky_key = self._sky_key(self._visibility_key(directions, contributes, receivers, resolution, settings,
                                                             spread=spread), settings)
                level = self._sky_sum.factor(sky_key, vectors) if self._sky_sum is not None else None
                if level == 1.0:
                    sky, slice_plan = self._sky_sum.values.copy(), self._sky_sum.slice_plan
                    stats.sky_reused = stats.visibility_reused = True
                elif level is not None:
                    # The slice plan is this sky's (planned above at the scale α·s); the integers
                    # summed are the last sky's. Kept as this sky's sum from now on.
                    sky = self._sky_sum.values * level
                    self._sky_sum = _KeptSum(sky_key, vectors.copy(), sky.copy(), slice_plan)
                    stats.sky_reused = stats.sky_rescaled = stats.visibility_reused = True
                else:
                    self._sky_sum = None
                    sky, slice_plan = self._sky_component(directions, vectors, contributes, receivers, resolution,
                                                          settings, stats, progress, cancel, spread)
                    self._sky_sum = _KeptSum(sky_key, vectors.copy(), sky.copy(), slice_plan)
            sun_values = np.zeros(texels)
            sun_direction, _ = self._sun_vector(sun)
            if sun_direction is not None:
                t = time.perf_counter()
                vector = sun_direction[None, :] * float(sun.direct_normal_illuminance)
                facing = self._sun_facing(sun_direction, receivers)
                sun_res = settings.sun_map_resolution(receivers.clearance, receivers.sparse)
                sun_key = self._sun_key(sun, receivers, settings)
                level = self._sun_sum.factor(sun_key, vector) if self._sun_sum is not None else None
                if level is not None:
                    sun_values = self._sun_sum.values * level
                    self._sun_sum = _KeptSum(sun_key, vector.copy(), sun_values.copy(), None)
                    stats.sun_reused = True
                    stats.sun_rescaled = level != 1.0
                else:
                    vis, reused = self._visibility(sun_direction[None, :], facing, receivers, sun_res,
                                                   self._sun_visibility, None, cancel)
                    stats.shadow_maps_drawn += 0 if reused else vis.maps_drawn
                    self._sun_visibility = vis
                    sun_values = self._sum_float(vis, vector, receivers)
                    self._sun_sum = _KeptSum(sun_key, vector.copy(), sun_values.copy(), None)
                stats.seconds["sun"] = time.perf_counter() - t
            if progress is not None:
                progress(1.0, "done")
            return RenderResult(sky + sun_values, sky, sun_values, plan, stats, slice_plan)
        finally:
            self.settings = old_settings


PROBE_WINDOW_TEXELS = 4   # half-size of the rasterised window around a sparse probe [texels]

#: The normal offset of a probe (``visibility.glsl``) is kept in full while its clearance (distance
#: to the nearest face) is at most OFFSET_FULL_TEXELS texels of a map, and shrinks linearly to none
#: at OFFSET_NONE_TEXELS. The offset keeps a receiver's own surface from shadowing it through the
#: map's sampling (a texel's depth is its centre's, up to 0.71 texel aside); a surface farther than
#: that cannot, and the offset would only move the probe towards what stands above it (−5.6 % for a
#: probe 9 cm below a 2 cm louvre with texels up to 6 mm).
OFFSET_FULL_TEXELS = 1.0
OFFSET_NONE_TEXELS = 2.0

#: The blocker search for partly seen elements (``visibility.glsl``): at most (2·SEARCH_STEPS + 1)²
#: taps per receiver and element, over a radius of at most SEARCH_TEXELS texels.
SEARCH_STEPS = 4
SEARCH_TEXELS = 16.0


def widened_arc(arc: tuple[float, float] | None, step: float) -> tuple[float, float] | None:
    """``arc`` [rad] (``azimuth_arc``) with its ends moved out to multiples of ``step`` [rad]; None
    (the full circle) for None or where it then spans half a turn or more."""
    if arc is None:
        return None
    start, end = math.floor(arc[0] / step) * step, math.ceil(arc[1] / step) * step
    return None if end - start >= math.pi - 1e-3 else (start, end)


def element_spread(sky_elements) -> np.ndarray | None:
    """tan of each element's angular radius (its blocker search's cone), at most tan 45°; None for
    a set of elements without bounds (directions and vectors only: no search)."""
    if sky_elements is None or not hasattr(sky_elements, "angular_radius"):
        return None
    return np.tan(np.minimum(sky_elements.angular_radius(), np.pi / 4))


def _probe_windows(frames: LightFrames, batch: np.ndarray, origins: np.ndarray, points: np.ndarray,
                   resolution: int, wanted: list | None = None, most: float = float("inf"),
                   radius: int | None = None) -> list[list[tuple[int, int, int, int]]]:
    """Per element of the batch, the atlas rectangles around each probe's projection in its map.

    The window (±``radius``, default PROBE_WINDOW_TEXELS) covers the texel a probe reads after its
    normal offset (half a texel) with room to spare, and the blocker search's taps when it runs.
    Windows whose probes fall in the same WINDOW_CELL² block of texels are merged into their
    bounding rectangle: one draw instead of several (a draw costs far more than its few texels on
    llvmpipe), the same depth in every texel. An element with more than ``most`` rectangles gets
    its whole tile (:func:`window_limit`).
    ``wanted``: per element of the batch, the indices of the points that need it (default: all).
    """
    r = PROBE_WINDOW_TEXELS if radius is None else radius
    b = len(batch)
    if wanted is None:
        element = np.repeat(np.arange(b), len(points))
        point = np.tile(np.arange(len(points)), b)
    else:  # every (element of the batch, wanted point) at once
        element = np.repeat(np.arange(b), [len(w) for w in wanted])
        point = np.concatenate(wanted).astype(np.int64) if b else np.zeros(0, np.int64)
    k = np.asarray(batch)[element]
    u = (np.einsum("ij,ij->i", points[point], frames.u[k]) - frames.u_range[k, 0]) / np.ptp(frames.u_range[k], axis=1)
    v = (np.einsum("ij,ij->i", points[point], frames.v[k]) - frames.v_range[k, 0]) / np.ptp(frames.v_range[k], axis=1)
    x, y = np.floor(u * resolution).astype(np.int64), np.floor(v * resolution).astype(np.int64)
    x0, y0 = np.maximum(0, x - r), np.maximum(0, y - r)
    x1, y1 = np.minimum(resolution, x + r + 1), np.minimum(resolution, y + r + 1)
    keep = (x1 > x0) & (y1 > y0)
    element, x, y, x0, y0, x1, y1 = (a[keep] for a in (element, x, y, x0, y0, x1, y1))
    cells = resolution // WINDOW_CELL + 1
    cell = (element * cells + np.clip(x, 0, resolution - 1) // WINDOW_CELL) * cells \
        + np.clip(y, 0, resolution - 1) // WINDOW_CELL
    order = np.argsort(cell, kind="stable")
    starts = np.flatnonzero(np.r_[True, np.diff(cell[order]) != 0]) if len(cell) else np.zeros(0, np.int64)
    owner = element[order][starts]                       # the element of each merged rectangle
    gx0, gy0 = np.minimum.reduceat(x0[order], starts), np.minimum.reduceat(y0[order], starts)
    gx1, gy1 = np.maximum.reduceat(x1[order], starts), np.maximum.reduceat(y1[order], starts)
    per_element = np.bincount(owner, minlength=b)
    windows = [[] for _ in range(b)]
    for i in np.nonzero(per_element > most)[0]:          # more draws than one whole tile is worth
        windows[i] = [(int(origins[i, 0]), int(origins[i, 1]), resolution, resolution)]
    small = per_element[owner] <= most
    for i, a, c, e, f in zip(owner[small], gx0[small], gy0[small], gx1[small], gy1[small]):
        windows[i].append((int(origins[i, 0] + a), int(origins[i, 1] + c), int(e - a), int(f - c)))
    return windows


# llvmpipe's cost of drawing a shadow map, measured on 2 cores (house: 230 faces, 14 720 faces):
DRAW_SECONDS = 37e-6                  # one scissored draw call
DRAW_SECONDS_PER_TRIANGLE = 0.036e-6  # its vertex work, which a scissor does not cut
FILL_SECONDS_PER_TEXEL = 0.22e-9      # depth fill of a whole tile


def window_limit(triangles: int, resolution: int) -> float:
    """Rectangles per map above which one whole-tile draw is cheaper than a draw per rectangle.

    Each draw processes every occluder triangle whatever its scissor; the whole tile costs one
    draw plus its fill. (The result is the same either way, up to depths rounded from clipped
    vertices.) Measured for a draw per window; the instanced windows (``_draw_windows``) cost less
    per window, so this limit switches to whole tiles early: not recalibrated yet.
    """
    draw = DRAW_SECONDS + DRAW_SECONDS_PER_TRIANGLE * triangles
    return 1.0 + FILL_SECONDS_PER_TEXEL * resolution ** 2 / draw


#: Side of the texel blocks in which sparse probes' windows are merged [texels].
WINDOW_CELL = 256


#: Rings of neighbours added around the elements whose state differs from a neighbour's: a thin
#: aperture can cover parts of elements whose centres, and their neighbours', all read hidden.
EDGE_DILATION = 1
#: Rings of neighbours added around the elements the blocker search finds seen partly.
FOUND_DILATION = 1

#: Rings grown around the marks of the second and later levels (inside the refined cells only):
#: the first level's ring already widened the edge.
REFINE_LEVEL_DILATION = 0

#: At most this many probe × element pairs refined per level of one request (the house's 165-sensor DF grid
#: at 2° has 81 000: ≈ 7 s on llvmpipe). Beyond it (large outdoor grids, whose every sensor sees
#: a long skyline) the pairs likeliest to change are refined and the plan says so.
REFINE_PAIR_LIMIT = 150_000


def likeliest_pairs(weight: np.ndarray, core: np.ndarray, limit: int) -> np.ndarray:
    """Indices (sorted) of the ``limit`` pairs an edge refinement keeps past its pair limit: those
    where the state changes (``core``) first, then the grown ring, each by its bound
    |children − element| ≤ ``weight`` = n·V_k, larger first."""
    return np.sort(np.lexsort((-weight, ~core))[:limit])


def partial_view_elements(state: np.ndarray, dilation: int = EDGE_DILATION) -> np.ndarray:
    """(P, Nθ, Nφ) True where a probe may see an element partly.

    ``state``: (P, Nθ, Nφ) whether each element is visible and in front of each probe. An element
    is marked where its state differs from one of its four neighbours' (azimuth wraps around),
    then the marks grow by ``dilation`` rings.
    """
    edge = (state != np.roll(state, 1, axis=2)) | (state != np.roll(state, -1, axis=2))
    edge[:, 1:] |= state[:, 1:] != state[:, :-1]
    edge[:, :-1] |= state[:, :-1] != state[:, 1:]
    return grown(edge, dilation)


def grown(marks: np.ndarray, rings: int = 1) -> np.ndarray:
    """(P, Nθ, Nφ) marks grown by ``rings`` rings of four neighbours (azimuth wraps around)."""
    for _ in range(rings):
        out = marks | np.roll(marks, 1, axis=2) | np.roll(marks, -1, axis=2)
        out[:, 1:] |= marks[:, :-1]
        out[:, :-1] |= marks[:, 1:]
        marks = out
    return marks


def _contributing(normals: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """Elements with some luminance that lie (within rounding) in front of some receiver."""
    magnitude = np.linalg.norm(vectors, axis=1)
    if not len(normals):
        return np.zeros(len(vectors), dtype=bool)
    return (magnitude > 0.0) & (normals @ vectors.T > -2e-3 * magnitude).any(axis=0)


def element_grid(elements) -> np.ndarray:
    """(Nθ, Nφ) element indices of a discretised sky by ring and azimuth step (its bounds)."""
    dt, dp = np.radians(elements.dtheta_deg), np.radians(elements.dphi_deg)
    ring = np.rint(np.asarray(elements.theta_bounds)[:, 0] / dt).astype(np.int64)
    step = np.rint(np.asarray(elements.phi_bounds)[:, 0] / dp).astype(np.int64)
    grid = np.full((ring.max() + 1, step.max() + 1), -1, dtype=np.int64)
    grid[ring, step] = np.arange(len(ring))
    if (grid < 0).any():
        raise InputError("the sky elements do not form a full Δθ × Δφ grid")
    return grid


def nested_children(coarse, fine) -> np.ndarray:
    """(K, 4) indices into ``fine`` (Δ/2) of the four children of each ``coarse`` element."""
    if not (np.isclose(fine.dtheta_deg * 2, coarse.dtheta_deg) and np.isclose(fine.dphi_deg * 2, coarse.dphi_deg)):
        raise InputError(f"refinement needs Δθ/2 × Δφ/2 elements ({coarse.dtheta_deg / 2:g}° × "
                         f"{coarse.dphi_deg / 2:g}°), got {fine.dtheta_deg:g}° × {fine.dphi_deg:g}°")
    coarse_grid, fine_grid = element_grid(coarse), element_grid(fine)
    rings, steps = np.nonzero(coarse_grid >= 0)
    children = np.empty((len(rings), 4), dtype=np.int64)
    for i, (a, b) in enumerate([(0, 0), (0, 1), (1, 0), (1, 1)]):
        children[coarse_grid[rings, steps], i] = fine_grid[2 * rings + a, 2 * steps + b]
    return children


def _visibility_bytes(texels: int, elements: int, search: bool) -> int:
    """Bytes of the visibility bits of ``elements`` at ``texels`` receivers (twice with the search's
    bits), with each chunk's hidden-word flags."""
    chunk = _chunk_size(texels)
    words = [-(-min(chunk, elements - i) // 32) for i in range(0, elements, chunk)]
    return 4 * texels * sum(w * (2 if search else 1) + _flag_words(w) for w in words)


def _flag_words(words: int) -> int:
    """32-bit words of hidden-word flags per receiver for ``words`` words of visibility bits."""
    return -(-words // 32)


def _footprint_reach(edges: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """(W, B, 2): per wedge (edge directions (sin φ, cos φ) of its start and end) and box, the least
    cross2(start, c) and the largest cross2(end, c) over the box's footprint corners c, where
    cross2(e, c) = e.x·c.y − e.y·c.x (``occluder_ceiling.glsl``)."""
    lo, hi = boxes[None, :, 0, :2], boxes[None, :, 1, :2]
    corners = np.stack([np.stack([lo[..., 0], lo[..., 1]], -1), np.stack([lo[..., 0], hi[..., 1]], -1),
                        np.stack([hi[..., 0], lo[..., 1]], -1), np.stack([hi[..., 0], hi[..., 1]], -1)], axis=2)
    start, end = edges[:, None, None, 0:2], edges[:, None, None, 2:4]
    cross_start = start[..., 0] * corners[..., 1] - start[..., 1] * corners[..., 0]
    cross_end = end[..., 0] * corners[..., 1] - end[..., 1] * corners[..., 0]
    return np.stack([cross_start.min(axis=2), cross_end.max(axis=2)], axis=-1)


def _word_runs(start: int, stop: int):
    """(first, end) slot runs of [start, stop) that lie within one 32-bit word each."""
    while start < stop:
        end = min(stop, (start // 32 + 1) * 32)
        yield start, end
        start = end


def _chunk_size(texels: int) -> int:
    """Elements per visibility chunk: one SSBO of ≤ SSBO_LIMIT_BYTES (a 4-byte word per texel for
    each 32 elements), a multiple of 32, ≤ MAX_ELEMENTS."""
    return min(MAX_ELEMENTS, 32 * max(1, SSBO_LIMIT_BYTES // (4 * texels)))


def segment_lengths(mapped: int, always_visible: int, texels: int) -> list[int]:
    """Lengths of the summation segments (``Renderer._segments``): the mapped elements' visibility
    chunks, then the always-visible elements MAX_ELEMENTS at a time."""
    chunk = _chunk_size(texels)
    return ([min(chunk, mapped - i) for i in range(0, mapped, chunk)]
            + [min(MAX_ELEMENTS, always_visible - i) for i in range(0, always_visible, MAX_ELEMENTS)])


def compact_order(directions: np.ndarray, elements: np.ndarray) -> np.ndarray:
    """``elements`` reordered so that each run of 32 covers a compact patch of the dome.

    Bands of R zenith-angle rings, each band cut into patches of S azimuth steps (R·S = 32, S
    the largest of 8, 4, 16, 2, 32 that divides the usual ring size, so patches align with words).
    A word of visibility bits is then more often all visible or all hidden, and all in front of a
    receiver, which the float summation's word shortcut uses (sum_float.glsl). Ring and step
    indices are ranks of the elements' θ, and of φ within their ring.
    """
    elements = np.asarray(elements)
    if len(elements) <= 1:
        return elements
    d = np.asarray(directions, dtype=np.float64)[elements]
    theta = np.round(np.arccos(np.clip(d[:, 2], -1.0, 1.0)), 9)
    phi = np.round(np.arctan2(d[:, 0], d[:, 1]) % (2.0 * np.pi), 9)
    ring = np.searchsorted(np.unique(theta), theta)
    by_ring = np.lexsort((phi, ring))
    step = np.empty(len(elements), dtype=np.int64)
    step[by_ring] = np.arange(len(elements)) - np.searchsorted(ring[by_ring], ring[by_ring], side="left")
    ring_size = int(np.bincount(np.bincount(ring)).argmax())
    steps = next((s for s in (8, 4, 16, 2, 32) if ring_size % s == 0), 8)
    rings = 32 // steps
    return elements[np.lexsort((step, ring, step // steps, ring // rings))]


def _summation_order(vis: _Visibility) -> np.ndarray:
    """Element indices in the order the summation passes visit them (``Renderer._segments``)."""
    return np.concatenate([vis.mapped, vis.always_visible]).astype(np.int64)


def _tiles_per_batch(resolution: int, maps: int, atlas_bytes: int) -> int:
    """Shadow maps per atlas: one column of tiles (each contiguous in memory) within the budget."""
    return int(max(1, min(MAX_BATCH, MAX_TEXTURE // resolution, atlas_bytes // (4 * resolution * resolution), maps or 1)))


def _set_uniforms(program, **values) -> None:
    """Set uniforms by name, skipping those the GLSL compiler optimised away."""
    for name, value in values.items():
        if name in program:
            program[name].value = value


def _groups(size: tuple[int, int]) -> tuple[int, int, int]:
    return (-(-size[0] // LOCAL_SIZE), -(-size[1] // LOCAL_SIZE), 1)


def normal_classes(host_position: np.ndarray, host_normal: np.ndarray,
                   limit: int = TABLE_NORMALS) -> tuple[np.ndarray, np.ndarray]:
    """(M,3) float32 table normals and (texels,) int32 class of each texel (−1: none).

    The table holds the ``limit`` commonest normals among the receivers, compared bit for bit
    (a texel in class m has exactly that normal, so a table of q_k(n_m) is its own q_k).
    """
    normals = np.ascontiguousarray(host_normal.reshape(-1, 4)[:, :3], dtype=np.float32)
    hit = host_position.reshape(-1, 4)[:, 3] > 0.5
    classes = np.full(len(normals), -1, dtype=np.int32)
    if not hit.any():
        return np.zeros((0, 3), np.float32), classes
    bits = normals[hit].view(np.uint32)
    # Neighbouring texels mostly share a face: find the distinct normals among the runs' heads.
    starts = np.flatnonzero(np.r_[True, np.any(bits[1:] != bits[:-1], axis=1)])
    runs = np.diff(np.r_[starts, len(bits)])
    distinct, first, inverse = np.unique(bits[starts], axis=0, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    counts = np.bincount(inverse, weights=runs, minlength=len(distinct))
    kept = np.argsort(-counts, kind="stable")[:limit]
    rank = np.full(len(distinct), -1, dtype=np.int32)
    rank[kept] = np.arange(len(kept), dtype=np.int32)
    classes[hit] = np.repeat(rank[inverse], runs)
    return normals[hit][starts[first[kept]]], classes


def class_word_sums(vectors: np.ndarray, elements: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(M, W) Σ max(0, n_m·V_k) over each word of 32 of ``elements`` for each table normal n_m:
    float64 sums of the float32 vectors and normals the shaders see (sum_float.glsl)."""
    words = -(-len(elements) // 32)
    v = np.zeros((words * 32, 3))
    v[:len(elements)] = np.asarray(vectors, dtype=np.float32)[elements]
    n = np.asarray(normals, dtype=np.float32).astype(np.float64).reshape(-1, 3)
    return np.maximum(0.0, n @ v.T).reshape(len(n), words, 32).sum(axis=2)


def _distinct_normals(normals: np.ndarray) -> np.ndarray:
    """The distinct receiver normals (to 1e-3), for deciding which elements can contribute."""
    if len(normals) == 0:
        return normals
    return np.unique(np.round(normals, 3), axis=0)


def _fit_points(points: np.ndarray) -> np.ndarray:
    """Receiver points for fitting maps: the bounding-box corners of the visible points."""
    if len(points) == 0:
        return points
    lo, hi = points.min(0), points.max(0)
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
