"""``skylight plan SCENE``: the effect plan (passes run and skipped, with reasons) without rendering."""
from __future__ import annotations

from app.render_options import (
    ANALYSIS_DELTA_DEG,
    add_accuracy_arguments,
    add_camera_arguments,
    add_display_arguments,
    add_point_method_arguments,
    add_refine_arguments,
    add_scene_arguments,
    add_sky_and_scene_defaults,
    apply_analysis_discretisation,
    load_scene_from_args,
    settings_from_args,
)
from app.settings import REFINE_OFF


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser("plan", help="print the effect plan of a render without rendering it")
    add_scene_arguments(parser)
    parser.add_argument("--points", metavar="FILE.csv", help="plan a probe request for these points instead of the view "
                                                              "(as `skylight probe` does it: 2° elements by default)")
    add_refine_arguments(parser)
    add_point_method_arguments(parser)
    add_sky_and_scene_defaults(parser)
    add_accuracy_arguments(parser)
    add_display_arguments(parser)
    add_camera_arguments(parser)
    for action in parser._actions:     # the view's Δ, or the probes' with --points
        if action.dest in ("dtheta", "dphi"):
            action.help = action.help.rstrip(")") + f"; {ANALYSIS_DELTA_DEG:g} with --points, as `skylight probe`)"
    parser.set_defaults(handler=run)


def run(args) -> int:
    from app.pipeline import build_inputs, explain_plan, headless_renderer
    from app.render_options import print_accuracy_notes, print_sky_and_sun, sun_requested_from_args
    from render.scene import load_probe_points

    if args.points:  # the plan of `skylight probe`: its discretisation
        apply_analysis_discretisation(args)
    elif args.refine_levels is not None:
        from sky_models.errors import InputError

        raise InputError("--refine-levels and --no-refine plan a probe request: give --points FILE.csv")
    scene = load_scene_from_args(args, "plan")
    settings = settings_from_args(args, scene)
    print_sky_and_sun(settings)
    with headless_renderer(settings, scene) as renderer:
        inputs = build_inputs(settings, scene, sun_requested_from_args(args))
        if args.points:
            points, normals = load_probe_points(scene, args.points)
            levels = settings.accuracy.refine_levels if args.refine_levels is None else args.refine_levels
            plan = renderer.plan_probes(points, normals, inputs.elements, inputs.sun, refine=bool(levels))
            if not levels and inputs.elements is not None:
                plan.skip("edge refinement", 1, REFINE_OFF)
            elif levels and inputs.elements is not None:
                from render.gpu.refinement import REFINE_PAIR_LIMIT

                plan.run("edge refinement", levels,
                         "levels (Δ/2, Δ/4, …) of the elements each probe sees partly, drawn after the render: "
                         f"which they are is known from its visibility (at most {REFINE_PAIR_LIMIT} pairs per level)")
        else:
            plan = renderer.plan_image(inputs.camera, settings.display.width, settings.display.height,
                                       inputs.elements, inputs.sun)
    explain_plan(plan, settings, inputs)
    print(plan.format())
    print_accuracy_notes(plan, settings, args, where="probe" if args.points else "pixel")
    return 0
