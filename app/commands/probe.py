"""``skylight probe SCENE --points FILE.csv``: illuminance at probe points (same GPU path as images)."""
from __future__ import annotations

import sys

import numpy as np

from app.render_options import (add_sky_and_scene_defaults, ProgressLine, add_accuracy_arguments, add_scene_arguments, load_scene_from_args,
                                settings_from_args)


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser("probe", help="illuminance [lx] at points given in a CSV (x,y,z,nx,ny,nz)")
    add_scene_arguments(parser)
    parser.add_argument("--points", required=True, metavar="FILE.csv", help="CSV with header x,y,z,nx,ny,nz (scene coordinates)")
    parser.add_argument("--out", metavar="FILE.csv", help="write the CSV here instead of standard output")
    add_sky_and_scene_defaults(parser)
    add_accuracy_arguments(parser)
    parser.set_defaults(handler=run)


def probe_values(settings, scene, points, normals, progress=None, ctx=None):
    from app.pipeline import build_inputs
    from render.context import create_headless_context
    from render.renderer import Renderer

    own = ctx is None
    ctx = ctx or create_headless_context()
    renderer = Renderer(ctx, scene, settings.render_settings())
    try:
        inputs = build_inputs(settings, scene)
        return renderer.render_probes(points, normals, inputs.elements, inputs.sun, settings.render_settings(), progress)
    finally:
        renderer.release()
        if own:
            ctx.release()


def run(args) -> int:
    from render.export import write_csv
    from render.scene import load_probe_points

    settings = settings_from_args(args)
    scene = load_scene_from_args(args)
    points, normals = load_probe_points(scene, args.points)
    result = probe_values(settings, scene, points, normals, progress=ProgressLine("probe"))
    print(result.plan.format(), file=sys.stderr)
    scene_points = scene.points_from_local(points)
    raw = np.genfromtxt(args.points, delimiter=",", names=True, dtype=None, encoding="utf-8", comments="#")
    scene_normals = np.column_stack([np.atleast_1d(raw[c]).astype(float) for c in ("nx", "ny", "nz")])
    rows = np.column_stack([scene_points, scene_normals, result.illuminance])
    header = ["x", "y", "z", "nx", "ny", "nz", "illuminance"]
    if args.out:
        write_csv(args.out, header, rows, float_format="%.6f")
        print(f"wrote {len(rows)} probes to {args.out}", file=sys.stderr)
    else:
        print(",".join(header))
        for row in rows:
            print(",".join(f"{v:.6f}" for v in row))
    return 0
