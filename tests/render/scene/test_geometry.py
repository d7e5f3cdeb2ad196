"""extreme_points: the hull's vertices give every linear function's extremes of the whole set."""
import numpy as np
import pytest

from render.scene.geometry import extreme_points


def _extremes(points, directions):
    values = points @ directions.T
    return values.min(0), values.max(0)


@pytest.mark.parametrize("shape", ["solid", "flat", "tilted_flat", "line", "few", "duplicates"])
def test_extreme_points_keep_every_projection_range(shape):
    rng = np.random.default_rng(3)
    if shape == "solid":
        points = rng.normal(size=(20000, 3))
    elif shape == "flat":          # a grid of receivers on a floor
        points = np.c_[rng.random((5000, 2)) * 10.0, np.full(5000, 0.8)]
    elif shape == "tilted_flat":   # points on a sloping roof plane
        uv = rng.random((3000, 2))
        points = uv[:, :1] * [1.0, 0.0, 0.5] + uv[:, 1:] * [0.0, 1.0, 0.0] + [100.0, 200.0, 3.0]
    elif shape == "line":
        points = np.outer(rng.random(400), [1.0, 2.0, 3.0])
    elif shape == "few":
        points = rng.random((5, 3))
    else:
        points = np.repeat(rng.random((30, 3)), 50, axis=0)
    directions = rng.normal(size=(200, 3))
    kept = extreme_points(points)
    assert len(kept) <= len(points)
    # every kept point is one of the input points
    assert (np.abs(kept[:, None, :] - points[None, :, :]).sum(axis=2).min(axis=1) == 0.0).all()
    lo, hi = _extremes(points, directions)
    klo, khi = _extremes(kept, directions)
    scale = np.abs(points).max()
    np.testing.assert_allclose(klo, lo, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(khi, hi, rtol=0, atol=1e-9 * scale)


def test_extreme_points_are_few_for_a_box_of_many_vertices():
    # the corners of a box plus many points on its faces: only the corners are extreme
    rng = np.random.default_rng(4)
    corners = np.array([[x, y, z] for x in (0, 4) for y in (0, 3) for z in (0, 2)], float)
    on_faces = rng.random((10000, 3)) * [4, 3, 2]
    on_faces[np.arange(10000), rng.integers(0, 3, 10000)] = 0.0
    kept = extreme_points(np.vstack([on_faces, corners]))
    assert len(kept) == 8
    assert {tuple(p) for p in kept} == {tuple(c) for c in corners}


def test_light_frames_from_extreme_points_equal_those_from_every_vertex():
    from render.gpu.light_frames import fit_light_frames
    from render.scene import load_scene
    from sample_scenes import SAMPLES_DIR

    scene = load_scene(SAMPLES_DIR / "house")
    occluders = scene.vertices[scene.faces].reshape(-1, 3)
    receivers = np.random.default_rng(5).random((500, 3)) * [6.0, 6.0, 1.0] - [3.0, 3.0, 0.0]
    theta = np.radians(np.linspace(2.0, 88.0, 12))
    phi = np.radians(np.linspace(0.0, 350.0, 12))
    directions = np.stack([np.sin(theta) * np.sin(phi), np.sin(theta) * np.cos(phi), np.cos(theta)], axis=1)
    spread = np.full(len(directions), np.tan(np.radians(2.5)))
    every = fit_light_frames(directions, occluders, receivers, 1024, spread, 16.0)
    few = fit_light_frames(directions, extreme_points(occluders), extreme_points(receivers), 1024, spread, 16.0)
    for name in ("u_range", "v_range", "depth_range"):
        np.testing.assert_allclose(getattr(few, name), getattr(every, name), rtol=0, atol=1e-9)
    np.testing.assert_array_equal(few.needs_map, every.needs_map)
