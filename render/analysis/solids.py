"""The model's geometry as a sensor grid meets it (no GL): ground level and footprint, closed
solids (points inside them, buried probes), the distance to walls, and the tolerances these share.

Conventions (ground faces, the footprint, what counts as inside a solid): :mod:`render.analysis.grids`.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from render.scene.views import WALL_NZ
from render.stages import stage

__all__ = [
    "ground_level",
    "footprint",
    "inside_solids",
    "buried_probes",
    "wall_distance",
]


#: |n_z| above which a face counts as horizontal.
HORIZONTAL_NZ = 0.999
#: Tolerance for "at the same height" / "in the same plane" [m].
PLANE_TOL_M = 1e-3
#: Points this close to (or on) a closed solid's surface count as inside it [m].
SURFACE_TOL_M = 1e-3
_SHIFTS = SURFACE_TOL_M * np.array([[0, 0, 0], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)


def ground_level(scene) -> float:
    """Local z of the scene's ground level: its lowest vertex [m]."""
    return float(scene.bounds[0, 2])


def _ground_faces(scene) -> np.ndarray:
    z = np.asarray(scene.vertices)[np.asarray(scene.faces)][:, :, 2]  # (F, 3)
    flat = np.abs(np.asarray(scene.face_normals)[:, 2]) > HORIZONTAL_NZ
    return flat & (np.abs(z - ground_level(scene)).max(axis=1) <= PLANE_TOL_M)


def _top(scene) -> float | None:
    """Highest z of the non-ground geometry [m], or None for a ground-only scene."""
    other = ~_ground_faces(scene)
    if not other.any():
        return None
    return float(np.asarray(scene.vertices)[np.asarray(scene.faces)[other]][:, :, 2].max())


def _terrain_faces(scene) -> np.ndarray:
    """Sloped faces (between 0.5 and 0.999 in |n_z|) of a scene that has walls: a terrain round the
    buildings (pitched roofs too, which the walls under them bound anyway)."""
    nz = np.abs(np.asarray(scene.face_normals)[:, 2])
    walls = nz < WALL_NZ
    return (nz >= WALL_NZ) & (nz <= HORIZONTAL_NZ) if walls.any() else np.zeros(len(nz), dtype=bool)


def footprint(scene) -> tuple[float, float, float, float]:
    """Default boundary, local frame: XY bounding rectangle of the non-ground faces, a terrain's
    sloped faces left out (``_terrain_faces``) (else all)."""
    other = ~_ground_faces(scene) & ~_terrain_faces(scene)
    tri = np.asarray(scene.vertices)[np.asarray(scene.faces)[other] if other.any() else np.asarray(scene.faces)]
    lo, hi = tri.reshape(-1, 3).min(axis=0), tri.reshape(-1, 3).max(axis=0)
    return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])


#: A level is the floor under a grid where its horizontal faces hold at least this share of the points.
FLOOR_SHARE_LEAST = 0.25
#: The share is measured on at most about this many of the grid's points (evenly taken).
FLOOR_SAMPLE_POINTS = 1000


def floor_level(scene, points_xy: np.ndarray) -> tuple[float, str]:
    """Local z of the floor under the grid points ``points_xy`` (N, 2), and how it was found: the
    lowest level of horizontal faces under at least a quarter of the points (a floor slab, a
    courtyard's paving; a terrain round the building is sloped and is not one); the ground level
    (lowest z) where no level is."""
    vertices, faces = np.asarray(scene.vertices), np.asarray(scene.faces)
    flat = np.abs(np.asarray(scene.face_normals)[:, 2]) > HORIZONTAL_NZ
    if flat.any() and len(points_xy):
        tri = vertices[faces[flat]]
        lo, hi = points_xy.min(axis=0), points_xy.max(axis=0)
        near = ((tri[:, :, :2].max(axis=1) >= lo) & (tri[:, :, :2].min(axis=1) <= hi)).all(axis=1)
        tri = tri[near]
        z = np.round(tri[:, :, 2].mean(axis=1) / PLANE_TOL_M) * PLANE_TOL_M
        edges = tri[:, 1, :2] - tri[:, 0, :2], tri[:, 2, :2] - tri[:, 0, :2]
        area = 0.5 * np.abs(edges[0][:, 0] * edges[1][:, 1] - edges[0][:, 1] * edges[1][:, 0])
        box_area = float(np.prod(np.maximum(hi - lo, 1e-6)))
        sample = points_xy[::max(1, len(points_xy) // FLOOR_SAMPLE_POINTS)]     # a share needs no more
        for level in np.unique(z):
            at = z == level
            if area[at].sum() < FLOOR_SHARE_LEAST * box_area and len(points_xy) > 1:
                continue            # too small to lie under a quarter of the points, whatever its place
            under = _inside_triangles_2d(sample, tri[at][:, :, :2])
            if under.mean() >= FLOOR_SHARE_LEAST:
                return float(tri[at][:, :, 2].mean()), "the floor under the grid"
    return ground_level(scene), "ground level (lowest z: no floor under the grid)"


def _inside_triangles_2d(p: np.ndarray, tri: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Whether 2D points (N,2) lie inside any of the 2D triangles (K,3,2) (edges included)."""
    inside = np.zeros(len(p), dtype=bool)
    for start in range(0, len(tri), 256):
        t = tri[start:start + 256]
        a, b, c = t[:, 0], t[:, 1], t[:, 2]                       # (k,2)
        def cross(o, e, q):  # noqa: E306 - z of (e-o)×(q-o), q: (N,1,2) against (k,2)
            return (e[..., 0] - o[..., 0]) * (q[..., 1] - o[..., 1]) - (e[..., 1] - o[..., 1]) * (q[..., 0] - o[..., 0])
        q = p[:, None, :]
        area = cross(a, b, c)                                       # (k,)
        sign = np.where(area >= 0, 1.0, -1.0)
        scale = tol * np.maximum(np.abs(area), 1e-30)
        w0 = sign * cross(a, b, q) >= -scale
        w1 = sign * cross(b, c, q) >= -scale
        w2 = sign * cross(c, a, q) >= -scale
        ok = w0 & w1 & w2 & (np.abs(area) > 0)
        inside |= ok.any(axis=1)
    return inside


def edge_adjacency(faces: np.ndarray):
    """(unique edge id per face edge (F,3), edge use counts, face pairs sharing a 2-use edge)."""
    f = np.asarray(faces, dtype=np.int64)
    edges = np.sort(np.stack([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]], axis=1).reshape(-1, 2), axis=1)
    # one int64 key per edge: a 1-D unique sorts numbers, not rows (seven times faster on 2M edges)
    keys = edges[:, 0] * (int(f.max(initial=0)) + 1) + edges[:, 1]
    _, inv, counts = np.unique(keys, return_inverse=True, return_counts=True)
    inv = inv.reshape(-1)
    face_of = np.repeat(np.arange(len(f)), 3)
    two = counts[inv] == 2
    order = np.argsort(inv[two], kind="stable")
    pairs = face_of[two][order].reshape(-1, 2)
    return inv.reshape(-1, 3), counts, pairs


def _closed_components(scene) -> list[np.ndarray]:
    """Face index arrays of the scene's closed (each edge used by exactly two faces) components."""
    faces = np.asarray(scene.faces)
    edge_ids, counts, pairs = edge_adjacency(faces)
    n = len(faces)
    adj = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    ncomp, labels = connected_components(adj, directed=False)
    open_face = (counts[edge_ids] != 2).any(axis=1)
    closed = np.ones(ncomp, dtype=bool)
    closed[np.unique(labels[open_face])] = False
    # the faces of each component by one sort (a comparison per component would be components × faces)
    members = np.split(np.argsort(labels, kind="stable"), np.cumsum(np.bincount(labels, minlength=ncomp))[:-1])
    return [members[c] for c in np.flatnonzero(closed)]


def inside_solids(scene, points) -> np.ndarray:
    """Whether each point (local frame) lies inside, or within 1 mm of, a closed component of the scene.

    Parameters
    ----------
    scene : Scene
    points : array_like (N, 3)
        Local frame [m].

    Returns
    -------
    ndarray (N,) bool
    """
    import trimesh

    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    inside = np.zeros(len(p), dtype=bool)
    if len(p) == 0:
        return inside
    vertices = np.asarray(scene.vertices, dtype=np.float64)
    faces = np.asarray(scene.faces)
    components = _closed_components(scene)
    if not components:
        return inside
    # every component's box at once (a model of spheres and columns has thousands of them)
    corners = vertices[faces[np.concatenate(components)]].reshape(-1, 3, 3)
    starts = np.concatenate([[0], np.cumsum([len(c) for c in components])[:-1]])
    lows = np.minimum.reduceat(corners.min(axis=1), starts)
    highs = np.maximum.reduceat(corners.max(axis=1), starts)
    near = np.all((p[None] >= lows[:, None] - 1e-9) & (p[None] <= highs[:, None] + 1e-9), axis=2)   # (C, N)
    for c in np.flatnonzero(near.any(axis=1)):
        comp = components[c]
        cand = np.flatnonzero(~inside & near[c])
        if len(cand) == 0:
            continue
        mesh = trimesh.Trimesh(vertices=vertices, faces=faces[comp], process=False, validate=False)
        hit = np.zeros(len(cand), dtype=bool)
        for shift in _SHIFTS:  # also points within SURFACE_TOL_M of the solid's walls (on a wall)
            hit |= mesh.contains(p[cand] + shift)
        inside[cand] = hit
    return inside


#: How far along its normal a probe is tested for lying inside a solid [m]: past the surface
#: tolerance, so a probe on a wall's face (normal outwards) is not inside the wall.
BURIED_PROBE_OFFSET_M = 5.0 * SURFACE_TOL_M


@stage("probes: inside closed solids?")
def buried_probes(scene, points, normals) -> np.ndarray:
    """Whether each probe (point and normal, local frame) lies inside a closed solid (tested
    ``BURIED_PROBE_OFFSET_M`` along its normal, so a probe on a face looking out is not) or under
    the ground plane (below it and within its outline). Such a probe sees no sky, so its 0 lx is
    the geometry's, not the light's."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    ground = _ground_faces(scene)
    below = np.zeros(len(p), dtype=bool)
    if ground.any():
        low = p[:, 2] < ground_level(scene) - SURFACE_TOL_M
        if low.any():
            outline = np.asarray(scene.vertices)[np.asarray(scene.faces)[ground]][:, :, :2]
            below[low] = _inside_triangles_2d(p[low, :2], outline)
    return below | inside_solids(scene, p + BURIED_PROBE_OFFSET_M * n)


def wall_distance(scene, points, cap: float = math.inf) -> np.ndarray:
    """Distance [m] from each point to the nearest wall: the scene's non-horizontal faces (trimesh's
    closest point on a triangle); at a work plane crossing vertical walls, the horizontal distance.
    ``inf`` where the scene has no wall. With a finite ``cap``, only walls within ``cap`` of a
    point are measured (an rtree query: memory and time stay small beside detailed geometry), and
    the distance is ``cap`` where none is."""
    import trimesh

    from render.scene.geometry import clearance_within

    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    walls = np.abs(np.asarray(scene.face_normals)[:, 2]) <= HORIZONTAL_NZ
    if not walls.any() or len(p) == 0:
        return np.full(len(p), np.inf)
    mesh = trimesh.Trimesh(vertices=np.asarray(scene.vertices, dtype=np.float64),
                           faces=np.asarray(scene.faces)[walls], process=False, validate=False)
    if math.isfinite(cap):
        return clearance_within(mesh, p, cap)
    return np.asarray(trimesh.proximity.closest_point(mesh, p)[1], dtype=np.float64)
