"""Orthographic shadow maps, one per sky element, fitted to what can occlude the receivers.

Each sky element k is a directional light along its direction d_k (Takada, Dobashi, Yamamoto,
§3.1; a stratified sample inside the element, ``sky_models.discretisation.stratified_offsets``).
Its map covers the intersection of two regions in the light's image plane: the projection of
the occluder geometry and the projection of the receivers (plus a margin), so a large ground
plane never dilutes the resolution spent on a thin wall. Faces that cannot occlude
any receiver (an upward-facing plane with every receiver on or above it: the ground) are not
drawn at all, which also keeps open ground free of shadow acne.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from render.scene.geometry import orthonormal_basis
from render.stages import stage

# Margin added around the receivers' projection, in texels, to cover the normal offset.
RECEIVER_MARGIN_TEXELS = 4.0
#: The coarsest texel [m] to which a frame is widened for its blocker search to reach its cone.
SEARCH_TEXEL_MOST = 0.01


@dataclass(frozen=True)
class LightFrames:
    """Light-space frames of a batch of elements (arrays over elements)."""

    u: np.ndarray          # (K,3) light-space x axis
    v: np.ndarray          # (K,3) light-space y axis
    d: np.ndarray          # (K,3) unit direction towards the element
    u_range: np.ndarray    # (K,2) [m]
    v_range: np.ndarray    # (K,2) [m]
    depth_range: np.ndarray  # (K,2) depth −X·d of near and far planes [m]
    needs_map: np.ndarray  # (K,) bool: some occluder can block some receiver

    def texel_size(self, resolution: int, indices=slice(None)) -> np.ndarray:
        """World size of one texel [m] (the larger of the two axes), of every element or of ``indices``."""
        u, v = self.u_range[indices], self.v_range[indices]
        return np.maximum(u[:, 1] - u[:, 0], v[:, 1] - v[:, 0]) / resolution

    def matrices(self) -> np.ndarray:
        """(K,4,4) orthographic world-to-clip matrices (depth: near plane → −1, far → +1)."""
        k = len(self.d)
        m = np.zeros((k, 4, 4))
        du = np.ptp(self.u_range, axis=1)
        dv = np.ptp(self.v_range, axis=1)
        dz = np.ptp(self.depth_range, axis=1)
        m[:, 0, :3] = 2.0 * self.u / du[:, None]
        m[:, 0, 3] = -2.0 * self.u_range[:, 0] / du - 1.0
        m[:, 1, :3] = 2.0 * self.v / dv[:, None]
        m[:, 1, 3] = -2.0 * self.v_range[:, 0] / dv - 1.0
        m[:, 2, :3] = -2.0 * self.d / dz[:, None]
        m[:, 2, 3] = -2.0 * self.depth_range[:, 0] / dz - 1.0
        m[:, 3, 3] = 1.0
        return m


def occluder_face_mask(vertices: np.ndarray, faces: np.ndarray, face_normals: np.ndarray,
                       receiver_points: np.ndarray, tolerance: float = 1e-4) -> np.ndarray:
    """Faces that can block some sky direction for some receiver.

    A horizontal face with every receiver on or above its plane cannot: a ray from such a
    receiver towards the sky only moves away from that plane. That is the ground.
    """
    # Either winding: an open ground plane keeps the file's orientation, often facing down.
    horizontal = np.abs(face_normals[:, 2]) > 1.0 - 1e-6
    face_height = vertices[faces[:, 0], 2]
    lowest_receiver = float(np.min(receiver_points[:, 2])) if len(receiver_points) else np.inf
    cannot_block = horizontal & (lowest_receiver >= face_height - tolerance)
    return ~cannot_block


def fit_light_frames(directions: np.ndarray, occluder_points: np.ndarray, receiver_points: np.ndarray,
                     resolution: int, spread: np.ndarray | None = None,
                     search_texels: float | None = None) -> LightFrames:
    """Fit one orthographic frame per direction to occluders ∩ receivers (see module doc).

    ``spread`` (tan of each element's angular radius): an element whose blocker search
    (``visibility.glsl``) can reach an occluder, the farthest an occluder lies above a receiver
    times the spread, gets a map even where its centre cannot be blocked (framed to that reach);
    every other frame keeps the window fitted without it. ``search_texels`` (the search's widest
    radius in texels): every frame is then widened until this radius spans that reach, up to
    texels of ``SEARCH_TEXEL_MOST`` [m], so a searched request's values are its own (the renderer
    keys its sums by the search). Without it a lone probe's frame is a few centimetres wide
    and its 16-texel search a millimetre or two, too short to find a window's strip of sky behind
    an overhang 7 mm away in the map.
    """
    d = np.asarray(directions, dtype=np.float64)
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    u, v = orthonormal_basis(d)
    k = len(d)
    if len(occluder_points) == 0 or len(receiver_points) == 0:
        zero = np.tile([0.0, 1.0], (k, 1))
        return LightFrames(u, v, d, zero, zero, zero, np.zeros(k, dtype=bool))
    o_u, o_v, o_d = occluder_points @ u.T, occluder_points @ v.T, occluder_points @ d.T  # (M,K)
    r_u, r_v, r_d = receiver_points @ u.T, receiver_points @ v.T, receiver_points @ d.T
    occ_u = np.stack([o_u.min(0), o_u.max(0)], axis=1)
    occ_v = np.stack([o_v.min(0), o_v.max(0)], axis=1)
    rec_u = np.stack([r_u.min(0), r_u.max(0)], axis=1)
    rec_v = np.stack([r_v.min(0), r_v.max(0)], axis=1)
    # Margin for the receivers' normal offset: a few texels of the occluder extent's resolution.
    margin = RECEIVER_MARGIN_TEXELS * np.maximum(np.ptp(occ_u, 1), np.ptp(occ_v, 1)) / resolution + 1e-4

    def window(m):
        lo_u, hi_u = np.maximum(occ_u[:, 0], rec_u[:, 0] - m), np.minimum(occ_u[:, 1], rec_u[:, 1] + m)
        lo_v, hi_v = np.maximum(occ_v[:, 0], rec_v[:, 0] - m), np.minimum(occ_v[:, 1], rec_v[:, 1] + m)
        return lo_u, hi_u, lo_v, hi_v, (hi_u > lo_u) & (hi_v > lo_v)

    u_lo, u_hi, v_lo, v_hi, overlaps = window(margin)
    if spread is not None:
        # An element whose cone, not only its centre, reaches an occluder gets a map, framed to the
        # search's reach; the others keep their window (widened below with ``search_texels``).
        reach = np.maximum(0.0, o_d.max(0) - r_d.min(0)) * np.asarray(spread, dtype=np.float64)   # [m]
        wide = window(np.maximum(margin, reach))
        only_cone = wide[4] & ~overlaps
        u_lo, u_hi, v_lo, v_hi = (np.where(only_cone, w, a) for w, a in zip(wide[:4], (u_lo, u_hi, v_lo, v_hi)))
        overlaps = wide[4]
    # An occluder can block only if part of it is nearer the sky (larger X·d) than some receiver.
    in_front = o_d.max(0) > r_d.min(0) + 1e-6
    needs_map = overlaps & in_front
    # Square texels: grow the shorter side so both axes have the same texel size.
    size = np.maximum(u_hi - u_lo, v_hi - v_lo)
    if spread is not None and search_texels is not None:
        size = np.maximum(size, np.minimum(reach / search_texels, SEARCH_TEXEL_MOST) * resolution)
    size = np.where(needs_map, np.maximum(size, 1e-3), 1.0)
    u_mid, v_mid = (u_lo + u_hi) / 2, (v_lo + v_hi) / 2
    u_range = np.stack([u_mid - size / 2, u_mid + size / 2], axis=1)
    v_range = np.stack([v_mid - size / 2, v_mid + size / 2], axis=1)
    depth = -o_d
    pad = 1e-3 + 1e-3 * np.ptp(depth, axis=0)
    depth_range = np.stack([depth.min(0) - pad, depth.max(0) + pad], axis=1)
    return LightFrames(u, v, d, u_range, v_range, depth_range, needs_map)


FRAME_BYTES = 6 * 16   # one std140 ``LightFrame`` of visibility.glsl


def element_lowest(frames: LightFrames, spread: np.ndarray | None = None) -> np.ndarray:
    """float32 sine of the elevation of each element's lowest direction that the visibility
    shader tests: its centre, or with ``spread`` (tan of its angular radius) the foot of its
    blocker search's cone."""
    elevation = np.arcsin(np.clip(frames.d[:, 2], -1.0, 1.0))
    if spread is not None:
        elevation = elevation - np.arctan(spread)
    return np.sin(elevation).astype(np.float32)


def pack_frames(frames: LightFrames, indices: np.ndarray, resolution: int, tile_origins: np.ndarray,
                spread: np.ndarray | None, lowest: np.ndarray) -> bytes:
    """The std140 ``LightFrame`` records (6 vec4 each) of ``indices`` for the visibility shader
    (``spread``: tan of each element's angular radius, for its blocker search; ``lowest``: the
    ``element_lowest`` of ``indices``)."""
    n = len(indices)
    rec = np.zeros((n, 6, 4), dtype=np.float32)
    rec[:, 0, :3], rec[:, 0, 3] = frames.u[indices], frames.u_range[indices, 0]
    rec[:, 1, :3], rec[:, 1, 3] = frames.v[indices], frames.v_range[indices, 0]
    rec[:, 2, :3], rec[:, 2, 3] = frames.d[indices], frames.depth_range[indices, 0]
    rec[:, 3, 0] = 1.0 / np.ptp(frames.u_range[indices], axis=1)
    rec[:, 3, 1] = 1.0 / np.ptp(frames.v_range[indices], axis=1)
    rec[:, 3, 2] = np.ptp(frames.depth_range[indices], axis=1)
    rec[:, 3, 3] = frames.texel_size(resolution, indices)
    rec[:, 4, 0:2] = tile_origins
    rec[:, 4, 2] = resolution
    if spread is not None:
        rec[:, 4, 3] = spread
    rec[:, 5, 0] = lowest
    return rec.tobytes()


OCCLUDER_BOXES = 16   # boxes of the visibility shader's occluder-ceiling test
#: The occluder boxes are built from pieces of the triangles no longer than this share of the
#: scene's extent (while there are fewer than BOX_PIECES_MOST pieces).
BOX_PIECE_SHARE = 1.0 / 16.0
BOX_PIECES_MOST = 1 << 16
#: A box is cut where that leaves the least total volume if that saves at least a tenth of it,
#: else halved along its longest side.
SPLIT_GAIN_LEAST = 0.9
#: Groups of more pieces than this choose their cut on a sample of this many (O(n) per split).
SPLIT_SAMPLE = 1 << 15


def triangle_pieces(triangles: np.ndarray, longest: float, most: int = BOX_PIECES_MOST) -> np.ndarray:
    """(M, 3, 3) pieces that tile ``triangles``: each cut at the midpoint of its longest edge
    until no edge is longer than ``longest`` [m], or until another round would make more than
    ``most`` pieces (then the pieces of the last round are returned)."""
    tri = np.asarray(triangles, dtype=np.float64).reshape(-1, 3, 3)
    while len(tri):
        edges = np.linalg.norm(np.roll(tri, -1, axis=1) - tri, axis=2)   # edge i: vertex i to i + 1
        first = np.argmax(edges, axis=1)
        cut = edges[np.arange(len(tri)), first] > longest
        if not cut.any() or len(tri) + np.count_nonzero(cut) > most:
            break
        # Rotate each cut triangle so that its longest edge runs from vertex 0 to vertex 1.
        order = (first[cut, None] + np.arange(3)[None, :]) % 3
        t = np.take_along_axis(tri[cut], order[:, :, None], axis=1)
        middle = (t[:, 0] + t[:, 1]) / 2.0
        halves = np.concatenate([np.stack([t[:, 0], middle, t[:, 2]], axis=1),
                                 np.stack([middle, t[:, 1], t[:, 2]], axis=1)])
        tri = np.concatenate([tri[~cut], halves])
    return tri


@stage("occluders: boxes")
def occluder_boxes(triangles: np.ndarray, count: int = OCCLUDER_BOXES) -> np.ndarray:
    """(B ≤ count, 2, 3) axis-aligned boxes (lower, upper corner) that together hold the triangles.

    Top-down, like a bounding-volume hierarchy: the box of largest volume is split, along the
    axis and at the piece (ordered by centre) that leave the least total volume, until there
    are ``count`` boxes. The pieces are the triangles cut down to a sixteenth of the scene's
    extent (``triangle_pieces``): a block's 40 m wall is two triangles, and a box that must hold
    whole triangles cannot part a ring of blocks round a court (every cut keeps some wall that
    spans it), so one box would hold the court and every receiver in it would look up every
    element. The ground, flat and wide, comes apart from the buildings on it.
    ``occluder_ceiling.glsl`` bounds from the boxes the highest elevation at which a receiver can
    see an occluder; the elements above it need no shadow-map lookup.
    """
    tri = np.asarray(triangles, dtype=np.float64).reshape(-1, 3, 3)
    if len(tri) == 0:
        return np.zeros((0, 2, 3))
    flat = tri.reshape(-1, 3)
    extent = float(np.max(flat.max(0) - flat.min(0)))
    tri = triangle_pieces(tri, extent * BOX_PIECE_SHARE)
    lo = np.minimum(np.minimum(tri[:, 0], tri[:, 1]), tri[:, 2])   # (faster than a reduction over axis 1)
    hi = np.maximum(np.maximum(tri[:, 0], tri[:, 1]), tri[:, 2])
    centre = (lo + hi) / 2
    pad = 1e-3 * float(np.max(hi.max(0) - lo.min(0))) + 1e-9   # flat boxes still have a size
    def volume(extent_lo, extent_hi):
        return np.prod(extent_hi - extent_lo + pad, axis=-1)

    def group_volume(g):   # -1: a single piece, not to be split
        return float(volume(lo[g].min(0), hi[g].max(0))) if len(g) > 1 else -1.0

    groups = [np.arange(len(tri))]
    volumes = [group_volume(groups[0])]
    sampler = np.random.default_rng(0)      # the same boxes every run
    while len(groups) < count:
        largest = int(np.argmax(volumes))
        if volumes[largest] < 0:
            break   # every box holds one triangle
        group, best, halves_volumes = groups[largest], None, None
        # A large group's cut is chosen on a sample of its pieces; every piece then goes to the
        # side of the cut its centre is on, so the boxes still hold every piece.
        chosen = group if len(group) <= SPLIT_SAMPLE else np.sort(sampler.choice(group, SPLIT_SAMPLE, replace=False))
        for axis in range(3):
            order = chosen[np.argsort(centre[chosen, axis], kind="stable")]
            before = volume(np.minimum.accumulate(lo[order], 0), np.maximum.accumulate(hi[order], 0))
            after = volume(np.minimum.accumulate(lo[order][::-1], 0), np.maximum.accumulate(hi[order][::-1], 0))[::-1]
            total = before[:-1] + after[1:]
            cut = int(np.argmin(total))
            if best is None or total[cut] < best[0]:
                best = (total[cut], order[:cut + 1], order[cut + 1:], axis, centre[order[cut], axis])
        if chosen is not group:
            below = centre[group, best[3]] <= best[4]
            if below.all() or not below.any():
                best = (np.inf,)            # no parting on this sample: halve below
            else:
                halves = group[below], group[~below]
                sizes = [float(volume(lo[h].min(0), hi[h].max(0))) for h in halves]
                best = (sizes[0] + sizes[1], *halves)
                halves_volumes = [v if len(h) > 1 else -1.0 for v, h in zip(sizes, halves)]   # as group_volume
        if best[0] > SPLIT_GAIN_LEAST * volumes[largest]:
            # No cut saves volume (a ring of blocks: each half still spans the whole box); halve
            # the pieces along the box's longest side instead, so that the next cuts can.
            axis = int(np.argmax(hi[group].max(0) - lo[group].min(0)))
            order = group[np.argsort(centre[group, axis], kind="stable")]
            best, halves_volumes = (None, order[:len(order) // 2], order[len(order) // 2:]), None
        groups[largest:largest + 1] = [best[1], best[2]]
        volumes[largest:largest + 1] = halves_volumes or [group_volume(best[1]), group_volume(best[2])]
    return np.array([[lo[g].min(0), hi[g].max(0)] for g in groups])


def azimuth_arc(directions: np.ndarray) -> tuple[float, float] | None:
    """The shortest azimuth range [start, end] [rad] (``atan2(x, y)``, end ≥ start) that holds
    every direction's azimuth; None when it spans half a turn or more (no wedge to bound)."""
    d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    phi = np.sort(np.arctan2(d[:, 0], d[:, 1]) % (2 * np.pi))
    gaps = np.diff(np.concatenate([phi, phi[:1] + 2 * np.pi]))
    widest = int(np.argmax(gaps))
    start = phi[(widest + 1) % len(phi)]
    span = 2 * np.pi - gaps[widest]
    return None if span >= np.pi - 1e-3 else (float(start), float(start + span))
