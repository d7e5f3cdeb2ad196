"""``skylight render SCENE --out FILE.png|FILE.exr``: an illuminance image of the scene's view."""
from __future__ import annotations

from app.render_options import (
    ProgressLine,
    add_accuracy_arguments,
    add_camera_arguments,
    add_display_arguments,
    add_scene_arguments,
    add_sky_and_scene_defaults,
    load_scene_from_args,
    settings_from_args,
)


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser("render", help="render an illuminance image (PNG with legend, or EXR in lux)")
    add_scene_arguments(parser)
    parser.add_argument("--out", required=True, metavar="FILE", help="output .png (view + legend + caption) or .exr (float32 lux, linear RGB, mask); checked before rendering")
    add_sky_and_scene_defaults(parser)
    add_accuracy_arguments(parser)
    add_display_arguments(parser)
    add_camera_arguments(parser)
    parser.set_defaults(handler=run)


def run(args) -> int:
    from app.pipeline import check_output_path, export_image, render_scene_image
    from app.render_options import (
        print_accuracy_notes,
        print_measured_memory,
        print_sky_and_sun,
        sun_requested_from_args,
    )

    check_output_path(args.out)  # before anything is loaded or rendered
    scene = load_scene_from_args(args, "render")
    settings = settings_from_args(args, scene)
    print_sky_and_sun(settings)
    result = render_scene_image(settings, scene, progress=ProgressLine("render"),
                                sun_requested=sun_requested_from_args(args))
    print(result.plan.format())
    print_accuracy_notes(result.plan, settings, args)
    export_image(args.out, result, settings, scene.name)
    e = result.illuminance[result.mask]
    if e.size:
        print(f"illuminance: min {e.min():.1f} lx, median {float(_median(e)):.1f} lx, max {e.max():.1f} lx "
              f"({result.stats.seconds.get('total', 0):.2f} s)")
    stats = result.stats
    if stats.visibility_pairs:
        print(f"visibility: {stats.visibility_lookups:,} of {stats.visibility_pairs:,} receiver × element pairs tested "
              f"({stats.visibility_lookups / stats.visibility_pairs:.0%}); the others see no occluder that high")
    print(f"wrote {args.out}")
    print_measured_memory(result.plan)
    return 0


def _median(values):
    import numpy as np

    return np.median(values)
