"""Triangles of Radiance surfaces (no GL): planar polygons, holes and seams included, and the
curved surfaces' tessellations, for :mod:`render.scene.rad_reader`.

- Polygons: triangles and quads directly (a quad split along the diagonal inside it), larger ones
  by ear clipping in their own plane (``mapbox_earcut``); a seamed outline is cut into rings, and a
  ring inside an odd number of others (crossing count, as Radiance's ``inface``) is a hole. Each
  triangle faces along the outline's normal by Newell's method (its vertex order, as Radiance
  reads it).
- Rings, cylinders and cones: a regular polygon of n sides, the fewest whose chordal error
  r·(1 − cos(π/n)) is at most the tolerance (``CHORDAL_ERROR_M`` by default), from
  ``MIN_SEGMENTS`` to ``MAX_SEGMENTS``; spheres: trimesh's icosphere at the fewest subdivisions
  whose faces lie within the tolerance of the sphere (20 triangles for a 2 cm knob, 1280 for a
  0.5 m ball), at most ``MAX_SPHERE_SUBDIVISIONS``.
"""
from __future__ import annotations

import mapbox_earcut
import numpy as np

from render.scene.geometry import orthonormal_basis

#: Largest distance [m] between a curved surface and its triangles, by default (scene.toml's
#: mesh.chordal_error): a 0.25 m column gets 16 sides, a 1 m one 32, a 5 cm rail 8.
CHORDAL_ERROR_M = 0.005
MIN_SEGMENTS = 8
MAX_SEGMENTS = 128
MAX_SPHERE_SUBDIVISIONS = 4      # 5120 triangles


def circle_segments(radius: float, tolerance: float) -> int:
    """Sides n of the regular polygon inscribed in a circle of ``radius`` whose chordal error
    r·(1 − cos(π/n)) is at most ``tolerance`` (same units), within MIN_SEGMENTS..MAX_SEGMENTS."""
    ratio = float(tolerance) / float(radius) if radius > 0 else 1.0
    if ratio >= 1.0:
        return MIN_SEGMENTS
    n = int(np.ceil(np.pi / np.arccos(1.0 - ratio) - 1e-9))
    return int(min(MAX_SEGMENTS, max(MIN_SEGMENTS, n)))


def _icosphere(subdivisions: int):
    import trimesh

    return trimesh.creation.icosphere(subdivisions=subdivisions)


_SPHERE_DEPTH: dict[int, float] = {}


def icosphere_depth(subdivisions: int) -> float:
    """Largest depth of the unit icosphere's faces below the unit sphere: 1 − the least distance of
    a face's plane from the centre (its chordal error per unit radius)."""
    if subdivisions not in _SPHERE_DEPTH:
        sphere = _icosphere(subdivisions)
        v, f = np.asarray(sphere.vertices), np.asarray(sphere.faces)
        n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        _SPHERE_DEPTH[subdivisions] = float(1.0 - np.abs(np.einsum("ij,ij->i", n, v[f[:, 0]])).min())
    return _SPHERE_DEPTH[subdivisions]


def sphere_subdivisions(radius: float, tolerance: float) -> int:
    """The fewest icosphere subdivisions whose faces lie within ``tolerance`` of a sphere of
    ``radius`` (same units), at most MAX_SPHERE_SUBDIVISIONS."""
    for level in range(MAX_SPHERE_SUBDIVISIONS + 1):
        if radius * icosphere_depth(level) <= tolerance:
            return level
    return MAX_SPHERE_SUBDIVISIONS


def triangulate_surfaces(polygons: list, curved: list) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Every surface's vertices and triangles, in file order of kind: triangles and quads in one
    vectorised pass, the other polygons one by one, then the curved surfaces."""
    vertices, faces, groups = [], [], []
    offset = 0

    def add(v, f, names):
        nonlocal offset
        vertices.append(v)
        faces.append(f + offset)
        groups.extend(names)
        offset += len(v)

    by_size: dict[int, list[int]] = {}
    for i, (points, _) in enumerate(polygons):
        by_size.setdefault(len(points) if len(points) <= 4 else 0, []).append(i)
    general = by_size.get(0, [])
    for size in (3, 4):
        idx = np.array(by_size.get(size, []), dtype=np.int64)
        if not len(idx):
            continue
        stacked = np.stack([polygons[i][0] for i in idx])                  # (P, size, 3)
        pairs = [(a, b) for a in range(size) for b in range(a + 1, size)]
        repeated = np.any([(stacked[:, a] == stacked[:, b]).all(axis=1) for a, b in pairs], axis=0)
        general.extend(idx[repeated].tolist())                              # a seam or a closing vertex
        idx, stacked = idx[~repeated], stacked[~repeated]
        f = np.arange(3 * len(idx)).reshape(-1, 3) if size == 3 else _quad_triangles(stacked)
        add(stacked.reshape(-1, 3), f, [polygons[i][1] for i in idx for _ in range(size - 2)])
    for i in sorted(general):
        points, name = polygons[i]
        f = _polygon_triangles(points)
        add(points, f, [name] * len(f))
    for v, f, name in curved:
        add(v, f, [name] * len(f))
    if not vertices:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), []
    return np.concatenate(vertices), np.concatenate(faces).astype(np.int64), groups


def _newell(points: np.ndarray) -> np.ndarray:
    """Twice the vector area of a closed outline (Newell's method), about its first point so that
    far-off coordinates keep their precision."""
    p = points - points[..., :1, :]
    return np.cross(p, np.roll(p, -1, axis=-2)).sum(axis=-2)


def _quad_triangles(quads: np.ndarray) -> np.ndarray:
    """(2Q,3) triangles of (Q,4,3) quads: split along AC where both halves face the quad's way
    (a convex quad, or a dart whose reflex corner is A or C), else along BD (the diagonal through
    the reflex corner is the one inside)."""
    normal = _newell(quads)
    a, b, c, d = (quads[:, i] - quads[:, 0] for i in range(4))
    ac_ok = (np.einsum("ij,ij->i", np.cross(b - a, c - a), normal) > 0) & \
            (np.einsum("ij,ij->i", np.cross(c - a, d - a), normal) > 0)
    base = 4 * np.arange(len(quads))[:, None]
    along_ac = np.array([[0, 1, 2], [0, 2, 3]])
    along_bd = np.array([[0, 1, 3], [1, 2, 3]])
    f = np.where(ac_ok[:, None, None], along_ac[None], along_bd[None]) + base[:, :, None]
    return f.reshape(-1, 3)


def _rings(points: np.ndarray) -> list[np.ndarray]:
    """The vertex indices of the simple rings of a seamed outline: the walk is cut wherever it
    comes back to a vertex it passed (a seam's two ends); pieces of fewer than 3 vertices (the
    seams themselves) are dropped."""
    keys = [tuple(p) for p in points]
    path: list[int] = []
    seen: dict = {}
    rings = []
    for i, key in enumerate(keys + [keys[0]]):
        if key in seen:
            start = seen[key]
            ring = path[start:]
            for j in ring[1:]:
                seen.pop(keys[j], None)
            del path[start + 1:]
            if len(ring) >= 3:
                rings.append(np.array(ring))
            continue
        seen[key] = len(path)
        path.append(i)
    return rings


def _inside(point: np.ndarray, ring: np.ndarray) -> bool:
    """Whether a 2-D point is inside a 2-D ring (crossing count, as Radiance's ``inface``)."""
    x, y = ring[:, 0], ring[:, 1]
    x2, y2 = np.roll(x, -1), np.roll(y, -1)
    crosses = (y > point[1]) != (y2 > point[1])
    with np.errstate(divide="ignore", invalid="ignore"):
        at = x + (point[1] - y) * (x2 - x) / (y2 - y)
    return bool(np.count_nonzero(crosses & (point[0] < at)) % 2)


def _polygon_triangles(points: np.ndarray) -> np.ndarray:
    """Triangles (indices into ``points``) of a planar polygon, seamed holes left open, each facing
    along the outline's Newell normal (its vertex order, as Radiance reads it)."""
    rings = _rings(points)
    if not rings:
        return np.zeros((0, 3), dtype=np.int64)
    areas = [_newell(points[r]) for r in rings]
    outer = int(np.argmax([np.linalg.norm(a) for a in areas]))
    normal = areas[outer]
    length = float(np.linalg.norm(normal))
    if length == 0.0:   # degenerate: a fan, whose zero-area faces the scene's validation drops and counts
        return np.array([[0, i, i + 1] for i in range(1, len(points) - 1)], dtype=np.int64)
    normal = normal / length
    (u,), (w,) = orthonormal_basis(normal[None])
    flat = np.stack([(points - points[0]) @ u, (points - points[0]) @ w], axis=1)
    # Nesting depth of each ring (a vertex of it inside how many others): odd depths are holes of
    # the ring of depth one less that holds them.
    depth = [sum(_inside(flat[r[0]], flat[s]) for j, s in enumerate(rings) if j != i) for i, r in enumerate(rings)]
    triangles = []
    for i, ring in enumerate(rings):
        if depth[i] % 2:
            continue
        holes = [s for j, s in enumerate(rings) if depth[j] == depth[i] + 1 and _inside(flat[s[0]], flat[ring])]
        order = np.concatenate([ring, *holes])
        ends = np.cumsum([len(ring), *(len(h) for h in holes)]).astype(np.uint32)
        tri = np.asarray(mapbox_earcut.triangulate_float64(flat[order], ends), dtype=np.int64).reshape(-1, 3)
        triangles.append(order[tri])
    tri = np.concatenate(triangles) if triangles else np.zeros((0, 3), dtype=np.int64)
    a, b, c = points[tri[:, 0]], points[tri[:, 1]], points[tri[:, 2]]
    backwards = np.cross(b - a, c - a) @ normal < 0
    tri[backwards] = tri[backwards][:, ::-1]
    return tri


def tessellate_frustum(p0: np.ndarray, axis: np.ndarray, r0: float, r1: float, ring: bool = False,
                       segments: int = 32):
    """Side of a truncated cone from p0 (radius r0) to p0 + axis (radius r1), facing outwards;
    with ``ring``, the annulus at p0 between radii r0 and r1, facing along the axis; ``segments``
    sides (``circle_segments``)."""
    (u,), (w,) = orthonormal_basis((axis / np.linalg.norm(axis))[None])
    angle = 2.0 * np.pi * np.arange(segments) / segments
    rim = np.cos(angle)[:, None] * u + np.sin(angle)[:, None] * w          # (segments, 3)
    v = np.vstack([p0 + r0 * rim, (p0 if ring else p0 + axis) + r1 * rim])
    i = np.arange(segments)
    j = (i + 1) % segments
    f = np.vstack([np.stack([i, j, j + segments], axis=1), np.stack([i, j + segments, i + segments], axis=1)])
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    f = f[np.linalg.norm(np.cross(b - a, c - a), axis=1) > 1e-12 * max(r0, r1) ** 2]   # a cone's apex: no slivers
    # Every triangle winds the same way: turn them all if the first faces away from where it should.
    a, b, c = v[f[0]]
    facing = axis if ring else rim[0] + rim[1]
    return v, (f if np.cross(b - a, c - a) @ facing > 0 else f[:, ::-1])


def tessellate_sphere(centre: np.ndarray, radius: float, subdivisions: int = 3):
    """An icosphere of ``subdivisions`` (``sphere_subdivisions``) around ``centre``, facing out."""
    sphere = _icosphere(subdivisions)
    return np.asarray(sphere.vertices) * radius + centre, np.asarray(sphere.faces, dtype=np.int64)
