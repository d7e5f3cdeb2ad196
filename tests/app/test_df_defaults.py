"""``skylight df`` at its defaults against a converged CPU ray cast of the same sensors (issue 23, item 8).

The command is run as a user runs it, with only the grid spacing and the output folder given:
the CIE standard overcast sky (``cie-overcast``, 10 000 lx diffuse horizontal), Δθ = Δφ = 2°
(``app.render_options.ANALYSIS_DELTA_DEG``), two levels of edge refinement
(``app.settings.REFINE_LEVELS``), the default accumulation (bits, B = 16, S = 8) and shadow-map
resolutions, no sun pass. ``--no-picture`` is the one flag added: the picture is drawn from the
values after they are computed and changes none of them (it costs ~14 s on llvmpipe).

The reference is render/validation/cpu_reference.py's ray cast (trimesh/Embree, nothing shared
with the GPU path) of the sensors read back from df.csv, under the same sky discretised finely,
DF_ref = 100 · E / E_h with E_h that sky's unobstructed horizontal illuminance.
"""
from __future__ import annotations

import csv

import numpy as np
import pytest

from app.cli import main

SAMPLES = "sample_scenes"

#: Grid spacing [m]: 24 indoor sensors of the house's room on the default 0.85 m work plane (30 on
#: the grid, 6 inside walls dropped). The render is ~35 s of CPU on llvmpipe (2 cores), the two
#: reference ray casts ~6 s; at 1 m (48 sensors) the render alone took 47 s, at 0.5 m (165) ~80 s.
SPACING = "1.25"
#: Element size of the reference [°] and the coarser one it is checked converged against.
REFERENCE_DELTA_DEG = 0.25
CHECK_DELTA_DEG = 0.5
#: Bounds on |DF − DF_ref| [DF percentage points] (docstring of the test).
MEAN_BOUND_PP = 0.01
P90_BOUND_PP = 0.02
#: Bounds on the reference's own discretisation error, |DF_ref(0.5°) − DF_ref(0.25°)| [pp].
CONVERGED_MEAN_PP = 0.005
CONVERGED_P90_PP = 0.01


def _read_csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _reference_df(scene, points, normals, delta_deg):
    """DF [%] of the CIE overcast sky cut into ``delta_deg`` elements, by the CPU ray cast."""
    from render.validation.cpu_reference import cpu_sky_illuminance
    from sky_models.discretisation import discretise_sky
    from sky_models.registry import create_sky_model

    model = create_sky_model("cie-overcast", diffuse_illuminance=10000.0)
    # One luminance sample per element: at 0.25° the overcast sky's gradient inside an element is
    # far below the test's resolution (4 sub-samples gave the same DF to 1e-4 pp at every sensor).
    sky = discretise_sky(model, delta_deg, delta_deg, subsamples=1)
    e = cpu_sky_illuminance(scene, points, normals, sky.directions, sky.irradiance_vectors)
    return 100.0 * e / sky.horizontal_illuminance()


@pytest.mark.slow
@pytest.mark.parametrize("method", ["auto", "elements"])
def test_df_at_defaults_matches_a_converged_ray_cast(gl_context, tmp_path, capsys, method):
    """The house's daylight factor at the command's defaults is within 0.01 pp (mean) and 0.02 pp
    (90th percentile) of the 0.25° ray cast of the same 24 sensors.

    Measured (llvmpipe): mean |DF − DF_ref| = 0.0031 pp, p90 = 0.0058 pp, worst 0.012 pp over
    sensors with DF 0.21 %–10.6 % (mean 2.9 %); at 1 m spacing (48 sensors) 0.0029 / 0.0059 pp.
    The bounds are ~3.3× the measured values; the same run with ``--no-refine`` (the edge
    refinement off: the kind of defect they are meant to catch) measures 0.022 pp mean and
    0.048 pp p90, and fails both by ~2×. Compared with the unobstructed sky (100 %) it fails by far.

    The reference is converged well below the bounds: a 0.125° ray cast differs from the 0.25° one
    by 0.0005 pp mean, 0.0009 pp p90 (and the GPU from the 0.125° one by 0.0029 / 0.0056 pp). In
    the test the 0.5° ray cast must lie within CONVERGED_MEAN_PP / CONVERGED_P90_PP of the 0.25°
    one (measured 0.0022 / 0.0048 pp): the reference's own error is then a fraction of the bounds.
    The bits accumulation's own error bound is 0.18 lx = 0.0018 pp (the plan's line).

    At the defaults the planner picks per-receiver maps for these 24 sensors (the plan says so);
    ``elements`` forces the per-element maps with their edge refinement: both must meet the bounds.
    """
    from render.scene import load_scene

    out = tmp_path / "df"
    forced = [] if method == "auto" else ["--point-method", method]
    rc = main(["df", f"{SAMPLES}/house", "--spacing", SPACING, "--no-picture", "--out", str(out), *forced])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    # the defaults this test is about, as the command reports them
    assert "sky: cie-overcast (diffuse_illuminance 10000 lx), Δθ 2° × Δφ 2°" in captured.out
    assert "sun: a daylight factor is the sky's alone: no sun pass" in captured.err
    if method == "auto":
        assert "method: per-receiver maps, the cheaper" in captured.err
    else:
        assert "edge refinement: shadow maps of children" in captured.err and "2 levels deep" in captured.err
        assert "bits: B = 16, S = 8" in captured.err

    rows = _read_csv(out / "df.csv")
    assert len(rows) == 24
    scene = load_scene(f"{SAMPLES}/house")
    # df.csv holds scene-file coordinates (render.analysis.results.write_grid_csv): back to local
    points = scene.points_to_local(np.array([[float(r[k]) for k in ("x", "y", "z")] for r in rows]))
    normals = scene.directions_to_local(np.array([[float(r[k]) for k in ("nx", "ny", "nz")] for r in rows]))
    df = np.array([float(r["df_sky_component_pct"]) for r in rows])

    reference = _reference_df(scene, points, normals, REFERENCE_DELTA_DEG)
    coarser = _reference_df(scene, points, normals, CHECK_DELTA_DEG)
    drift = np.abs(coarser - reference)
    assert drift.mean() <= CONVERGED_MEAN_PP and np.percentile(drift, 90) <= CONVERGED_P90_PP, \
        ("reference not converged", drift.mean(), np.percentile(drift, 90))
    assert reference.min() > 0.05 and reference.max() < 30.0   # indoor sensors, all seeing some sky

    error = np.abs(df - reference)
    summary = f"mean {error.mean():.4f} pp, p90 {np.percentile(error, 90):.4f} pp, worst {error.max():.4f} pp"
    assert error.mean() <= MEAN_BOUND_PP, summary
    assert np.percentile(error, 90) <= P90_BOUND_PP, summary
