"""What the benchmark reports: the sweep's CSV and table, the accuracy-versus-time chart, the speed
goals as measured ratios, and the plain-text report of a run.
"""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from render.validation.bench_skies import HORIZONTAL_LUX
from render.validation.paper_and_update_paths import PAPER_ACCUM_S, PAPER_BITS_S, PAPER_MEAN_DIFF_255

COLUMNS = ["scene", "delta_deg", "elements", "mode", "shadow_res", "size", "time_s", "time_spread_s", "passes",
           "accumulations", "shadow_maps", "gpu_mib_est", "error_bound_lux", "mean_abs_lux", "max_abs_lux",
           "mean_rel", "max_rel", "mean_diff_255"]


def write_csv(rows: list[dict], path: Path, columns=None) -> None:
    columns = columns or list(rows[0].keys())
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=columns, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})


def format_table(rows: list[dict]) -> str:
    head = "| scene | Δ° | mode | res | time s (spread) | passes | accum. | maps | GPU MiB est | mean/max err lx | mean rel | diff /255 |"
    lines = [head, "|" + "---|" * 12]
    for r in rows:
        lines.append(f"| {r['scene']} | {r['delta_deg']:g} | {r['mode']} | {r['shadow_res']} | {r['time_s']:.3f} "
                     f"({r['time_spread_s']:.3f}) | {r['passes']} | {r['accumulations']} | {r['shadow_maps']} | "
                     f"{r['gpu_mib_est']:.0f} | {r['mean_abs_lux']:.1f} / {r['max_abs_lux']:.0f} | "
                     f"{r['mean_rel']:.2%} | {r['mean_diff_255']:.2f} |")
    return "\n".join(lines)


def draw_chart(rows: list[dict], path: Path, title: str) -> None:
    """Mean absolute error against time, one line per mode, points labelled by Δ (one panel per scene)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenes = list(dict.fromkeys(r["scene"] for r in rows))
    fig, axes = plt.subplots(1, len(scenes), figsize=(5 * len(scenes), 4.2), squeeze=False)
    for ax, name in zip(axes[0], scenes):
        sub = [r for r in rows if r["scene"] == name]
        res0 = max(r["shadow_res"] for r in sub)
        for mode in dict.fromkeys(r["mode"] for r in sub):
            pts = sorted((r for r in sub if r["mode"] == mode and r["shadow_res"] == res0), key=lambda r: -r["delta_deg"])
            x = [r["time_s"] for r in pts]
            y = [max(r["mean_abs_lux"], 1e-3) for r in pts]
            ax.plot(x, y, marker="o", label=mode)
            for r, xi, yi in zip(pts, x, y):
                ax.annotate(f"{r['delta_deg']:g}°", (xi, yi), fontsize=7, xytext=(2, 2), textcoords="offset points")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("wall time per frame [s]")
        ax.set_ylabel("mean |E − E_ref| [lx]")
        ax.set_title(f"{name} (shadow maps {res0}²)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].legend(fontsize=8)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def speed_goals(rows: list[dict], paper: dict, paths: dict, radiance: dict | None) -> list[dict]:
    """The issue's speed goals as measured ratios: met or missed, and by how much."""
    goals = []

    def goal(name, measured, target, unit="×"):
        met = measured >= target
        goals.append({"goal": name, "measured": measured, "target": target, "met": met,
                      "note": "met" if met else f"missed by {target / measured:.2f}{unit}"})

    full = min(paths["full_bits_s"], paths["full_float_s"]) if np.isfinite(paths["full_float_s"]) else paths["full_bits_s"]
    goal(f"5° frame at {paths['size']}² vs straightforward loop", paths["baseline_s"] / full, 4.0)
    goal("sky change with visibility reused vs full frame", paths["full_bits_s"] / paths["sky_change_s"], 20.0)
    goal("sky change (float summation) with visibility reused vs full frame", paths["full_bits_s"] / paths["sky_change_float_s"], 20.0)
    if np.isfinite(paths["full_float_s"]):
        goal("sky change (float summation) with visibility reused vs full float frame",
             paths["full_float_s"] / paths["sky_change_float_s"], 20.0)
    if "sky_change_default_s" in paths:
        goal(f"sky change with visibility reused vs full frame, app default (bits S={paths['default_slices']})",
             paths["full_default_s"] / paths["sky_change_default_s"], 20.0)
    goal("sun brightness change (sky sum kept) vs full frame", paths["full_bits_s"] / paths["sun_change_s"], 20.0)
    goal("sun move (sky sum kept, one new sun map) vs full frame", paths["full_bits_s"] / paths["sun_move_s"], 20.0)
    goal("bits vs accum (paper 22.7×)", paper["speed_ratio"], 10.0)
    if radiance and radiance.get("speed_ratio"):
        goal("64×64 grid vs Radiance at equal or lower error", radiance["speed_ratio"], 3.0)
    return goals


def _bracket(runs, around: str, lead: str) -> str:
    """How a bracketed time was formed, after ``lead`` (nothing for a single run, as in reports
    written before the brackets)."""
    if not runs or len(runs) < 2:
        return ""
    return f"{lead}mean of {runs[0]:.2f} s just before {around} and {runs[1]:.2f} s just after"


def format_report(rows, checks, paper, paths, radiance, goals, label: str) -> str:
    out = [f"machine: {label}", "", format_table(rows), ""]
    out.append("reference (float at the finest Δ, high shadow-map resolution) against the CPU ray cast at the probes:")
    for c in checks:
        out.append(f"  {c['scene']}: {c['probes']} probes, max |Δ| {c['max_abs_lux']:.1f} lx "
                   f"({c['max_rel_of_horizontal']:.2%} of the unobstructed horizontal {HORIZONTAL_LUX:g} lx)")
    out += ["", f"paper's experiment ({paper['scene']}, Δθ = Δφ = 5°, {paper['size']}², 16 bits in 4 slices):",
            f"  accum {paper['accum_s']:.2f} s ({paper['accum_accumulations']} accumulations), bits {paper['bits_s']:.2f} s "
            f"({paper['bits_accumulations']} accumulations{_bracket(paper.get('bits_runs_s'), 'accum', '; ')}): speed ratio {paper['speed_ratio']:.2f}× "
            f"(summation alone {paper['summation_ratio']:.2f}×); paper {PAPER_ACCUM_S:g} s / {PAPER_BITS_S:g} s = "
            f"{paper['paper_ratio']:.1f}× on a GeForce3",
            f"  mean difference bits vs accum: {paper['mean_diff_255']:.2f} of 255 (paper: {PAPER_MEAN_DIFF_255})"]
    fb = paths["full_bits_s"]
    out += ["", f"update paths ({paths['scene']}, 5°, {paths['size']}², the bits frame above as the full render):",
            f"  full render                        {fb:8.3f} s  1.00  ({paths['full_maps']} shadow maps; "
            f"{paths.get('full_lookup_share', 1.0):.0%} of the receiver × element pairs tested: the others see no "
            f"occluder that high)",
            f"  sky model change (→ CIE overcast) {paths['sky_change_s']:8.3f} s  {paths['sky_change_s'] / fb:.3f}  "
            f"({paths['sky_change_maps']} maps drawn)",
            *([f"  sky level change (×1.7), sum scaled {paths['sky_level_change_s']:8.3f} s  "
               f"{paths['sky_level_change_s'] / fb:.3f}  (the same distribution: no pass drawn)"]
              if paths.get("sky_level_rescaled") else []),
            f"  sky change, float summation        {paths['sky_change_float_s']:8.3f} s  {paths['sky_change_float_s'] / fb:.3f}"
            + (f"  ({paths['sky_change_float_s'] / paths['full_float_s']:.3f} of the full float frame below)"
               if np.isfinite(paths['full_float_s']) else ""),
            *([f"  the app's default, bits S={paths['default_slices']} (the same result, {paths['default_passes']} passes): "
               f"full render {paths['full_default_s']:.3f} s, sky change {paths['sky_change_default_s']:.3f} s  "
               f"{paths['sky_change_default_s'] / paths['full_default_s']:.3f} of its full render"]
              if "sky_change_default_s" in paths else []),
            f"  sun brightness change, sky sum kept {paths['sun_change_s']:8.3f} s  {paths['sun_change_s'] / fb:.3f}  "
            f"({paths['sun_change_maps']} maps drawn"
            + ("; the sun's sum scaled)" if paths.get("sun_change_rescaled") else ")"),
            f"  sun move (40° → 45°), sky sum kept {paths['sun_move_s']:8.3f} s  {paths['sun_move_s'] / fb:.3f}  "
            f"({paths['sun_move_maps']} map drawn: the sun's)",
            f"  coarse preview (15°, {paths['size'] // 4}², float) {paths['preview_s']:8.3f} s  {paths['preview_s'] / fb:.3f}",
            f"  straightforward loop (float, 1 depth + 1 blended pass per element) {paths['baseline_s']:.3f} s, "
            f"{paths['baseline_passes']} passes; "
            + (f"full float frame {paths['full_float_s']:.3f} s{_bracket(paths.get('full_float_runs_s'), 'the loop', ', ')}; "
               if np.isfinite(paths['full_float_s']) else "")
            + f"mean |loop − float frame| {paths['baseline_mean_abs_diff_lux']:.1f} lx"]
    if radiance:
        m = radiance["match"]
        out += ["", f"Radiance side by side ({radiance['grid']}×{radiance['grid']} work-plane grid, courtyard, uniform sky, "
                    f"black materials; errors against the closed form, mean {radiance['exact_mean_lux']:.0f} lx):"]
        for r in radiance["radiance"]:
            out.append(f"  rtrace -I -ab 1 -aa 0 -ad {r['ad']}: {r['time_s']:.2f} s (second run {r['time_s_run2']:.2f} s), "
                       f"mean/max |err| {r['mean_abs_lux']:.1f} / {r['max_abs_lux']:.0f} lx, noise rms {r['noise_rms_lux']:.1f} lx")
        for o in radiance["ours"]:
            out.append(f"  ours Δ={o['delta_deg']:g}° {o['mode']} maps {o.get('shadow_res', 1024)}²: {o['time_s']:.2f} s, "
                       f"mean/max |err| {o['mean_abs_lux']:.1f} / {o['max_abs_lux']:.0f} lx")
        out.append(f"  at equal or lower error than -ad {radiance['radiance_reference_ad']}: ours Δ={m['delta_deg']:g}° "
                   f"{m['mode']} maps {m.get('shadow_res', 1024)}² "
                   f"({'the fastest that matches' if radiance['match_equal_or_lower_error'] else 'NONE matched; closest'}), "
                   f"speed ratio (Radiance time / ours) {radiance['speed_ratio']:.2f}×")
    out += ["", "speed goals (ratios measured in this run):"]
    for g in goals:
        out.append(f"  [{'met' if g['met'] else 'MISSED'}] {g['goal']}: {g['measured']:.2f}× (goal ≥ {g['target']:g}×)"
                   + ("" if g["met"] else f" — {g['note']}"))
    return "\n".join(out)
