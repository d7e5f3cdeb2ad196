"""Sensor grids: regular grids of probe points on a horizontal work plane or on a facade (no GL).

A grid is only points and unit normals in the scene's local frame; the renderer's probe path
(:meth:`render.gpu.renderer.Renderer.render_probes`) computes their illuminance.

This module holds what a grid is (:class:`SensorGrid`) and its error (:class:`GridError`); the
conventions below hold for all of these modules:

- :mod:`render.analysis.placement`: work-plane and facade grids (where the sensors go);
- :mod:`render.analysis.solids`: ground level, footprint, points inside solids, buried probes,
  distance to walls, and the tolerances they share;
- :mod:`render.analysis.faces`: planar face groups, their orientation, face selection;
- :mod:`render.analysis.outdoor`: indoor and outdoor sensors.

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

from dataclasses import dataclass

import numpy as np

from sky_models.errors import InputError

__all__ = [
    "GridError",
    "SensorGrid",
]


#: A work-plane point nearer a wall than this [m] lies on it (in the wall's plane, up to the
#: model's rounding): it is dropped, as a point inside a solid is.
ON_WALL_M = 1e-3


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
        return f"{plural(len(self), 'sensor')}, {where}, spacing {self.spacing:g} m, boundary: {self.boundary}{dropped}"


def plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"
