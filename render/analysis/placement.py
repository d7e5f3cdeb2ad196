"""Where a grid's sensors go (no GL): regular, cell-centred points on a horizontal work plane
or on a facade's face polygons, less those inside solids, on walls or too near them.

Conventions (heights, boundaries, spacing, which points are dropped): :mod:`render.analysis.grids`.
"""
from __future__ import annotations

import math

import numpy as np

from render.analysis.faces import face_groups, list_face_candidates, select_faces
from render.analysis.grids import ON_WALL_M, GridError, SensorGrid
from render.analysis.outdoor import classify_sensors
from render.analysis.solids import (
    PLANE_TOL_M,
    _inside_triangles_2d,
    _top,
    floor_level,
    footprint,
    ground_level,
    inside_solids,
    wall_distance,
)

__all__ = [
    "MAX_POINTS",
    "work_plane_grid",
    "facade_grid",
]


#: Most points one grid may have (a guard against a spacing typed in the wrong unit).
MAX_POINTS = 1_000_000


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
        boundary = f"rectangle x {r[0]:g}..{r[2]:g} m, y {r[1]:g}..{r[3]:g} m (world)"
    else:
        box = footprint(scene)
        boundary = ("scene footprint (XY bounds of the non-ground geometry)" if _top(scene) is not None
                    else "the scene's XY bounds (ground only)")
    u, v = _grid_2d(box[0], box[1], box[2], box[3], spacing)
    if tri2d is None:
        # Above the floor under the grid, not the lowest z (a terrain can lie far below the floor).
        base, found = floor_level(scene, np.stack([u, v], axis=1))
        boundary = f"{boundary}, height above {found} (z {base + float(scene.origin[2]):g} m)"
    plane_z = base + height
    top = _top(scene)
    if top is not None and plane_z >= top - 1e-9:
        raise GridError(f"plane at {plane_z - ground_level(scene):g} m is above the model's top at "
                        f"{top - ground_level(scene):g} m (heights above ground level, the lowest z): nothing could "
                        "shade it")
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
                        f"one by face index (--facade INDEX):\n{list_face_candidates(scene, groups)}")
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
