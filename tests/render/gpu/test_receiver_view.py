"""The camera receivers are the first surface along each pixel's ray (checked by an independent
CPU ray cast through the same pixel centres): no face behind another shows through it, which
the G-buffer's depth precision decides (render/gpu/camera.py, near plane fitted to the nearest geometry)."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from render.gpu.camera import look_at, nearest_distance
from render.gpu.renderer import Renderer, RenderSettings
from render.scene import load_scene
from tests.support.skies import uniform_sky


def _pixel_rays(camera, width, height):
    view = look_at(camera.position, camera.target, camera.up)
    side, up, back = view[0, :3], view[1, :3], view[2, :3]
    t = np.tan(np.radians(camera.fov_deg) / 2.0)
    cols, rows = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    x = (cols / width * 2.0 - 1.0) * t * width / height
    y = (1.0 - rows / height * 2.0) * t
    d = -back + x[..., None] * side + y[..., None] * up
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


@pytest.mark.parametrize("name", ["courtyard", "house", "street_canyon"])
def test_every_pixel_sees_the_first_surface_along_its_ray(gl_context, name):
    scene = load_scene(f"sample_scenes/{name}/scene.toml")
    width, height = 400, 300
    renderer = Renderer(gl_context, scene)
    try:
        result = renderer.render_image(scene.camera, width, height, uniform_sky(1000.0, 15.0), None,
                                       RenderSettings(mode="float", shadow_resolution=256))
    finally:
        renderer.release()
    eye = np.asarray(scene.camera.position, dtype=np.float64)
    rays = _pixel_rays(scene.camera, width, height).reshape(-1, 3)
    mesh = trimesh.Trimesh(scene.vertices, scene.faces, process=False)
    hits, index_ray, _ = mesh.ray.intersects_location(np.broadcast_to(eye, rays.shape), rays, multiple_hits=False)
    first = np.full(len(rays), np.inf)
    first[index_ray] = np.linalg.norm(hits - eye, axis=1)
    first = first.reshape(height, width)
    seen = np.linalg.norm(result.positions.astype(np.float64) - eye, axis=-1)
    mask = result.mask
    # A receiver farther than the first surface along its ray is a face showing through another.
    through = mask & (seen > first + 0.01)
    assert not through.any(), (np.argwhere(through)[:5].tolist(), seen[through][:5], first[through][:5])
    # And the two agree on which pixels hit anything (a few silhouette pixels may differ).
    assert np.mean(mask != np.isfinite(first)) < 2e-3


def test_nearest_distance_is_the_closest_point_of_any_triangle():
    tri = np.array([[[0, 0, 0], [4, 0, 0], [0, 4, 0]], [[10, 0, 0], [10, 1, 0], [10, 0, 1]]], float)
    assert nearest_distance(tri, [1.0, 1.0, 3.0]) == pytest.approx(3.0)          # above the first face
    assert nearest_distance(tri, [12.0, 0.0, 0.0]) == pytest.approx(2.0)         # the second's vertex
    assert nearest_distance(np.zeros((0, 3, 3)), [0, 0, 0]) == np.inf
