"""Views of a scene: what the default view frames (the buildings, not the terrain) and the named
views (plan and elevations) the commands offer. No GL here.

The buildings are found by their walls: faces within 60° of vertical (|n_z| < 0.5). Terrain and
ground are gently sloped, so a 60 m site round a 10 m house does not shrink the house to a few
pixels. A scene without walls (open ground, a roof alone) is framed whole.
"""
from __future__ import annotations

import math

import numpy as np

from render.scene.model import Camera, SceneError

#: Faces steeper than this (|n_z| below it) are walls: they say where the buildings are.
WALL_NZ = 0.5
#: Named views: the direction from the framed centre towards the eye (local frame, Z up).
NAMED_VIEWS = {
    "south-east": (1.0, -1.0, 0.8), "south-west": (-1.0, -1.0, 0.8),
    "north-east": (1.0, 1.0, 0.8), "north-west": (-1.0, 1.0, 0.8),
    "south": (0.0, -1.0, 0.25), "north": (0.0, 1.0, 0.25), "east": (1.0, 0.0, 0.25), "west": (-1.0, 0.0, 0.25),
    "plan": (0.0, 0.0, 1.0),
}
DEFAULT_VIEW = "south-east"
DEFAULT_FOV_DEG = 50.0


def framed_bounds(vertices: np.ndarray, faces: np.ndarray, face_normals: np.ndarray) -> np.ndarray:
    """(2, 3) the box a default view frames: the walls' extent in plan, from the lowest wall foot
    to the highest face above that extent; the whole scene where it has no walls."""
    everything = np.array([vertices.min(axis=0), vertices.max(axis=0)])
    walls = np.abs(face_normals[:, 2]) < WALL_NZ
    if not walls.any():
        return everything
    wall_points = vertices[np.unique(faces[walls])]
    lo, hi = wall_points.min(axis=0), wall_points.max(axis=0)
    centres = vertices[faces].mean(axis=1)
    over = ((centres[:, :2] >= lo[:2]) & (centres[:, :2] <= hi[:2])).all(axis=1)
    top = max(float(hi[2]), float(vertices[np.unique(faces[over])][:, 2].max()) if over.any() else hi[2])
    return np.array([lo, [hi[0], hi[1], top]])


def framing_camera(bounds: np.ndarray, view: str = DEFAULT_VIEW, fov_deg: float = DEFAULT_FOV_DEG) -> Camera:
    """A camera that holds the sphere round ``bounds`` in its ``fov_deg`` vertical field of view,
    looking from the named ``view`` (``NAMED_VIEWS``)."""
    if view not in NAMED_VIEWS:
        raise SceneError(f"unknown view {view!r}: choose one of {', '.join(NAMED_VIEWS)}")
    centre = bounds.mean(axis=0)
    radius = max(0.5 * float(np.linalg.norm(bounds[1] - bounds[0])), 1.0)
    direction = np.array(NAMED_VIEWS[view], dtype=np.float64)
    direction /= np.linalg.norm(direction)
    distance = radius / math.sin(math.radians(fov_deg / 2.0))
    up = np.array([0.0, 1.0, 0.0]) if view == "plan" else np.array([0.0, 0.0, 1.0])   # plan: north up
    return Camera(centre + distance * direction, centre, up, float(fov_deg))


def named_view(scene, view: str, fov_deg: float = DEFAULT_FOV_DEG) -> Camera:
    """The named view of ``scene``'s buildings (``framed_bounds``)."""
    return framing_camera(framed_bounds(scene.vertices, scene.faces, scene.face_normals), view, fov_deg)
