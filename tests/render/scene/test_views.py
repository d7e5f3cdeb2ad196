"""The default view frames the buildings, not the terrain; named views; camera flags in scene units."""
import numpy as np
import pytest

from render.scene import scene_from_arrays
from render.scene.views import NAMED_VIEWS, framed_bounds, framing_camera, named_view


def _box(lo, hi):
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    v = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                  [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]], float)
    f = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                  [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]])
    return v, f


def house_on_a_terrain():
    """A 10 × 8 × 6 m house on a gently sloping 60 m terrain (2 % slope)."""
    hv, hf = _box((0, 0, 0), (10, 8, 6))
    n = 7
    xs = np.linspace(-25, 35, n)
    gx, gy = np.meshgrid(xs, xs - 1)
    tv = np.c_[gx.ravel(), gy.ravel(), 0.02 * gx.ravel() - 0.3]
    tf = []
    for i in range(n - 1):
        for j in range(n - 1):
            a = i * n + j
            tf += [[a, a + 1, a + n + 1], [a, a + n + 1, a + n]]
    v = np.vstack([hv, tv])
    f = np.vstack([hf, np.array(tf) + len(hv)])
    return scene_from_arrays(v, f, name="house on terrain")


def test_the_default_view_frames_the_house_not_the_terrain():
    scene = house_on_a_terrain()
    box = framed_bounds(scene.vertices, scene.faces, scene.face_normals)
    np.testing.assert_allclose(box[0][:2], scene.points_to_local(np.array([0.0, 0.0, 0.0]))[:2], atol=1e-9)
    np.testing.assert_allclose(box[1], scene.points_to_local(np.array([10.0, 8.0, 6.0])), atol=1e-9)
    # the scene's camera looks at the house's centre and holds its bounding sphere in its field of view
    camera = scene.camera
    centre = box.mean(axis=0)
    np.testing.assert_allclose(camera.target, centre, atol=1e-9)
    radius = 0.5 * np.linalg.norm(box[1] - box[0])
    distance = np.linalg.norm(camera.position - camera.target)
    assert np.degrees(np.arcsin(radius / distance)) == pytest.approx(camera.fov_deg / 2, abs=1e-6)
    # the whole terrain would put the camera several times farther away
    assert distance < 0.3 * np.linalg.norm(scene.bounds[1] - scene.bounds[0]) / np.sin(np.radians(25))


def test_a_scene_without_walls_is_framed_whole():
    v = np.array([[0, 0, 0], [50, 0, 0], [50, 40, 0], [0, 40, 0]], float)
    scene = scene_from_arrays(v, np.array([[0, 1, 2], [0, 2, 3]]))
    np.testing.assert_allclose(framed_bounds(scene.vertices, scene.faces, scene.face_normals), scene.bounds)


@pytest.mark.parametrize("view", list(NAMED_VIEWS))
def test_named_views_look_at_the_buildings_from_their_side(view):
    scene = house_on_a_terrain()
    camera = named_view(scene, view, 40.0)
    seen_from = (camera.position - camera.target) / np.linalg.norm(camera.position - camera.target)
    expected = np.array(NAMED_VIEWS[view]) / np.linalg.norm(NAMED_VIEWS[view])
    np.testing.assert_allclose(seen_from, expected, atol=1e-12)
    assert camera.fov_deg == 40.0
    assert abs(np.dot(camera.up, seen_from)) < 1.0 - 1e-6     # up is not along the line of sight
    with pytest.raises(ValueError, match="unknown view"):
        framing_camera(scene.bounds, "upside-down")
