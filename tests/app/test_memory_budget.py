"""The memory model: the plan's predicted peak against the peak measured in a clean process
(within 25 %), on the sample scenes and a generated 100k-triangle model; the budget degrades a
request with notes, or refuses it before any work."""
from __future__ import annotations

import re
import subprocess
import sys

import pytest

from app.cli import main
from render.gpu.memory import degraded_settings, request_items
from render.gpu.settings import RenderSettings
from render.validation.large_models import generated_model, write_obj

MEASURED = re.compile(r"memory: measured peak (\d+) MB \(predicted (\d+) MB\)")


def _measured_and_predicted(args: list[str]) -> tuple[int, int]:
    """Run ``skylight ARGS`` in its own process (its peak is its own) and read both figures."""
    done = subprocess.run([sys.executable, "-m", "app", *args], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    found = MEASURED.search(done.stdout + done.stderr)
    assert found, (done.stdout + done.stderr)[-2000:]
    return int(found.group(1)), int(found.group(2))


@pytest.fixture(scope="module")
def district(tmp_path_factory):
    folder = tmp_path_factory.mktemp("district")
    return write_obj(generated_model(100_000), folder / "district.obj").parent


@pytest.mark.parametrize("case", ["courtyard view", "atrium float, 1280×960", "house probes", "100k district view",
                                  "100k district probes"])
def test_the_predicted_peak_is_within_a_quarter_of_the_measured_one(case, district, tmp_path):
    args = {
        "courtyard view": ["render", "sample_scenes/courtyard", "--out", str(tmp_path / "a.png")],
        "atrium float, 1280×960": ["render", "sample_scenes/atrium", "--out", str(tmp_path / "a.exr"), "--mode",
                                   "float", "--width", "1280", "--height", "960", "--dtheta", "10", "--dphi", "10"],
        "house probes": ["probe", "sample_scenes/house", "--points", "sample_scenes/house/probes.csv", "--no-refine",
                         "--dtheta", "5", "--dphi", "5"],
        "100k district view": ["render", str(district), "--out", str(tmp_path / "a.png"), "--dtheta", "15",
                               "--dphi", "15"],
        "100k district probes": ["probe", str(district), "--points", str(district / "probes.csv"), "--no-refine",
                                 "--dtheta", "15", "--dphi", "15"],
    }[case]
    measured, predicted = _measured_and_predicted(args)
    assert abs(predicted - measured) <= 0.25 * measured, (measured, predicted)


def test_the_items_are_the_buffers_the_passes_allocate():
    settings = RenderSettings()
    items = {i.name: i for i in request_items(640 * 480, 200_000, (640, 480), 5000, mapped=1296, resolution=1024,
                                              search=False, sun_resolution=2048, settings=settings,
                                              groups_per_pass=4, visibility_kept=False)}
    assert items["shadow-map atlas"].bytes == 4 * 16 * 1024 * 1024          # 16 depth maps of 1024², 32 bits
    assert items["visibility bits"].bytes == 4 * 640 * 480 * (41 + 2)       # 41 words of bits, 2 of flags
    assert items["sun's shadow map"].bytes == 4 * 2048 * 2048
    # 4 groups × 2 RGBA8 targets and 2 RGBA32F targets per texel
    assert items["summation targets"].bytes == 640 * 480 * (4 * 4 * 2 + 16 * 2)
    kept = {i.name for i in request_items(640 * 480, 200_000, (640, 480), 5000, 1296, 1024, False, None, settings, 4,
                                          visibility_kept=True)}
    assert "shadow-map atlas" not in kept and "visibility bits" not in kept and "sun's shadow map" not in kept


def test_each_cheaper_variant_says_what_it_costs():
    settings = RenderSettings()
    first, note = degraded_settings(settings, 0)
    assert first.visibility_cache_bytes == 0 and "streamed" in note
    second, note = degraded_settings(first, 1)
    assert second.atlas_bytes == settings.atlas_bytes // 4 and "atlas" in note
    resolution, step = second, 2
    while True:
        cheaper, note = degraded_settings(resolution, step)
        if cheaper is None:
            break
        assert cheaper.shadow_resolution == resolution.shadow_resolution // 2 and "coarsened" in note
        resolution, step = cheaper, step + 1
    assert resolution.shadow_resolution == 256


def test_a_request_over_the_budget_is_made_cheaper_with_notes(capsys):
    assert main(["plan", "sample_scenes/courtyard", "--memory-budget", "100"]) == 0
    generous = capsys.readouterr().out
    assert "memory: predicted peak" in generous and "memory note" not in generous
    # what is still to come: the process now and the run (a test run's own earlier peak is past)
    now, now_unit, run, run_unit = re.search(r"([\d.]+) (MB|GB) now .*? up to ([\d.]+) (MB|GB) for the run",
                                             generous).groups()
    gigabytes = {"MB": 1e-3, "GB": 1.0}
    coming_gb = float(now) * gigabytes[now_unit] + float(run) * gigabytes[run_unit]
    # a budget just under it: the maps are coarsened, and the plan says so
    assert main(["plan", "sample_scenes/courtyard", "--memory-budget", f"{coming_gb - 0.03}"]) == 0
    tight = capsys.readouterr().out
    # the process may have grown between the two plans, so the maps may be coarsened further
    coarsened = [int(r) for r in re.findall(r"memory note: shadow maps coarsened to (\d+)² texels", tight)]
    assert coarsened and coarsened[0] == 512 and coarsened == sorted(coarsened, reverse=True)
    assert f"shadow map: sky elements some occluder can block ({coarsened[-1]}² each)" in tight
    # one that nothing can meet: refused before any work, naming the figures
    assert main(["plan", "sample_scenes/courtyard", "--memory-budget", "0.05"]) == 2
    err = capsys.readouterr().err
    assert "over the memory budget of 50 MB" in err and "--memory-budget" in err


def test_the_peak_is_the_commands_own_not_its_parents():
    """A command started from a large process (a test run, the GUI) reports its own peak: the
    kernel's getrusage maximum survives exec, /proc's VmHWM does not."""
    from render.stages import peak_rss_bytes

    ballast = bytearray(600 * 1024 * 1024)       # this process: over 600 MB resident
    ballast[::4096] = b"x" * len(ballast[::4096])
    assert peak_rss_bytes() > 600e6
    done = subprocess.run([sys.executable, "-c", "from render.stages import peak_rss_bytes; print(peak_rss_bytes())"],
                          capture_output=True, text=True, timeout=60)
    assert int(done.stdout) < 300e6
    del ballast


def test_a_request_with_nothing_to_make_cheaper_is_refused_at_once(capsys):
    """Open ground under a uniform sky: no shadow map, so no cheaper variant lowers the need; the
    degradation ends and refuses instead of trying forever."""
    assert main(["plan", "sample_scenes/open_ground", "--sky", "uniform", "--no-sun", "--memory-budget", "0.05"]) == 2
    assert "nothing left to make cheaper" in capsys.readouterr().err


def test_the_phases_peak_apart_and_a_past_peak_does_not_count_against_the_budget():
    from render.gpu.memory import MemoryEstimate, MemoryItem

    mb = 1_000_000
    estimate = MemoryEstimate(100 * mb, [MemoryItem("atlas", 60 * mb, "GPU"),
                                         MemoryItem("queue", 40 * mb, "host", "visibility"),
                                         MemoryItem("results", 30 * mb, "host", "summation")],
                              budget_bytes=205 * mb, peak_so_far_bytes=400 * mb)
    assert estimate.run_bytes == 100 * mb            # the atlas, and the queue (the larger phase)
    assert estimate.peak_bytes == 400 * mb           # the loading's peak was higher
    assert estimate.fits                             # what is still to come: 200 MB
    assert "the loading's peak, 400 MB, is higher" in estimate.summary()
