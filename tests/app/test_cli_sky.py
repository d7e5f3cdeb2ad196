"""``skylight sky``: CSV in/out, horizontal illuminance, one clear error line for bad input."""
from __future__ import annotations

import argparse
import csv
import io
import math

import numpy as np
import pytest

from app.cli import main
from app.sky_options import add_sky_arguments, discretisation_from_args, sky_from_args, sun_from_args
from tests.support import DATA_DIR

DATA = DATA_DIR
SUN = ["--sun-altitude", "30", "--sun-azimuth", "180"]


def run(argv, capsys):
    rc = main(["sky", *argv])
    out, err = capsys.readouterr()
    return rc, out, err


def test_horizontal_uniform(capsys):
    rc, out, err = run(["--sky", "uniform", "--luminance", "1000", "--horizontal",
                        "--dtheta", "9", "--dphi", "12"], capsys)
    assert rc == 0 and err == ""
    lines = {l.split(":")[0]: l for l in out.splitlines()}
    q = float(lines["quadrature"].split()[1])
    d = float(lines["discretised"].split()[1])
    assert "lx" in lines["quadrature"] and "lx" in lines["discretised"]
    assert q == pytest.approx(1000 * math.pi, abs=0.06)
    assert d == pytest.approx(1000 * math.pi, abs=0.06)


def test_horizontal_cie_diffuse(capsys):
    rc, out, _ = run(["--sky", "cie", "--cie-type", "12", "--diffuse-illuminance", "20000",
                      *SUN, "--horizontal"], capsys)
    assert rc == 0
    assert "quadrature: 20000.0 lx" in out


def test_directions_csv(tmp_path, capsys):
    f = tmp_path / "d.csv"
    f.write_text("dx,dy,dz\n0,0,1\n0,-1,1\n1,0,-0.5\n")
    rc, out, _ = run(["--sky", "cie", "--cie-type", "1", "--zenith-luminance", "3000",
                      "--directions", str(f)], capsys)
    assert rc == 0
    rows = list(csv.DictReader(io.StringIO(out)))
    assert list(rows[0]) == ["dx", "dy", "dz", "luminance_cd_m2"]
    lum = [float(r["luminance_cd_m2"]) for r in rows]
    # type 1: L = Lz (1 + 4 e^{-0.7 / cos Z}) / (1 + 4 e^{-0.7}); Z = 45° for (0, -1, 1)
    assert lum[0] == pytest.approx(3000)
    assert lum[1] == pytest.approx(3000 * (1 + 4 * math.exp(-0.7 * math.sqrt(2))) / (1 + 4 * math.exp(-0.7)), rel=1e-9)
    assert lum[2] == 0.0


def test_perez_from_weather_file(capsys):
    rc, out, err = run(["--sky", "perez", "--weather", str(DATA / "tiny_site.epw"),
                        "--date", "2001-06-21", "--hour", "12", "--horizontal"], capsys)
    assert rc == 0, err
    assert "direct normal illuminance" in out and "quadrature:" in out


def test_perez_from_site_and_time(capsys):
    rc, out, err = run(["--sky", "perez", "--dhi", "120", "--dni", "700", "--latitude", "52.5",
                        "--longitude", "13.4", "--time", "2024-06-21T13:00+02:00",
                        "--horizontal"], capsys)
    assert rc == 0, err
    assert "sky: perez (dhi 120 W/m², dni 700 W/m², day_of_year 173)" in out
    assert "check the offset" not in err


@pytest.mark.parametrize("day, noted", [([], True), (["--day-of-year", "1"], False)])
def test_perez_without_a_date_says_which_day_it_takes(day, noted, capsys):
    rc, out, err = run(["--sky", "perez", "--dhi", "120", "--dni", "700", "--sun-altitude", "40",
                        "--sun-azimuth", "180", *day, "--horizontal"], capsys)
    assert rc == 0, err
    assert err.count("without --day-of-year (or --time): day 172 (21 June) is taken") == (1 if noted else 0)
    assert ("day_of_year 172)" in out) == noted


def test_a_utc_offset_far_from_the_sites_solar_time_is_noted_once(capsys):
    """Berlin at Sydney's +10 h: 9.1 h from its mean solar time (10 − 13.4/15), said once on stderr."""
    rc, out, err = run(["--sky", "perez", "--dhi", "120", "--dni", "700", "--latitude", "52.5",
                        "--longitude", "13.4", "--time", "2024-06-21T20:00+10:00",
                        "--horizontal"], capsys)
    assert rc == 0, err
    assert err.count("note: --time 2024-06-21T20:00+10:00: UTC offset +10.00 h is 9.1 h from mean solar time") == 1


@pytest.mark.parametrize("argv,msg", [
    (["--sky", "cie", "--cie-type", "16", *SUN, "--horizontal"], "1..15"),
    (["--sky", "uniform", "--luminance", "nan", "--horizontal"], "finite"),
    (["--sky", "preetham", "--turbidity", "3", "--sun-altitude", "-5", "--sun-azimuth", "90",
      "--horizontal"], "below the horizon"),
    (["--sky", "perez", "--dhi", "100", "--dni", "100", "--horizontal"], "needs a sun"),
    (["--sky", "none", "--horizontal"], "--sky none"),
    (["--sky", "cie", "--turbidity", "3", *SUN, "--horizontal"], "does not apply"),
    (["--sky", "uniform", "--dtheta", "7", "--horizontal"], "does not divide 90"),
    (["--sky", "uniform", "--sun-altitude", "10", "--horizontal"], "both --sun-altitude"),
    (["--sky", "cie", "--latitude", "50", "--longitude", "5", "--time", "2024-06-21T12:00",
      "--horizontal"], "offset"),
])
def test_bad_input_one_error_line(argv, msg, capsys):
    rc, out, err = run(argv, capsys)
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("skylight: error:") and msg in lines[0], err


@pytest.mark.parametrize("content,msg", [
    ("x,y,z\n0,0,1\n", "header must be dx,dy,dz"),
    ("dx,dy,dz\n0,0\n", "line 2: expected 3 values"),
    ("dx,dy,dz\n0,a,1\n", "line 2: not a number"),
    ("dx,dy,dz\n0,nan,1\n", "NaN"),
    ("dx,dy,dz\n0,0,0\n", "zero direction"),
    ("", "empty"),
    ("dx,dy,dz\n", "no directions"),
])
def test_malformed_csv(tmp_path, capsys, content, msg):
    f = tmp_path / "bad.csv"
    f.write_text(content)
    rc, _, err = run(["--sky", "uniform", "--directions", str(f)], capsys)
    assert rc == 2 and msg in err and len(err.strip().splitlines()) == 1


def test_unknown_model_is_refused(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["sky", "--sky", "hosek", "--horizontal"])
    assert exc.value.code == 2
    assert "invalid choice: 'hosek'" in capsys.readouterr().err


def test_options_reusable_by_other_commands():
    parser = argparse.ArgumentParser()
    add_sky_arguments(parser)
    args = parser.parse_args(["--sky", "none", "--sun-altitude", "20", "--sun-azimuth", "90",
                              "--dtheta", "10", "--dphi", "15", "--subsamples", "2"])
    assert sky_from_args(args) is None
    sun = sun_from_args(args)
    np.testing.assert_allclose(sun.direction, [math.cos(math.radians(20)), 0,
                                               math.sin(math.radians(20))], atol=1e-15)
    opts = discretisation_from_args(args)
    assert (opts.dtheta_deg, opts.dphi_deg, opts.subsamples) == (10, 15, 2)
    args = parser.parse_args(["--sky", "preetham", "--turbidity", "4", *SUN,
                              "--sun-illuminance", "80000"])
    m = sky_from_args(args)
    assert m.name == "preetham" and m.sun.direct_normal_illuminance == 80000
    assert m.parameters == {"turbidity": 4.0}


def test_optional_sky_flags_default_to_none():
    parser = argparse.ArgumentParser()
    add_sky_arguments(parser, require_sky=False)
    args = parser.parse_args([])
    assert args.sky is None and args.dtheta is None and args.subsamples is None
    assert tuple(discretisation_from_args(args)) == (5.0, 5.0, 4)
    with pytest.raises(ValueError, match="--sky"):
        sky_from_args(args)


def test_cie_default_type_is_overcast_and_needs_no_sun(capsys):
    """The registry's default CIE type is 1 (overcast): `sky --sky cie --horizontal` runs sunless."""
    from sky_models.registry import SKY_MODELS

    assert SKY_MODELS["cie"].parameter("cie_type").default == 1
    rc, out, err = run(["--sky", "cie", "--horizontal"], capsys)
    assert rc == 0 and err == ""
    assert "sky: cie (cie_type 1," in out and "sun:" not in out
    q = float(next(l for l in out.splitlines() if l.startswith("quadrature")).split()[1])
    assert q == pytest.approx(10000.0, rel=1e-3)
