"""Indoor and outdoor sensors (no GL): rays from each sensor, straight up and around it, tell
whether it lies under a roof within walls, outdoors, or inside a wall; and a work-plane grid
without its outdoor sensors (what ``skylight df`` assesses).

Conventions (what counts as indoors): :mod:`render.analysis.grids`.
"""
from __future__ import annotations

import numpy as np

from render.analysis.grids import SensorGrid, plural
from render.analysis.solids import _SHIFTS

__all__ = [
    "classify_sensors",
    "outdoor_mask",
    "drop_outdoor",
]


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
        notes.append(f"dropped {plural(ns, 'sensor')} inside walls (within the thickness of a wall or another solid part)")
    n = int(out.sum())
    if n == 0:
        notes.append("all sensors are indoors (under a roof, within walls)")
    elif n == len(grid) - ns:
        notes.append(f"no sensor is indoors (none under a roof within walls, e.g. no roof at all): kept all "
                     f"{plural(n, 'sensor')} as an outdoor grid")
        out = np.zeros_like(out)
        n = 0
    else:
        notes.append(f"dropped {plural(n, 'sensor')} with open sky above or outside the walls (outdoors); "
                     "use --include-outdoor to keep them")
    if n == 0 and ns == 0:
        return grid, 0, notes[-1]
    keep = ~out & ~solid
    kept = replace(grid, points=grid.points[keep], normals=grid.normals[keep],
                   excluded_inside=grid.excluded_inside + ns, excluded_outdoor=n)
    return kept, n, "; ".join(notes)
