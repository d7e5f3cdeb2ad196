"""``skylight probe SCENE --points FILE.csv``: illuminance at probe points (same GPU path as images)."""
from __future__ import annotations

import sys

import numpy as np

from app.render_options import (
    ProgressLine,
    add_accuracy_arguments,
    add_point_method_arguments,
    add_refine_arguments,
    add_scene_arguments,
    add_sky_and_scene_defaults,
    apply_analysis_discretisation,
    load_scene_from_args,
    settings_from_args,
    use_analysis_discretisation,
)
from app.settings import REFINE_OFF


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser("probe", help="illuminance [lx] at points given in a CSV (x,y,z,nx,ny,nz): the input columns + illuminance")
    add_scene_arguments(parser)
    parser.add_argument("--points", required=True, metavar="FILE.csv",
                        help="CSV with header x,y,z,nx,ny,nz (scene coordinates; commas, semicolons, tabs or spaces), "
                             "or a Radiance points file (rows of x y z dx dy dz, no header); other columns are copied "
                             "to the output")
    parser.add_argument("--out", metavar="FILE.csv", help="write the CSV here instead of standard output")
    add_refine_arguments(parser)
    add_point_method_arguments(parser)
    add_sky_and_scene_defaults(parser)
    add_accuracy_arguments(parser)
    use_analysis_discretisation(parser)
    parser.set_defaults(handler=run)


def probe_values(settings, scene, points, normals, progress=None, ctx=None, sun_requested=None, refine_levels=None):
    """Illuminance at probe points (local frame) for these settings, on a headless context.

    ``refine_levels`` (default ``settings.accuracy.refine_levels``; 0: none): replace each element a
    probe may see partly by its four Δ/2 children, those still on an edge by theirs, …
    (``Renderer.render_probes(refined=...)``).
    """
    from app.pipeline import build_inputs, explain_plan, headless_renderer

    with headless_renderer(settings, scene, ctx) as renderer:
        inputs = build_inputs(settings, scene, sun_requested)
        refined = settings.refined_sky_elements(inputs.model, refine_levels) if inputs.elements is not None else None
        result = renderer.render_probes(points, normals, inputs.elements, inputs.sun, settings.render_settings(), progress,
                                        refined=refined)
        if refined is None and inputs.elements is not None:
            result.plan.skip("edge refinement", 1, REFINE_OFF)
        explain_plan(result.plan, settings, inputs)
        return result


def run(args) -> int:
    """The input CSV's columns, as written, plus ``illuminance`` [lx]; the CSV is read once."""
    import csv

    from app.pipeline import check_output_path
    from app.render_options import (
        print_accuracy_notes,
        print_measured_memory,
        print_sky_and_sun,
        sun_requested_from_args,
    )
    from render.analysis.solids import buried_probes
    from render.output.csv_files import write_csv
    from render.scene import read_probe_table

    apply_analysis_discretisation(args)

    if args.out:
        check_output_path(args.out, formats=None)  # before rendering
    scene = load_scene_from_args(args, "probe")
    settings = settings_from_args(args, scene)
    print_sky_and_sun(settings, file=sys.stderr)
    points, normals, header, table = read_probe_table(scene, args.points)
    buried = np.flatnonzero(buried_probes(scene, points, normals))
    if len(buried):
        listed = ", ".join(str(i + 1) for i in buried[:10]) + (", …" if len(buried) > 10 else "")
        one = len(buried) == 1
        print(f"probe: note: {len(buried)} of {len(points)} probes {'lies' if one else 'lie'} inside a closed solid "
              f"or under the ground ({'probe' if one else 'probes'} {listed}, in file order): "
              f"{'it sees' if one else 'they see'} no sky, "
              f"so {'it reads' if one else 'they read'} 0 lx", file=sys.stderr)
    result = probe_values(settings, scene, points, normals, progress=ProgressLine("probe"),
                          sun_requested=sun_requested_from_args(args), refine_levels=args.refine_levels)
    # A probe under a finite ground plane still has a sliver of horizon under its edge, which an
    # element's sample may catch: buried probes read 0 lx, as the note above says.
    result.illuminance = np.array(result.illuminance, dtype=float)
    result.illuminance[buried] = 0.0
    print(result.plan.format(), file=sys.stderr)
    print_accuracy_notes(result.plan, settings, args, file=sys.stderr, where="probe")
    print_measured_memory(result.plan, file=sys.stderr)
    # Which method produced each value, and its stated bound: per-receiver maps, each probe's
    # (its texels on an open/blocked edge); per-element maps, the accumulation's rounding only
    # (the Δθ × Δφ discretisation is separate).
    method = "per-receiver" if result.method == "receivers" else "per-element"
    bounds = result.error_bounds if result.error_bounds is not None else \
        np.full(len(points), float(result.plan.error_bound_lux))
    bounds = np.where(np.isin(np.arange(len(points)), buried), 0.0, bounds)
    out_header = [*header, "illuminance_lx", "method", "error_bound_lx"]
    rows = [[*row, f"{float(e):.6f}", method, f"{float(b):.6f}"]
            for row, e, b in zip(table, np.asarray(result.illuminance, dtype=float), bounds)]
    if args.out:
        write_csv(args.out, out_header, rows)
        print(f"wrote {len(rows)} probe{'s' if len(rows) != 1 else ''} to {args.out}", file=sys.stderr)
    else:
        writer = csv.writer(sys.stdout, lineterminator="\n")
        writer.writerow(out_header)
        writer.writerows(rows)
    return 0
