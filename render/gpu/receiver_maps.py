"""Per-receiver maps: the scene drawn from each receiver, the dual of the per-element shadow maps
(docs/design.md §9).

A few receivers see the sky best from where they stand. Each one's hemicube (Cohen & Greenberg,
SIGGRAPH '85; world-aligned, ``sky_models.hemicube``) is rasterised with the nearest face's id in
every texel (0: open sky), and the sky is integrated over the open texels exactly, texel by
texel: E = Σ_t open_t · L(ω_t) · max(0, n·Φ_t), the luminance at each texel's centre from the sky
model, Φ_t the texel's exact vector solid angle. The sun is seen through a narrow window of its
own around its direction, the disc's 0.533° drawn: E_sun = E_v,sun · max(0, n·s) · (open part of
the disc).

The stated bound of a receiver is the weight of its texels on a blocked/open edge (a texel with a
4-neighbour of the other kind, within one window), Σ L_t max(0, n·Φ_t): a boundary that crosses
a texel can misclassify it, one that crosses none cannot, for openings at least a texel wide.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import moderngl
import numpy as np

from render.gpu.memory import DRIVER_BYTES_PER_TRIANGLE, DRIVER_WORKING_BYTES, MemoryEstimate, MemoryItem, \
    default_budget_bytes
from render.gpu.occluders import Occluders
from render.gpu.resources import MIB, Gpu, digest, set_uniforms
from render.gpu.results import CancelCallback, ProgressCallback, RenderCancelled
from render.stages import current_rss_bytes, peak_rss_bytes, stage
from sky_models.errors import InputError
from sky_models.hemicube import Hemicube, hemicube, largest_texel_deg

#: The receiver is moved this far along its normal [m]: a face through the receiver is then
#: behind it (a probe on a floor), not edge-on through the eye.
EYE_OFFSET = 1e-4
#: Near plane of the windows [m]: faces nearer the eye than this are not drawn.
NEAR = 5e-4
#: Texels a side of the sun's window, and its half-width in disc radii.
SUN_TEXELS = 32
SUN_WINDOW_RADII = 1.5
#: The id maps of one batch of receivers are at most this large (colour and depth each).
BATCH_BYTES = 64 * MIB
#: The id maps kept after a run for the daylight coefficients and form factors, at most.
KEPT_BYTES = 256 * MIB


def perspective(right: np.ndarray, up: np.ndarray, along: np.ndarray, s_range, t_range, near: float,
                far: float) -> np.ndarray:
    """(4,4) view × off-axis projection of a window looking along ``along`` that covers
    s ∈ s_range and t ∈ t_range on the plane at distance 1 (glFrustum's matrix), for points
    relative to the eye."""
    (left, right_), (b, t) = s_range, t_range
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = right, up, -np.asarray(along)
    proj = np.zeros((4, 4))
    proj[0, 0], proj[0, 2] = 2.0 / (right_ - left), (right_ + left) / (right_ - left)
    proj[1, 1], proj[1, 2] = 2.0 / (t - b), (t + b) / (t - b)
    proj[2, 2], proj[2, 3] = -(far + near) / (far - near), -2.0 * far * near / (far - near)
    proj[3, 2] = -1.0
    return proj @ view


def sun_window(direction: np.ndarray, radius_rad: float):
    """(right, up, along, half-width on the plane at distance 1) of the sun's window."""
    along = np.asarray(direction, float) / np.linalg.norm(direction)
    helper = np.array([0.0, 0.0, 1.0]) if abs(along[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    right = np.cross(along, helper)
    right /= np.linalg.norm(right)
    up = np.cross(right, along)
    return right, up, along, math.tan(SUN_WINDOW_RADII * radius_rad)


def sun_disc_texels(radius_rad: float) -> np.ndarray:
    """(S·S,) bool: the sun window's texels whose centre lies on the disc (row-major, row 0 lowest)."""
    half = math.tan(SUN_WINDOW_RADII * radius_rad)
    c = -half + (np.arange(SUN_TEXELS) + 0.5) * (2.0 * half / SUN_TEXELS)
    s, t = np.meshgrid(c, c)
    return (np.arctan(np.hypot(s, t)) <= radius_rad).ravel()


def sky_key(model) -> str:
    """What a sky model's luminance depends on: its kind, its parameters (the sky level among them)
    and its sun's position (a GUI or CLI request builds a new model object for the same sky)."""
    sun = getattr(model, "sun", None)
    where = None if sun is None else (sun.position.altitude_deg, sun.position.azimuth_deg)
    return f"{type(model).__name__}:{model.parameters!r}:{where!r}"


def batch_receivers(resolution: int) -> int:
    """Receivers whose hemicubes one id target holds: colour and depth, 24 bytes per R² texels."""
    return max(1, min(16384 // resolution, BATCH_BYTES // (24 * resolution * resolution)))


def receiver_items(count: int, resolution: int, triangles: int) -> list[MemoryItem]:
    """What a per-receiver request allocates after its plan (``render.gpu.memory``'s items)."""
    texels = 3 * resolution * resolution
    batch = min(count, batch_receivers(resolution))
    tile = 4 * (TILE * REFINE) ** 2
    refined = count * EXPECTED_REFINED_TILES * tile
    kept = 4 * texels * count + refined
    kept = kept if kept <= KEPT_BYTES else 0
    target = 2 * tile * min(count * EXPECTED_REFINED_TILES, REFINED_SQUARES ** 2)
    return [MemoryItem("texel geometry (hemicube)", 7 * 8 * texels, "host"),
            MemoryItem("texel vectors and sky luminance", 16 * texels, "GPU"),
            MemoryItem("id maps being drawn", 8 * texels * batch, "GPU", "visibility"),
            MemoryItem("refined edge tiles being drawn", target, "GPU", "visibility"),
            MemoryItem("kept id maps", kept, "GPU"),
            MemoryItem("integration partials", 16 * texels // TILE * batch, "host", "summation"),
            MemoryItem("GL driver (triangle bins)", DRIVER_BYTES_PER_TRIANGLE * triangles, "host", "visibility"),
            MemoryItem("GL driver (shaders, working memory)", DRIVER_WORKING_BYTES, "host")]


def select_edge_tiles(sums: np.ndarray, cube: Hemicube) -> np.ndarray:
    """(K, 4) int32 the tiles to refine, (receiver, window, first texel x, y in the region): per
    receiver, its edge tiles heaviest first, until the others' edge weight is at most
    REFINE_TARGET of its open sky's, MAX_REFINED_TILES at most (weights Σ max(0, n·Φ), the
    geometry's alone)."""
    r = cube.resolution
    chosen = []
    for receiver, tiles in enumerate(sums):
        edge = tiles[..., 2].ravel()        # by the geometry alone: the same tiles under any sky
        total = float(edge.sum())
        if total <= 0.0:
            continue
        allowed = REFINE_TARGET * float(tiles[..., 3].sum())
        order = np.argsort(-edge, kind="stable")
        left = total - np.cumsum(edge[order])
        count = int(np.searchsorted(-left, -allowed)) + 1     # the first count tiles leave ≤ allowed
        order = order[:min(count, MAX_REFINED_TILES)]
        order = order[edge[order] > 0.0]
        ty, tx = np.divmod(order, 3 * r // TILE)
        x, y = tx * TILE, ty * TILE
        window = np.where(x < r, 0, np.where(x < 2 * r, 1, 3) + (y >= r // 2))
        chosen.append(np.stack([np.full(len(order), receiver), window, x, y], axis=1))
    return np.concatenate(chosen).astype(np.int32) if chosen else np.zeros((0, 4), dtype=np.int32)


def window_layout(cube: Hemicube) -> list[tuple[int, int, int, int]]:
    """(x, y, columns, rows) of each window in a receiver's 3R × R region: 'up' at x ∈ [0, R),
    north below east at x ∈ [R, 2R), south below west at x ∈ [2R, 3R) (receiver_sum.glsl)."""
    r = cube.resolution
    return [(0, 0, r, r), (r, 0, r, r // 2), (r, r // 2, r, r // 2), (2 * r, 0, r, r // 2), (2 * r, r // 2, r, r // 2)]


def to_texel_order(region: np.ndarray, cube: Hemicube) -> np.ndarray:
    """(..., T) the hemicube's texel order of regions (..., R, 3R) in the layout of ``window_layout``."""
    out = np.empty((*region.shape[:-2], len(cube)), dtype=region.dtype)
    for w, (x, y, columns, rows) in zip(cube.windows, window_layout(cube)):
        out[..., w.first:w.first + rows * columns] = region[..., y:y + rows, x:x + columns].reshape(
            *region.shape[:-2], -1)
    return out


def to_region(values: np.ndarray, cube: Hemicube) -> np.ndarray:
    """(R, 3R, ...) one receiver's region of per-texel values (T, ...) in the hemicube's order."""
    r = cube.resolution
    out = np.zeros((r, 3 * r, *values.shape[1:]), dtype=values.dtype)
    for w, (x, y, columns, rows) in zip(cube.windows, window_layout(cube)):
        out[y:y + rows, x:x + columns] = values[w.first:w.first + rows * columns].reshape(rows, columns,
                                                                                          *values.shape[1:])
    return out


#: The integration's tiles [texels a side]: one invocation sums a row of a tile; an edge tile
#: (one whose texels on an open/blocked edge weigh enough) is drawn again at REFINE × REFINE
#: sub-texels per texel.
TILE = 16
REFINE = 8
#: Edge tiles are refined, the heaviest first, until what the others leave of the bound is at
#: most this fraction of the receiver's illuminance (or MAX_REFINED_TILES of them are).
REFINE_TARGET = 0.002
MAX_REFINED_TILES = 1024
#: Refined tiles per receiver the memory estimate expects (sample scenes' probes: 10 to 60).
EXPECTED_REFINED_TILES = 64
#: The refined target: squares of TILE·REFINE sub-texels, this many a side.
REFINED_SQUARES = 16


@dataclass
class IdBatch:
    """One batch's id target kept on the GPU: receivers [first, first + count)."""

    texture: moderngl.Texture
    first: int
    count: int


class ReceiverVisibility:
    """What each receiver's map saw: per texel of the hemicube, the id + 1 of the nearest face
    (its place in the occluders' draw order, ``face_order``; 0: open sky). Read back from the
    GPU when first asked for; gives the daylight coefficients and the form factors
    (docs/design.md §9)."""

    def __init__(self, cube: Hemicube, normals: np.ndarray, batches: list[IdBatch] | None,
                 face_order: np.ndarray | None = None):
        self.cube = cube
        self.normals = normals
        self.face_order = face_order if face_order is not None else np.zeros(0, dtype=np.int64)
        self._batches = batches
        self._ids: np.ndarray | None = None
        # The refined edge tiles: (receiver, window, first texel x, y in the region) per tile, and
        # the refined targets holding them, REFINED_SQUARES² tiles each.
        self.refined_tiles = np.zeros((0, 4), dtype=np.int32)
        self.refined_targets: list[moderngl.Texture] = []

    @property
    def kept(self) -> bool:
        return self._batches is not None

    @property
    def ids(self) -> np.ndarray:
        """(P, T) uint32 the face ids + 1 (0: open sky), in the hemicube's texel order."""
        if self._ids is None:
            if self._batches is None:
                raise RuntimeError(f"the per-receiver maps were not kept (over {KEPT_BYTES >> 20} MiB): "
                                   "ask for fewer receivers")
            r = self.cube.resolution
            parts = []
            for batch in self._batches:
                raw = np.frombuffer(batch.texture.read(), dtype=np.uint32).reshape(batch.count, r, 3 * r)
                parts.append(to_texel_order(raw, self.cube))
            self._ids = np.concatenate(parts)
        return self._ids

    def weights(self, receiver: int) -> np.ndarray:
        """(T,) [sr] max(0, n·Φ_t) of one receiver's texels."""
        return np.maximum(0.0, self.cube.vector_solid_angles @ self.normals[receiver])

    def open_sky(self, receiver: int) -> np.ndarray:
        """(T,) bool: the texels of open sky."""
        return self.ids[receiver] == 0

    def daylight_coefficients(self, dtheta_deg: float, dphi_deg: float) -> np.ndarray:
        """(P, K) [sr] each receiver's coefficient of each Δθ × Δφ sky element (ring-major, as
        ``sky_models.discretisation``): D_pk = Σ_{open t in k} max(0, n_p·Φ_t), so that a sky of
        element luminances L_k gives E_p ≈ Σ_k D_pk L_k (each texel binned by its centre)."""
        ids = self.ids
        element = self.cube.element_index(dtheta_deg, dphi_deg)
        k = int(round(90.0 / dtheta_deg)) * int(round(360.0 / dphi_deg))
        out = np.zeros((len(ids), k))
        for p in range(len(ids)):
            open_ = ids[p] == 0
            out[p] = np.bincount(element[open_], weights=self.weights(p)[open_], minlength=k)
        return out

    def form_factors(self, receiver: int) -> tuple[np.ndarray, np.ndarray]:
        """(scene face indices, form factors) from the receiver (a differential area of normal n) to
        each face it sees above the horizon: F = Σ_{t: face} max(0, n·Φ_t) / π (the hemicube's
        delta form factors, Cohen & Greenberg 1985, with each texel's exact weight). The lower
        half of the sphere (the ground seen from a facade) is not mapped."""
        ids = self.ids[receiver]
        seen = ids > 0
        drawn, where = np.unique(ids[seen], return_inverse=True)
        factors = np.bincount(where, weights=self.weights(receiver)[seen], minlength=len(drawn)) / math.pi
        return self.face_order[drawn.astype(np.int64) - 1], factors

    def release(self) -> None:
        for batch in self._batches or ():
            batch.texture.release()
        for texture in self.refined_targets:
            texture.release()
        self._batches = None
        self.refined_targets = []


@dataclass
class ReceiverMapResult:
    """Per receiver [lx]: the sky's and the sun's illuminance and their stated bounds."""

    sky: np.ndarray
    sun: np.ndarray
    sky_bound: np.ndarray
    sun_bound: np.ndarray
    visibility: ReceiverVisibility
    maps: int = 0                        # windows drawn (0: the kept maps were summed again)
    refined_tiles: int = 0               # edge tiles drawn again at REFINE² sub-texels per texel
    reused: bool = False
    seconds: dict = field(default_factory=dict)


class ReceiverMaps:
    """Draws the per-receiver maps of a request's receivers and integrates the sky over them.

    The last run's id maps are kept on the GPU (up to KEPT_BYTES) with a key of the receivers,
    the occluders and the resolution: a new sky is then one integration pass, no drawing."""

    def __init__(self, gpu: Gpu, occluders: Occluders):
        self.gpu = gpu
        self.occluders = occluders
        self.kept: ReceiverVisibility | None = None
        self._key: str | None = None
        self._vectors: tuple | None = None  # (resolution, Φ_t texture)
        self._sky: tuple | None = None      # (sky_key of the model, resolution, L_t texture)

    def key(self, points, normals, resolution: int) -> str:
        """What the kept maps depend on: receivers, occluders, resolution, the refinement's rule."""
        return digest(np.asarray(points, np.float64), np.asarray(normals, np.float64), resolution,
                      self.occluders.key, TILE, REFINE, REFINE_TARGET, MAX_REFINED_TILES)

    def holds(self, points, normals, resolution: int) -> bool:
        """Whether the kept maps are these receivers' at this resolution (a new sky draws none)."""
        return self.kept is not None and self._key == self.key(points, normals, resolution)

    @stage("per-receiver maps")
    def run(self, points: np.ndarray, normals: np.ndarray, model, sun, resolution: int,
            progress: ProgressCallback | None = None, cancel: CancelCallback | None = None) -> ReceiverMapResult:
        """Sky and sun illuminance [lx] of receivers (P,3) with unit normals (P,3): ``model`` the
        sky model (None: no sky), ``sun`` a ``Sun`` with a direct normal illuminance (or None)."""
        points = np.asarray(points, dtype=np.float64)
        normals = np.asarray(normals, dtype=np.float64)
        cube = hemicube(resolution)
        occluders = self.occluders.prepare(points)
        eyes = points + EYE_OFFSET * normals
        far = self._far(eyes)
        count = len(points)
        seconds = {"receiver maps": 0.0, "integration": 0.0}
        sky, sky_bound = np.zeros(count), np.zeros(count)
        maps, reused = 0, False
        visibility = ReceiverVisibility(cube, normals, None)
        if model is not None:
            t0 = time.perf_counter()
            if self.holds(points, normals, resolution):
                visibility, reused = self.kept, True
                sums = self._tile_sums(visibility, model)
                self._replace_refined(visibility, model, sums)
            else:
                self.forget()
                visibility, sums = self._draw_all(occluders, eyes, normals, cube, far, model, progress, cancel)
                self._refine(occluders, eyes, visibility, far, model, sums, cancel)
                maps = 5 * count + len(visibility.refined_tiles)
                if visibility.kept:
                    self.kept, self._key = visibility, self.key(points, normals, resolution)
                else:
                    visibility.release()
            sky, sky_bound = sums[..., 0].sum(axis=(1, 2)), sums[..., 1].sum(axis=(1, 2))
            seconds["receiver maps"] = time.perf_counter() - t0
        sun_value, sun_bound = np.zeros(count), np.zeros(count)
        if sun is not None and sun.direct_normal_illuminance:
            t0 = time.perf_counter()
            sun_value, sun_bound = self._sun(occluders, eyes, normals, sun, far)
            maps += int((normals @ sun.position.direction > 0).sum())
            seconds["sun"] = time.perf_counter() - t0
        return ReceiverMapResult(sky, sun_value, sky_bound, sun_bound, visibility, maps,
                                 len(visibility.refined_tiles), reused, seconds)

    def warm(self, model, resolution: int) -> bool:
        """Whether this sky's texel luminances at this resolution are on the GPU already."""
        return self._sky is not None and model is not None and self._sky[0] == sky_key(model) \
            and self._sky[1] == resolution

    def forget(self) -> None:
        """Release the kept id maps."""
        if self.kept is not None:
            self.kept.release()
        self.kept, self._key = None, None

    def release(self) -> None:
        self.forget()
        for kept in (self._sky, self._vectors):
            if kept is not None:
                kept[-1].release()
        self._sky = self._vectors = None

    # ---------------------------------------------------------------- drawing
    def _far(self, eyes: np.ndarray) -> float:
        pts = self.occluders.points
        if len(pts) == 0:
            return 1.0
        lo, hi = np.minimum(pts.min(0), eyes.min(0)), np.maximum(pts.max(0), eyes.max(0))
        return float(np.linalg.norm(hi - lo)) * 1.01 + 1.0

    def _vertex_array(self, occluders: Occluders):
        prog = self.gpu.program("receiver_map.glsl")
        vao = self.gpu.ctx.vertex_array(prog, [(occluders.buffer, "3f", "in_position")],
                                        index_buffer=occluders.index_buffer, index_element_size=4)
        return prog, vao

    def _draw(self, prog, vao, occluders: Occluders, eye, frustum, far: float) -> None:
        """Draw the occluders from ``eye`` through one window, ``frustum`` = (right, up, along,
        s range, t range) on the plane at distance 1 (the viewport set by the caller): only the
        clusters of faces whose box the window can see (``Occluders.clusters_in_view``)."""
        right, up, along, (s0, s1), (t0, t1) = frustum
        set_uniforms(prog, eye=tuple(float(v) for v in eye))
        prog["view_projection"].write(perspective(right, up, along, (s0, s1), (t0, t1), NEAR, far).T
                                      .astype("f4").tobytes())
        planes = np.array([[*(right - s0 * along), 0.0], [*(s1 * along - right), 0.0],
                           [*(up - t0 * along), 0.0], [*(t1 * along - up), 0.0], [*along, NEAR]])
        selected = occluders.clusters_in_view(np.asarray(eye, float), planes)
        occluders.render_clusters(vao, selected, lambda first: set_uniforms(prog, first_face=first))

    def _draw_all(self, occluders, eyes, normals, cube, far, model, progress, cancel):
        """(visibility, tile sums (P, R/TILE, 3R/TILE, 4), as ``_tile_sums``): every receiver's hemicube drawn batch
        by batch and integrated as it is drawn; the id maps are kept when they fit KEPT_BYTES."""
        r, count = cube.resolution, len(eyes)
        per_batch = batch_receivers(r)
        keep = count * 12 * r * r <= KEPT_BYTES
        visibility = ReceiverVisibility(cube, normals, [], occluders.order.copy())
        sums = np.zeros((count, r // TILE, 3 * r // TILE, 4))
        try:
            for start in range(0, count, per_batch):
                if cancel is not None and cancel():
                    raise RenderCancelled()
                stop = min(count, start + per_batch)
                batch = IdBatch(self._draw_batch(occluders, eyes[start:stop], cube, far), start, stop - start)
                visibility._batches.append(batch)
                sums[start:stop] = self._tile_sums(visibility, model, [batch])[start:stop]
                if not keep:
                    visibility._batches.pop().texture.release()
                if progress is not None:
                    progress(0.9 * stop / count, f"per-receiver maps: {stop} of {count} receivers")
        except BaseException:
            visibility.release()
            raise
        if not keep:
            visibility._batches = None
        return visibility, sums

    def _draw_batch(self, occluders, eyes, cube, far) -> moderngl.Texture:
        """The id target of a batch of receivers: receiver i's region at rows [i R, (i + 1) R)."""
        r = cube.resolution
        frusta = [(w.right, w.up, w.along, (-1.0, 1.0), (w.t_low, w.t_high)) for w in cube.windows]
        views = [(i, (x, i * r + y, columns, rows), frustum) for i in range(len(eyes))
                 for (x, y, columns, rows), frustum in zip(window_layout(cube), frusta)]
        return self._draw_views(occluders, eyes, (3 * r, r * len(eyes)), views, far)

    def _targets(self, size):
        """(colour, depth, framebuffer) of an id target of ``size``: uint32 ids, 0 where nothing is drawn."""
        ctx = self.gpu.ctx
        colour = ctx.texture(size, 1, dtype="u4")
        colour.filter = (moderngl.NEAREST, moderngl.NEAREST)
        depth = ctx.depth_texture(size)
        return colour, depth, ctx.framebuffer([colour], depth)

    def _draw_views(self, occluders, eyes, size, views, far: float) -> moderngl.Texture:
        """An id target of ``size`` with each view (eye index, viewport, frustum) drawn into it."""
        ctx = self.gpu.ctx
        colour, depth, fbo = self._targets(size)
        prog, vao = self._vertex_array(occluders)
        try:
            fbo.use()
            fbo.clear(0, 0, 0, 0, depth=1.0)
            ctx.enable(moderngl.DEPTH_TEST)
            ctx.depth_func = "<"
            for i, viewport, frustum in views:
                ctx.viewport = viewport
                self._draw(prog, vao, occluders, eyes[i], frustum, far)
        except BaseException:
            colour.release()
            raise
        finally:
            ctx.disable(moderngl.DEPTH_TEST)
            self.gpu.park()
            for obj in (vao, fbo, depth):
                obj.release()
        return colour

    # ---------------------------------------------------------------- refinement of edge tiles
    def _refine(self, occluders, eyes, visibility: ReceiverVisibility, far, model, sums, cancel) -> None:
        """Draw the heaviest edge tiles of each receiver again at REFINE² sub-texels per texel and
        put their sums in place of the tiles' (``sums`` is changed)."""
        tiles = select_edge_tiles(sums, visibility.cube)
        if not len(tiles):
            return
        cube = visibility.cube
        r = cube.resolution
        h = 2.0 / r
        side = TILE * REFINE
        layout = window_layout(cube)
        per_target = REFINED_SQUARES * REFINED_SQUARES
        for start in range(0, len(tiles), per_target):
            if cancel is not None and cancel():
                raise RenderCancelled()
            part = tiles[start:start + per_target]
            views = []
            for k, (receiver, w, x, y) in enumerate(part):
                window = cube.windows[w]
                rx, ry = layout[w][0], layout[w][1]
                s0, t0 = -1.0 + (x - rx) * h, window.t_low + (y - ry) * h
                frustum = (window.right, window.up, window.along, (s0, s0 + TILE * h), (t0, t0 + TILE * h))
                views.append((receiver, ((k % REFINED_SQUARES) * side, (k // REFINED_SQUARES) * side, side, side),
                              frustum))
            rows = -(-len(part) // REFINED_SQUARES)
            visibility.refined_targets.append(
                self._draw_views(occluders, eyes, (REFINED_SQUARES * side, rows * side), views, far))
        visibility.refined_tiles = tiles
        self._replace_refined(visibility, model, sums)
        kept = sum(4 * t.width * t.height for t in visibility.refined_targets)
        kept += sum(4 * b.texture.width * b.texture.height for b in visibility._batches or ())
        if kept > KEPT_BYTES:
            visibility.release()      # too many to keep: summed, and the next sky draws them again

    def _replace_refined(self, visibility: ReceiverVisibility, model, sums) -> None:
        """Put the refined tiles' sums in place of their tiles' (``sums`` is changed)."""
        tiles = visibility.refined_tiles
        if not len(tiles):
            return
        refined = self._refined_sums(visibility, model)
        sums[tiles[:, 0], tiles[:, 3] // TILE, tiles[:, 2] // TILE] = refined

    # ---------------------------------------------------------------- integration
    def _texel_vectors(self, cube: Hemicube) -> moderngl.Texture:
        """Φ_t [sr] of every texel in a receiver's region layout (kept per resolution)."""
        if self._vectors is None or self._vectors[0] != cube.resolution:
            if self._vectors is not None:
                self._vectors[1].release()
            region = to_region(cube.vector_solid_angles.astype("f4"), cube)
            texture = self.gpu.ctx.texture((3 * cube.resolution, cube.resolution), 3, region.tobytes(), dtype="f4")
            texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self._vectors = (cube.resolution, texture)
        return self._vectors[1]

    def _sky_texture(self, cube: Hemicube, model) -> moderngl.Texture:
        """L(ω_t) [cd/m²] of every texel in a receiver's region layout (kept while the sky model
        and the resolution are the same)."""
        if not self.warm(model, cube.resolution):
            if self._sky is not None:
                self._sky[2].release()
            region = to_region(cube.luminance(model).astype("f4"), cube)
            texture = self.gpu.ctx.texture((3 * cube.resolution, cube.resolution), 1, region.tobytes(), dtype="f4")
            texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self._sky = (sky_key(model), cube.resolution, texture)
        return self._sky[2]

    def _normals(self, visibility: ReceiverVisibility) -> moderngl.Buffer:
        normals = np.zeros((len(visibility.normals), 4), dtype="f4")
        normals[:, :3] = visibility.normals
        return self.gpu.ctx.buffer(normals.tobytes())

    def _partials(self, prog, rows: int, items: int) -> np.ndarray:
        """Run the integration over ``items`` × ``rows`` invocations: (items, rows, 4) float64."""
        ctx = self.gpu.ctx
        groups = -(-rows // 64)
        partials = ctx.buffer(reserve=16 * groups * 64 * items)
        try:
            partials.bind_to_storage_buffer(1)
            prog.run(groups, items, 1)
            ctx.memory_barrier(moderngl.SHADER_STORAGE_BARRIER_BIT | moderngl.BUFFER_UPDATE_BARRIER_BIT)
            out = np.frombuffer(partials.read(), dtype=np.float32).reshape(items, groups * 64, 4)[:, :rows]
        finally:
            partials.release()
        return out.astype(np.float64)

    def _tile_sums(self, visibility: ReceiverVisibility, model, batches=None) -> np.ndarray:
        """(P, R/TILE, 3R/TILE, 4) per tile of each receiver's region: the sky over its open texels
        and over its texels on an edge [lx], then the edge's and the open texels' Σ max(0, n·Φ)
        [sr] (receivers of other batches are left 0)."""
        cube = visibility.cube
        r = cube.resolution
        prog = self.gpu.program("receiver_sum.glsl", TILE=TILE)
        set_uniforms(prog, resolution=r, face_ids=0, texel_vectors=1, texel_luminance=2)
        self._texel_vectors(cube).use(1)
        self._sky_texture(cube, model).use(2)
        count = len(visibility.normals)
        sums = np.zeros((count, r // TILE, 3 * r // TILE, 4))
        rows = r * (3 * r // TILE)
        normal_buffer = self._normals(visibility)
        try:
            normal_buffer.bind_to_storage_buffer(0)
            for batch in (batches if batches is not None else visibility._batches):
                batch.texture.use(0)
                set_uniforms(prog, first_receiver=batch.first)
                part = self._partials(prog, rows, batch.count).reshape(batch.count, r // TILE, TILE, 3 * r // TILE, 4)
                sums[batch.first:batch.first + batch.count] = part.sum(axis=2)
        finally:
            normal_buffer.release()
        return sums

    def _refined_sums(self, visibility: ReceiverVisibility, model) -> np.ndarray:
        """(K, 4) the refined tiles' sums (as ``_tile_sums``'), over their sub-texels."""
        cube = visibility.cube
        prog = self.gpu.program("receiver_sum.glsl", TILE=TILE, REFINE=REFINE, REFINED=1)
        layout = window_layout(cube)
        set_uniforms(prog, resolution=cube.resolution, face_ids=0, texel_luminance=1, tiles_per_row=REFINED_SQUARES)
        for name, values in (("window_rect", [tuple(v) for v in layout]),
                             ("window_along", [tuple(map(float, w.along)) for w in cube.windows]),
                             ("window_right", [tuple(map(float, w.right)) for w in cube.windows]),
                             ("window_up", [tuple(map(float, w.up)) for w in cube.windows]),
                             ("window_t_low", [float(w.t_low) for w in cube.windows])):
            if name in prog:
                prog[name].value = values
        self._sky_texture(cube, model).use(1)
        side = TILE * REFINE
        per_target = REFINED_SQUARES * REFINED_SQUARES
        out = np.zeros((len(visibility.refined_tiles), 4))
        ctx = self.gpu.ctx
        normal_buffer = self._normals(visibility)
        try:
            normal_buffer.bind_to_storage_buffer(0)
            for n, texture in enumerate(visibility.refined_targets):
                part = visibility.refined_tiles[n * per_target:(n + 1) * per_target]
                table = ctx.buffer(np.ascontiguousarray(part, dtype=np.int32).tobytes())
                try:
                    table.bind_to_storage_buffer(2)
                    texture.use(0)
                    out[n * per_target:n * per_target + len(part)] = self._partials(prog, side, len(part)).sum(axis=1)
                finally:
                    table.release()
        finally:
            normal_buffer.release()
        return out

    def _sun(self, occluders: Occluders, eyes: np.ndarray, normals: np.ndarray, sun, far: float):
        """(E_sun, bound) [lx]: the open part of the solar disc through each receiver's sun window."""
        direction = sun.position.direction
        radius = math.radians(sun.angular_diameter_deg) / 2.0
        right, up, along, half = sun_window(direction, radius)
        frustum = (right, up, along, (-half, half), (-half, half))
        disc = sun_disc_texels(radius)
        cosine = np.maximum(0.0, normals @ along)
        per_row = 16384 // SUN_TEXELS
        values, bounds = np.zeros(len(eyes)), np.zeros(len(eyes))
        ctx = self.gpu.ctx
        prog, vao = self._vertex_array(occluders)
        try:
            for start in range(0, len(eyes), per_row):
                part = eyes[start:start + per_row]
                colour, depth, fbo = self._targets((SUN_TEXELS * len(part), SUN_TEXELS))
                try:
                    fbo.use()
                    fbo.clear(0, 0, 0, 0, depth=1.0)
                    ctx.enable(moderngl.DEPTH_TEST)
                    ctx.depth_func = "<"
                    for i, eye in enumerate(part):
                        if cosine[start + i] > 0.0:
                            ctx.viewport = (i * SUN_TEXELS, 0, SUN_TEXELS, SUN_TEXELS)
                            self._draw(prog, vao, occluders, eye, frustum, far)
                    raw = np.frombuffer(fbo.read(components=1, dtype="u4"), dtype=np.uint32)
                finally:
                    ctx.disable(moderngl.DEPTH_TEST)
                    self.gpu.park()
                    for obj in (fbo, colour, depth):
                        obj.release()
                grid = raw.reshape(SUN_TEXELS, len(part), SUN_TEXELS).transpose(1, 0, 2) != 0
                blocked = grid.reshape(len(part), -1)
                rim = np.zeros(grid.shape, dtype=bool)
                dx, dy = grid[:, :, 1:] != grid[:, :, :-1], grid[:, 1:, :] != grid[:, :-1, :]
                rim[:, :, 1:] |= dx
                rim[:, :, :-1] |= dx
                rim[:, 1:, :] |= dy
                rim[:, :-1, :] |= dy
                level = sun.direct_normal_illuminance * cosine[start:start + len(part)]
                values[start:start + len(part)] = level * (~blocked & disc).sum(1) / disc.sum()
                bounds[start:start + len(part)] = level * (rim.reshape(len(part), -1) & disc).sum(1) / disc.sum()
        finally:
            vao.release()
        return values, bounds


@dataclass
class ReceiverRequest:
    """A probe request planned for the per-receiver maps; ``Renderer.run`` consumes it once."""

    points: np.ndarray
    normals: np.ndarray
    model: object                 # the sky model (None: no sky)
    sun: object                   # a Sun to draw, or None (``effects`` says why)
    settings: object
    effects: object
    probes: int
    generation: int = 0
    consumed: bool = False


def plan_receivers(maps: ReceiverMaps, points, normals, sky_elements, sun, settings, effects, sun_skip_reason,
                   refine_asked: bool) -> ReceiverRequest:
    """The effect plan's lines for per-receiver maps (no map is drawn)."""
    count = len(points)
    resolution = settings.receiver_map_resolution
    model = getattr(sky_elements, "model", None) if sky_elements is not None and len(sky_elements.directions) else None
    effects.run("receiver buffer", 1, f"{count} probe points")
    effects.skip("camera image", 1, "probe-only request")
    if model is not None:
        if maps.holds(points, normals, resolution):
            effects.skip("per-receiver map", 5 * count, "receivers and geometry unchanged since the last request: "
                         "the kept maps are integrated under this sky, none drawn")
        else:
            effects.run("per-receiver map", 5 * count,
                        f"a world-aligned hemicube from each probe: the zenith face and the upper halves of the "
                        f"four sides, {resolution}² texels a face ({largest_texel_deg(resolution):.3f}° at a face's "
                        f"centre), the nearest face's id in each texel")
        effects.run("sky integration", 1, f"E = Σ open texels' L·max(0, n·Φ) in float32 terms summed in float64, "
                    f"the luminance from the sky model ({model.name}) at each texel, not from the "
                    f"{len(sky_elements.directions)} elements' means")
        effects.skip("shadow map", len(sky_elements.directions),
                     "per-element maps not used: the per-receiver maps see the sky instead")
    else:
        effects.skip("sky", 1, "no sky in these settings (sun only)")
    if refine_asked:
        effects.skip("edge refinement", 1, "per-receiver maps: no element is seen partly (each texel is open or "
                     "blocked, and the texels on an edge make the stated bound)")
    if sun_skip_reason:
        effects.skip("sun", 1, sun_skip_reason)
    else:
        facing = int((np.asarray(normals) @ sun.position.direction > 0).sum())
        effects.run("sun", facing, f"the solar disc ({sun.angular_diameter_deg:.3f}°) through a {SUN_TEXELS}² window "
                    "around the sun from each probe facing it: the open part of the disc")
    effects.skip("ground-reflected light", 1, "not computed: these values hold no reflected light (a daylight "
                 "factor from them is its sky component)")
    effects.skip("interreflections", 1, "not computed")
    budget = default_budget_bytes() if settings.memory_budget_bytes is None else settings.memory_budget_bytes
    estimate = MemoryEstimate(current_rss_bytes(), receiver_items(count, resolution, maps.occluders.face_count),
                              budget, peak_so_far_bytes=peak_rss_bytes())
    if not estimate.fits:
        raise InputError(f"this request would need about {(estimate.now_bytes + estimate.run_bytes) / 1e6:.0f} MB, "
                         f"over the memory budget of {budget / 1e6:.0f} MB ({estimate.summary()}): give fewer "
                         "probes, a smaller --receiver-resolution, or a larger --memory-budget")
    effects.memory = estimate.summary()
    effects.predicted_peak_bytes = estimate.peak_bytes
    effects.bound_note = ("the per-receiver maps' bound, the sky over each probe's texels on an open/blocked "
                          "edge plus the sun's disc texels on one (each probe's own in a probe CSV's error_bound_lx; "
                          "no Δθ×Δφ error: the sky is integrated texel by texel)")
    effects.mode_summary = ("per-receiver maps: the accumulation mode and slices govern the per-element path "
                            "(images) only; each probe's bound is the weight of its texels on an open/blocked edge")
    return ReceiverRequest(np.asarray(points, np.float64), np.asarray(normals, np.float64), model,
                           None if sun_skip_reason else sun, settings, effects, count)

