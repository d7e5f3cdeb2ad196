"""The commands' options end to end, on real GL and real files: refusals named before any work
(sky, Δ, sun position, CIE type, unknown options, outputs), help texts, model flags, local times
and sites, and the plan's sun messages."""
from __future__ import annotations

import re

import numpy as np
import pytest

from app.cli import main
from render.output.image_files import read_exr

OPEN = "sample_scenes/open_ground"
FAST = ["--dtheta", "15", "--dphi", "15", "--shadow-resolution", "256"]


def test_render_refuses_unknown_sky_and_bad_delta(capsys):
    with pytest.raises(SystemExit):
        main(["render", OPEN, "--out", "x.png", "--sky", "cloudy"])
    assert main(["render", OPEN, "--out", "x.png", "--sky", "uniform", "--dtheta", "7"]) == 2
    assert "90" in capsys.readouterr().err


@pytest.mark.parametrize("command, sky, needs", [
    (["render", OPEN, "--out", "x.png"], ["--sky", "cie", "--cie-type", "12", "--diffuse-illuminance", "10000"],
     "CIE sky type 12"),
    (["probe", OPEN, "--points", "p.csv"], ["--sky", "cie", "--cie-type", "12", "--diffuse-illuminance", "10000"],
     "CIE sky type 12"),
    (["plan", OPEN], ["--sky", "preetham", "--turbidity", "3"], "Preetham"),
    (["plan", OPEN], ["--sky", "cie", "--cie-type", "1", "--diffuse-illuminance", "10000", "--sun-illuminance", "80000"],
     "a direct sun"),
])
def test_a_sky_or_sun_without_a_sun_position_is_refused(command, sky, needs, capsys):
    """No silent default sun (35°, 180°): a sky that depends on the sun's position, or a direct sun,
    needs --sun-altitude/--sun-azimuth or --time (or a settings file), as ``skylight sky`` does."""
    assert main([*command, *sky, *FAST]) == 2
    err = capsys.readouterr().err
    assert needs in err and "needs a sun position" in err and "--sun-altitude" in err
    # with a position, the same sky plans
    assert main(["plan", OPEN, *sky, "--sun-altitude", "40", "--sun-azimuth", "180", *FAST]) == 0
    capsys.readouterr()


@pytest.mark.parametrize("sky_type", ["0", "16"])
def test_a_cie_type_out_of_range_is_named_before_any_missing_sun(sky_type, capsys):
    """CIE S 011 has types 1..15: type 16 is refused as such, not as a sky that "needs a sun position"."""
    assert main(["plan", OPEN, "--sky", "cie", "--cie-type", sky_type, *FAST]) == 2
    err = capsys.readouterr().err
    assert f"cie_type must be one of 1..15, got {sky_type}" in err and "sun position" not in err


def test_no_sun_lifts_the_need_for_a_sun_position_only_where_the_sky_does_not_depend_on_it(capsys):
    """--no-sun drops the direct sun, so its --sun-illuminance needs no position; a sky that depends
    on the sun's position still does."""
    sky = ["--sky", "cie", "--diffuse-illuminance", "10000", "--sun-illuminance", "80000", "--no-sun", *FAST]
    assert main(["plan", OPEN, "--cie-type", "1", *sky]) == 0
    capsys.readouterr()
    assert main(["plan", OPEN, "--cie-type", "12", *sky]) == 2
    assert "CIE sky type 12" in capsys.readouterr().err


def test_an_unknown_option_is_one_line_naming_the_command(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["render", OPEN, "--out", "x.png", "--no-such-option"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "usage" not in err
    assert err.startswith("skylight render: error: unrecognized arguments: --no-such-option")
    assert "skylight render --help" in err


@pytest.mark.parametrize("command", [[], ["sky"], ["render"], ["probe"], ["plan"], ["gui"], ["bench"], ["grid"], ["df"]])
def test_every_help_text_formats(command, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main([*command, "--help"])
    assert exit_info.value.code == 0
    assert "usage: skylight" in capsys.readouterr().out


def test_shared_model_flags_apply_to_each_model(tmp_path, gl_context):
    """--diffuse-illuminance belongs to both the CIE and the Perez schemas."""
    points = tmp_path / "p.csv"
    points.write_text("x,y,z,nx,ny,nz\n0,0,0.01,0,0,1\n")
    out = tmp_path / "out.csv"
    assert main(["probe", OPEN, "--points", str(points), "--out", str(out), "--sky", "cie", "--cie-type", "12",
                 "--diffuse-illuminance", "20000", "--sun-altitude", "30", "--sun-azimuth", "180", "--no-sun",
                 *FAST]) == 0
    value = np.genfromtxt(out, delimiter=",", names=True)["illuminance_lx"]
    assert value == pytest.approx(20000.0, rel=5e-3)  # open ground receives the whole diffuse level


def test_a_time_without_offset_is_the_clock_time_of_the_scene_sites_zone(tmp_path, capsys):
    """The house's [site] is Copenhagen (Europe/Copenhagen): 13:00 in June is 13:00+02:00 (summer
    time), in January 13:00+01:00; with a place of one's own the offset must be given."""
    small = ["--width", "32", "--height", "24", "--sky", "cie", "--cie-type", "12", "--sun-illuminance", "80000", *FAST]
    suns = {}
    for text in ("2024-06-21T13:00", "2024-06-21T13:00+02:00", "2024-01-15T13:00", "2024-01-15T13:00+01:00"):
        out = tmp_path / f"{len(suns)}.exr"
        assert main(["render", "sample_scenes/house", "--out", str(out), "--time", text, *small]) == 0
        sun = read_exr(out)[2]["sun"]
        suns[text] = (sun["local_time"], sun["altitude_deg"], sun["azimuth_deg"])
    assert suns["2024-06-21T13:00"][1:] == suns["2024-06-21T13:00+02:00"][1:]
    assert suns["2024-06-21T13:00"][0] == "2024-06-21T13:00:00+02:00"      # the export says which offset
    assert suns["2024-01-15T13:00"][1:] == suns["2024-01-15T13:00+01:00"][1:]
    assert suns["2024-06-21T13:00"][1] > suns["2024-01-15T13:00"][1] + 40   # midsummer against January
    capsys.readouterr()
    assert main(["render", "sample_scenes/house", "--out", str(tmp_path / "y.exr"), "--latitude", "55.68",
                 "--longitude", "12.57", "--time", "2024-06-21T13:00", *small]) == 2
    assert "has no time-zone offset" in capsys.readouterr().err
    assert not (tmp_path / "y.exr").exists()


def test_render_time_with_explicit_site_and_with_the_scene_site(tmp_path, capsys, gl_context):
    """--elevation unset no longer reaches the sun as None; --time alone uses the scene's [site]."""
    from render.output.image_files import read_exr_channels

    small = ["--width", "32", "--height", "24", *FAST]
    out = tmp_path / "x.exr"
    assert main(["render", "sample_scenes/house", "--out", str(out), "--sky", "cie", "--cie-type", "12",
                 "--latitude", "55.68", "--longitude", "12.57", "--time", "2024-06-21T13:00+02:00",
                 "--sun-illuminance", "80000", *small]) == 0
    _, _, settings = read_exr(out)
    assert settings["sun"]["source"] == "site" and settings["sun"]["elevation_m"] == 0.0
    # The file records the position the place and time gave (pvlib's SPA, called here directly), and says it.
    import pandas as pd
    import pvlib

    spa = pvlib.solarposition.get_solarposition(pd.DatetimeIndex([pd.Timestamp("2024-06-21T13:00+02:00")]),
                                                55.68, 12.57, altitude=0.0, method="nrel_numpy")
    assert settings["sun"]["altitude_deg"] == pytest.approx(90.0 - float(spa["apparent_zenith"].iloc[0]), abs=0.05)
    assert settings["sun"]["azimuth_deg"] == pytest.approx(float(spa["azimuth"].iloc[0]), abs=0.05)
    assert f"sun: altitude {settings['sun']['altitude_deg']:.2f}°, azimuth {settings['sun']['azimuth_deg']:.2f}° " \
           "at 2024-06-21T13:00+02:00" in capsys.readouterr().out
    # EXR mask channel: 1 where geometry was hit, 0 for the background
    mask = read_exr_channels(out)["mask"]
    assert mask.shape == (24, 32) and set(np.unique(mask)) <= {0.0, 1.0} and mask.any() and not mask.all()
    E = read_exr(out)[0]
    assert (E[mask == 0] == 0).all()
    capsys.readouterr()
    assert main(["render", "sample_scenes/house", "--out", str(out), "--sky", "cie", "--cie-type", "12",
                 "--time", "2024-06-21T13:00+02:00", "--sun-illuminance", "80000", *small]) == 0
    sun = read_exr(out)[2]["sun"]
    assert (sun["latitude_deg"], sun["longitude_deg"], sun["elevation_m"]) == (55.6761, 12.5683, 5.0)
    assert "accumulation error bound" in capsys.readouterr().out
    # a settings file with a sun from site and time but no place: the scene's site
    from app.settings import Settings

    s = Settings()
    s.sun.source, s.sun.local_time = "site", "2024-06-21T13:00+02:00"
    path = s.save(tmp_path / "s.json")
    assert main(["render", "sample_scenes/house", "--settings", str(path), "--out", str(out), *small]) == 0
    assert read_exr(out)[2]["sun"]["latitude_deg"] == 55.6761


@pytest.mark.parametrize("target, message", [
    ("nodir/x.png", "directory {tmp}/nodir does not exist"),
    ("afile/x.png", "{tmp}/afile is not a directory"),
    ("x.jpg", "unknown image format"),
])
def test_render_output_checked_before_loading_or_rendering(tmp_path, capsys, monkeypatch, target, message):
    (tmp_path / "afile").write_text("x")
    import app.pipeline

    def boom(*a, **k):
        raise AssertionError("rendered before the output path was checked")

    monkeypatch.setattr(app.pipeline, "render_scene_image", boom)
    assert main(["render", "no_such_scene_dir", "--out", str(tmp_path / target), "--sky", "uniform"]) == 2
    err = capsys.readouterr().err
    assert message.format(tmp=tmp_path) in err and "scene" not in err


def test_probe_keeps_extra_columns_and_refuses_extra_values(tmp_path, capsys, gl_context):
    import csv

    points = tmp_path / "p.csv"
    points.write_text("label,x,y,z,nx,ny,nz\ncentre,0,0,0.01,0,0,1\nwall,5,5,1.0,1,0,0\n")
    out = tmp_path / "out.csv"
    assert main(["probe", OPEN, "--points", str(points), "--out", str(out), "--sky", "uniform",
                 "--luminance", "1000", *FAST]) == 0
    rows = list(csv.DictReader(out.open()))
    assert list(rows[0]) == ["label", "x", "y", "z", "nx", "ny", "nz", "illuminance_lx", "method", "error_bound_lx"]
    assert {r["method"] for r in rows} <= {"per-element", "per-receiver"}
    assert [r["label"] for r in rows] == ["centre", "wall"] and rows[1]["nx"] == "1"
    np.testing.assert_allclose([float(r["illuminance_lx"]) for r in rows], [np.pi * 1000, np.pi * 500], rtol=5e-3)
    err = capsys.readouterr().err
    assert "sun: no direct sun requested" in err and "give --sun-illuminance" not in err
    points.write_text("x,y,z,nx,ny,nz\n0,0,0.01,0,0,1,7\n")
    assert main(["probe", OPEN, "--points", str(points), "--out", str(out), "--sky", "uniform", *FAST]) == 2
    err = capsys.readouterr().err
    assert "p.csv:2: expected 6 values, got 7" in err and "Effect plan" not in err


def test_plan_sun_messages_and_accuracy_notes(capsys, gl_context):
    assert main(["plan", OPEN, "--sky", "cie", *FAST]) == 0
    out = capsys.readouterr().out
    assert "sun: no direct sun requested" in out and "--sun-illuminance" not in out
    assert "accumulation error bound" in out and "discretisation error is separate" in out
    assert "error bound of the sky sum" not in out
    assert main(["plan", OPEN, "--sky", "cie", "--cie-type", "12", "--sun-altitude", "40", "--sun-azimuth", "180",
                 *FAST]) == 0
    assert "give --sun-illuminance" in capsys.readouterr().out
    assert main(["plan", OPEN, "--sky", "uniform", "--mode", "accum", "--slices", "3", *FAST]) == 0
    assert "note: --slices apply to --mode bits only; ignored for --mode accum" in capsys.readouterr().out
    assert main(["plan", OPEN, "--sky", "uniform", "--mode", "float", "--bits", "12", *FAST]) == 0
    assert "--bits apply to --mode bits only" in capsys.readouterr().out


def test_sun_only_below_the_horizon_is_an_error(tmp_path, capsys, gl_context):
    out = tmp_path / "x.png"
    assert main(["render", OPEN, "--out", str(out), "--sky", "none", "--sun-altitude", "-5", "--sun-azimuth", "180",
                 "--sun-illuminance", "80000", "--width", "16", "--height", "12"]) == 2
    assert "below the horizon" in capsys.readouterr().err and not out.exists()


def test_verbose_prints_where_the_time_and_memory_went(tmp_path, capsys):
    """--verbose: a table of the stages (load, receivers, occluders, shadow maps, summation, output),
    each with calls, seconds and peak memory, whose own times add up to no more than the run."""
    out = tmp_path / "v.png"
    assert main(["render", "sample_scenes/courtyard", "--out", str(out), "--verbose", *FAST,
                 "--width", "64", "--height", "48"]) == 0
    err = capsys.readouterr().err
    table = err[err.index("where the time went"):].splitlines()[1:]
    assert table[0].split()[:3] == ["stage", "calls", "time"]
    rows = {cells[0]: cells[1:] for cells in (re.split(r"\s{2,}", line.strip()) for line in table[1:])}
    for name in ("load: read mesh file", "load: orient faces", "receivers: camera view (G-buffer)",
                 "occluders: boxes", "light frames: fit", "shadow maps: draw", "visibility bits", "summation",
                 "write image", "whole run"):
        assert name in rows, name
    whole = float(rows.pop("whole run")[0])
    own = sum(float(v[1]) for k, v in rows.items() if not k.startswith("other"))
    assert float(rows["other (imports, set-up)"][0]) >= 0.0
    assert 0.0 < own <= whole * 1.001
    assert int(rows["write image"][0]) == 1 and out.exists()
    # without the flag, no table
    assert main(["plan", "sample_scenes/courtyard", *FAST]) == 0
    assert "where the time went" not in capsys.readouterr().err


def test_progress_without_a_terminal_is_a_line_at_a_steady_interval_with_the_time_left():
    import io

    from app.render_options import ProgressLine

    now = [0.0]
    stream = io.StringIO()          # not a terminal: a log, CI
    progress = ProgressLine("render", stream=stream, clock=lambda: now[0])
    for t, fraction in [(0.0, 0.0), (1.0, 0.001), (4.0, 0.01), (10.0, 0.1), (12.0, 0.11), (25.0, 0.25), (26.0, 0.9),
                        (100.0, 0.99), (101.0, 1.0)]:
        now[0] = t
        progress(fraction, "shadow maps")
    lines = stream.getvalue().splitlines()
    # one line at the start, then one per 10 s whatever the progress (0.1 % in the first 10 s), and the end
    assert [line.split("%")[0].split()[-1] for line in lines] == ["0.0", "10.0", "25.0", "99.0", "100.0"]
    assert "(10.0 s, about 1 min 30 s left)" in lines[1]        # 10 s for 10 %: 90 s to go
    assert "(25.0 s, about 1 min 15 s left)" in lines[2]
    assert lines[-1].endswith("(101.0 s)")


def test_camera_flags_are_in_scene_coordinates_and_units(tmp_path, capsys):
    from app.cli import build_parser
    from app.render_options import settings_from_args
    from render.scene import load_scene
    from sky_models.errors import InputError

    parser, _ = build_parser()
    scene = load_scene("sample_scenes/courtyard/courtyard.obj", up="z", units="ft")
    args = parser.parse_args(["render", "x", "--out", "x.png", "--eye", "100,0,10", "--target", "0,0,0", "--fov", "30"])
    camera = settings_from_args(args, scene).camera
    np.testing.assert_allclose(camera.position, scene.points_to_local(np.array([100.0, 0.0, 10.0])))
    np.testing.assert_allclose(np.array(camera.position) - camera.target, [30.48, 0.0, 3.048], atol=1e-9)
    assert camera.fov_deg == 30
    plan = settings_from_args(parser.parse_args(["render", "x", "--out", "x.png", "--camera", "plan"]), scene).camera
    # --camera scene --fov: the scene's own camera with that field of view, even over a settings file's
    wide = settings_from_args(parser.parse_args(["render", "x", "--out", "x.png", "--camera", "scene", "--fov", "70"]),
                              scene).camera
    np.testing.assert_allclose(wide.position, scene.camera.position)
    assert wide.fov_deg == 70
    assert plan.position[2] > plan.target[2] and np.allclose(plan.position[:2], plan.target[:2])
    for bad, message in ((["--eye", "1,2,3"], "go together"), (["--camera", "plan", "--eye", "1,2,3", "--target", "0,0,0"],
                                                               "not both"), (["--fov", "200"], "--fov")):
        with pytest.raises(InputError, match=message):
            settings_from_args(parser.parse_args(["render", "x", "--out", "x.png", *bad]), scene)
    # end to end: a plan view of the courtyard renders
    assert main(["render", "sample_scenes/courtyard", "--out", str(tmp_path / "plan.png"), "--camera", "plan", *FAST,
                 "--width", "64", "--height", "48"]) == 0
    assert (tmp_path / "plan.png").exists()
    capsys.readouterr()


def test_the_plan_names_every_material_feature_not_simulated(tmp_path, capsys):
    """Glass transmission, textures and patterns, mirrors, and instances left out: each in the
    loader's notes and in the effect plan's skips."""
    (tmp_path / "room.rad").write_text(
        "void plastic m 0 0 5 .5 .5 .5 0 0\nvoid mirror mir 0 0 3 .9 .9 .9\nvoid glass g 0 0 3 .9 .9 .9\n"
        "void brightfunc pat 2 f f.cal 0 0\npat plastic pm 0 0 5 .3 .3 .3 0 0\n"
        "m polygon floor 0 0 12  -5 -5 0 5 -5 0 5 5 0 -5 5 0\nmir polygon w 0 0 12  0 0 0 1 0 0 1 0 2 0 0 2\n"
        "g polygon w2 0 0 12  0 1 0 1 1 0 1 1 2 0 1 2\npm polygon w3 0 0 12  0 2 0 1 2 0 1 2 2 0 2 2\n"
        "void instance sofa 1 sofa.oct 0 0\n")
    assert main(["plan", str(tmp_path / "room.rad"), "--skip-instances", *FAST]) == 0
    captured = capsys.readouterr()
    skips = [line for line in captured.out.splitlines() if "model feature:" in line]
    assert len(skips) == 4
    for words in ("openings (1 glass): no transmission loss", "textures and patterns ignored (brightfunc",
                  "1 mirror", "left out 1 instance (--skip-instances)"):
        assert any(words in line for line in skips), words
        assert words in captured.err                    # and the loader's note
