"""The benchmark's building blocks (``skylight bench`` itself is a command, never a timed test):
its baseline computes the right image, its goals are reported as measured, bad options are refused."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from render.gpu.renderer import Renderer, RenderSettings
from render.scene import load_scene
from render.validation import benchmark as bm
from render.validation.bench_report import speed_goals
from render.validation.cpu_reference import cpu_sky_illuminance
from render.validation.straightforward_loop import StraightforwardLoop
from tests.support.skies import uniform_sky

L = 10000.0 / np.pi


def _receivers(gl_context, scene, size=64):
    renderer = Renderer(gl_context, scene)
    try:
        return renderer.render_image(scene.camera, size, size, uniform_sky(L, 15.0), None,
                                     RenderSettings(mode="float", shadow_resolution=256))
    finally:
        renderer.release()


def test_straightforward_loop_on_open_ground_is_pi_l(ctx):
    gl_context = ctx   # asserts no GL error is left behind
    scene = load_scene("sample_scenes/open_ground/scene.toml")
    frame = _receivers(gl_context, scene)
    loop = StraightforwardLoop(gl_context, scene)
    try:
        image, stats = loop.render(frame.positions, frame.normals, frame.mask, uniform_sky(L, 10.0), 256)
    finally:
        loop.release()
    assert stats["passes"] == 2 * 324 and stats["shadow_maps"] == 324
    np.testing.assert_allclose(image[frame.mask], np.pi * L, rtol=1e-4)   # E = π L, closed form
    assert np.all(image[~frame.mask] == 0.0)


def test_straightforward_loop_matches_the_cpu_ray_cast_in_the_courtyard(gl_context):
    scene = load_scene("sample_scenes/courtyard/scene.toml")
    frame = _receivers(gl_context, scene)
    sky = uniform_sky(L, 10.0)
    loop = StraightforwardLoop(gl_context, scene)
    try:
        image, _ = loop.render(frame.positions, frame.normals, frame.mask, sky, 1024)
    finally:
        loop.release()
    rows, cols = np.nonzero(frame.mask)
    pick = np.random.default_rng(3).choice(len(rows), 300, replace=False)
    points = frame.positions[rows[pick], cols[pick]].astype(np.float64)
    normals = frame.normals[rows[pick], cols[pick]].astype(np.float64)
    cpu = cpu_sky_illuminance(scene, points, normals, sky.directions, sky.irradiance_vectors)
    diff = np.abs(image[rows[pick], cols[pick]] - cpu)
    assert diff.mean() < 0.005 * np.pi * L      # binary visibility at a 1024² map: resolution-limited
    assert np.median(diff) < 1.0


def test_speed_goals_say_by_how_much_a_goal_is_missed():
    paper = {"speed_ratio": 12.0}
    paths = {"size": 512, "full_bits_s": 8.0, "full_float_s": float("nan"), "baseline_s": 4.0,
             "sky_change_s": 0.8, "sky_change_float_s": 0.2, "sun_change_s": 0.1, "sun_move_s": 0.5,
             "default_slices": 8, "full_default_s": 6.0, "sky_change_default_s": 0.4}
    goals = {g["goal"]: g for g in speed_goals([], paper, paths, {"speed_ratio": 1.5})}
    # the app's default arithmetic against its own full frame
    default = goals["sky change with visibility reused vs full frame, app default (bits S=8)"]
    assert default["measured"] == pytest.approx(15.0) and "missed by 1.33×" in default["note"]
    loop = goals["5° frame at 512² vs straightforward loop"]
    assert loop["measured"] == pytest.approx(0.5) and not loop["met"] and "missed by 8.00×" in loop["note"]
    assert goals["sky change with visibility reused vs full frame"]["measured"] == pytest.approx(10.0)
    assert goals["sky change (float summation) with visibility reused vs full frame"]["met"]
    assert goals["sun move (sky sum kept, one new sun map) vs full frame"]["measured"] == pytest.approx(16.0)
    assert goals["bits vs accum (paper 22.7×)"]["met"]
    assert "missed by 2.00×" in goals["64×64 grid vs Radiance at equal or lower error"]["note"]
    # the float summation against its own kind of full frame, where one was timed
    own = "sky change (float summation) with visibility reused vs full float frame"
    assert own not in goals
    timed = {g["goal"]: g for g in speed_goals([], paper, {**paths, "full_float_s": 3.0}, None)}
    assert timed[own]["measured"] == pytest.approx(15.0) and "missed by 1.33×" in timed[own]["note"]


@pytest.mark.parametrize("options, message", [
    (["--deltas", "7"], "Δ = 7° does not divide 90°"),
    (["--deltas", "five"], "comma-separated numbers"),
    (["--resolutions", "300"], "power of two"),
    (["--scenes", "atrium,nowhere"], "unknown sample scene 'nowhere'"),
    (["--repeats", "0"], "repeats must be at least 1"),
])
def test_bench_refuses_bad_options_with_one_clear_line(tmp_path, options, message):
    out = tmp_path / "bench"
    proc = subprocess.run([sys.executable, "-m", "app.cli", "bench", "--out", str(out), *options],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert message in proc.stderr
    assert not out.exists()


def test_sweep_reports_every_frame_with_the_time_left(gl_context):
    """The sweep prints a line after every frame (repeats included): frames done of all, and a
    time left that reaches 0 with the last frame; then one row per mode with its median."""
    import re

    config = bm.BenchConfig(size=32, deltas=(15.0, 10.0), modes=(("float", 4), ("bits", 4)),
                            shadow_resolutions=(256,), scenes=("open_ground",), repeats=2,
                            reference_delta=10.0, reference_resolution=256)
    lines = []
    rows, checks = bm.sweep(gl_context, config, log=lines.append)
    frames = [re.match(r"  \[(\d+)/(\d+)\] .*: [0-9.]+ s \(elapsed [0-9.]+ min, ~([0-9.]+) min left\)$", line)
              for line in lines]
    frames = [m for m in frames if m]
    assert [int(m.group(1)) for m in frames] == list(range(1, 9)) and {int(m.group(2)) for m in frames} == {8}
    assert float(frames[-1].group(3)) == 0.0
    assert sum("(repeat 2)" in line for line in lines) == 4
    assert len(rows) == 4 and len(checks) == 1
    assert [line.strip().split(":")[0] for line in lines if "median" in line] == [
        "open_ground Δ=15° float res 256", "open_ground Δ=15° bits S=4 res 256",
        "open_ground Δ=10° float res 256", "open_ground Δ=10° bits S=4 res 256"]


def test_the_points_benchs_reference_is_the_rectangles_closed_form():
    """The roof-light room's reference (quadrature over the opening) equals the closed form of a
    rectangle's view for floor probes under a uniform sky (render.validation.points_bench)."""
    from render.validation.points_bench import OPENING, ROOM, opening_illuminance, roof_light_room
    from render.validation.radiance_compare import rectangle_view
    from sky_models.registry import create_sky_model

    scene, points, normals = roof_light_room()
    assert len(points) == 14 and len(scene.faces) == 18
    floor = normals[:, 2] == 1.0
    uniform = create_sky_model("uniform", luminance=1000.0)
    exact = 1000.0 * rectangle_view(points[floor, :2], OPENING / 2, OPENING / 2, ROOM[2] - points[floor, 2])
    np.testing.assert_allclose(opening_illuminance(uniform, points[floor], normals[floor]), exact, rtol=1e-9)
