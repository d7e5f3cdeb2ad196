"""``skylight bench [--quick] [--out DIR]``: what accuracy costs in time (a command, not a test).

Prints the sweep table, writes it as CSV, draws the accuracy-versus-time chart, and reports the
paper's experiment, the update paths, the Radiance comparison and the speed goals (met, or missed
by how much). Every ratio is measured in this one run on this one machine.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import sys
import time
from pathlib import Path


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser("bench", help="benchmark: accuracy against time of the accumulation modes",
                                   description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="a small sweep that ends in under two minutes on 2 cores")
    parser.add_argument("--out", default="out/bench", help="folder for bench.csv, bench.png, bench.json (default out/bench)")
    parser.add_argument("--no-radiance", action="store_true", help="skip the Radiance side-by-side")
    parser.add_argument("--deltas", type=_float_list, metavar="D,D,...",
                        help="sweep only these Δ [°] (default: 15,10,5 quick; 15,10,5,2.5,1 full)")
    parser.add_argument("--resolutions", type=_int_list, metavar="R,R,...",
                        help="sweep only these shadow-map resolutions [texels] (default: 512 quick; 256,512,1024 full)")
    parser.add_argument("--scenes", type=_name_list, metavar="NAME,...",
                        help="sweep only these sample scenes (default: open_ground,courtyard,atrium)")
    parser.add_argument("--repeats", type=int, metavar="N", help="frames per sweep point (median; default 1 quick, 3 full)")
    parser.add_argument("--large", action="store_true",
                        help="only the large-models part: generated models of 10k, 100k and 1M triangles loaded, "
                             "planned, rendered and probed at the defaults, each command in its own process "
                             "(time and peak memory; up to about 30 min on 2 cores)")
    parser.add_argument("--large-sizes", type=_int_list, metavar="N,N,...",
                        help="the large models' sizes [triangles] (default 10000,100000,1000000)")
    parser.add_argument("--large-limit", type=float, default=300.0, metavar="S",
                        help="seconds after which one large-model command is stopped (default 300)")
    parser.set_defaults(handler=run)


def _float_list(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None
    if not values:
        raise argparse.ArgumentTypeError("expected at least one value")
    return values


def _int_list(text: str) -> tuple[int, ...]:
    values = _float_list(text)
    if any(v != int(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected whole numbers, got {text!r}")
    return tuple(int(v) for v in values)


def _name_list(text: str) -> tuple[str, ...]:
    names = tuple(x.strip() for x in text.split(",") if x.strip())
    if not names:
        raise argparse.ArgumentTypeError("expected at least one scene name")
    return names


def machine_label(ctx) -> str:
    renderer = ctx.info.get("GL_RENDERER", "unknown GL")
    return f"{renderer}, {os.cpu_count()} CPU cores, {platform.machine()} {platform.system()}"


def _log(message: str) -> None:
    print(message, flush=True)


def run(args) -> int:
    from render.gpu.context import create_headless_context
    from render.validation import benchmark as bm
    from render.validation.bench_report import COLUMNS, draw_chart, format_report, speed_goals, write_csv
    from render.validation.bench_skies import LUMINANCE
    from render.validation.paper_and_update_paths import paper_and_update_paths

    out = Path(args.out)
    if args.large:
        return run_large(args, out)
    config = bm.BenchConfig.make(args.quick)
    overrides = {name: value for name, value in (("deltas", args.deltas), ("shadow_resolutions", args.resolutions),
                                                 ("scenes", args.scenes), ("repeats", args.repeats)) if value is not None}
    config = dataclasses.replace(config, **overrides)
    problem = bm.config_problem(config)
    if problem:
        print(f"skylight bench: {problem}", file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    ctx = create_headless_context()
    label = machine_label(ctx)
    t0 = time.perf_counter()
    runs = len(config.scenes) * len(config.deltas) * len(config.modes) * len(config.shadow_resolutions)
    if config.quick:
        _log(f"skylight bench --quick on {label}: {runs} frames at {config.size}², expected under 2 minutes")
    else:
        est = bm.estimate_full_seconds(ctx, config)
        _log(f"skylight bench (full sweep) on {label}: {runs} frames at {config.size}², "
             f"estimated {est / 60:.0f} min (from a calibration run; progress below)")
    _log("sweep:")
    rows, checks = bm.sweep(ctx, config, log=_log)
    _log("paper's experiment, then the update paths on its renderer:")
    paper, paths = paper_and_update_paths(ctx, config, log=_log)
    radiance = None
    if not args.no_radiance:
        _log("Radiance side by side:")
        try:
            from render.validation.radiance_compare import compare

            radiance = compare(ctx, LUMINANCE, deltas=(15.0, 10.0, 5.0) if config.quick else (15.0, 10.0, 5.0, 2.5, 1.0),
                               ambient_divisions=(256, 1024) if config.quick else (256, 1024, 4096),
                               modes=("float",) if config.quick else ("float", "bits"),
                               resolutions=(256, 512) if config.quick else (256, 512, 1024), log=_log)
        except RuntimeError as exc:
            _log(f"  skipped: {exc}")
    _log("points: per-receiver against per-element maps, and Radiance:")
    from render.validation.points_bench import format_points, points_bench

    points = points_bench(ctx, log=_log, radiance=not args.no_radiance, quick=config.quick)
    goals = speed_goals(rows, paper, paths, radiance)
    ctx.release()

    write_csv(rows, out / "bench.csv", COLUMNS)
    draw_chart(rows, out / "bench.png", f"skylight bench{' --quick' if config.quick else ''}: {label}")
    report = {"machine": label, "quick": config.quick, "config": dataclasses.asdict(config), "reference_checks": checks,
              "paper": paper, "update_paths": paths, "radiance": radiance, "points": points, "goals": goals,
              "seconds": time.perf_counter() - t0}
    (out / "bench.json").write_text(json.dumps(report, indent=2, default=str))
    print()
    print(format_report(rows, checks, paper, paths, radiance, goals, label))
    print("\n".join(format_points(points)))
    print(f"\nwrote {out / 'bench.csv'}, {out / 'bench.png'}, {out / 'bench.json'} "
          f"({time.perf_counter() - t0:.0f} s in all)")
    return 0


def run_large(args, out: Path) -> int:
    """``--large``: the large-models table (``app.commands.bench_large``), printed and written."""
    from app.commands.bench_large import LARGE_SIZES, format_large, run_large_models
    from render.gpu.context import create_headless_context

    ctx = create_headless_context()
    label = machine_label(ctx)
    ctx.release()
    out.mkdir(parents=True, exist_ok=True)
    sizes = args.large_sizes or LARGE_SIZES
    _log(f"skylight bench --large on {label}: {', '.join(f'{n:,}' for n in sizes)} triangles, "
         f"each command stopped after {args.large_limit:.0f} s")
    t0 = time.perf_counter()
    rows = run_large_models(out / "large_models", sizes, args.large_limit, log=_log)
    table = format_large(rows, label, args.large_limit)
    (out / "large_models.md").write_text(table + "\n", encoding="utf-8")
    print()
    print(table)
    print(f"\nwrote {out / 'large_models.md'} ({time.perf_counter() - t0:.0f} s in all)")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(0)
