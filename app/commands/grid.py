"""``skylight grid SCENE --plane HEIGHT --spacing S --out DIR``: illuminance on a sensor grid.

The grid (see :mod:`render.analysis.grids` for every convention):

- a horizontal work plane ``--plane`` metres above ground level (the scene's lowest z), or above
  the ``--face`` boundary's plane; boundary: ``--face INDEX|MATERIAL``, ``--rect XMIN YMIN XMAX
  YMAX`` (world metres east/north), or by default the scene's footprint (XY bounds of the
  non-ground geometry; the whole bounds for a ground-only scene); points inside (or on) closed
  solids, and points on a wall (within 1 mm of a vertical face: in its plane), are dropped;
- or ``--facade INDEX|MATERIAL|MATERIAL:DIRECTION``: sensors 1 cm in front of a wall polygon,
  facing out (``walls:S``: the material's walls facing south, or an azimuth in degrees); a
  selection spanning several planes gets every plane's sensors but those inside solids (the
  walls' faces into rooms included: pick face indices for the outside alone), or, where every
  sensor is inside a solid, is refused with a list of its planar groups to pick from.

``--list-faces`` prints the model's planar face groups (face index, material, orientation as a
compass direction and azimuth, area, centroid in world metres) and exits.

Outdoor sensors (render.analysis.outdoor.classify_sensors: nothing above, or outside the walls as
under an overhang): ``grid`` keeps them and prints how many there are; ``df`` (an interior
measure) drops them, and sensors inside walls that are not closed solids, unless
``--include-outdoor``; a grid with no indoor sensor at all (courtyard, open ground) is kept whole.

Computed through the renderer's probe path under the sky of the sky flags (``--sky`` and its
model flags, the sun flags, ``--dtheta/--dphi/--subsamples``; app/sky_options.py) and the
accuracy flags, it prints the plan, the grid and the statistics table (mean, minimum, median,
maximum, uniformity min/mean, share at or above ``--target``) and writes into DIR:
``grid.csv`` (x,y,z,nx,ny,nz in scene coordinates, values), ``grid.vtp`` (world frame, values as
point data), ``grid.png`` (3D picture, false colour and scalar bar; ``--no-picture`` skips it)
and, with ``--surfaces``, ``surfaces.vtp`` (illuminance at every triangle corner of the model).

``skylight df`` (app/commands/df.py) is the same with the CIE overcast sky by default and the
daylight factor (sky component) as the main quantity.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass, replace
from pathlib import Path

from app.render_options import (
    ProgressLine,
    add_accuracy_arguments,
    add_point_method_arguments,
    add_refine_arguments,
    add_sky_and_scene_defaults,
    apply_analysis_discretisation,
    print_scene_notes,
    sun_not_drawn_note,
    use_analysis_discretisation,
)
from app.settings import REFINE_OFF
from sky_models.errors import InputError

#: Default work-plane height [m] (EN 17037's reference plane 0.85 m above the floor).
DEFAULT_PLANE_M = 0.85


def add_scene_arguments(parser) -> None:
    parser.add_argument("scene", metavar="SCENE", help="scene.toml, a folder holding one, or a bare mesh (OBJ, glTF/GLB, STL, PLY) or Radiance scene file (.rad)")
    parser.add_argument("--up", choices=("z", "y"), help="up axis of a bare mesh (given with a scene.toml: overrides its mesh.up)")
    parser.add_argument("--units", choices=("m", "cm", "mm", "ft", "in"),
                        help="units of a bare mesh (given with a scene.toml: overrides its mesh.units)")
    parser.add_argument("--settings", metavar="FILE",
                        help="JSON settings file (as saved by the GUI): its sky, sun and accuracy; flags override it")
    parser.add_argument("--verbose", action="store_true",
                        help="at the end, print a table of where the time and memory went, stage by stage (stderr)")
    parser.add_argument("--skip-instances", action="store_true",
                        help="leave a Radiance scene's octree instances and meshes out (noted: the daylight is then "
                             "overstated) instead of refusing them")


def add_grid_arguments(parser, *, out_required: bool, interior: bool = False) -> None:
    """Grid geometry and output flags shared by ``grid`` and ``df`` (``interior``: df's --include-outdoor).

    ``--spacing`` (and ``--out`` where ``out_required``) are checked by :func:`run_analysis`, so
    that ``--list-faces`` needs neither.
    """
    group = parser.add_argument_group("sensor grid (lengths in the scene's units, or with a unit: 0.85m, 85cm, 2.8ft)")
    group.add_argument("--plane", type=length, metavar="HEIGHT",
                       help=f"work plane height above the floor under the grid (the lowest level of horizontal "
                            f"faces under a quarter of its points; else the lowest z), or above the --face "
                            f"boundary (default {DEFAULT_PLANE_M} m)")
    group.add_argument("--spacing", type=length, metavar="S", help="distance between sensors (required)")
    group.add_argument("--wall-margin", type=length, metavar="M",
                       help="drop work-plane sensors nearer than M to a wall (the perimeter band a daylight "
                            "assessment leaves out, commonly 0.5 m); default 0: none")
    where = group.add_mutually_exclusive_group()
    where.add_argument("--face", metavar="INDEX|MATERIAL",
                       help="boundary from a face of the model: a face index (its coplanar connected polygon) "
                            "or a material name (its upward-facing horizontal faces)")
    where.add_argument("--rect", type=length, nargs=4, metavar=("XMIN", "YMIN", "XMAX", "YMAX"),
                       help="boundary rectangle east/north in world coordinates, in the scene's units or with a unit "
                            "(a negative corner with a unit, -10m, reads as an option: give negative corners as plain "
                            "numbers)")
    where.add_argument("--facade", metavar="INDEX|MATERIAL[:DIR]",
                       help="a facade grid instead of a work plane: a wall polygon (face index, see --list-faces), "
                            "a material's coplanar walls, or MATERIAL:DIR, its walls facing DIR (N, NE, ..., NW "
                            "or an azimuth in degrees); walls in several planes: all their sensors but those "
                            "inside solids (faces into rooms included)")
    group.add_argument("--list-faces", action="store_true",
                       help="print the model's planar face groups (index, material, orientation, area, centroid) "
                            "and exit")
    if interior:
        group.add_argument("--include-outdoor", action="store_true",
                           help="keep work-plane sensors with open sky above or outside the walls (by default "
                                "they are dropped: the daylight factor is an interior measure)")
    group.add_argument("--target", type=float, help="threshold for the 'share >=' statistic (lx for grid, %% for df)")
    group.add_argument("--surfaces", action="store_true",
                       help="also write surfaces.vtp: illuminance at every triangle corner of the model (not edge-refined)")
    group.add_argument("--no-picture", action="store_true", help="do not render the 3D picture")
    add_refine_arguments(group)
    add_point_method_arguments(group)
    group.add_argument("--out", metavar="DIR",
                       help="folder for the CSV, VTK and PNG files (created if missing)"
                            + (" (required)" if out_required else ""))
    parser.set_defaults(out_required=out_required)


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser("grid", help="illuminance [lx] on a work-plane or facade sensor grid, with "
                                                "statistics, CSV, VTK and a 3D picture")
    add_scene_arguments(parser)
    add_grid_arguments(parser, out_required=True)
    add_sky_and_scene_defaults(parser)  # --sky optional: a --settings file's sky stands
    add_accuracy_arguments(parser)
    use_analysis_discretisation(parser)
    parser.set_defaults(handler=run)


@dataclass(frozen=True)
class Length:
    """A length flag as given: a number, and its unit where one was written (else the scene's)."""

    value: float
    unit: str | None

    def metres(self, scene) -> float:
        from render.scene.model import UNITS

        return self.value * (UNITS[self.unit] if self.unit else float(scene.unit_scale))


def length(text: str) -> Length:
    """``0.85`` (the scene's units), ``0.85m``, ``85cm``, ``850mm``, ``2.8ft``, ``33in``."""
    import argparse
    import math
    import re

    from render.scene.model import UNITS

    found = re.fullmatch(r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([a-z]*)\s*", text)
    if not found or (found.group(2) and found.group(2) not in UNITS):
        raise argparse.ArgumentTypeError(f"expected a length such as 0.85, 0.85m, 85cm or 2.8ft "
                                         f"(units: {', '.join(UNITS)}), got {text!r}")
    value = float(found.group(1))
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite length, got {text!r}")
    return Length(value, found.group(2) or None)


def _metres(value, scene):
    return None if value is None else value.metres(scene) if isinstance(value, Length) else float(value)


def make_grid(args, scene):
    """The SensorGrid the flags describe (lengths in the scene's units unless they name one)."""
    from render.analysis.placement import facade_grid, work_plane_grid

    spacing, plane, margin = (_metres(getattr(args, name, None), scene) for name in ("spacing", "plane", "wall_margin"))
    rect = None if args.rect is None else [_metres(v, scene) for v in args.rect]

    if args.facade is not None:
        if plane is not None:
            raise InputError("--plane does not apply to a facade grid (--facade): sensors sit 1 cm in front of the wall")
        if margin:
            raise InputError("--wall-margin applies to a work plane, not to a facade grid (--facade)")
        return facade_grid(scene, args.facade, spacing)
    height = DEFAULT_PLANE_M if plane is None else plane
    return work_plane_grid(scene, height, spacing, face=args.face, rect=rect, wall_margin=margin or 0.0)


def _out_dir(path) -> Path | None:
    from render.output.atomic_files import prepare_folder

    return None if path is None else prepare_folder(path, f"--out {path}")


@dataclass(frozen=True)
class AnalysisInputs:
    """What ``grid``/``df`` compute with, and what the picture's caption says of it."""

    settings: object        # RenderSettings
    elements: object        # SkyElements, or None (--sky none)
    refined: object         # the edge refinement's skies at Δ/2, Δ/4, …, or None
    sun: object             # the direct sun asked for (Sun), or None
    label: str              # the sky and Δ (app.pipeline.sky_label)
    model: object           # the sky model, or None
    where: str = ""         # the time and place the sun came from (app.pipeline.where_and_when)


def settings_inputs_from_args(args, scene, *, with_sun: bool = True) -> AnalysisInputs:
    """The render settings, sky elements, their Δ/2 children or None, the sun and the labels from
    ``--settings FILE`` (or the defaults) with the given flags applied: the path every command
    takes (``settings_from_args``, ``build_inputs``)."""
    from app.pipeline import build_inputs, settings_where, sky_label
    from app.render_options import settings_from_args, sun_requested_from_args
    from app.sky_options import print_model_notes

    settings = settings_from_args(args, scene)      # the scene's [site]: --time alone, the place note
    inputs = build_inputs(settings, scene, sun_requested_from_args(args))
    print_model_notes(inputs.model)
    sun = inputs.sun if with_sun else None
    acc = settings.accuracy
    label = sky_label(inputs.model if inputs.elements is not None else None, acc.dtheta_deg, acc.dphi_deg)
    if inputs.elements is None and (sun is None or not sun.direct_normal_illuminance):
        raise InputError("nothing to compute: no sky in the settings and no sun with a direct normal illuminance")
    refined = settings.refined_sky_elements(inputs.model, getattr(args, "refine_levels", None)) \
        if inputs.elements is not None else None
    return AnalysisInputs(settings.render_settings(), inputs.elements, refined, sun, label, inputs.model,
                          settings_where(settings, getattr(scene, "site", None)))


def run_analysis(args, *, daylight_factor: bool, stem: str, with_sun: bool = True) -> int:
    """Shared body of ``grid`` and ``df``: render the grid, print the table, write the files."""
    from app.pipeline import picture_caption
    from render.analysis.faces import format_face_groups
    from render.analysis.grid_files import surface_samples, write_grid_csv, write_grid_vtk, write_surface_vtk
    from render.analysis.grid_picture import DF_TITLE, ILLUMINANCE_TITLE, PictureError, render_picture
    from render.analysis.outdoor import classify_sensors, drop_outdoor
    from render.analysis.results import DF_NAME, compute_grid, format_statistics, grid_statistics, illuminance_quantity
    from render.gpu.context import create_headless_context
    from render.gpu.renderer import Renderer
    from render.output.atomic_files import check_target
    from render.scene import load_scene

    apply_analysis_discretisation(args)
    scene = load_scene(args.scene, up=args.up, units=args.units, skip_instances=args.skip_instances)
    print_scene_notes(scene, stem)
    if getattr(args, "list_faces", False):
        print(format_face_groups(scene))
        return 0
    if args.spacing is None:
        raise InputError("the following argument is required: --spacing S (distance between sensors [m])")
    if getattr(args, "out_required", False) and args.out is None:
        raise InputError("the following argument is required: --out DIR")
    grid = make_grid(args, scene)
    if grid.kind == "work plane":
        if daylight_factor and not getattr(args, "include_outdoor", False):
            grid, _, note = drop_outdoor(scene, grid)
            print(f"{stem}: {note}", file=sys.stderr)
        else:
            outdoor = int(classify_sensors(scene, grid.points)[0].sum())
            print(f"{stem}: note: {outdoor} of {len(grid)} sensors are outdoors (open sky above, or outside the walls, "
                  "e.g. under an overhang); they are kept" + ("" if daylight_factor else
                                                            " (skylight df drops them)"), file=sys.stderr)
    if args.sky is None and not getattr(args, "settings", None):
        raise InputError("give a sky model with --sky (or a settings file with --settings FILE)")
    inputs = settings_inputs_from_args(args, scene, with_sun=with_sun)
    settings, elements, refined, sun = inputs.settings, inputs.elements, inputs.refined, inputs.sun
    if daylight_factor and elements is None:
        raise InputError("the daylight factor needs a sky (not --sky none)")
    model = inputs.model
    overcast = model is not None and (model.name == "cie-overcast" or
                                      (model.name == "cie" and int(model.parameters.get("cie_type", 0)) == 1))
    if daylight_factor and model is not None and not overcast:
        print(f"{stem}: note: a daylight factor is defined under the CIE standard overcast sky (--sky cie-overcast, "
              f"or CIE S 011 type 1); under {inputs.label.split(', Δθ')[0]} these are that sky's ratios of sky "
              "illuminance to its unobstructed horizontal illuminance", file=sys.stderr)
    out = _out_dir(args.out)
    targets = _targets(out, stem, surfaces=bool(args.surfaces), picture=not args.no_picture)
    for path in targets:          # before rendering: a render is minutes at fine Δ
        check_target(path)
    print(f"{stem}: {grid.describe()}", file=sys.stderr)
    ctx = create_headless_context()
    renderer = Renderer(ctx, scene, settings)
    try:
        result = compute_grid(renderer, grid, elements, sun, settings, progress=ProgressLine(stem), refined=refined)
        if refined is None and elements is not None:
            result.plan.skip("edge refinement", 1, REFINE_OFF)
        if not with_sun:
            result.plan.skipped = [replace(p, reason="a daylight factor is the sky's alone: no sun pass")
                                   if p.name == "sun" else p for p in result.plan.skipped]
        corner = None
        if args.surfaces and out is not None:
            points, normals = surface_samples(scene)
            corner = renderer.render_probes(points, normals, elements, sun, settings,
                                            progress=ProgressLine("surfaces")).illuminance
    finally:
        renderer.release()
        ctx.release()
    print(result.plan.format(), file=sys.stderr)
    sun_note = sun_not_drawn_note(result.plan)
    if sun_note:
        print(f"{stem}: {sun_note}", file=sys.stderr)

    arrays = {"illuminance_lx": result.illuminance}
    tables = []
    if daylight_factor:
        if result.daylight_factor is None:
            raise InputError("the sky's unobstructed horizontal illuminance is 0 lx: no daylight factor")
        name = DF_NAME if grid.kind == "work plane" else \
            "vertical sky component (VSC: sky only, no reflected light)"
        target = 2.0 if args.target is None else args.target
        tables.append(grid_statistics(result.daylight_factor, quantity=name, unit="%", target=target))
        arrays["df_sky_component_pct"] = result.daylight_factor
        tables.append(grid_statistics(result.sky_illuminance, quantity="sky illuminance", unit="lx"))
        print(f"unobstructed horizontal illuminance of the discretised sky: {result.unobstructed_horizontal:.1f} lx")
    else:
        tables.append(grid_statistics(result.illuminance, quantity=illuminance_quantity(result.plan, elements is not None),
                                      unit="lx", target=args.target))
    print(format_statistics(*tables, title=f"{scene.name}: {grid.describe()}\nsky: {inputs.label}"))

    if out is None:
        return 0
    written = []
    try:   # every file or none: a failure removes the ones this run wrote
        written.append(write_grid_csv(targets[0], scene, grid, arrays))
        written.append(write_grid_vtk(targets[1], scene, grid, arrays))
        if corner is not None:
            written.append(write_surface_vtk(out / "surfaces.vtp", scene, corner))
        if not args.no_picture:
            values, title = (result.daylight_factor, DF_TITLE) if daylight_factor else (result.illuminance, ILLUMINANCE_TITLE)
            caption = picture_caption(scene, grid, inputs.label, inputs.model, sun, result.plan.includes("sun"),
                                      settings, refined, inputs.where)
            written.append(render_picture(targets[-1], scene, grid, values, title=title, caption=caption))
    except (PictureError, InputError, OSError) as exc:
        for path in written:
            Path(path).unlink(missing_ok=True)
        print(f"skylight: error: {exc}" + (f" (removed {', '.join(map(str, written))})" if written else ""),
              file=sys.stderr)
        return 2
    for path in written:
        print(f"wrote {path}")
    return 0


def _targets(out: Path | None, stem: str, surfaces: bool, picture: bool) -> list[Path]:
    """The files ``grid``/``df`` will write into ``out``: the CSV, the VTK grid, then the surfaces'
    VTK and the picture when asked for."""
    if out is None:
        return []
    return [out / f"{stem}.csv", out / f"{stem}.vtp"] + ([out / "surfaces.vtp"] if surfaces else []) \
        + ([out / f"{stem}.png"] if picture else [])


def run(args) -> int:
    return run_analysis(args, daylight_factor=False, stem="grid")
