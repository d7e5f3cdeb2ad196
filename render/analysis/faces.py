"""The model's planar face groups (no GL): what ``--list-faces`` shows, a face's compass
orientation, and the faces a grid's ``face`` boundary or ``--facade`` selection names.

Conventions (azimuth, compass directions, face selection): :mod:`render.analysis.grids`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from render.analysis.grids import GridError
from render.analysis.solids import HORIZONTAL_NZ, PLANE_TOL_M, edge_adjacency

__all__ = [
    "FaceGroup",
    "face_groups",
    "format_face_groups",
    "plane_groups",
    "PlaneGroup",
    "compass",
    "select_faces",
]


_COMPASS = ("N", "NE", "E", "SE", "S", "SW", "W", "NW")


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
    _, _, pairs = edge_adjacency(faces)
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


@dataclass(frozen=True)
class PlaneGroup:
    """The faces of one material in one plane, connected or not (a facade's windows, a floor's tiles)."""

    material: str
    normal: np.ndarray      # outward unit normal
    offset: float           # n · x of the plane, local frame [m]
    area: float             # [m²]
    polygons: list          # its planar polygons (FaceGroup), by face index

    @property
    def index(self) -> int:
        return self.polygons[0].index

    def describe(self, origin=None) -> str:
        area = f"{self.area:.0f}" if self.area >= 10 else f"{self.area:.2f}"
        first = self.polygons[0]
        many = len(self.polygons) > 1
        return (f"{first.orientation}, {area} m² in {len(self.polygons)} polygon"
                f"{'s' if many else ''}" + (f" (faces {', '.join(str(g.index) for g in self.polygons[:4])}"
                                            f"{', …' if len(self.polygons) > 4 else ''})" if many else
                                            f" (face {first.index})")
                + f", centroid of the first ({(first.centroid + (0 if origin is None else np.asarray(origin)))[0]:.2f}, "
                  f"{(first.centroid + (0 if origin is None else np.asarray(origin)))[1]:.2f}, "
                  f"{(first.centroid + (0 if origin is None else np.asarray(origin)))[2]:.2f}) m")


#: Planes per material listed in full; the rest (curved surfaces' facets, small parts) are summed.
PLANES_LISTED = 12


def plane_groups(scene, groups=None) -> list[PlaneGroup]:
    """The planar face groups gathered by material and plane (normal within 1e-3, offset within
    ``PLANE_TOL_M``), largest first within each material."""
    groups = face_groups(scene) if groups is None else groups
    if not groups:
        return []
    normal = np.array([g.normal for g in groups])
    offset = np.einsum("ij,ij->i", normal, np.array([g.centroid for g in groups]))
    code = {name: i for i, name in enumerate(sorted({g.material for g in groups}))}
    key = np.stack([np.array([code[g.material] for g in groups], float), *np.round(normal.T * 1e3),
                    np.round(offset / PLANE_TOL_M)], axis=1)
    _, label = np.unique(key, axis=0, return_inverse=True)
    label = label.reshape(-1)
    planes = []
    for lab in np.unique(label):
        members = [groups[i] for i in np.flatnonzero(label == lab)]
        planes.append(PlaneGroup(members[0].material, members[0].normal, float(offset[label == lab][0]),
                                 float(sum(g.area for g in members)), sorted(members, key=lambda g: g.index)))
    return sorted(planes, key=lambda p: (p.material, -p.area))


def format_face_groups(scene, groups=None) -> str:
    """Lines for ``--list-faces``: per material, its planes (its polygons in one plane gathered,
    largest first, the first ``PLANES_LISTED``), the rest summed; centroids in world metres."""
    groups = face_groups(scene) if groups is None else groups
    planes = plane_groups(scene, groups)
    materials = list(dict.fromkeys(p.material for p in planes))
    lines = [f"{scene.name}: {len(groups)} planar polygon{'s' if len(groups) != 1 else ''} in {len(planes)} "
             f"plane{'s' if len(planes) != 1 else ''} of {len(materials)} material{'s' if len(materials) != 1 else ''} "
             f"({len(scene.faces)} triangles); give a face index to --face (floors) or --facade (walls), or "
             "MATERIAL:DIRECTION to --facade"]
    for material in materials:
        mine = [p for p in planes if p.material == material]
        total = sum(p.area for p in mine)
        lines.append(f"  {material}: {len(mine)} plane{'s' if len(mine) != 1 else ''}, {total:.1f} m²")
        lines += [f"    {p.describe(scene.origin)}" for p in mine[:PLANES_LISTED]]
        rest = mine[PLANES_LISTED:]
        if rest:
            lines.append(f"    … and {len(rest)} smaller planes, {sum(p.area for p in rest):.2f} m² in all "
                         f"({sum(len(p.polygons) for p in rest)} polygons: curved surfaces' facets, small parts)")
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


def list_face_candidates(scene, groups, limit: int = 20) -> str:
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
    _, _, pairs = edge_adjacency(faces)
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
