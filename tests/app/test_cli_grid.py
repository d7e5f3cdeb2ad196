"""``skylight grid`` and ``skylight df`` end to end: real GL, real files, clear errors."""
from __future__ import annotations

import csv
import re

import numpy as np
import pytest

from app.cli import main

SAMPLES = "sample_scenes"


#: A 15° × 15° sky and float summation at 512² shadow maps: fast.
COARSE = ["--dtheta", "15", "--dphi", "15", "--mode", "float", "--shadow-resolution", "512"]


def _read_csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_df_on_open_ground_is_100_percent(gl_context, tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(["df", f"{SAMPLES}/open_ground/scene.toml", "--plane", "0.8", "--spacing", "50",
               *COARSE, "--out", str(out)])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    assert "daylight factor (sky component only: no reflected light) [%]" in captured.out
    assert "100.00%" in captured.out and "share >= 2.00%" in captured.out
    rows = _read_csv(out / "df.csv")
    assert len(rows) == 16
    np.testing.assert_allclose([float(r["df_sky_component_pct"]) for r in rows], 100.0, rtol=5e-3)
    np.testing.assert_allclose([float(r["z"]) for r in rows], 0.8)
    assert sorted(p.name for p in out.iterdir()) == ["df.csv", "df.png", "df.vtp"]
    assert "Effect plan" in captured.err  # the plan is shown
    assert "a daylight factor is defined" not in captured.err   # under its own sky: no note
    assert "sky: cie-overcast (diffuse_illuminance 10000 lx), Δθ" in captured.out  # the DF's sky by default
    from PIL import Image

    with Image.open(out / "df.png") as picture:             # the caption under the picture says what it shows
        lines = picture.text["skylight_caption"].splitlines()
        height = picture.size[1]
    assert lines[0].startswith("open_ground: 16 sensors, work plane 0.8")
    assert lines[1].startswith("sky: cie-overcast (diffuse_illuminance 10000 lx), Δθ")
    assert lines[2] == "no direct sun" and lines[3].startswith("accumulation: ")
    assert height > 900                                      # the 1200 × 900 picture and the band under it


def test_grid_picture_caption_gives_the_sun_a_sky_follows_with_its_time_and_place(gl_context, tmp_path):
    """A CIE type 12 sky at a given time without a direct sun: the caption gives the sun's position,
    time and place (the scene's [site]), and says no direct sun was drawn; with --sun-illuminance it
    was, at that illuminance."""
    from PIL import Image

    for extra, ending in (([], "; no direct sun"),
                          (["--sun-illuminance", "70000"], "; direct sun drawn, direct normal illuminance 70000 lx")):
        out = tmp_path / f"g{len(extra)}"
        assert main(["grid", f"{SAMPLES}/open_ground/scene.toml", "--plane", "0.8", "--spacing", "50", *COARSE,
                     "--sky", "cie", "--cie-type", "12", "--time", "2026-12-21T12:00", *extra, "--out", str(out)]) == 0
        with Image.open(out / "grid.png") as picture:
            line = picture.text["skylight_caption"].splitlines()[2]
        assert line.startswith("sun: altitude ") and "at 2026-12-21T12:00:00+11:00, latitude -33.8688°" in line
        assert line.endswith(ending), line


def test_grid_files_agree_and_read_back(gl_context, tmp_path, capsys):
    import pyvista as pv

    out = tmp_path / "g"
    rc = main(["grid", f"{SAMPLES}/courtyard/scene.toml", "--plane", "0.8", "--spacing", "5", *COARSE,
               "--sky", "cie", "--cie-type", "1",
               "--target", "100", "--surfaces", "--no-picture", "--out", str(out)])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    assert " lx" in captured.out and "uniformity (min/mean)" in captured.out
    rows = _read_csv(out / "grid.csv")
    mesh = pv.read(out / "grid.vtp")
    assert mesh.n_points == len(rows) == 16  # 40 m footprint at 5 m: 8 × 8, the courtyard's 4 × 4 kept
    np.testing.assert_allclose(mesh.points, [[float(r[c]) for c in "xyz"] for r in rows], atol=1e-6)
    np.testing.assert_allclose(mesh.point_data["illuminance_lx"], [float(r["illuminance_lx"]) for r in rows],
                               rtol=1e-6, atol=1e-6)
    assert pv.read(out / "surfaces.vtp").n_cells > 0
    assert not (out / "grid.png").exists()


@pytest.mark.parametrize("flags, message", [
    (["--spacing", "0"], "spacing must be > 0 m, got 0 m"),
    (["--spacing", "2", "--plane", "50"], "plane at 50 m is above the model's top at 10 m"),
    (["--spacing", "2", "--face", "glass"], "no face 'glass' in scene 'courtyard'"),
    (["--spacing", "2", "--face", "9999"], "no face 9999 in scene 'courtyard'"),
    (["--spacing", "2", "--facade", "3", "--plane", "1"], "--plane does not apply to a facade grid"),
])
def test_bad_grid_parameters_give_clear_errors(tmp_path, capsys, flags, message):
    rc = main(["df", f"{SAMPLES}/courtyard/scene.toml", *flags, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("skylight: error: ") and message in err
    assert not (tmp_path / "o").exists() or list((tmp_path / "o").iterdir()) == []


def test_grid_under_a_uniform_sky_on_open_ground_is_pi_L(gl_context, tmp_path, capsys):
    out = tmp_path / "u"
    rc = main(["grid", f"{SAMPLES}/open_ground/scene.toml", "--plane", "1", "--spacing", "100", "--sky", "uniform",
               "--luminance", "1000", *COARSE, "--target", "3000", "--no-picture", "--out", str(out)])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    rows = _read_csv(out / "grid.csv")
    assert len(rows) == 4
    np.testing.assert_allclose([float(r["illuminance_lx"]) for r in rows], np.pi * 1000.0, rtol=5e-3)
    assert "share >= 3000.0 lx" in captured.out and "100.0 %" in captured.out


def _settings_file(path, model, parameters, **sun):
    from app.settings import Settings

    s = Settings()
    s.sky.model, s.sky.parameters = model, dict(parameters)
    for k, v in sun.items():
        setattr(s.sun, k, v)
    s.accuracy.dtheta_deg = s.accuracy.dphi_deg = 45.0  # overridden by the COARSE flags below
    s.save(path)
    return path


def test_df_takes_the_overcast_sky_not_the_settings_files(gl_context, tmp_path, capsys):
    """A settings file's sky is the GUI view's: df takes the CIE overcast sky (as the GUI's Analysis
    panel does), the file's accuracy, and says so."""
    settings = _settings_file(tmp_path / "uniform.json", "uniform", {"luminance": 1000.0})
    out = tmp_path / "o"
    rc = main(["df", f"{SAMPLES}/open_ground/scene.toml", "--plane", "0.8", "--spacing", "50", *COARSE,
               "--settings", str(settings), "--no-picture", "--out", str(out)])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    assert "sky: cie-overcast (" in captured.out and "Δθ 15°" in captured.out  # the overcast sky, the flags' Δ
    assert "takes the CIE standard overcast sky, not the settings file's 'uniform' sky" in captured.err
    np.testing.assert_allclose([float(r["df_sky_component_pct"]) for r in _read_csv(out / "df.csv")], 100.0,
                               rtol=5e-3)
    sky_e = [float(r["illuminance_lx"]) for r in _read_csv(out / "df.csv")]
    np.testing.assert_allclose(sky_e, 10000.0, rtol=5e-3)   # the overcast sky's 10 klx, not the file's π·1000 lx


def test_df_under_another_sky_needs_sky_flags(gl_context, tmp_path, capsys):
    settings = _settings_file(tmp_path / "cie12.json", "cie", {"cie_type": 12, "diffuse_illuminance": 10000.0},
                              source="angles", altitude_deg=40.0, azimuth_deg=135.0)
    common = ["df", f"{SAMPLES}/courtyard/scene.toml", "--plane", "0.8", "--spacing", "5", *COARSE, "--no-picture"]
    cie12 = ["--sky", "cie", "--cie-type", "12", "--diffuse-illuminance", "10000", "--sun-altitude", "40",
             "--sun-azimuth", "135"]
    assert main([*common, "--settings", str(settings), "--out", str(tmp_path / "file")]) == 0
    assert main([*common, "--out", str(tmp_path / "overcast")]) == 0
    assert main([*common, *cie12, "--out", str(tmp_path / "flags")]) == 0
    assert main([*common, "--settings", str(settings), *cie12, "--out", str(tmp_path / "file_flags")]) == 0
    err = capsys.readouterr().err
    assert "df: note: a daylight factor is defined under the CIE standard overcast sky (--sky cie-overcast, or " \
           "CIE S 011 type 1); under cie (cie_type 12, diffuse_illuminance 10000 lx) these are" in err
    df = {name: [float(r["df_sky_component_pct"]) for r in _read_csv(tmp_path / name / "df.csv")]
          for name in ("file", "overcast", "flags", "file_flags")}
    assert len(df["file"]) == 16
    np.testing.assert_allclose(df["file"], df["overcast"], rtol=1e-6)      # the file's sky is not taken
    np.testing.assert_allclose(df["file_flags"], df["flags"], rtol=1e-6)   # the flags' sky is
    assert not np.allclose(df["flags"], df["overcast"], rtol=1e-2)         # and it is another sky


def test_grid_needs_a_sky_or_a_settings_file(tmp_path, capsys):
    rc = main(["grid", f"{SAMPLES}/open_ground/scene.toml", "--spacing", "50", "--out", str(tmp_path / "o")])
    assert rc == 2 and "--settings FILE" in capsys.readouterr().err


def test_grid_sun_needs_a_position_and_time_alone_uses_the_scene_site(gl_context, tmp_path, capsys):
    """A --sun-illuminance without a position is refused (it was dropped unsaid); --time alone
    takes the place from the scene's [site] (the house's, Copenhagen), as render and probe do."""
    common = ["grid", f"{SAMPLES}/house", "--plane", "0.8", "--spacing", "3", *COARSE, "--no-refine", "--no-picture"]
    assert main([*common, "--sky", "cie", "--cie-type", "1", "--diffuse-illuminance", "10000",
                 "--sun-illuminance", "80000", "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err
    assert "--sun-illuminance" in err and "needs a sun position" in err
    assert not (tmp_path / "a").exists()
    assert main([*common, "--sky", "cie", "--cie-type", "12", "--diffuse-illuminance", "10000",
                 "--time", "2026-06-21T12:00", "--out", str(tmp_path / "b")]) == 0
    capsys.readouterr()
    assert len(_read_csv(tmp_path / "b" / "grid.csv")) > 0


@pytest.mark.slow
def test_df_in_the_house_keeps_only_the_room(gl_context, tmp_path, capsys):
    out = tmp_path / "h"
    rc = main(["df", f"{SAMPLES}/house/scene.toml", "--plane", "0.8", "--spacing", "0.5", *COARSE,
               "--no-picture", "--out", str(out)])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    assert "24 on a wall (within 1 mm) dropped" in captured.err   # x = ±4: the walls' outer faces
    assert "df: dropped 15 sensors inside walls" in captured.err
    assert "dropped 34 sensors with open sky above or outside the walls (outdoors)" in captured.err
    assert "sun: a daylight factor is the sky's alone: no sun pass" in captured.err
    rows = _read_csv(out / "df.csv")
    assert len(rows) == 165
    xy = np.array([[float(r["x"]), float(r["y"])] for r in rows])
    assert np.all(np.abs(xy[:, 0]) < 3.75) and np.all(np.abs(xy[:, 1]) < 2.75)  # inside the walls
    df = np.array([float(r["df_sky_component_pct"]) for r in rows])
    # the brightest sensor is 0.25 m from the unglazed east window; outdoors it would be ~50 %
    assert df.max() < 25.0 and np.median(df) < 5.0
    rc = main(["df", f"{SAMPLES}/house/scene.toml", "--plane", "0.8", "--spacing", "0.5", *COARSE,
               "--no-picture", "--include-outdoor", "--out", str(tmp_path / "all")])
    assert rc == 0 and len(_read_csv(tmp_path / "all" / "df.csv")) == 214  # every sensor kept but the 24 on a wall


def test_grid_facade_walls_in_several_planes_and_list_faces(gl_context, tmp_path, capsys):
    """The street canyon's walls facing E: the street's west facade and the back of the east row,
    two planes in one grid, every sensor facing east, none in the dark (both see open sky)."""
    rc = main(["grid", f"{SAMPLES}/street_canyon", "--facade", "walls:E", "--spacing", "6", "--sky", "uniform",
               "--luminance", "1000", "--dtheta", "10", "--dphi", "10", "--no-picture", "--no-refine",
               "--out", str(tmp_path / "g")])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    assert "2 planar polygons" in captured.err and "NaN" not in captured.err
    rows = _read_csv(tmp_path / "g" / "grid.csv")
    assert {(float(r["nx"]), float(r["ny"]), float(r["nz"])) for r in rows} == {(1.0, 0.0, 0.0)}
    assert len({r["x"] for r in rows}) == 2
    lux = np.array([float(r["illuminance_lx"]) for r in rows])
    assert np.all(lux > 0.05 * np.pi * 1000.0) and np.all(lux < 0.5 * np.pi * 1000.0 + 1.0)  # a vertical facade sees at most half
    rc = main(["grid", f"{SAMPLES}/house", "--list-faces"])
    captured = capsys.readouterr()
    assert rc == 0 and "planar polygons in" in captured.out and "  walls: " in captured.out and "facing S (azimuth 180°)" in captured.out
    rc = main(["grid", f"{SAMPLES}/house", "--sky", "cie", "--out", str(tmp_path / "x")])
    assert rc == 2 and "--spacing" in capsys.readouterr().err


def test_grid_notes_outdoor_sensors(gl_context, tmp_path, capsys):
    rc = main(["grid", f"{SAMPLES}/house/scene.toml", "--spacing", "1", "--sky", "cie", "--cie-type", "1", *COARSE,
               "--no-picture", "--out", str(tmp_path / "g")])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    assert "sensors are outdoors" in captured.err and "they are kept" in captured.err


def test_analysis_commands_default_to_two_degree_elements(gl_context, tmp_path, capsys):
    """probe, grid and df use Δ = 2° unless told otherwise; a settings file's Δ stands (probe and
    plan --points with per-element maps, whose plan counts the elements)."""
    from app.settings import Settings

    points = tmp_path / "p.csv"
    points.write_text("x,y,z,nx,ny,nz\n0,0,0.8,0,0,1\n")
    assert main(["df", f"{SAMPLES}/open_ground/scene.toml", "--plane", "0.8", "--spacing", "50", "--no-picture"]) == 0
    assert "Δθ 2° × Δφ 2°" in capsys.readouterr().out
    elements = re.compile(r"^\s*(\d+)\s+shadow map: no geometry can block", re.M)  # the plan's line
    assert main(["probe", f"{SAMPLES}/open_ground/scene.toml", "--points", str(points), "--sky", "uniform",
                 "--point-method", "elements"]) == 0
    assert elements.search(capsys.readouterr().err)[1] == "8100"  # 90/2 × 360/2 elements
    assert main(["plan", f"{SAMPLES}/open_ground/scene.toml", "--points", str(points), "--sky", "uniform",
                 "--point-method", "elements"]) == 0
    planned = capsys.readouterr().out
    assert elements.search(planned)[1] == "8100"  # the plan of that probe request
    assert re.search(r"^\s*2\s+edge refinement: levels", planned, re.M)  # and its refinement, two levels
    assert main(["plan", f"{SAMPLES}/open_ground/scene.toml", "--sky", "uniform", "--no-refine"]) == 2
    assert "plan a probe request: give --points" in capsys.readouterr().err
    assert main(["probe", f"{SAMPLES}/open_ground/scene.toml", "--points", str(points), "--sky", "uniform",
                 "--dtheta", "10", "--dphi", "10", "--point-method", "elements"]) == 0
    assert elements.search(capsys.readouterr().err)[1] == "324"
    settings = tmp_path / "s.json"
    Settings().save(settings)  # the GUI's defaults: 5°
    assert main(["grid", f"{SAMPLES}/open_ground/scene.toml", "--plane", "0.8", "--spacing", "50", "--no-picture",
                 "--settings", str(settings), "--out", str(tmp_path / "g")]) == 0
    assert "Δθ 5° × Δφ 5°" in capsys.readouterr().out


@pytest.mark.slow
def test_df_refines_the_elements_a_sensor_sees_partly(gl_context, tmp_path, capsys):
    """The house's 165 room sensors at 5°: the edge refinement (plan line; not with --no-refine)
    brings the DF closer to a 1° CPU ray cast of the same sky, on average, at the 90th percentile
    and at the worst sensor."""
    from render.scene import load_scene
    from render.validation.cpu_reference import cpu_sky_illuminance
    from sky_models.discretisation import discretise_sky
    from sky_models.registry import create_sky_model

    values = {}
    for label, flags in (("refined", []), ("plain", ["--no-refine"])):
        out = tmp_path / label
        rc = main(["df", f"{SAMPLES}/house/scene.toml", "--plane", "0.8", "--spacing", "0.5", "--dtheta", "5",
                   "--dphi", "5", "--mode", "float", "--no-picture", "--out", str(out), "--point-method", "elements",
                   *flags])
        captured = capsys.readouterr()
        assert rc == 0, captured.err
        assert ("edge refinement: shadow maps of children" in captured.err) == (label == "refined")
        assert ("edge refinement: off" in captured.err) == (label == "plain")
        rows = _read_csv(out / "df.csv")
        values[label] = np.array([float(r["df_sky_component_pct"]) for r in rows])
    points = np.array([[float(r[k]) for k in ("x", "y", "z")] for r in rows])
    scene = load_scene(f"{SAMPLES}/house/scene.toml")
    model = create_sky_model("cie-overcast", diffuse_illuminance=10000.0)
    sky = discretise_sky(model, 1.0, 1.0)
    normals = np.tile([0.0, 0.0, 1.0], (len(points), 1))
    cpu = cpu_sky_illuminance(scene, scene.points_to_local(points), normals, sky.directions, sky.irradiance_vectors)
    reference = 100.0 * cpu / sky.horizontal_illuminance()
    error = {label: np.abs(v / reference - 1.0) for label, v in values.items()}
    # measured: mean 7.3 % → 4.7 %, p90 13.9 % → 9.5 %, worst 86 % → 69 % (a sensor deep in the room)
    summary = {k: (e.mean(), np.percentile(e, 90), e.max()) for k, e in error.items()}
    assert error["refined"].mean() < 0.8 * error["plain"].mean(), summary
    assert np.percentile(error["refined"], 90) < 0.8 * np.percentile(error["plain"], 90), summary
    assert error["refined"].max() < error["plain"].max(), summary


def test_grid_refuses_an_unwritable_output_before_rendering(gl_context, tmp_path, capsys):
    """A picture path taken by a folder: refused with one line before the render (no plan, no
    progress), and nothing written."""
    out = tmp_path / "g"
    (out / "grid.png").mkdir(parents=True)
    rc = main(["grid", f"{SAMPLES}/open_ground/scene.toml", "--plane", "1", "--spacing", "100", "--sky", "uniform",
               "--luminance", "1000", *COARSE, "--out", str(out)])
    captured = capsys.readouterr()
    assert rc == 2
    assert f"cannot write {out / 'grid.png'}: it is a directory" in captured.err
    assert "Effect plan" not in captured.err
    assert sorted(p.name for p in out.iterdir()) == ["grid.png"]


def test_a_failed_grid_export_removes_the_files_it_wrote(gl_context, tmp_path, capsys, monkeypatch):
    import render.analysis.grid_picture as analysis

    def broken_picture(path, *args, **kwargs):
        raise analysis.PictureError("no room for the picture")

    monkeypatch.setattr(analysis, "render_picture", broken_picture)
    out = tmp_path / "g"
    rc = main(["df", f"{SAMPLES}/open_ground/scene.toml", "--plane", "1", "--spacing", "100", *COARSE,
               "--out", str(out)])
    captured = capsys.readouterr()
    assert rc == 2
    assert "skylight: error: no room for the picture (removed" in captured.err
    assert list(out.iterdir()) == []


@pytest.mark.parametrize("flags, parts", [(["--sun-illuminance", "70000"], "sky + sun"),
                                          (["--sun-illuminance", "70000", "--no-sun"], "sky"),
                                          ([], "sky")])
def test_grid_statistics_name_what_was_summed(gl_context, tmp_path, capsys, flags, parts):
    """Illuminance from the sky and the sun only when the sun pass ran (a CIE sky gives the sun
    no direct normal illuminance of its own; without one the plan skips it)."""
    rc = main(["grid", f"{SAMPLES}/open_ground/scene.toml", "--plane", "1", "--spacing", "100", "--sky", "cie",
               "--cie-type", "12", "--sun-altitude", "40", "--sun-azimuth", "180", *flags, *COARSE, "--no-picture",
               "--out", str(tmp_path / "o")])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    assert f"illuminance ({parts}) [lx]" in captured.out


def test_a_settings_files_coarser_delta_is_noted(gl_context, tmp_path, capsys):
    """A settings file's Δ stands in df (as documented), but where it is coarser than the analysis
    default (a file saved from a 45° or 5° view) a note says so; --dtheta/--dphi silence it."""
    settings = _settings_file(tmp_path / "coarse.json", "uniform", {"luminance": 1000.0})   # 45° elements
    common = ["df", f"{SAMPLES}/open_ground/scene.toml", "--plane", "0.8", "--spacing", "50", "--mode", "float",
              "--shadow-resolution", "256", "--settings", str(settings), "--no-picture"]
    assert main([*common, "--out", str(tmp_path / "a")]) == 0
    err = capsys.readouterr().err
    assert "note: Δθ 45° × Δφ 45° from the settings file coarse.json, coarser than the 2° this analysis" in err
    assert main([*common, "--dtheta", "15", "--dphi", "15", "--out", str(tmp_path / "b")]) == 0
    assert "from the settings file" not in capsys.readouterr().err


def test_wall_margin_is_for_work_planes(tmp_path, capsys):
    rc = main(["grid", f"{SAMPLES}/street_canyon/scene.toml", "--facade", "walls:S", "--spacing", "2",
               "--wall-margin", "0.5", "--sky", "uniform", "--out", str(tmp_path / "o")])
    assert rc == 2 and "--wall-margin applies to a work plane, not to a facade grid" in capsys.readouterr().err


def test_grid_with_a_settings_file_takes_the_scenes_site_and_prints_the_skys_notes(gl_context, tmp_path, capsys):
    """`grid --settings FILE --time T` places the sun at the scene's [site] (Sydney for open ground) as
    render does; a Perez sky past BSRN's limits in the file is noted; a --weather hour's time and
    place reach the picture's caption."""
    from PIL import Image

    common = ["grid", f"{SAMPLES}/open_ground/scene.toml", "--plane", "0.8", "--spacing", "50", *COARSE]
    cie12 = _settings_file(tmp_path / "cie12.json", "cie", {"cie_type": 12, "diffuse_illuminance": 10000.0})
    assert main([*common, "--settings", str(cie12), "--time", "2026-12-21T12:00", "--out", str(tmp_path / "a")]) == 0
    with Image.open(tmp_path / "a" / "grid.png") as picture:
        assert "at 2026-12-21T12:00:00+11:00, latitude -33.8688°" in picture.text["skylight_caption"]
    perez = _settings_file(tmp_path / "perez.json", "perez", {"dhi": 900.0, "dni": 1300.0},
                           source="angles", altitude_deg=10.0, azimuth_deg=180.0)
    assert main([*common, "--settings", str(perez), "--no-picture", "--out", str(tmp_path / "b")]) == 0
    assert "exceeds the BSRN physically possible limit" in capsys.readouterr().err
    assert main([*common, "--sky", "perez", "--weather", "tests/data/tiny_site.epw", "--date", "06-21", "--hour", "13",
                 "--out", str(tmp_path / "c")]) == 0
    with Image.open(tmp_path / "c" / "grid.png") as picture:
        assert "at 2001-06-21T12:30:00-07:00, latitude 39.7420°, longitude -105.1790°" in picture.text["skylight_caption"]
    assert capsys.readouterr().err.count("note: the place of the weather file tiny_site.epw") == 1


def test_grid_places_the_sun_from_the_scenes_site_and_its_elevation():
    """--time alone places the sun at the scene's [site], its elevation included (the canyon's
    New York site at 10 m; 15:00 there on 21 June is 19:00 UTC), as render, probe and plan do:
    grid and df once set an unset elevation to 0 m, 1.2e-5° off in altitude."""
    from datetime import datetime, timezone

    from app.cli import build_parser
    from app.commands.grid import settings_inputs_from_args
    from app.render_options import apply_analysis_discretisation
    from render.scene import load_scene
    from sky_models.sun import sun_position_from_site

    parser, _ = build_parser()
    args = parser.parse_args(["grid", f"{SAMPLES}/street_canyon", "--spacing", "2", "--sky", "cie",
                              "--cie-type", "12", "--time", "2024-06-21T15:00"])
    apply_analysis_discretisation(args)
    scene = load_scene(args.scene)
    assert scene.site.elevation_m == 10.0
    sun = settings_inputs_from_args(args, scene).model.sun.position
    expected = sun_position_from_site(scene.site.latitude_deg, scene.site.longitude_deg, 10.0,
                                      datetime(2024, 6, 21, 19, 0, tzinfo=timezone.utc))
    at_sea_level = sun_position_from_site(scene.site.latitude_deg, scene.site.longitude_deg, 0.0,
                                          datetime(2024, 6, 21, 19, 0, tzinfo=timezone.utc))
    assert abs(expected.altitude_deg - at_sea_level.altitude_deg) > 5e-6   # the test can tell them apart
    assert sun.altitude_deg == pytest.approx(expected.altitude_deg, abs=1e-9)
    assert sun.azimuth_deg == pytest.approx(expected.azimuth_deg, abs=1e-9)


def test_grid_lengths_are_in_the_scenes_units_unless_they_name_one(capsys):
    """A model in feet: --spacing 10 is 10 ft; --spacing 3m is 3 m; --plane 2.8ft above the floor."""
    import argparse

    from app.cli import build_parser
    from app.commands.grid import length, make_grid
    from render.scene import load_scene

    scene = load_scene("sample_scenes/courtyard/courtyard.obj", up="z", units="ft")
    parser, _ = build_parser()
    feet = make_grid(parser.parse_args(["grid", "x", "--spacing", "10", "--plane", "2.8", "--out", "o"]), scene)
    assert feet.spacing == pytest.approx(3.048)
    assert feet.points[0, 2] - scene.bounds[0, 2] == pytest.approx(2.8 * 0.3048)
    metres = make_grid(parser.parse_args(["grid", "x", "--spacing", "3m", "--plane", "85cm", "--out", "o"]), scene)
    assert metres.spacing == 3.0 and metres.points[0, 2] - scene.bounds[0, 2] == pytest.approx(0.85)
    for bad in ("3 parsecs", "ft", "1e999"):
        with pytest.raises(argparse.ArgumentTypeError):
            length(bad)
