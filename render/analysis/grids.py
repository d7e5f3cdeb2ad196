"""Sensor grids: regular grids of probe points on a horizontal work plane or on a facade (no GL).

A grid is only points and unit normals in the scene's local frame; the renderer's probe path
(:meth:`render.gpu.renderer.Renderer.render_probes`) computes their illuminance.

Conventions (what the numbers mean)
-----------------------------------
- **Ground level** is the lowest z of the scene's geometry (``scene.bounds[0, 2]``, local frame).
- **Work plane** ``height`` is in metres above ground level; with a ``face`` boundary that is
  horizontal (a floor slab, a courtyard floor) it is in metres above *that face's plane* instead.
- **Ground faces** are horizontal faces (``|n_z| > 0.999``) lying at ground level (within
  1 mm). The **default boundary** (the scene's *footprint*) is the XY bounding rectangle of every
  face that is not a ground face; a scene made only of ground (open ground) uses its whole XY
  bounds.
- A ``rect`` boundary is ``(xmin, ymin, xmax, ymax)`` in metres east/north in the *world* frame
  (local + origin; for a Z-up scene file in metres these are the file's own x, y).
- A ``face`` boundary is either an integer face index, or a material name. A face index selects
  that face and every face edge-connected to it in the same plane (one polygon of the model,
  split into triangles); a material name selects that material's upward-facing horizontal
  faces. The grid keeps the points whose XY position lies inside the selected triangles, so
  non-rectangular floors work.
- Points are **cell centred**: a side of length w carries ``max(1, floor(w / spacing))`` points,
  spaced ``spacing`` apart and centred on the side.
- Points **inside solid geometry** are dropped: for every closed (watertight) component of the
  model, trimesh's ``contains`` (ray parity) tells which points lie inside it. The sample scenes'
  buildings are closed boxes, so a footprint grid loses the points inside the blocks and keeps
  the courtyard/street/room points. Points on a solid's surface (within 1 mm, e.g. a grid line
  that falls exactly on a wall) count as inside and are dropped too. Open surfaces (a single roof sheet, a wall with holes) enclose
  nothing and drop nothing.
- A work plane at or above the top of the model's non-ground geometry is refused (nothing of the
  model could shade it). A ground-only scene has no such top.
- **Facade grids** lie on a non-horizontal face polygon (face index, a material whose
  non-horizontal faces share one plane, or ``MATERIAL:DIRECTION``: that material's walls facing a
  compass direction ``N``/``NE``/.../``NW`` or an azimuth in degrees, within 22.5°), ``offset``
  metres out along its outward normal, in rows along the horizontal direction of the face and
  columns up its slope; their normals are the face's normal. A selection spanning several planes
  gets every plane's sensors but those inside solids (faces into rooms included), and is refused
  with a list of its planar groups (:func:`face_groups`) to pick from by index only where every
  sensor lies inside a solid.
- **Orientation**: a face's azimuth is the compass direction of its outward normal's horizontal
  part, degrees clockwise from north (+Y north, +X east: the local frame is the world frame
  shifted by the origin).
- **Outdoor sensors** (:func:`outdoor_mask`): a work-plane sensor counts as *indoors* when a ray
  straight up from it hits the model (a roof or slab is above it) and a strict majority of
  :data:`ENCLOSURE_RAYS` horizontal rays from it hit the model too (it is surrounded by walls);
  anything else is *outdoors* (open sky above, or under an overhang or canopy but outside the
  walls). ``skylight df`` drops outdoor sensors by default (:func:`drop_outdoor`); ``skylight
  grid`` keeps them and counts them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from sky_models.errors import InputError

__all__ = [
    "GridError",
    "SensorGrid",
    "MAX_POINTS",
    "ground_level",
    "footprint",
    "select_faces",
    "work_plane_grid",
    "facade_grid",
    "inside_solids",
    "buried_probes",
    "wall_distance",
    "FaceGroup",
    "face_groups",
    "format_face_groups",
    "compass",
    "classify_sensors",
    "outdoor_mask",
    "drop_outdoor",
]

#: Most points one grid may have (a guard against a spacing typed in the wrong unit).
MAX_POINTS = 1_000_000
#: |n_z| above which a face counts as horizontal.
HORIZONTAL_NZ = 0.999
#: Tolerance for "at the same height" / "in the same plane" [m].
PLANE_TOL_M = 1e-3
#: Points this close to (or on) a closed solid's surface count as inside it [m].
SURFACE_TOL_M = 1e-3
_SHIFTS = SURFACE_TOL_M * np.array([[0, 0, 0], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)


class GridError(InputError):
    """Grid parameters that cannot make a grid: the message says which and why."""


@dataclass(frozen=True)
class SensorGrid:
    """Probe points of one grid, local frame.

    Attributes
    ----------
    points : ndarray (N, 3) float64
        Sensor positions, local frame [m].
    normals : ndarray (N, 3) float64
        Unit sensor normals [-] (+Z for a work plane).
    kind : str
        ``'work plane'`` or ``'facade'``.
    spacing : float
        Distance between neighbouring points [m].
    plane_z : float or None
        Work plane height, local frame z [m] (None for a facade grid).
    height : float or None
        Work plane height above its base (ground level or the boundary face) [m].
    boundary : str
        Where the grid's boundary came from, in words.
    excluded_inside : int
        Points dropped because they lie inside solid geometry.
    excluded_outdoor : int
        Points dropped as outdoors (:func:`drop_outdoor`).
    wall_margin : float
        Least distance from a wall kept [m] (0: none); ``excluded_margin`` points were nearer.
    excluded_on_wall : int
        Points dropped because they lie on a wall (within ON_WALL_M of one): a point in a wall's
        plane sees a sky that depends on which side of it the wall is taken to be.
    """

    points: np.ndarray
    normals: np.ndarray
    kind: str
    spacing: float
    plane_z: float | None
    height: float | None
    boundary: str
    excluded_inside: int = 0
    excluded_outdoor: int = 0
    wall_margin: float = 0.0
    excluded_margin: int = 0
    excluded_on_wall: int = 0

    def __len__(self) -> int:
        return len(self.points)

    def describe(self) -> str:
        """One line for CLI output."""
        if self.kind == "work plane":
            where = f"work plane {self.height:g} m above its base (z = {self.plane_z:g} m local)"
        else:
            where = "facade"
        dropped = f", {self.excluded_inside} inside solids dropped" if self.excluded_inside else ""
        if self.excluded_on_wall:
            dropped += f", {self.excluded_on_wall} on a wall (within {ON_WALL_M * 1000:g} mm) dropped"
        if self.excluded_margin:
            dropped += f", {self.excluded_margin} within {self.wall_margin:g} m of a wall dropped"
        if self.excluded_outdoor:
            dropped += f", {self.excluded_outdoor} outdoors dropped"
        return f"{_plural(len(self), 'sensor')}, {where}, spacing {self.spacing:g} m, boundary: {self.boundary}{dropped}"


# ------------------------------------------------------------------ checks and helpers
def _check_number(name: str, value, *, positive: bool = False, nonnegative: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise GridError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise GridError(f"{name} must be finite, got {value!r}")
    if positive and v <= 0.0:
        raise GridError(f"{name} must be > 0 m, got {v:g} m")
    if nonnegative and v < 0.0:
        raise GridError(f"{name} must be >= 0 m, got {v:g} m")
    return v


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


def footprint(scene) -> tuple[float, float, float, float]:
    """Default boundary, local frame: XY bounding rectangle of the non-ground faces (else all)."""
    other = ~_ground_faces(scene)
    tri = np.asarray(scene.vertices)[np.asarray(scene.faces)[other] if other.any() else np.asarray(scene.faces)]
    lo, hi = tri.reshape(-1, 3).min(axis=0), tri.reshape(-1, 3).max(axis=0)
    return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])


def _axis_points(lo: float, hi: float, spacing: float) -> np.ndarray:
    width = hi - lo
    n = max(1, int(math.floor(width / spacing + 1e-9)))
    start = lo + (width - (n - 1) * spacing) / 2.0
    return start + spacing * np.arange(n)


def _grid_2d(lo_u, lo_v, hi_u, hi_v, spacing):
    nu = max(1, int(math.floor((hi_u - lo_u) / spacing + 1e-9)))
    nv = max(1, int(math.floor((hi_v - lo_v) / spacing + 1e-9)))
    if nu * nv > MAX_POINTS:
        raise GridError(
            f"spacing {spacing:g} m over {hi_u - lo_u:g} m × {hi_v - lo_v:g} m gives {nu * nv:,} points; "
            f"at most {MAX_POINTS:,} (use a larger spacing)")
    u, v = np.meshgrid(_axis_points(lo_u, hi_u, spacing), _axis_points(lo_v, hi_v, spacing), indexing="xy")
    return u.ravel(), v.ravel()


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


def _edge_adjacency(faces: np.ndarray):
    """(unique edge id per face edge (F,3), edge use counts, face pairs sharing a 2-use edge)."""
    f = np.asarray(faces, dtype=np.int64)
    edges = np.sort(np.stack([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]], axis=1).reshape(-1, 2), axis=1)
    _, inv, counts = np.unique(edges, axis=0, return_inverse=True, return_counts=True)
    inv = inv.reshape(-1)
    face_of = np.repeat(np.arange(len(f)), 3)
    two = counts[inv] == 2
    order = np.argsort(inv[two], kind="stable")
    pairs = face_of[two][order].reshape(-1, 2)
    return inv.reshape(-1, 3), counts, pairs


def _closed_components(scene) -> list[np.ndarray]:
    """Face index arrays of the scene's closed (each edge used by exactly two faces) components."""
    faces = np.asarray(scene.faces)
    edge_ids, counts, pairs = _edge_adjacency(faces)
    n = len(faces)
    adj = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    ncomp, labels = connected_components(adj, directed=False)
    open_face = (counts[edge_ids] != 2).any(axis=1)
    closed = np.ones(ncomp, dtype=bool)
    closed[np.unique(labels[open_face])] = False
    return [np.flatnonzero(labels == c) for c in np.flatnonzero(closed)]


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
    for comp in _closed_components(scene):
        tri = vertices[faces[comp]].reshape(-1, 3)
        lo, hi = tri.min(axis=0), tri.max(axis=0)
        cand = np.flatnonzero(~inside & np.all((p >= lo - 1e-9) & (p <= hi + 1e-9), axis=1))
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


# ------------------------------------------------------------------ face groups and orientation
_COMPASS = ("N", "NE", "E", "SE", "S", "SW", "W", "NW")


def _plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


def compass(azimuth_deg: float) -> str:
    """The 8-point compass name of an azimuth (degrees clockwise from north)."""
    return _COMPASS[int(math.floor(((float(azimuth_deg) % 360.0) + 22.5) / 45.0)) % 8]


def _azimuth(normal) -> float:
    """Azimuth of a normal's horizontal part [deg], clockwise from north (+Y), 0..360."""
    return float(math.degrees(math.atan2(float(normal[0]), float(normal[1]))) % 360.0)


@dataclass(frozen=True)
class FaceGroup:
    """One planar polygon of the model: edge-connected triangles in one plane.

    Attributes
    ----------
    index : int
        Lowest face index of the group (what ``--face``/``--facade`` take).
    material : str
        Material of that face.
    normal : ndarray (3,)
        Outward unit normal.
    centroid : ndarray (3,)
        Area-weighted centroid, local frame [m].
    area : float
        [m²].
    faces : ndarray of int
        The group's triangles.
    """

    index: int
    material: str
    normal: np.ndarray
    centroid: np.ndarray
    area: float
    faces: np.ndarray

    @property
    def orientation(self) -> str:
        """``facing S (azimuth 180°)``, or ``facing up`` / ``facing down`` for a horizontal face."""
        nz = float(self.normal[2])
        if nz > HORIZONTAL_NZ:
            return "facing up"
        if nz < -HORIZONTAL_NZ:
            return "facing down"
        az = _azimuth(self.normal)
        tilt = "" if abs(nz) < 1e-3 else f", tilted {math.degrees(math.asin(max(-1.0, min(1.0, nz)))):+.0f}°"
        return f"facing {compass(az)} (azimuth {az:.0f}°{tilt})"

    def describe(self, origin=None) -> str:
        c = self.centroid + (np.zeros(3) if origin is None else np.asarray(origin, float))
        area = f"{self.area:.0f}" if self.area >= 10 else f"{self.area:.2f}"
        return (f"face {self.index}: {self.material}, {self.orientation}, {area} m², "
                f"centroid ({c[0]:.2f}, {c[1]:.2f}, {c[2]:.2f}) m")


def _group_labels(scene) -> np.ndarray:
    """A label per face: faces edge-connected through faces in the same plane share one."""
    faces = np.asarray(scene.faces)
    normals = np.asarray(scene.face_normals, dtype=np.float64)
    vertices = np.asarray(scene.vertices, dtype=np.float64)
    _, _, pairs = _edge_adjacency(faces)
    a, b = pairs[:, 0], pairs[:, 1]
    d_a = np.einsum("ij,ij->i", normals[a], vertices[faces[a, 0]])
    off = np.abs(np.einsum("ikj,ij->ik", vertices[faces[b]], normals[a]) - d_a[:, None]).max(axis=1)
    keep = (np.einsum("ij,ij->i", normals[a], normals[b]) > 1.0 - 1e-6) & (off <= PLANE_TOL_M)
    n = len(faces)
    adj = coo_matrix((np.ones(int(keep.sum())), (a[keep], b[keep])), shape=(n, n))
    return connected_components(adj, directed=False)[1]


def face_groups(scene, faces=None) -> list[FaceGroup]:
    """The model's planar face groups (or those holding any of ``faces``), by lowest face index."""
    tris = np.asarray(scene.faces)
    vertices = np.asarray(scene.vertices, dtype=np.float64)
    normals = np.asarray(scene.face_normals, dtype=np.float64)
    names = tuple(scene.material_names)
    material = np.asarray(scene.face_material)
    labels = _group_labels(scene)
    tri = vertices[tris]
    areas = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    wanted = np.unique(labels if faces is None else labels[np.asarray(faces, dtype=np.int64)])
    order = np.argsort(labels, kind="stable")
    bounds = np.searchsorted(labels[order], np.arange(labels.max() + 2))
    groups = []
    for lab in wanted:
        members = np.sort(order[bounds[lab]:bounds[lab + 1]])
        w = areas[members]
        area = float(w.sum())
        centroid = (tri[members].mean(axis=1) * (w[:, None] if area > 0 else 1.0)).sum(axis=0) / (area or len(members))
        first = int(members[0])
        groups.append(FaceGroup(first, names[int(material[first])], normals[first].copy(), centroid, area, members))
    return sorted(groups, key=lambda g: g.index)


def format_face_groups(scene, groups=None) -> str:
    """Lines for ``--list-faces``: one planar face group a line (centroid in world metres)."""
    groups = face_groups(scene) if groups is None else groups
    lines = [f"{scene.name}: {len(groups)} planar face group{'s' if len(groups) != 1 else ''} "
             f"({len(scene.faces)} triangles); give a group's face index to --face (floors) or --facade (walls)"]
    lines += [f"  {g.describe(scene.origin)}" for g in groups]
    return "\n".join(lines)


def _parse_direction(text: str) -> float:
    t = text.strip().upper()
    if t in _COMPASS:
        return 45.0 * _COMPASS.index(t)
    try:
        v = float(t.rstrip("°"))
    except ValueError:
        raise GridError(f"facing direction {text!r}: give N, NE, E, SE, S, SW, W, NW or an azimuth in degrees") from None
    if not math.isfinite(v):
        raise GridError(f"facing direction {text!r} must be finite")
    return v % 360.0


def _list_candidates(scene, groups, limit: int = 20) -> str:
    biggest = sorted(groups, key=lambda g: -g.area)[:limit]
    more = f"\n  ... and {len(groups) - limit} more (skylight grid SCENE --list-faces)" if len(groups) > limit else ""
    return "\n".join(f"  {g.describe(scene.origin)}" for g in sorted(biggest, key=lambda g: g.index)) + more


# ------------------------------------------------------------------ face selection
def _coplanar_region(scene, face: int) -> np.ndarray:
    """Faces edge-connected to ``face`` through faces in the same plane."""
    faces = np.asarray(scene.faces)
    normals = np.asarray(scene.face_normals)
    vertices = np.asarray(scene.vertices)
    n0 = normals[face]
    d0 = float(n0 @ vertices[faces[face, 0]])
    same = (normals @ n0 > 1.0 - 1e-6) & (np.abs(vertices[faces].reshape(-1, 3) @ n0 - d0).reshape(-1, 3).max(axis=1) <= PLANE_TOL_M)
    _, _, pairs = _edge_adjacency(faces)
    keep = same[pairs[:, 0]] & same[pairs[:, 1]]
    pairs = pairs[keep]
    n = len(faces)
    adj = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, labels = connected_components(adj, directed=False)
    return np.flatnonzero((labels == labels[face]) & same)


def select_faces(scene, spec, *, horizontal: bool | None = None) -> tuple[np.ndarray, str]:
    """The faces that a ``face`` boundary names, and a description of them.

    Parameters
    ----------
    scene : Scene
    spec : int or str
        A face index (``12`` or ``"12"``): that face and its coplanar edge-connected neighbours;
        or a material name: that material's faces (upward-facing horizontal ones when
        ``horizontal`` is True).
    horizontal : bool, optional
        True: a work-plane boundary (must be horizontal, facing up); False: a facade (must not
        be horizontal); None: no check.

    Raises
    ------
    GridError
        No such face or material, or the selection has the wrong orientation.
    """
    normals = np.asarray(scene.face_normals)
    nfaces = len(normals)
    text = str(spec).strip()
    index = None
    if isinstance(spec, (int, np.integer)):
        index = int(spec)
    elif text.lstrip("-").isdigit():
        index = int(text)
    if index is not None:
        if not 0 <= index < nfaces:
            raise GridError(f"no face {index} in scene {scene.name!r}: face indices run 0..{nfaces - 1}")
        sel = _coplanar_region(scene, index)
        what = f"face {index} ({len(sel)} coplanar connected triangles)"
        nz = normals[index, 2]
        if horizontal is True and nz <= HORIZONTAL_NZ:
            raise GridError(f"{what} is not a horizontal upward-facing face (normal z = {nz:.3f}); "
                            "use a facade grid for walls")
        if horizontal is False and abs(nz) > HORIZONTAL_NZ:
            raise GridError(f"{what} is horizontal (normal z = {nz:.3f}); use a work-plane grid for floors")
        return sel, what
    names = tuple(scene.material_names)
    facing = None
    if text not in names and ":" in text and horizontal is not True:
        text, direction = text.rsplit(":", 1)
        facing = _parse_direction(direction)
    if text not in names:
        raise GridError(f"no face {text!r} in scene {scene.name!r}: give a face index (0..{nfaces - 1}) "
                        f"or a material name ({', '.join(names)})")
    sel = np.flatnonzero(np.asarray(scene.face_material) == names.index(text))
    if horizontal is True:
        sel = sel[normals[sel, 2] > HORIZONTAL_NZ]
        if len(sel) == 0:
            raise GridError(f"material {text!r} has no horizontal upward-facing face to bound a work plane")
    elif horizontal is False:
        sel = sel[np.abs(normals[sel, 2]) <= HORIZONTAL_NZ]
        if len(sel) == 0:
            raise GridError(f"material {text!r} has no non-horizontal face for a facade grid")
    if facing is not None:
        az = np.degrees(np.arctan2(normals[sel, 0], normals[sel, 1])) % 360.0
        diff = np.abs((az - facing + 180.0) % 360.0 - 180.0)
        sel = sel[diff <= 22.5 + 1e-9]
        if len(sel) == 0:
            raise GridError(f"material {text!r} has no wall facing {compass(facing)} (azimuth {facing:.0f}° ± 22.5°)")
        return sel, f"material {text!r} facing {compass(facing)} ({len(sel)} triangles)"
    return sel, f"material {text!r} ({len(sel)} triangles)"


# ------------------------------------------------------------------ grids
#: A work-plane point nearer a wall than this [m] lies on it (in the wall's plane, up to the
#: model's rounding): it is dropped, as a point inside a solid is.
ON_WALL_M = 1e-3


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


def work_plane_grid(scene, height: float, spacing: float, *, face=None, rect=None,
                    exclude_inside: bool = True, wall_margin: float = 0.0) -> SensorGrid:
    """A horizontal grid of upward-facing sensors.

    Parameters
    ----------
    scene : Scene
    height : float
        Work plane height [m] above ground level, or above the ``face`` boundary's plane.
    spacing : float
        Distance between points [m], > 0.
    face : int or str, optional
        Boundary from a face of the model (see :func:`select_faces`).
    rect : (xmin, ymin, xmax, ymax), optional
        Boundary rectangle in world metres east/north. Not with ``face``. Default: the
        scene's footprint (:func:`footprint`).
    exclude_inside : bool
        Drop points inside closed solids (default True).
    wall_margin : float
        Drop points nearer than this to a wall [m] (:func:`wall_distance`; the perimeter band a
        daylight-factor assessment leaves out, commonly 0.5 m). Default 0: none.

    Raises
    ------
    GridError
        Bad spacing or height, a plane at or above the model's top, an empty or unknown face
        selection, a bad rectangle, too many points, or no point left.
    """
    spacing = _check_number("spacing", spacing, positive=True)
    height = _check_number("plane height", height, nonnegative=True)
    wall_margin = _check_number("wall margin", wall_margin, nonnegative=True)
    if face is not None and rect is not None:
        raise GridError("give either a face or a rectangle as the grid's boundary, not both")
    vertices = np.asarray(scene.vertices)
    faces = np.asarray(scene.faces)
    tri2d = None
    if face is not None:
        sel, boundary = select_faces(scene, face, horizontal=True)
        z = vertices[faces[sel]][:, :, 2]
        if z.max() - z.min() > PLANE_TOL_M:
            raise GridError(f"the faces of {boundary} lie at different heights "
                            f"({z.min():g} to {z.max():g} m local): pick one face by index")
        base = float(z.mean())
        tri2d = vertices[faces[sel]][:, :, :2]
        lo, hi = tri2d.reshape(-1, 2).min(axis=0), tri2d.reshape(-1, 2).max(axis=0)
        box = (lo[0], lo[1], hi[0], hi[1])
        boundary = f"{boundary}, height above its plane"
    elif rect is not None:
        try:
            r = [float(v) for v in rect]
        except (TypeError, ValueError):
            raise GridError(f"rectangle must be four numbers xmin ymin xmax ymax, got {rect!r}") from None
        if len(r) != 4 or not all(math.isfinite(v) for v in r):
            raise GridError(f"rectangle must be four finite numbers xmin ymin xmax ymax, got {rect!r}")
        if r[2] <= r[0] or r[3] <= r[1]:
            raise GridError(f"rectangle needs xmin < xmax and ymin < ymax, got {r[0]:g} {r[1]:g} {r[2]:g} {r[3]:g}")
        ox, oy = float(scene.origin[0]), float(scene.origin[1])
        box = (r[0] - ox, r[1] - oy, r[2] - ox, r[3] - oy)
        base = ground_level(scene)
        boundary = f"rectangle x {r[0]:g}..{r[2]:g} m, y {r[1]:g}..{r[3]:g} m (world)"
    else:
        box = footprint(scene)
        base = ground_level(scene)
        boundary = ("scene footprint (XY bounds of the non-ground geometry)" if _top(scene) is not None
                    else "the scene's XY bounds (ground only)")
    plane_z = base + height
    top = _top(scene)
    if top is not None and plane_z >= top - 1e-9:
        raise GridError(f"plane at {plane_z - ground_level(scene):g} m is above the model's top at "
                        f"{top - ground_level(scene):g} m (heights above ground level): nothing could shade it")
    u, v = _grid_2d(box[0], box[1], box[2], box[3], spacing)
    if tri2d is not None:
        keep = _inside_triangles_2d(np.stack([u, v], axis=1), tri2d)
        u, v = u[keep], v[keep]
        if len(u) == 0:
            raise GridError(f"no grid point falls inside {boundary} at spacing {spacing:g} m (use a smaller spacing)")
    points = np.stack([u, v, np.full(len(u), plane_z)], axis=1)
    dropped = 0
    if exclude_inside:
        inside = inside_solids(scene, points)
        dropped = int(inside.sum())
        points = points[~inside]
    if len(points) == 0:
        raise GridError(f"every grid point lies inside solid geometry ({boundary}, plane "
                        f"{height:g} m above its base): choose another boundary or height")
    on_wall = wall_distance(scene, points, cap=ON_WALL_M) < ON_WALL_M
    points = points[~on_wall]
    if len(points) == 0:
        raise GridError(f"every grid point lies on a wall ({boundary}, spacing {spacing:g} m): choose another "
                        "spacing or boundary")
    near = 0
    if wall_margin > 0:
        close = wall_distance(scene, points, cap=wall_margin) < wall_margin
        near = int(close.sum())
        points = points[~close]
        if len(points) == 0:
            raise GridError(f"every grid point lies within {wall_margin:g} m of a wall ({boundary}): use a smaller "
                            "wall margin or spacing")
    normals = np.tile([0.0, 0.0, 1.0], (len(points), 1))
    return SensorGrid(points, normals, "work plane", spacing, plane_z, height, boundary, dropped,
                      wall_margin=wall_margin, excluded_margin=near, excluded_on_wall=int(on_wall.sum()))


def facade_grid(scene, face, spacing: float, *, offset: float = 0.01) -> SensorGrid:
    """Sensors on a facade: non-horizontal face polygons, ``offset`` m out along their normals.

    Parameters
    ----------
    scene : Scene
    face : int or str
        Face index (its coplanar connected polygon), a material name (its non-horizontal faces),
        or ``MATERIAL:DIRECTION`` (its walls facing ``N``...``NW`` or an azimuth in degrees,
        ± 22.5°). Walls in several planes make one grid of every plane's sensors, each with its
        plane's normal, but those inside solids (where two blocks share a face, or within a
        wall's thickness): walls' faces into rooms are included (pick face indices for the
        outside alone).
    spacing : float
        Distance between points [m], > 0.
    offset : float
        Distance of the sensors from the surface along its normal [m], > 0.

    Raises
    ------
    GridError
        Bad spacing or offset, unknown face, a horizontal face, no grid point in the polygon(s),
        walls in several planes all of whose sensors lie inside solids (the message lists the
        planar groups: face index, orientation, area, centroid), too many points in all.
    """
    spacing = _check_number("spacing", spacing, positive=True)
    offset = _check_number("facade offset", offset, positive=True)
    sel, boundary = select_faces(scene, face, horizontal=False)
    if _one_plane(scene, sel):
        points, normals = _plane_sensors(scene, sel, spacing, offset)
        if len(points) == 0:
            raise GridError(f"no grid point falls inside {boundary} at spacing {spacing:g} m (use a smaller spacing)")
        return SensorGrid(points, normals, "facade", spacing, None, None,
                          f"{boundary}, {offset:g} m out along its normal", 0)
    groups = face_groups(scene, sel)
    parts = [(g, *_plane_sensors(scene, np.intersect1d(g.faces, sel), spacing, offset)) for g in groups]
    parts = [(g, p, n) for g, p, n in parts if len(p)]
    total = sum(len(p) for _, p, _ in parts)
    if total == 0:
        raise GridError(f"no grid point falls inside {boundary} ({len(groups)} planar polygons) at spacing "
                        f"{spacing:g} m (use a smaller spacing)")
    if total > MAX_POINTS:
        raise GridError(f"spacing {spacing:g} m over the {len(parts)} planar polygons of {boundary} gives {total:,} "
                        f"points; at most {MAX_POINTS:,} (use a larger spacing)")
    points = np.vstack([p for _, p, _ in parts])
    normals = np.vstack([n for _, _, n in parts])
    # Sensors inside a solid: a closed component (as where two blocks share a face) or, by the
    # enclosure test's majority of back faces, a wall that is not closed.
    inside = inside_solids(scene, points) | classify_sensors(scene, points)[1]
    if inside.all():
        raise GridError(f"every sensor on the {len(groups)} planar polygons of {boundary} lies inside a solid; pick "
                        f"one by face index (--facade INDEX):\n{_list_candidates(scene, groups)}")
    owner = np.repeat([g.index for g, _, _ in parts], [len(p) for _, p, _ in parts])
    kept = np.unique(owner[~inside])
    listed = ", ".join(str(i) for i in kept[:12]) + (", …" if len(kept) > 12 else "")
    return SensorGrid(points[~inside], normals[~inside], "facade", spacing, None, None,
                      f"{boundary}: {len(kept)} planar polygons (faces {listed}), {offset:g} m out along their "
                      "normals", int(inside.sum()))


def _one_plane(scene, faces: np.ndarray) -> bool:
    """The faces share one plane (normals and offsets within PLANE_TOL_M)."""
    normals = np.asarray(scene.face_normals)[faces]
    n0 = normals[0]
    d = np.asarray(scene.vertices)[np.asarray(scene.faces)[faces]].reshape(-1, 3) @ n0
    return bool((normals @ n0).min() >= 1.0 - 1e-6 and d.max() - d.min() <= PLANE_TOL_M)


def _plane_sensors(scene, faces: np.ndarray, spacing: float, offset: float) -> tuple[np.ndarray, np.ndarray]:
    """(points, normals) of a grid over coplanar ``faces``, ``offset`` out along their normal."""
    vertices = np.asarray(scene.vertices)
    normals = np.asarray(scene.face_normals)[faces]
    tri = vertices[np.asarray(scene.faces)[faces]]          # (k,3,3)
    n = normals.mean(axis=0)
    n /= np.linalg.norm(n)
    u_axis = np.cross([0.0, 0.0, 1.0], n)
    u_axis /= np.linalg.norm(u_axis)
    v_axis = np.cross(n, u_axis)
    origin = tri.reshape(-1, 3).mean(axis=0)
    rel = tri - origin
    tri2d = np.stack([rel @ u_axis, rel @ v_axis], axis=-1)  # (k,3,2)
    lo, hi = tri2d.reshape(-1, 2).min(axis=0), tri2d.reshape(-1, 2).max(axis=0)
    u, v = _grid_2d(lo[0], lo[1], hi[0], hi[1], spacing)
    keep = _inside_triangles_2d(np.stack([u, v], axis=1), tri2d)
    u, v = u[keep], v[keep]
    points = origin + u[:, None] * u_axis + v[:, None] * v_axis + offset * n
    return points, np.tile(n, (len(points), 1))


# ------------------------------------------------------------------ outdoor sensors
#: Horizontal rays per sensor for the enclosure test of :func:`outdoor_mask`.
ENCLOSURE_RAYS = 16


def _first_hits(mesh, origins, dirs) -> np.ndarray:
    """Per ray: 0 miss, 1 a front face first (facing the ray), 2 a back face first."""
    tri = mesh.ray.intersects_first(origins, dirs)
    kind = np.zeros(len(origins), dtype=np.int8)
    hit = tri >= 0
    facing = np.einsum("ij,ij->i", np.asarray(mesh.face_normals)[tri[hit]], dirs[hit])
    kind[hit] = np.where(facing > 0.0, 2, 1)
    return kind


def classify_sensors(scene, points, *, rays: int = ENCLOSURE_RAYS) -> tuple[np.ndarray, np.ndarray]:
    """(outdoor, in_solid) masks for points (local frame).

    Each point casts one ray straight up and ``rays`` horizontal rays (evenly spaced from east).
    It is **outdoors** when the up ray does not first meet a face turned towards it (nothing
    above: open sky), or when no strict majority of the horizontal rays first meets such a face
    (outside the walls, e.g. under an overhang or a canopy: beside one long wall only 7 of 16
    rays hit it). It is **in a solid** (inside a wall, or within 1 mm of one, that is not a
    closed component so :func:`inside_solids` cannot tell) when, from it or a point 1 mm away,
    most rays first meet the back of a face. Faces must be wound outward (as the renderer needs).
    """
    import trimesh

    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    outdoor = np.zeros(len(p), dtype=bool)
    in_solid = np.zeros(len(p), dtype=bool)
    if len(p) == 0:
        return outdoor, in_solid
    mesh = trimesh.Trimesh(vertices=np.asarray(scene.vertices, np.float64), faces=np.asarray(scene.faces),
                           process=False, validate=False)
    a = 2.0 * np.pi * np.arange(rays) / rays
    dirs = np.vstack([[0.0, 0.0, 1.0], np.stack([np.cos(a), np.sin(a), np.zeros(rays)], axis=1)])
    m = len(dirs)
    for k, shift in enumerate(_SHIFTS):
        # Points on a wall's outer face read outdoors from where they are: the shifted copies (1 mm
        # into the wall) are tried for every point not yet in a solid, outdoor ones included.
        idx = np.flatnonzero(~in_solid)
        if len(idx) == 0:
            break
        kind = _first_hits(mesh, np.repeat(p[idx] + shift, m, axis=0), np.tile(dirs, (len(idx), 1))).reshape(-1, m)
        in_solid[idx] = (kind == 2).sum(axis=1) * 2 > m
        if k == 0:
            outdoor[idx] = ~in_solid[idx] & ((kind[:, 0] != 1) | ((kind[:, 1:] == 1).sum(axis=1) * 2 <= rays))
    outdoor &= ~in_solid
    return outdoor, in_solid


def outdoor_mask(scene, points, *, rays: int = ENCLOSURE_RAYS) -> np.ndarray:
    """Whether each point is outdoors (see :func:`classify_sensors`); points in solids are not."""
    return classify_sensors(scene, points, rays=rays)[0]


def drop_outdoor(scene, grid: SensorGrid) -> tuple[SensorGrid, int, str]:
    """The grid without its outdoor sensors (:func:`outdoor_mask`), their count, and a note.

    A grid whose sensors are all outdoors (a courtyard, open ground: no roof above any of them)
    is returned whole, with a note saying so. A facade grid is returned whole (its sensors are
    outside by definition).
    """
    from dataclasses import replace

    if grid.kind != "work plane":
        return grid, 0, ""
    out, solid = classify_sensors(scene, grid.points)
    notes = []
    ns = int(solid.sum())
    if ns:
        notes.append(f"dropped {_plural(ns, 'sensor')} inside walls (within the thickness of a wall or another solid part)")
    n = int(out.sum())
    if n == 0:
        notes.append("all sensors are indoors (under a roof, within walls)")
    elif n == len(grid) - ns:
        notes.append(f"no sensor is indoors (none under a roof within walls, e.g. no roof at all): kept all "
                     f"{_plural(n, 'sensor')} as an outdoor grid")
        out = np.zeros_like(out)
        n = 0
    else:
        notes.append(f"dropped {_plural(n, 'sensor')} with open sky above or outside the walls (outdoors); "
                     "use --include-outdoor to keep them")
    if n == 0 and ns == 0:
        return grid, 0, notes[-1]
    keep = ~out & ~solid
    kept = replace(grid, points=grid.points[keep], normals=grid.normals[keep],
                   excluded_inside=grid.excluded_inside + ns, excluded_outdoor=n)
    return kept, n, "; ".join(notes)
