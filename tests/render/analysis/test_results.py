"""Grid analysis on the real GL stack: DF on open ground, courtyard vs the CPU ray cast, statistics
from closed forms, VTK/CSV round trips and the off-screen picture."""
from __future__ import annotations

import csv
from types import SimpleNamespace

import numpy as np
import pytest

from render.analysis.grid_files import surface_samples, write_grid_csv, write_grid_vtk, write_surface_vtk
from render.analysis.grid_picture import PictureError, render_picture
from render.analysis.placement import work_plane_grid
from render.analysis.results import DF_NAME, compute_grid, grid_statistics
from render.gpu.renderer import Renderer, RenderSettings
from render.output.atomic_files import ExportError
from render.scene import load_scene
from render.validation.cpu_reference import cpu_sky_illuminance
from sky_models.errors import InputError
from tests.support.skies import vector_solid_angles

SAMPLES = "sample_scenes"


def cie_overcast(dtheta: float, zenith_luminance: float = 3000.0):
    """CIE type 1 (L ∝ (1 + 2 cos θ) / 3), each element at its centre direction's luminance.

    The element luminance need not be the sky model's sub-sampled mean here: DF is a ratio to the
    same elements' unobstructed horizontal sum, so only self-consistency matters.
    """
    w = vector_solid_angles(dtheta, dtheta)
    d = w / np.linalg.norm(w, axis=1, keepdims=True)
    V = (zenith_luminance * (1.0 + 2.0 * d[:, 2]) / 3.0)[:, None] * w
    return SimpleNamespace(directions=d, irradiance_vectors=V, horizontal_illuminance=lambda: float(V[:, 2].sum()))


@pytest.fixture(scope="module")
def courtyard_run(gl_context):
    from render.gpu.context import ensure_current

    ensure_current(gl_context)
    assert gl_context.error == "GL_NO_ERROR"
    scene = load_scene(f"{SAMPLES}/courtyard/scene.toml")
    grid = work_plane_grid(scene, 0.8, 4.0)
    sky = cie_overcast(15.0)
    renderer = Renderer(gl_context, scene)
    try:
        result = compute_grid(renderer, grid, sky, None, RenderSettings(mode="float"))
    finally:
        renderer.release()
    assert gl_context.error == "GL_NO_ERROR"
    return scene, grid, sky, result


def test_statistics_closed_form():
    s = grid_statistics([1.0, 2.0, 3.0, 4.0], quantity=DF_NAME, unit="%", target=2.0)
    assert (s.count, s.mean, s.minimum, s.median, s.maximum) == (4, 2.5, 1.0, 2.5, 4.0)
    assert s.uniformity == pytest.approx(0.4) and s.share_above == pytest.approx(0.75)
    assert ("share >= 2.00%", "75.0 %") in s.rows()
    with pytest.raises(InputError, match="no sensor values"):
        grid_statistics([])
    with pytest.raises(InputError, match="not finite"):
        grid_statistics([1.0, float("nan")])


@pytest.mark.parametrize("mode", ["float", "bits"])
def test_open_ground_daylight_factor_is_100_percent(ctx, mode):
    scene = load_scene(f"{SAMPLES}/open_ground/scene.toml")
    grid = work_plane_grid(scene, 0.8, 40.0)
    renderer = Renderer(ctx, scene)
    try:
        result = compute_grid(renderer, grid, cie_overcast(10.0), None, RenderSettings(mode=mode))
    finally:
        renderer.release()
    assert len(grid) == 25
    np.testing.assert_allclose(result.daylight_factor, 100.0, rtol=5e-3)
    stats = grid_statistics(result.daylight_factor, unit="%", target=2.0)
    assert stats.uniformity == pytest.approx(1.0, abs=5e-3) and stats.share_above == 1.0


def test_courtyard_grid_agrees_with_cpu_ray_cast(courtyard_run):
    scene, grid, sky, result = courtyard_run
    cpu = cpu_sky_illuminance(scene, grid.points, grid.normals, sky.directions, sky.irradiance_vectors)
    cpu_df = 100.0 * cpu / sky.horizontal_illuminance()
    # the largest single-element contribution: a grid point on a shadow edge may differ by one element
    one = np.maximum(0.0, grid.normals @ sky.irradiance_vectors.T).max(axis=1) / sky.horizontal_illuminance() * 100
    err = np.abs(result.daylight_factor - cpu_df)
    assert np.all(err <= 0.01 * cpu_df + one), (err, one)
    assert np.median(err) <= 0.01 * np.median(cpu_df)
    # the courtyard is enclosed by 10 m blocks: well below open ground, highest at the centre
    assert 10.0 < result.daylight_factor.min() < result.daylight_factor.max() < 80.0


def test_vtk_and_csv_round_trip(courtyard_run, tmp_path):
    import pyvista as pv

    scene, grid, _, result = courtyard_run
    for name in ("grid.vtp", "grid.vtk"):
        path = write_grid_vtk(tmp_path / name, scene, grid, result.arrays())
        mesh = pv.read(path)
        np.testing.assert_allclose(mesh.points, grid.points + scene.origin, atol=1e-9)
        np.testing.assert_allclose(mesh.point_data["df_sky_component_pct"], result.daylight_factor, rtol=1e-12)
        np.testing.assert_allclose(mesh.point_data["illuminance_lx"], result.illuminance, rtol=1e-12)
    path = write_grid_csv(tmp_path / "grid.csv", scene, grid, result.arrays())
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["x", "y", "z", "nx", "ny", "nz", "illuminance_lx", "df_sky_component_pct"]
    np.testing.assert_allclose([float(r["df_sky_component_pct"]) for r in rows], result.daylight_factor, atol=1e-6)
    with pytest.raises(ExportError, match="does not exist"):
        write_grid_vtk(tmp_path / "missing" / "grid.vtp", scene, grid, result.arrays())
    with pytest.raises(ExportError, match=".vtp or .vtk"):
        write_grid_vtk(tmp_path / "grid.txt", scene, grid, result.arrays())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["grid.csv", "grid.vtk", "grid.vtp"]


def test_surface_vtk_per_corner_illuminance(ctx, tmp_path):
    import pyvista as pv

    scene = load_scene(f"{SAMPLES}/courtyard/scene.toml")
    sky = cie_overcast(15.0)
    points, normals = surface_samples(scene)
    renderer = Renderer(ctx, scene)
    try:
        e = renderer.render_probes(points, normals, sky, None, RenderSettings(mode="float")).illuminance
    finally:
        renderer.release()
    mesh = pv.read(write_surface_vtk(tmp_path / "surfaces.vtp", scene, e))
    assert mesh.n_cells == len(scene.faces)
    np.testing.assert_allclose(mesh.point_data["illuminance_lx"], e)
    # roofs (upward faces 10 m up) see the whole sky: E = unobstructed horizontal
    roof = np.repeat((scene.face_normals[:, 2] > 0.99) & (scene.vertices[scene.faces][:, :, 2].min(1) > 9.9), 3)
    np.testing.assert_allclose(e[roof], sky.horizontal_illuminance(), rtol=5e-3)


def test_picture_has_the_grid_in_colour(courtyard_run, tmp_path):
    from PIL import Image

    scene, grid, _, result = courtyard_run
    path = render_picture(tmp_path / "df.png", scene, grid, result.daylight_factor, title="DF (SC) [%]",
                          window_size=(400, 300))
    image = np.asarray(Image.open(path).convert("RGB")).astype(int)
    assert image.shape == (300, 400, 3)
    saturated = (image.max(axis=2) - image.min(axis=2)) > 60  # viridis colours; the model is grey
    assert saturated.sum() > 200


def test_picture_failure_is_clear_and_leaves_no_file(courtyard_run, tmp_path, monkeypatch):
    import sys

    from render.analysis import grid_picture as analysis

    scene, grid, _, result = courtyard_run
    # a worker that fails as VTK does without any OpenGL
    monkeypatch.setattr(analysis, "_picture_command", lambda i, o: [
        sys.executable, "-c", "import sys; sys.exit('RuntimeError: no OpenGL context for vtkRenderWindow')"])
    with pytest.raises(PictureError, match="no off-screen OpenGL for VTK.*no OpenGL context.*CSV and VTK files"):
        render_picture(tmp_path / "df.png", scene, grid, result.daylight_factor)
    assert list(tmp_path.iterdir()) == []


def test_gl_context_survives_the_picture(gl_context, courtyard_run, tmp_path):
    from render.gpu.context import ensure_current

    scene, grid, _, result = courtyard_run
    ensure_current(gl_context)
    assert gl_context.error == "GL_NO_ERROR"
    render_picture(tmp_path / "a.png", scene, grid, result.daylight_factor, window_size=(200, 150))
    gl_context.buffer(reserve=64).release()  # the context is still alive and current (VTK ran elsewhere)
    assert gl_context.error == "GL_NO_ERROR"


def test_scalar_bar_labels_are_plain_numbers():
    from render.analysis.grid_picture import DF_TITLE, ILLUMINANCE_TITLE, scalar_bar_format

    assert ILLUMINANCE_TITLE == "Illuminance [lx]" and DF_TITLE == "Daylight factor (sky component) [%]"
    assert scalar_bar_format(0.0, 50800.0) % 50800.0 == "50800"
    assert scalar_bar_format(0.0, 21.0) == "%.1f" and scalar_bar_format(0.0, 2.0) == "%.2f"


@pytest.mark.parametrize("lo, hi, expected", [
    (1688.0, 68240.0, (0.0, 80000.0, 5)),    # lux: steps of 20 000
    (0.1, 20.6, (0.0, 25.0, 6)),             # a daylight factor [%]: steps of 5
    (4486.0, 9000.0, (4000.0, 9000.0, 6)),   # steps of 1000
    (-6.7e-4, 68240.0, (0.0, 80000.0, 5)),   # a float sum's −0.00067 lx where no sky is seen: 0, not −20 000
])
def test_picture_scalar_bar_labels_are_round_numbers(lo, hi, expected):
    from render.analysis.grid_picture import nice_bar_range

    low, high, labels = nice_bar_range(lo, hi)
    assert (low, high, labels) == pytest.approx(expected)
    assert low <= max(lo, 0.0) and high >= hi


def test_picture_frames_the_grid_and_the_model_around_it():
    """The frame: the grid's box widened by a quarter of its side, up to the model's height there
    (a roof 3 m up over the grid; a far tower outside the frame does not count)."""
    from render.analysis.grid_picture import picture_bounds

    grid = np.array([[0.0, 0.0, 0.8], [8.0, 4.0, 0.8]])
    model = np.array([[1.0, 1.0, 0.0], [7.0, 3.0, 3.0], [100.0, 100.0, 50.0]])
    assert picture_bounds(grid, model) == pytest.approx([-2.0, 10.0, -2.0, 6.0, -1.2, 3.0])
