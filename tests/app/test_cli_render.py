"""`skylight render / probe / plan` end to end: real GL, real files, closed-form expectations."""
from __future__ import annotations

import json
import os

import numpy as np
import pytest

from app.cli import main
from render.output.image_files import read_exr
from sky_models.errors import InputError

OPEN = "sample_scenes/open_ground"
FAST = ["--dtheta", "15", "--dphi", "15", "--shadow-resolution", "256"]


def test_render_exr_has_lux_channel_rgb_and_settings(tmp_path, gl_context):
    out = tmp_path / "view.exr"
    code = main(["render", OPEN, "--out", str(out), "--sky", "uniform", "--luminance", "1000", "--mode", "float",
                 "--width", "64", "--height", "48", *FAST])
    assert code == 0
    illuminance, rgb, settings = read_exr(out)
    assert illuminance.shape == (48, 64) and illuminance.dtype == np.float32 and rgb.shape == (48, 64, 3)
    ground = illuminance[illuminance > 0]
    np.testing.assert_allclose(ground, np.pi * 1000.0, rtol=5e-3)
    assert settings["sky"] == {"model": "uniform", "parameters": {"luminance": 1000.0}}
    assert settings["accuracy"]["mode"] == "float"


def test_render_png_and_settings_file_replay(tmp_path, gl_context):
    from PIL import Image

    from app.settings import Settings

    s = Settings()
    s.display.width, s.display.height = 80, 60
    s.accuracy.dtheta_deg = s.accuracy.dphi_deg = 15.0
    s.accuracy.shadow_resolution = 256
    path = s.save(tmp_path / "s.json")
    out = tmp_path / "view.png"
    assert main(["render", "sample_scenes/courtyard", "--settings", str(path), "--out", str(out)]) == 0
    image = Image.open(out)
    assert image.size[1] > 60 and image.size[0] > 80  # the legend on the right, the caption below
    assert json.loads(image.text["skylight_settings"])["accuracy"]["dtheta_deg"] == 15.0
    # --no-caption: the same view and legend, without the band; the band leaves them unchanged
    bare = tmp_path / "bare.png"
    assert main(["render", "sample_scenes/courtyard", "--settings", str(path), "--out", str(bare), "--no-caption"]) == 0
    with Image.open(bare) as plain:   # (the band is at least CAPTION_MIN_WIDTH wide: the view is padded)
        assert plain.size[1] == 60 and 80 < plain.size[0] <= image.size[0] and plain.text["skylight_caption"] == ""
        np.testing.assert_array_equal(np.asarray(image)[:60, :plain.size[0]], np.asarray(plain))


def test_an_exported_view_replays_as_a_settings_file(tmp_path, gl_context):
    """A PNG or EXR written by `render` carries its settings: `--settings VIEW.png` renders the same
    image; a PNG without them, or a binary file, is refused with its name."""
    from PIL import Image

    from app.settings import Settings

    first, again, exr = tmp_path / "first.png", tmp_path / "again.png", tmp_path / "first.exr"
    assert main(["render", OPEN, "--out", str(first), "--sky", "cie", "--cie-type", "12", "--sun-altitude", "40",
                 "--sun-azimuth", "135", "--width", "64", "--height", "48", *FAST]) == 0
    assert main(["render", OPEN, "--out", str(exr), "--settings", str(first)]) == 0
    assert main(["render", OPEN, "--out", str(again), "--settings", str(exr)]) == 0
    with Image.open(first) as a, Image.open(again) as b:
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    loaded = Settings.load(exr)
    assert loaded.sky.parameters["cie_type"] == 12 and loaded.sun.azimuth_deg == 135.0
    assert loaded.accuracy.dtheta_deg == 15.0
    plain = tmp_path / "plain.png"
    Image.new("RGB", (4, 4)).save(plain)
    with pytest.raises(InputError, match=f"{plain} holds no Skylight settings"):
        Settings.load(plain)
    renamed = tmp_path / "view.dat"                       # a view by its bytes, whatever its name
    renamed.write_bytes(first.read_bytes())
    assert Settings.load(renamed).sun.azimuth_deg == 135.0
    binary = tmp_path / "noise.json"
    binary.write_bytes(bytes(range(128, 256)))
    with pytest.raises(InputError, match="not a settings file"):
        Settings.load(binary)


def test_png_caption_names_the_sky_sun_time_and_accuracy(tmp_path, gl_context):
    """The band under an exported view says what it shows: the scene, the scale, the sky with its
    parameters, the sun's position with the place and time it came from, the mode and Δ."""
    from PIL import Image

    out = tmp_path / "view.png"
    assert main(["render", "sample_scenes/courtyard", "--out", str(out), "--sky", "cie", "--cie-type", "12",
                 "--time", "2026-06-21T15:00+02:00", "--latitude", "48.1", "--longitude", "11.6",
                 "--sun-illuminance", "80000", "--log", "--width", "320", "--height", "240", "--mode", "bits",
                 "--dtheta", "10", "--dphi", "15", "--shadow-resolution", "256"]) == 0
    with Image.open(out) as image:
        lines = image.text["skylight_caption"].splitlines()
        band = np.asarray(image.convert("RGB"))[240:]
    assert lines[0] == "courtyard: illuminance [lx], logarithmic scale"
    assert lines[1].startswith("sky: cie (cie_type 12")
    assert "at 2026-06-21T15:00+02:00, latitude 48.1000°, longitude 11.6000°" in lines[2]
    assert lines[2].endswith("; direct sun drawn, direct normal illuminance 80000 lx")
    assert lines[3].startswith("accumulation: bits (8 slices of 2 bits), sky elements Δθ\u00a010° × Δφ\u00a015°")
    assert band.shape[0] >= 4 * 12 and np.any(band != band[0, 0])     # four lines of 12-px text, drawn


def _caption(path) -> list[str]:
    from PIL import Image

    with Image.open(path) as image:
        return image.text["skylight_caption"].splitlines()


def test_png_caption_of_a_sun_alone_a_sun_below_the_horizon_and_a_sky_that_follows_the_sun(tmp_path):
    """No sky: the sun's strength is the picture's only light, and no sky elements are named; a sun
    given below the horizon is said not drawn; a Preetham sky's sun sets its pattern but draws no
    direct light."""
    out = tmp_path / "v.png"
    small = ["--width", "64", "--height", "48", "--dtheta", "15", "--dphi", "15", "--shadow-resolution", "256"]
    assert main(["render", OPEN, "--out", str(out), "--sky", "none", "--sun-illuminance", "80000",
                 "--sun-altitude", "30", "--sun-azimuth", "200", *small]) == 0
    lines = _caption(out)
    assert lines[1] == "sky: none (direct sun only)"
    assert lines[2] == ("sun: altitude 30.00°, azimuth 200.00° (clockwise from north); direct sun drawn, "
                        "direct normal illuminance 80000 lx")
    assert "sky elements" not in lines[3]
    assert main(["render", OPEN, "--out", str(out), "--sky", "uniform", "--sun-illuminance", "80000",
                 "--sun-altitude", "-5", "--sun-azimuth", "200", *small]) == 0
    assert _caption(out)[2].endswith("altitude -5.00°, azimuth 200.00° (clockwise from north); below the horizon: "
                                     "no direct sun")
    assert main(["render", OPEN, "--out", str(out), "--sky", "preetham", "--turbidity", "3",
                 "--time", "2026-12-21T12:00", *small]) == 0                    # the scene's [site]: Sydney
    line = _caption(out)[2]
    assert "at 2026-12-21T12:00:00+11:00, latitude -33.8688°, longitude 151.2093°" in line
    assert line.endswith("; no direct sun")


def test_render_reports_how_many_pairs_read_a_shadow_map(tmp_path, capsys, gl_context):
    """The courtyard's roofs and most of its ground see no occluder at most elements' heights: the
    command says how many receiver × element pairs the visibility pass tested, fewer than all."""
    import re

    from app.settings import Settings

    s = Settings()
    s.display.width, s.display.height = 64, 48
    s.accuracy.dtheta_deg = s.accuracy.dphi_deg = 10.0
    s.accuracy.shadow_resolution = 256
    path = s.save(tmp_path / "s.json")
    assert main(["render", "sample_scenes/courtyard", "--settings", str(path), "--out", str(tmp_path / "v.png")]) == 0
    line = next(l for l in capsys.readouterr().out.splitlines() if l.startswith("visibility:"))
    read, pairs = (int(x.replace(",", "")) for x in re.match(r"visibility: ([\d,]+) of ([\d,]+) ", line).groups())
    assert 0 < read < pairs


def test_render_to_unwritable_path_fails_cleanly(tmp_path, capsys, gl_context):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    code = main(["render", OPEN, "--out", str(blocker / "view.png"), *FAST])
    assert code == 2
    assert "skylight: error:" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="needs Linux's /proc")
@pytest.mark.parametrize("command", ["render", "probe"])
def test_a_filesystem_that_takes_no_files_is_refused_before_rendering(tmp_path, capsys, command):
    """/proc exists and root may 'write' it by the permission bits, but no file can be created
    there: refused at once (no plan printed: nothing was rendered), nothing left behind."""
    points = tmp_path / "p.csv"
    points.write_text("x,y,z,nx,ny,nz\n0,0,0.01,0,0,1\n")
    target = "/proc/skylight-test.png" if command == "render" else "/proc/skylight-test.csv"
    extra = [] if command == "render" else ["--points", str(points)]
    assert main([command, OPEN, *extra, "--out", target, "--sky", "uniform", *FAST]) == 2
    err = capsys.readouterr().err
    assert f"cannot write {target}: directory /proc takes no new files" in err and "Effect plan" not in err
    assert not os.path.exists(target)


def test_probe_csv_uniform_sky_and_sun_only(tmp_path, gl_context):
    points = tmp_path / "p.csv"
    points.write_text("x,y,z,nx,ny,nz\n0,0,0.01,0,0,1\n5,5,1.0,1,0,0\n")
    out = tmp_path / "out.csv"
    assert main(["probe", OPEN, "--points", str(points), "--out", str(out), "--sky", "uniform",
                 "--luminance", "1000", "--no-sun", *FAST]) == 0
    rows = np.genfromtxt(out, delimiter=",", names=True)
    np.testing.assert_allclose(rows["illuminance_lx"], [np.pi * 1000, np.pi * 1000 / 2], rtol=5e-3)
    # The sun alone: E = E_dn · max(0, n·s) on open ground (Lambert's cosine law).
    assert main(["probe", OPEN, "--points", str(points), "--out", str(out), "--sky", "none",
                 "--sun-altitude", "30", "--sun-azimuth", "90", "--sun-illuminance", "80000"]) == 0
    rows = np.genfromtxt(out, delimiter=",", names=True)
    np.testing.assert_allclose(rows["illuminance_lx"], [80000 * 0.5, 80000 * np.cos(np.radians(30))], rtol=1e-4)


def test_probe_reads_a_radiance_points_file(tmp_path, gl_context):
    """A .pts grid as rtrace reads it (x y z dx dy dz, no header): uniform sky on open ground,
    E = π L facing up and π L / 2 on a vertical face."""
    points = tmp_path / "grid.pts"
    points.write_text("0 0 0.01 0 0 1\n5 5 1.0 1 0 0\n")
    out = tmp_path / "out.csv"
    assert main(["probe", OPEN, "--points", str(points), "--out", str(out), "--sky", "uniform",
                 "--luminance", "1000", "--no-sun", *FAST]) == 0
    rows = np.genfromtxt(out, delimiter=",", names=True, dtype=None, encoding="utf-8")
    assert rows.dtype.names == ("x", "y", "z", "nx", "ny", "nz", "illuminance_lx", "method", "error_bound_lx")
    np.testing.assert_allclose(rows["illuminance_lx"], [np.pi * 1000, np.pi * 1000 / 2], rtol=5e-3)


@pytest.mark.parametrize("body, where", [
    ("x,y,z,nx,ny\n0,0,0,0,0,1\n", "nz"),
    ("x,y,z,nx,ny,nz\n0,0,zero,0,0,1\n", "p.csv:2:"),
    ("x,y,z,nx,ny,nz\n0,0,0,0,0,1\n0,0,0,0,0,0\n", "p.csv:3:"),
])
def test_probe_refuses_malformed_points(tmp_path, capsys, body, where):
    points = tmp_path / "p.csv"
    points.write_text(body)
    assert main(["probe", OPEN, "--points", str(points), "--sky", "uniform", *FAST]) == 2
    err = capsys.readouterr().err
    assert "skylight: error:" in err and where in err


def test_plan_prints_passes_and_skips(capsys, gl_context):
    assert main(["plan", OPEN, "--sky", "uniform", *FAST]) == 0
    out = capsys.readouterr().out
    assert "no geometry can block" in out and "shadow map" in out
    assert main(["plan", "sample_scenes/courtyard", "--sky", "cie", "--cie-type", "12",
                 "--sun-altitude", "40", "--sun-azimuth", "200", "--sun-illuminance", "70000", *FAST]) == 0
    out = capsys.readouterr().out
    assert "sky elements some occluder can block" in out and "direct sun" in out
    # a Perez sky by angles alone takes 21 June for its extraterrestrial irradiance, and says so
    perez = ["plan", OPEN, "--sky", "perez", "--dhi", "120", "--dni", "700", "--sun-altitude", "40",
             "--sun-azimuth", "200", *FAST]
    assert main(perez) == 0
    out, err = capsys.readouterr()
    assert err.count("without --day-of-year (or --time): day 172") == 1
    # what the model made of its inputs, with units: ε = ((820/120) + κZ³)/(1 + κZ³) = 4.448 (Perez 1990
    # eq. 1, κ = 1.041, Z = 50° = 0.873 rad)
    assert "sky: perez (dhi 120 W/m², dni 700 W/m², day_of_year 172)" in out
    assert "derived: epsilon 4.4" in out and " lm/W" in out and "diffuse_illuminance 1" in out
    assert main([*perez, "--day-of-year", "355"]) == 0
    assert "day-of-year" not in capsys.readouterr().err


def test_naive8_that_loses_everything_says_so(tmp_path, capsys, gl_context):
    """At 3° (3600 elements) every naive8 term is under half a unit: 0 lx, and a warning saying why."""
    assert main(["render", OPEN, "--out", str(tmp_path / "n8.png"), "--sky", "uniform", "--mode", "naive8",
                 "--dtheta", "3", "--dphi", "3", "--width", "32", "--height", "24"]) == 0
    out = capsys.readouterr().out
    assert "illuminance: min 0.0 lx, median 0.0 lx, max 0.0 lx" in out
    assert "warning: naive8 with 3600 elements: every contribution is under half an 8-bit unit" in out
    assert "the result is 0 lx: all the light is lost" in out


def test_ctrl_c_stops_a_render_cleanly(tmp_path):
    """SIGINT during a long render: exit 130, one 'cancelled' line, no file (not even a temporary)."""
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "view.exr"
    proc = subprocess.Popen([sys.executable, "-m", "app", "render", "sample_scenes/courtyard", "--out", str(out),
                             "--sky", "uniform", "--dtheta", "2", "--dphi", "2", "--width", "256", "--height", "192"],
                            stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True,
                            # as from a terminal: a shell's background job (CI's, say) ignores SIGINT
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 60
    progress = ""
    while time.time() < deadline:  # wait for the progress line: the render has started
        line = proc.stderr.readline()
        progress += line
        if "shadow maps" in line or not line:
            break
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, progress + err
    assert "skylight: cancelled" in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("sky", ["cie", "cie-overcast"])
def test_zenith_luminance_and_diffuse_illuminance_together_are_refused(tmp_path, capsys, sky):
    points = tmp_path / "p.csv"
    points.write_text("x,y,z,nx,ny,nz\n0,0,0.01,0,0,1\n")
    assert main(["probe", OPEN, "--points", str(points), "--sky", sky, "--zenith-luminance", "3000",
                 "--diffuse-illuminance", "5000"]) == 2
    assert "give --zenith-luminance or --diffuse-illuminance, not both" in capsys.readouterr().err


def test_probe_refines_partly_seen_elements_unless_told_not_to(tmp_path, capsys, gl_context):
    """A point in the court sees the wall tops cut through elements: they are refined two levels deep
    by default (plan line), one with --refine-levels 1, and --no-refine keeps them whole; the
    answers differ by less than the element size makes; a bad level count is refused."""
    points = tmp_path / "p.csv"
    points.write_text("x,y,z,nx,ny,nz\n0,0,0.8,0,0,1\n0,-9.99,3,0,1,0\n")
    common = ["probe", "sample_scenes/courtyard", "--points", str(points), "--sky", "cie-overcast",
              "--dtheta", "10", "--dphi", "10", "--mode", "float", "--point-method", "elements"]
    values = {}
    for label, flags in (("two", []), ("one", ["--refine-levels", "1"]), ("none", ["--no-refine"])):
        assert main([*common, *flags]) == 0
        captured = capsys.readouterr()
        assert ("edge refinement: shadow maps of children" in captured.err) == (label != "none")
        assert ("edge refinement: off" in captured.err) == (label == "none")
        assert ("2 levels deep" in captured.err) == (label == "two")
        values[label] = np.array([float(line.split(",")[-3]) for line in captured.out.splitlines()[1:]])  # illuminance_lx
    assert np.all(values["none"] > 0) and not np.allclose(values["one"], values["none"])
    assert not np.allclose(values["two"], values["one"])
    np.testing.assert_allclose(values["one"], values["none"], rtol=0.1)
    np.testing.assert_allclose(values["two"], values["one"], rtol=0.05)
    for flags, message in ((["--refine-levels", "4"], "--refine-levels: must be 0 to 3, got 4"),
                           (["--refine-levels", "1", "--no-refine"], "not allowed with argument")):
        with pytest.raises(SystemExit) as exit_info:
            main([*common, *flags])
        assert exit_info.value.code == 2 and message in capsys.readouterr().err
    # a settings file's levels stand (the GUI's Accuracy panel writes them); the flag overrides them
    from app.settings import Settings

    settings = Settings()
    settings.accuracy.refine_levels = 0
    path = settings.save(tmp_path / "s.json")
    for flags, refined in (([], False), (["--refine-levels", "1"], True)):
        assert main([*common, "--settings", str(path), *flags]) == 0
        assert ("edge refinement: shadow maps of children" in capsys.readouterr().err) == refined


def test_a_weather_files_place_and_hour_are_the_suns_and_a_far_site_is_noted(tmp_path, capsys, gl_context):
    """--weather sets the sun from the file's place at the middle of the hour (what pvlib's SPA gives
    there), records that place and time in the settings and the caption, and notes that the file's
    place is far from the scene's [site] (the house stands in Copenhagen, the file is Colorado's)."""
    import pvlib
    from PIL import Image

    from app.settings import Settings

    out = tmp_path / "epw.png"
    assert main(["render", "sample_scenes/house", "--sky", "perez", "--weather", "tests/data/tiny_site.epw",
                 "--date", "06-21", "--hour", "13", "--out", str(out), "--width", "64", "--height", "48", *FAST]) == 0
    err = capsys.readouterr().err
    assert err.count("note: the place of the weather file tiny_site.epw (latitude 39.7420°, longitude -105.1790°)") == 1
    assert "km from the scene's [site] (latitude 55.6761°" in err and "the sun and the sky stand as they do there" in err
    sun = Settings.load(out).sun
    assert (sun.source, sun.latitude_deg, sun.longitude_deg, sun.elevation_m, sun.local_time) == \
        ("site", 39.742, -105.179, 1829.0, "2001-06-21T12:30:00-07:00")
    import pandas as pd

    spa = pvlib.solarposition.get_solarposition(pd.DatetimeIndex([pd.Timestamp("2001-06-21T12:30:00-07:00")]),
                                                39.742, -105.179, altitude=1829.0)
    assert sun.altitude_deg == pytest.approx(90.0 - float(spa["apparent_zenith"].iloc[0]), abs=0.01)
    assert sun.azimuth_deg == pytest.approx(float(spa["azimuth"].iloc[0]), abs=0.01)
    with Image.open(out) as image:
        assert "at 2001-06-21T12:30:00-07:00, latitude 39.7420°, longitude -105.1790°" in image.text["skylight_caption"]


def test_probes_inside_a_block_or_below_the_ground_are_noted(tmp_path, capsys, gl_context):
    """The courtyard's ring of blocks spans 10 m ≤ |x|, |y| ≤ 20 m, 10 m tall, on ground at z = 0:
    a probe in a block's body and one under the ground read 0 lx and are named; probes on the
    block's outer and inner faces (normals outwards) and on the ground are not."""
    points = tmp_path / "p.csv"
    points.write_text("x,y,z,nx,ny,nz\n"
                      "15,0,5,0,0,1\n"       # 1: inside the east block
                      "20,0,5,1,0,0\n"       # 2: on its outer face
                      "10,0,5,-1,0,0\n"      # 3: on its inner face, towards the court
                      "0,30,-1,0,0,1\n"      # 4: a metre under the ground
                      "0,30,0.01,0,0,1\n"    # 5: on the ground
                      "0,30,0,0,0,-1\n"      # 6: on the ground, facing down (0 lx, but not buried)
                      "0,100,-1,0,0,1\n")    # 7: a metre low, 20 m beyond the 160 m ground plane's edge
    out = tmp_path / "out.csv"
    assert main(["probe", "sample_scenes/courtyard", "--points", str(points), "--out", str(out), "--sky", "uniform",
                 "--luminance", "1000", *FAST]) == 0
    err = capsys.readouterr().err
    assert "probe: note: 2 of 7 probes lie inside a closed solid or under the ground (probes 1, 4, in file order)" in err
    rows = np.genfromtxt(out, delimiter=",", names=True)["illuminance_lx"]
    assert rows[0] == 0.0 and rows[3] == 0.0 and rows[5] == 0.0 and np.all(rows[[1, 2, 4, 6]] > 100.0)


def test_probe_prints_the_loaders_notes_and_says_when_a_given_sun_is_not_drawn(tmp_path, capsys, gl_context):
    """A bare glTF's defaults (up axis, units) and what the loader changed are on stderr, named
    by scene; a CIE sky with a sun position but no direct normal illuminance says the sun is left
    out (the CIE general sky defines none), and says nothing once --sun-illuminance is given."""
    from tests.support.meshes import write_gltf

    ground = np.array([[-20, 0, -20], [20, 0, -20], [20, 0, 20], [-20, 0, 20], [0, 0, 0]], float)  # y up
    faces = np.array([[0, 2, 1], [0, 3, 2], [0, 4, 4]])                                              # one degenerate
    mesh = write_gltf(tmp_path / "plain.gltf", [("ground", ground, faces)])
    points = tmp_path / "p.csv"
    points.write_text("x,y,z,nx,ny,nz\n1,0.01,1,0,1,0\n")
    sky = ["--sky", "cie", "--cie-type", "12", "--zenith-luminance", "3000", "--sun-altitude", "35",
           "--sun-azimuth", "135", *FAST]
    assert main(["probe", str(mesh), "--points", str(points), *sky]) == 0
    err = capsys.readouterr().err
    assert "probe: note: plain: up axis y (glTF default)" in err
    assert "probe: note: plain: units m (default for a bare mesh)" in err
    assert "probe: note: plain: dropped 1 zero-area face(s)" in err
    assert "no direct sun is computed" in err and "--sun-illuminance" in err
    assert main(["probe", str(mesh), "--points", str(points), *sky, "--sun-illuminance", "70000"]) == 0
    assert "no direct sun is computed" not in capsys.readouterr().err
    # A direct normal illuminance of 0 (an overcast weather hour) is a sun with no light, not a missing one.
    assert main(["probe", str(mesh), "--points", str(points), *sky, "--sun-illuminance", "0"]) == 0
    err = capsys.readouterr().err
    assert "no direct sun is computed" not in err and "direct normal illuminance is 0 lx" in err
    # render and grid print the same notes.
    assert main(["render", str(mesh), "--out", str(tmp_path / "r.png"), *sky]) == 0
    captured = capsys.readouterr()   # render prints its plan and accuracy notes on stdout
    assert "render: note: plain: up axis y (glTF default)" in captured.err
    assert "no direct sun is computed" in captured.out
    assert main(["grid", str(mesh), "--spacing", "10", "--no-picture", "--out", str(tmp_path / "g"), *sky]) == 0
    err = capsys.readouterr().err
    assert "grid: note: plain: up axis y (glTF default)" in err and "grid: note: the sun's position is given" in err
