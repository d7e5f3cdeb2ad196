"""The scene model: triangles in the local frame, the site, the default camera, the load report.

No GL here. A :class:`Scene` holds triangles in the *local* frame: metres, +X east, +Y north,
+Z up, shifted so that large georeferenced coordinates become small (``world = local + origin``,
all in float64) before anything is converted to float32 by the renderer (docs/design.md §4).
The loaders that build scenes are in :mod:`render.scene.loading`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from sky_models.errors import InputError

#: Metres per file unit.
UNITS: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001, "ft": 0.3048, "in": 0.0254}
#: Coordinates farther than this from 0 [m] are shifted to a local origin.
LARGE_COORDINATE_M = 1.0e4

# file frame -> local frame rotation (applied to column vectors)
FILE_TO_LOCAL = {
    "z": np.eye(3),
    # glTF: +X east, +Y up, -Z north  =>  local (x, y, z) = (x_f, -z_f, y_f)
    "y": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]),
}


class Simplification(str):
    """A loader note naming what of the model is not simulated as it is (a texture, a mirror, glass
    transmission, a part left out): every command prints it, and the effect plan lists it."""


class SceneError(InputError):
    """A mesh, scene file or probe file that cannot be used; the message names file and problem."""


@dataclass(frozen=True)
class Camera:
    """A pinhole camera in the local frame.

    Attributes
    ----------
    position, target : ndarray (3,)
        Eye and look-at point, local frame [m], Z up.
    up : ndarray (3,)
        Up direction, unit, local frame [-].
    fov_deg : float
        Vertical field of view [°].
    """

    position: np.ndarray
    target: np.ndarray
    up: np.ndarray
    fov_deg: float


@dataclass(frozen=True)
class Site:
    """Where the scene stands.

    Attributes
    ----------
    latitude_deg : float
        Latitude, north positive [°].
    longitude_deg : float
        Longitude, east positive [°].
    elevation_m : float
        Elevation above sea level [m].
    timezone : str
        IANA time zone name, e.g. ``"Europe/London"``.
    """

    latitude_deg: float
    longitude_deg: float
    elevation_m: float
    timezone: str


@dataclass(frozen=True)
class LoadReport:
    """What the loader changed in the mesh.

    Attributes
    ----------
    zero_area_faces_dropped : int
        Faces with zero area (or repeated vertices) removed.
    normals_fixed : int
        Faces whose winding was flipped (consistency within a component, outward orientation of
        closed components).
    duplicate_vertices_merged : int
        Vertices removed because another vertex had exactly the same position.
    notes : tuple of str
        Human-readable notes (defaults taken, rotations applied, ...).
    """

    zero_area_faces_dropped: int
    normals_fixed: int
    duplicate_vertices_merged: int
    notes: tuple[str, ...]


@dataclass(frozen=True)
class Scene:
    """A validated triangle scene in the local frame (metres, +X east, +Y north, +Z up).

    Attributes
    ----------
    name : str
        Scene name.
    source : Path
        The scene.toml or the mesh file it was loaded from.
    vertices : ndarray (V, 3) float64
        Vertex positions, local frame [m]; ``world = local + origin``.
    faces : ndarray (F, 3) int32
        Triangle vertex indices.
    face_normals : ndarray (F, 3) float64
        Unit face normals (right-hand rule on the winding) [-].
    face_albedo : ndarray (F,) float32
        Reflectance of each face [-], 0..1.
    face_material : ndarray (F,) int32
        Index of each face's material in ``material_names``.
    material_names : tuple of str
        Material names.
    origin : ndarray (3,) float64
        Local origin in the world frame [m].
    unit_scale : float
        Metres per file unit [m].
    up_axis : str
        ``'z'`` or ``'y'``: the up axis of the file.
    site : Site or None
        The site, if the scene file gives one.
    camera : Camera
        Default camera, local frame.
    report : LoadReport
        What the loader changed.
    face_closed : ndarray (F,) bool or None
        Whether each face belongs to a closed, outward-oriented component (a solid); shadow maps
        draw only the faces of solids that look away from the light.
    """

    name: str
    source: Path
    vertices: np.ndarray
    faces: np.ndarray
    face_normals: np.ndarray
    face_albedo: np.ndarray
    face_material: np.ndarray
    material_names: tuple[str, ...]
    origin: np.ndarray
    unit_scale: float
    up_axis: str
    site: Site | None
    camera: Camera
    report: LoadReport
    face_closed: np.ndarray | None = None

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) min and max corner of the vertices, local frame [m]."""
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    def points_to_local(self, points) -> np.ndarray:
        """Scene/file coordinates (file units, file up axis, absolute) -> local frame [m], float64.

        Parameters
        ----------
        points : array_like (..., 3)
            Points in the scene's file coordinates [file units].

        Returns
        -------
        ndarray (..., 3) float64
            The same points in the local frame [m].
        """
        p = np.asarray(points, dtype=np.float64)
        world = (p * self.unit_scale) @ FILE_TO_LOCAL[self.up_axis].T
        return world - self.origin

    def points_from_local(self, points) -> np.ndarray:
        """Local frame [m] -> scene/file coordinates [file units].

        The inverse of :meth:`points_to_local`.
        """
        p = np.asarray(points, dtype=np.float64)
        world = p + self.origin
        return (world @ FILE_TO_LOCAL[self.up_axis]) / self.unit_scale

    def directions_to_local(self, normals) -> np.ndarray:
        """Rotate directions from the file frame to the local frame and normalise them.

        Parameters
        ----------
        normals : array_like (..., 3)
            Directions in the file frame [-]; must be non-zero.

        Returns
        -------
        ndarray (..., 3) float64
            Unit directions in the local frame [-].
        """
        d = np.asarray(normals, dtype=np.float64) @ FILE_TO_LOCAL[self.up_axis].T
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    def translated(self, offset_world_m) -> "Scene":
        """The scene as if its file's coordinates had been moved by ``offset_world_m`` [m].

        The world geometry moves by the offset and the local origin is chosen again (a move by
        10^6 m gives small local coordinates again). File coordinates of the moved scene are the
        old ones moved by the same offset (expressed in file units and axes), so
        ``moved.points_to_local(p + offset)`` is the same point on the geometry as
        ``scene.points_to_local(p)`` for a metre, Z-up scene.
        """
        offset = np.asarray(offset_world_m, dtype=np.float64).reshape(3)
        world = self.vertices + self.origin + offset
        origin = choose_origin(world)
        shift = self.origin + offset - origin  # new local = old local + shift
        cam = Camera(self.camera.position + shift, self.camera.target + shift,
                     self.camera.up, self.camera.fov_deg)
        return replace(self, vertices=world - origin, origin=origin, camera=cam)



def choose_origin(world: np.ndarray) -> np.ndarray:
    """Local origin [m] for world vertices: zero unless an axis lies far from 0.

    x, y: floor of the bounding-box centre; z: floor of the bounding-box minimum.
    Integers, so that ``world - origin`` and its inverse are exact for nearby points.
    """
    lo, hi = world.min(axis=0), world.max(axis=0)
    origin = np.zeros(3)
    far = np.maximum(np.abs(lo), np.abs(hi)) > LARGE_COORDINATE_M
    centre = np.floor(0.5 * (lo + hi))
    origin[:2] = np.where(far[:2], centre[:2], 0.0)
    origin[2] = math.floor(lo[2]) if far[2] else 0.0
    return origin
