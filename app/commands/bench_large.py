"""``skylight bench --large``: generated models of 10k, 100k and 1M triangles (blocks of buildings
with windows, louvres and round columns, ``render.validation.large_models``), each loaded, planned,
rendered at the defaults and probed at 11 points at the probe defaults, every command in its own
process so that its peak memory is its own. Prints time and peak memory per size, with the growth
rate between sizes (the exponent of time ∝ triangles^k). A command, not a test: nothing asserts
a speed; a command past its time limit is stopped and reported as such.
"""
from __future__ import annotations

import math
import re
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

#: Generated model sizes [triangles].
LARGE_SIZES = (10_000, 100_000, 1_000_000)
#: Seconds after which one command is stopped (its row says "> limit").
COMMAND_LIMIT_S = 300.0

_PEAK = re.compile(r"^whole run\s+([\d.]+)\s+(\d+)\s*$", re.M)
_LOAD = re.compile(r"^(load: [^\n]*?)\s{2,}(\d+)\s+([\d.]+)\s", re.M)


@dataclass
class Timing:
    seconds: float | None        # wall time of the command (None: stopped at the limit, or failed)
    peak_mb: float | None        # its peak resident memory [MB]
    note: str = ""

    def cell(self, limit: float) -> str:
        if self.seconds is None:
            return self.note or f"> {limit:.0f} s (stopped)"
        return f"{self.seconds:.1f} s, {self.peak_mb:.0f} MB"


@dataclass
class LargeRow:
    triangles: int
    load: Timing
    plan: Timing
    render: Timing
    probes: Timing
    load_stages: dict = field(default_factory=dict)


def _skylight(args: list[str], limit: float) -> tuple[Timing, str]:
    """Run ``skylight ARGS --verbose`` in its own process: its time, peak memory and output."""
    start = time.perf_counter()
    try:
        done = subprocess.run([sys.executable, "-m", "app", *args, "--verbose"], capture_output=True, text=True,
                              timeout=limit)
    except subprocess.TimeoutExpired:
        return Timing(None, None), ""
    seconds = time.perf_counter() - start
    text = done.stdout + done.stderr
    if done.returncode != 0:
        last = text.strip().splitlines()[-1] if text.strip() else f"exit status {done.returncode}"
        return Timing(None, None, f"failed: {last[:120]}"), text
    peak = _PEAK.search(text)
    return Timing(seconds, float(peak.group(2)) if peak else float("nan")), text


def run_large_models(folder: Path, sizes=LARGE_SIZES, limit: float = COMMAND_LIMIT_S, log=print) -> list[LargeRow]:
    """Generate, load, plan, render and probe each size; one row per size."""
    from render.validation.large_models import generated_model, write_obj

    rows = []
    for size in sizes:
        model = generated_model(size)
        scene = write_obj(model, folder / f"district_{size}" / "district.obj").parent
        log(f"  {model.triangles:,} triangles ({model.buildings} buildings): plan, render, 11 probes …")
        plan, text = _skylight(["plan", str(scene)], limit)
        load = Timing(None, None, "see plan")
        stages = {m.group(1): float(m.group(3)) for m in _LOAD.finditer(text)}
        if stages:
            load = Timing(sum(stages.values()), plan.peak_mb)
        render, _ = _skylight(["render", str(scene), "--out", str(scene / "view.png")], limit)
        probes, _ = _skylight(["probe", str(scene), "--points", str(scene / "probes.csv")], limit)
        rows.append(LargeRow(model.triangles, load, plan, render, probes, stages))
        log(f"    load {load.cell(limit)}; plan {plan.cell(limit)}; render {render.cell(limit)}; "
            f"probes {probes.cell(limit)}")
    return rows


def growth(rows: list[LargeRow], attribute: str) -> str:
    """The exponent k of time ∝ triangles^k between the first and last size measured."""
    points = [(r.triangles, getattr(r, attribute).seconds) for r in rows if getattr(r, attribute).seconds]
    if len(points) < 2:
        return "—"
    (n0, t0), (n1, t1) = points[0], points[-1]
    return f"{math.log(t1 / t0) / math.log(n1 / n0):.2f}"


def format_large(rows: list[LargeRow], label: str, limit: float = COMMAND_LIMIT_S) -> str:
    """A Markdown table: per size, load, plan, render and probes (time, peak memory), and growth."""
    lines = [f"Large models on {label} (each command in its own process; time, peak resident memory):", "",
             "| triangles | load (stages of `plan --verbose`) | `plan` | `render` (defaults) | `probe`, 11 points (defaults) |",
             "|---:|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r.triangles:,} | {r.load.cell(limit)} | {r.plan.cell(limit)} | {r.render.cell(limit)} | "
                     f"{r.probes.cell(limit)} |")
    lines.append(f"| growth k (time ∝ n^k) | {growth(rows, 'load')} | {growth(rows, 'plan')} | "
                 f"{growth(rows, 'render')} | {growth(rows, 'probes')} |")
    return "\n".join(lines)
