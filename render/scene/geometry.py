"""Geometric queries on a scene's triangles: bounded distances to the nearest face, orthonormal frames."""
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
