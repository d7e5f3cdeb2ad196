"""Camera matrices (right-handed, OpenGL clip space) for the receiver buffer of a view."""
from __future__ import annotations

import numpy as np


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


def view_projection(camera, width: int, height: int, scene_bounds: np.ndarray) -> np.ndarray:
    """The camera's view-projection matrix, near/far planes fitted to the scene bounds."""
    view = look_at(camera.position, camera.target, camera.up)
    corners = np.array([[x, y, z] for x in scene_bounds[:, 0] for y in scene_bounds[:, 1] for z in scene_bounds[:, 2]])
    depths = -(view[:3, :3] @ corners.T + view[:3, 3:4])[2]
    far = max(float(depths.max()) * 1.05, 1e-2)
    near = max(far * 1e-4, float(depths.min()) * 0.95, 1e-3)
    if near >= far:
        near = far * 1e-4
    return perspective(camera.fov_deg, width / height, near, far) @ view


def gl_matrix_bytes(matrix: np.ndarray) -> bytes:
    """A 4×4 matrix as the column-major float32 bytes a GLSL ``mat4`` uniform expects."""
    return np.asarray(matrix, dtype=np.float32).T.tobytes()
