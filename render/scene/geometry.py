"""Geometric queries on a scene's triangles: bounded distances to the nearest face, orthonormal frames,
the extreme points of a point set."""
from __future__ import annotations

import numpy as np
import trimesh


def clearance_within(mesh: trimesh.Trimesh, points: np.ndarray, cap: float) -> np.ndarray:
    """Distance [m] from each point to the nearest face of ``mesh``, or ``cap`` where none lies
    within ``cap``: the faces whose bounds meet a point's box of half-side ``cap`` (rtree), then
    trimesh's closest points on them. 0 where only faces it cannot measure (degenerate, NaN) are
    near: the full normal offset, as on a surface."""
    points = np.asarray(points, dtype=np.float64)
    out = np.full(len(points), float(cap))
    if not len(points) or cap <= 0.0:
        return out
    faces, counts = mesh.triangles_tree.intersection_v(points - cap, points + cap)
    if not len(faces):
        return out
    owner = np.repeat(np.arange(len(points)), counts.astype(np.int64))
    closest = trimesh.triangles.closest_point(mesh.triangles[faces.astype(np.int64)], points[owner])
    distance = np.linalg.norm(closest - points[owner], axis=1)
    np.minimum.at(out, owner, np.where(np.isfinite(distance), distance, 0.0))
    return out


def orthonormal_basis(directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal (u, v) completing each unit direction d to a right-handed frame (u × v = d)."""
    d = np.asarray(directions, dtype=np.float64)
    helper = np.where(np.abs(d[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    u = np.cross(helper, d)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(d, u)
    return u, v


def extreme_points(points: np.ndarray) -> np.ndarray:
    """The vertices of the convex hull of ``points`` (N, 3): the same minimum and maximum of any
    linear function as all the points, from far fewer of them (Qhull, O(n log n)).

    Flat and straight sets (a grid of receivers, a single wall) have no 3-D hull: their 2-D hull
    in their plane, or their two ends, are taken instead.
    """
    from scipy.spatial import ConvexHull, QhullError

    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(p) <= 8:
        return np.unique(p, axis=0)
    centre = p.mean(axis=0)
    variance, vectors = np.linalg.eigh(np.cov((p - centre).T))
    spread = np.sqrt(np.clip(variance[::-1], 0.0, None))        # largest first
    axes = vectors[:, ::-1].T
    scale = max(float(spread[0]), 1e-300)
    rank = int(np.count_nonzero(spread > 1e-9 * scale))
    if rank <= 1:
        t = (p - centre) @ axes[0]
        return p[[int(np.argmin(t)), int(np.argmax(t))]]
    try:
        if rank == 3:
            return p[ConvexHull(p).vertices]
    except QhullError:
        pass    # nearly flat: the plane's hull below, with every point within rounding of it kept
    flat = (p - centre) @ axes[:2].T
    try:
        keep = ConvexHull(flat).vertices
    except QhullError:
        return p
    off_plane = np.abs((p - centre) @ axes[2]) > 1e-9 * scale
    return p[np.union1d(keep, np.nonzero(off_plane)[0])]


def _spread_bits(v: np.ndarray) -> np.ndarray:
    """The 10 low bits of ``v`` (uint64) spread to every third bit (Morton interleaving)."""
    v = v & 0x3FF
    v = (v | (v << 16)) & 0x030000FF
    v = (v | (v << 8)) & 0x0300F00F
    v = (v | (v << 4)) & 0x030C30C3
    v = (v | (v << 2)) & 0x09249249
    return v


def morton_order(points: np.ndarray) -> np.ndarray:
    """Indices that sort ``points`` (N,3) along a Morton (Z-order) curve over their bounds, 1024
    cells an axis: consecutive runs of the order are spatially compact (for culling by boxes)."""
    p = np.asarray(points, dtype=np.float64)
    if len(p) == 0:
        return np.zeros(0, dtype=np.int64)
    lo, hi = p.min(axis=0), p.max(axis=0)
    cells = np.clip(((p - lo) / np.maximum(hi - lo, 1e-300) * 1023.0).astype(np.uint64), 0, 1023)
    code = (_spread_bits(cells[:, 0]) | (_spread_bits(cells[:, 1]) << np.uint64(1))
            | (_spread_bits(cells[:, 2]) << np.uint64(2)))
    return np.argsort(code, kind="stable")
