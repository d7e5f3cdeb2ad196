"""Shadow-map bias (issue 3): no acne on open ground, no peter-panning for a 0.3 m wall on a 400 m
site, for receivers 1 cm above or in front of surfaces. Reference: the independent CPU ray cast."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from render.gpu.renderer import Renderer, RenderSettings
from render.scene import scene_from_arrays
from render.validation.cpu_reference import cpu_sky_illuminance
from tests.support.skies import uniform_sky

L = 10000.0 / np.pi


@pytest.fixture(scope="module")
def low_wall_site(gl_context):
    """A 400 m ground with a 0.3 m tall, 0.2 m thick, 20 m long east–west wall, and a 6 m block."""
    ground = trimesh.Trimesh([[-200, -200, 0], [200, -200, 0], [200, 200, 0], [-200, 200, 0]], [[0, 1, 2], [0, 2, 3]])
    wall = trimesh.creation.box(extents=[20.0, 0.2, 0.3])
    wall.apply_translation([0.0, 0.0, 0.15])
    block = trimesh.creation.box(extents=[8.0, 8.0, 6.0])
    block.apply_translation([30.0, 0.0, 3.0])
    mesh = trimesh.util.concatenate([ground, wall, block])
    scene = scene_from_arrays(mesh.vertices, mesh.faces, name="low wall")
    renderer = Renderer(gl_context, scene)
    yield scene, renderer
    renderer.release()


def test_receivers_one_centimetre_from_surfaces_match_the_ray_cast(low_wall_site):
    scene, renderer = low_wall_site
    points = np.array([
        [0.0, 0.15, 0.01],     # 1 cm above ground, 5 cm north of the low wall: its shadow must be there
        [0.0, -0.15, 0.01],    # the same on the south side
        [5.0, 0.12, 0.01],     # 2 cm from the wall face
        [0.0, 0.0, 0.31],      # 1 cm above the wall's top
        [-60.0, 50.0, 0.01],   # open ground far away: the full sky, no acne
        [25.99, 0.0, 3.0],     # 1 cm in front of the block's west face
        [30.0, -4.01, 1.0],    # 1 cm in front of its south face
        [30.0, 0.0, 6.01],     # 1 cm above its roof
    ])
    normals = np.array([[0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 0, 1],
                        [-1, 0, 0], [0, -1, 0], [0, 0, 1]], dtype=float)
    sky = uniform_sky(L, 5.0)
    gpu = renderer.render_probes(points, normals, sky, None, RenderSettings(mode="float", shadow_resolution=1024))
    cpu = cpu_sky_illuminance(scene, points, normals, sky.directions, sky.irradiance_vectors)
    # The low wall really shades the ground beside it (no peter-panning) ...
    assert cpu[0] < 0.8 * np.pi * L and gpu.illuminance[0] < 0.8 * np.pi * L
    # ... and every receiver agrees with the ray cast to 1 % of the unobstructed value.
    np.testing.assert_allclose(gpu.illuminance, cpu, atol=0.01 * np.pi * L)
    # Open ground and roofs get the full sky: no acne.
    np.testing.assert_allclose(gpu.illuminance[[3, 4, 7]], np.pi * L, rtol=2e-3)
    # The 400 m ground never enters a shadow map, so the maps are fitted to the wall and block.
    assert renderer.last_max_texel_size < 0.1


def test_no_acne_on_roofs_and_facades(gl_context):
    """Roofs see the whole sky (π·L) and outward walls exactly half (π·L/2: the ground is below
    their horizon): a shadow map that shadowed its own surface would darken them."""
    from render.scene import load_scene

    scene = load_scene("sample_scenes/courtyard/scene.toml")
    renderer = Renderer(gl_context, scene)
    try:
        out = renderer.render_image(scene.camera, 200, 160, uniform_sky(L, 5.0), None,
                                    RenderSettings(mode="float", shadow_resolution=1024))
    finally:
        renderer.release()
    E, p, n = out.illuminance, out.positions, out.normals
    roof = out.mask & (n[..., 2] > 0.99) & (p[..., 2] > 9.99)
    outer = out.mask & (np.abs(n[..., 2]) < 0.01) & ((np.abs(p[..., 0]) > 19.99) | (np.abs(p[..., 1]) > 19.99))
    assert roof.sum() > 1000 and outer.sum() > 1000
    assert np.mean(np.abs(E[roof] - np.pi * L) < 0.001 * np.pi * L) > 0.999
    # Silhouette pixels at the walls' edges may fall off the wall in the maps: allow 0.2 %.
    assert np.mean(np.abs(E[outer] - np.pi * L / 2) < 0.002 * np.pi * L) > 0.998


def test_drawing_only_the_lit_side_of_solids_changes_no_result(gl_context):
    """Shadow maps draw a closed solid's faces that look at the light only (half the fill); the
    depth they store is the nearest surface to the sky either way, so the image is the same as
    with every face drawn from both sides (the scene without its closed-component marks)."""
    from dataclasses import replace

    from render.scene import load_scene

    scene = load_scene("sample_scenes/house/scene.toml")
    assert scene.face_closed is not None and scene.face_closed.any()
    results = []
    for variant in (scene, replace(scene, face_closed=None)):
        renderer = Renderer(gl_context, variant)
        try:
            results.append(renderer.render_image(variant.camera, 160, 120, uniform_sky(L, 10.0), None,
                                                 RenderSettings(mode="float", shadow_resolution=512)))
        finally:
            renderer.release()
    culled, both = results
    differ = np.abs(culled.illuminance - both.illuminance) > 1e-3 * np.pi * L
    assert differ.mean() < 1e-3          # at most a silhouette texel here and there
    assert np.abs(culled.illuminance - both.illuminance).mean() < 1e-4 * np.pi * L


def test_the_loader_marks_closed_solids_and_leaves_open_sheets_open():
    import trimesh

    from render.scene import scene_from_arrays

    box = trimesh.creation.box(bounds=[[0, 0, 0], [1, 1, 1]])
    sheet = np.array([[3, 0, 0], [4, 0, 0], [4, 1, 0]], float)
    vertices = np.vstack([box.vertices, sheet])
    faces = np.vstack([box.faces, [[8, 9, 10]]])
    scene = scene_from_arrays(vertices, faces)
    np.testing.assert_array_equal(scene.face_closed, [True] * 12 + [False])
