"""The bundled sample scenes: they load, are small, carry a site, camera and probes that sit
where the generator says (just off a surface, facing away from it)."""
from __future__ import annotations

import importlib.util

import numpy as np
import pytest
import trimesh

from render.scene import load_probe_points, load_scene
from tests.support import REPO_ROOT

ROOT = REPO_ROOT / "sample_scenes"
NAMES = ["open_ground", "courtyard", "street_canyon", "pavilion", "atrium", "house"]


def _generator():
    spec = importlib.util.spec_from_file_location("sample_generate", ROOT / "generate.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module", params=NAMES)
def sample(request):
    scene = load_scene(ROOT / request.param)
    pts, nrm = load_probe_points(scene, ROOT / request.param / "probes.csv")
    return request.param, scene, pts, nrm


def test_sample_loads_small_and_described(sample):
    name, scene, pts, nrm = sample
    assert scene.name == name
    assert len(scene.faces) < 2000
    assert scene.report.zero_area_faces_dropped == 0 and scene.report.normals_fixed == 0
    assert scene.site is not None and scene.site.timezone
    lo, hi = scene.bounds
    assert 100.0 <= hi[0] - lo[0] <= 200.0 and 100.0 <= hi[1] - lo[1] <= 200.0  # ground plane
    assert abs(lo[2]) < 1e-6  # the ground is at z = 0
    assert "ground" in scene.material_names
    gi = scene.material_names.index("ground")
    np.testing.assert_allclose(scene.face_albedo[scene.face_material == gi], 0.2, rtol=1e-6)
    assert np.all((scene.face_albedo >= 0) & (scene.face_albedo <= 1))
    assert 10 <= len(pts) <= 30
    # the camera looks at the scene from above
    assert scene.camera.position[2] > scene.camera.target[2]
    assert scene.camera.up[2] > 0.99


def test_probes_sit_just_off_a_surface_facing_away(sample):
    name, scene, pts, nrm = sample
    np.testing.assert_allclose(np.linalg.norm(nrm, axis=1), 1.0)
    labels = [r.split(",")[-1] for r in (ROOT / name / "probes.csv").read_text().split()[1:]]
    keep = np.array([not lbl.startswith("free_") for lbl in labels])
    pts, nrm = pts[keep], nrm[keep]
    mesh = trimesh.Trimesh(scene.vertices, scene.faces, process=False)
    loc, ray, tri = mesh.ray.intersects_location(pts, -nrm, multiple_hits=False)
    dist = np.full(len(pts), np.inf)
    dist[ray] = np.linalg.norm(loc - pts[ray], axis=1)
    assert np.all(dist >= 0.005) and np.all(dist <= 0.81), (name, dist)
    vertical = np.abs(nrm[:, 2]) < 0.1
    assert np.all(dist[vertical] <= 0.05)  # facade probes: 0.01-0.05 m in front of the wall
    # the surface behind each probe faces the probe (probes are on the outside)
    assert np.all(np.einsum("ij,ij->i", scene.face_normals[tri], nrm[ray]) > 0.99)


def test_pavilion_is_gltf_y_up_rotated():
    scene = load_scene(ROOT / "pavilion")
    assert scene.source.name == "scene.toml" and scene.up_axis == "y"
    roof = scene.face_material == scene.material_names.index("roof")
    np.testing.assert_allclose(scene.vertices[scene.faces[roof]][..., 2].max(), 3.8, atol=1e-6)
    # 12 m east-west by 8 m north-south
    v = scene.vertices[np.unique(scene.faces[roof])]
    np.testing.assert_allclose(v.max(axis=0) - v.min(axis=0), [12, 8, 0.3], atol=1e-5)


def test_dimensions_of_the_named_scenes():
    court = load_scene(ROOT / "courtyard")
    walls = court.vertices[np.unique(court.faces[court.face_material == 1])]
    assert walls[:, 2].max() == 10.0
    street = load_scene(ROOT / "street_canyon")
    w = street.vertices[np.unique(street.faces[street.face_material == 1])]
    xs = np.unique(w[:, 0])
    assert 12.0 in np.diff(xs) and w[:, 2].max() == 15.0


def test_committed_output_matches_the_generator(tmp_path):
    _generator().main(tmp_path)
    for name in NAMES:
        for f in (ROOT / name).iterdir():
            assert (tmp_path / name / f.name).read_bytes() == f.read_bytes(), f
