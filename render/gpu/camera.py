"""Camera matrices (right-handed, OpenGL clip space) for the receiver buffer of a view."""
from __future__ import annotations

import numpy as np
import trimesh


def look_at(position, target, up) -> np.ndarray:
    """World-to-view matrix (4×4 float64) looking from ``position`` at ``target``."""
    position, target, up = (np.asarray(a, dtype=np.float64) for a in (position, target, up))
    forward = target - position
    norm = np.linalg.norm(forward)
    if not np.isfinite(norm) or norm == 0.0:
        raise ValueError("camera position and target must differ and be finite")
    forward /= norm
    side = np.cross(forward, up)
    if np.linalg.norm(side) < 1e-9:  # looking along `up`: pick another up
        side = np.cross(forward, [0.0, 1.0, 0.0] if abs(forward[1]) < 0.9 else [1.0, 0.0, 0.0])
    side /= np.linalg.norm(side)
    true_up = np.cross(side, forward)
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = side, true_up, -forward
    view[:3, 3] = -view[:3, :3] @ position
    return view


def perspective(fov_y_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    """Perspective projection (4×4 float64), vertical field of view in degrees."""
    f = 1.0 / np.tan(np.radians(fov_y_deg) / 2.0)
    proj = np.zeros((4, 4))
    proj[0, 0] = f / aspect
    proj[1, 1] = f
    proj[2, 2] = (far + near) / (near - far)
    proj[2, 3] = 2.0 * far * near / (near - far)
    proj[3, 2] = -1.0
    return proj


def view_projection(camera, width: int, height: int, scene_bounds: np.ndarray,
                    nearest_distance: float | None = None) -> np.ndarray:
    """The camera's view-projection matrix, near/far planes fitted to the scene.

    ``nearest_distance`` [m] is how far the closest geometry is from the eye (``nearest_distance``
    below): the near plane moves out to just in front of it. Depth precision of a perspective
    buffer falls with z²/near, so a camera inside a large ground plane's bounding box would
    otherwise get a near plane of far·10⁻⁴ and millimetre depth steps at 50 m: enough for a face
    just below a roof to show through it.
    """
    view = look_at(camera.position, camera.target, camera.up)
    corners = np.array([[x, y, z] for x in scene_bounds[:, 0] for y in scene_bounds[:, 1] for z in scene_bounds[:, 2]])
    depths = -(view[:3, :3] @ corners.T + view[:3, 3:4])[2]
    far = max(float(depths.max()) * 1.05, 1e-2)
    near = max(far * 1e-4, float(depths.min()) * 0.95, 1e-3)
    aspect = width / height
    if nearest_distance is not None and np.isfinite(nearest_distance) and nearest_distance > 0.0:
        # Nothing is closer than nearest_distance; in the frustum its depth is at least that
        # times the cosine of the corner ray's angle to the view axis.
        t = np.tan(np.radians(camera.fov_deg) / 2.0)
        corner_cos = 1.0 / np.sqrt(1.0 + t * t * (1.0 + aspect * aspect))
        near = max(near, 0.99 * float(nearest_distance) * corner_cos)
    if near >= far:
        near = far * 1e-4
    return perspective(camera.fov_deg, aspect, near, far) @ view


def nearest_distance(triangles: np.ndarray, position) -> float:
    """Distance [m] from ``position`` to the closest of ``triangles`` (F,3,3) (inf for none)."""
    tri = np.asarray(triangles, dtype=np.float64).reshape(-1, 3, 3)
    if len(tri) == 0:
        return float("inf")
    p = np.broadcast_to(np.asarray(position, dtype=np.float64), (len(tri), 3))
    closest = trimesh.triangles.closest_point(tri, p)
    distance = np.linalg.norm(closest - p, axis=1)
    distance = distance[np.isfinite(distance)]
    return float(distance.min()) if len(distance) else float("inf")


def gl_matrix_bytes(matrix: np.ndarray) -> bytes:
    """A 4×4 matrix as the column-major float32 bytes a GLSL ``mat4`` uniform expects."""
    return np.asarray(matrix, dtype=np.float32).T.tobytes()
