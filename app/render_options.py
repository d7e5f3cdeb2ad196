"""CLI flags shared by ``render``, ``probe`` and ``plan``: scene, settings file, accuracy, display.

Flags build one ``Settings`` object (docs/design.md §5): start from ``--settings FILE`` (or the
defaults), then apply every flag given on the command line.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from app.settings import Settings
from render.gpu.accumulation import MODES
from render.output.colour_scale import COLORMAPS
from sky_models.errors import InputError


def add_sky_and_scene_defaults(parser: argparse.ArgumentParser) -> None:
    """Sky flags of ``app.sky_options`` that are optional here: unset flags keep the settings file's values."""
    from app.sky_options import add_sky_arguments

    add_sky_arguments(parser, require_sky=False, scene_site=True)
    parser.set_defaults(dtheta=None, dphi=None, subsamples=None, elevation=None)


#: Δθ = Δφ of the analysis commands (probe, grid, df) without --settings: finer than the viewport's 5°.
#: Against Radiance and the CPU ray cast, 5° elements put the house's room sensors off by 6.5 % on
#: average (up to 40 % behind small windows), 2° by 3.4 %; a 165-sensor DF grid takes ~17 s at 2°.
ANALYSIS_DELTA_DEG = 2.0


def use_analysis_discretisation(parser: argparse.ArgumentParser) -> None:
    """Say in --dtheta/--dphi's help that this command defaults to ANALYSIS_DELTA_DEG."""
    for action in parser._actions:
        if action.dest in ("dtheta", "dphi"):
            axis = "zenith angle" if action.dest == "dtheta" else "azimuth"
            action.help = (f"sky element size in {axis} [°], divides {90 if action.dest == 'dtheta' else 360} "
                           f"(default {ANALYSIS_DELTA_DEG:g} for this analysis; a --settings file's value stands)")


def apply_analysis_discretisation(args: argparse.Namespace) -> None:
    """Without --settings, an unset --dtheta/--dphi becomes ANALYSIS_DELTA_DEG; a settings file's
    coarser Δ stands, with a note (a file saved from a 5° view would otherwise pass unseen)."""
    if getattr(args, "settings", None):
        if getattr(args, "dtheta", None) is None and getattr(args, "dphi", None) is None:
            acc = Settings.load(args.settings).accuracy
            if max(acc.dtheta_deg, acc.dphi_deg) > ANALYSIS_DELTA_DEG:
                print(f"note: Δθ {acc.dtheta_deg:g}° × Δφ {acc.dphi_deg:g}° from the settings file "
                      f"{Path(args.settings).name}, coarser than the {ANALYSIS_DELTA_DEG:g}° this analysis takes "
                      "without one; give --dtheta/--dphi to change it", file=sys.stderr)
        return
    for flag in ("dtheta", "dphi"):
        if getattr(args, flag, None) is None:
            setattr(args, flag, ANALYSIS_DELTA_DEG)


def add_refine_arguments(parser) -> None:
    """``--refine-levels N`` / ``--no-refine`` of probe, grid, df and plan --points (dest ``refine_levels``)."""
    from render.gpu.refinement import MAX_REFINE_LEVELS, REFINE_LEVELS

    def levels(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
        if not 0 <= value <= MAX_REFINE_LEVELS:
            raise argparse.ArgumentTypeError(f"must be 0 to {MAX_REFINE_LEVELS}, got {value}")
        return value

    where = parser.add_mutually_exclusive_group()
    where.add_argument("--refine-levels", type=levels, default=None, metavar="N",
                       help=f"levels of edge refinement, 0 to {MAX_REFINE_LEVELS} (default: a --settings file's, else "
                            f"{REFINE_LEVELS}): each element a sensor may see "
                            "partly, e.g. at a window's edge, is replaced by its four Δ/2 children, and those still "
                            "on an edge by theirs (Δ/4), and so on")
    where.add_argument("--no-refine", dest="refine_levels", action="store_const", const=0,
                       help="keep every element whole (= --refine-levels 0)")


def add_point_method_arguments(parser) -> None:
    """``--point-method`` and ``--receiver-resolution`` of probe, grid, df and plan --points."""
    from render.gpu.settings import POINT_METHODS, RenderSettings

    parser.add_argument("--point-method", choices=POINT_METHODS, default=None,
                        help="how the points are computed: 'elements' (a shadow map per sky element, the paper's "
                             "method), 'receivers' (a hemicube drawn from each point, the sky integrated texel by "
                             "texel), or 'auto' (default, unless a --settings file says otherwise): the one the "
                             "planner predicts cheaper, printed in the effect plan with the reason")
    parser.add_argument("--receiver-resolution", type=int, default=None, metavar="N",
                        help=f"the per-receiver maps' texels a face side, a power of two (default "
                             f"{RenderSettings.receiver_map_resolution}: 0.22° at a face's centre; the tiles an edge "
                             "crosses are drawn 8× finer)")


def add_scene_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", metavar="SCENE", help="scene.toml, a folder holding one, or a bare mesh (OBJ, glTF/GLB, STL, PLY) or Radiance scene file (.rad)")
    parser.add_argument("--up", choices=("z", "y"), help="up axis of a bare mesh (given with a scene.toml: overrides its mesh.up)")
    parser.add_argument("--units", choices=("m", "cm", "mm", "ft", "in"),
                        help="units of a bare mesh (given with a scene.toml: overrides its mesh.units; probe files are read in the same units)")
    parser.add_argument("--settings", metavar="FILE", help="JSON settings file (as saved by the GUI); flags override it")
    parser.add_argument("--verbose", action="store_true",
                        help="at the end, print a table of where the time and memory went, stage by stage (stderr)")
    parser.add_argument("--skip-instances", action="store_true",
                        help="leave a Radiance scene's octree instances and meshes out (noted: the daylight is then "
                             "overstated) instead of refusing them")


def add_accuracy_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("accuracy")
    group.add_argument("--mode", choices=MODES, help="accumulation mode (default bits)")
    group.add_argument("--slices", type=int, help="bit-decomposition slices S (default 8: the same result as the paper's 4, in fewer passes)")
    group.add_argument("--bits", type=int, help="fixed-point bits B (default 16)")
    group.add_argument("--shadow-resolution", type=int,
                       help="shadow-map resolution per sky element [texels] (default 1024; requests of up to 16 probe "
                            "points use at least 2048², drawn only around the probes)")
    group.add_argument("--sun-resolution", type=int, help="the sun's shadow-map resolution [texels] (default 2048; probes and grids "
                       "use at least 8192: one map over the probes' spread, 6 mm texels over 50 m)")
    group.add_argument("--no-sun", action="store_true", help="no direct-sun pass")
    group.add_argument("--memory-budget", type=float, metavar="GB",
                       help="the most a request may take [GB] (default: half this machine's memory); a request "
                            "predicted to need more streams its visibility, then uses smaller atlases and coarser "
                            "maps, with a note, or is refused before any work")


def add_display_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("display")
    group.add_argument("--view", choices=("falsecolor", "shaded"), help="false-colour illuminance or shaded view")
    group.add_argument("--colormap", choices=COLORMAPS, help="false-colour map")
    group.add_argument("--range", metavar="MIN:MAX", help="false-colour range [lx], e.g. 0:10000 (default automatic)")
    group.add_argument("--log", action="store_true", default=None, help="logarithmic false-colour scale")
    group.add_argument("--contours", type=int, help="number of isolux contour lines")
    group.add_argument("--width", type=int, help="image width [px]")
    group.add_argument("--height", type=int, help="image height [px]")
    group.add_argument("--no-caption", dest="caption", action="store_false", default=None,
                       help="PNG without the band under the view that names the sky, sun, date and accuracy")


def _parse_range(text: str) -> list:
    try:
        lo, hi = (float(x) for x in text.split(":"))
    except ValueError:
        raise InputError(f"--range must be MIN:MAX in lux, e.g. 0:10000, got {text!r}") from None
    return [lo, hi]


def print_sky_and_sun(settings: Settings, file=None) -> None:
    """The sky's model, parameters and derived values (``describe_sky``), and one line with the
    sun's position where it comes from a place and time (``--time``)."""
    from app.sky_options import describe_sky, note_default_day_of_year, print_model_notes

    model = settings.sky_model()
    if model is not None:
        print("\n".join(describe_sky(model)), file=file)
        print_model_notes(model)
        if settings.sky.model == "perez" and "day_of_year" not in settings.sky.parameters \
                and settings.sun.source != "site":
            note_default_day_of_year(file=sys.stderr)
    sun = settings.sun
    if sun.source == "site" and sun.local_time and sun.latitude_deg is not None:
        print(f"sun: altitude {sun.altitude_deg:.2f}°, azimuth {sun.azimuth_deg:.2f}° at {sun.local_time} "
              f"(latitude {sun.latitude_deg:.4f}°, longitude {sun.longitude_deg:.4f}°; NREL SPA)", file=file)


def settings_from_args(args: argparse.Namespace, scene=None) -> Settings:
    """Settings from ``--settings`` (or defaults) with every given flag applied.

    ``scene`` (optional): its ``[site]`` is the place for --time alone, and for a settings file
    whose sun comes from site and time without a latitude and longitude.
    """
    site = getattr(scene, "site", None)
    settings = Settings.load(args.settings) if getattr(args, "settings", None) else Settings()
    apply_sky_arguments(args, settings, site)
    if not getattr(args, "settings", None):
        check_sun_position_given(args, settings)
    settings.fill_site(site)
    settings.record_site_position()
    sun = settings.sun
    if sun.source == "site" and getattr(args, "latitude", None) is None and sun.latitude_deg is not None:
        from app.sky_options import note_place

        source = (f"weather file {Path(args.weather).name}" if getattr(args, "weather", None)
                  else f"sun in the settings file {Path(args.settings).name}" if getattr(args, "settings", None)
                  else "sun in the settings")
        note_place(args, sun.latitude_deg, sun.longitude_deg, site, source)
    acc = settings.accuracy
    for flag, attr in (("mode", "mode"), ("slices", "slices"), ("bits", "bits"),
                       ("shadow_resolution", "shadow_resolution"), ("sun_resolution", "sun_resolution"),
                       ("memory_budget", "memory_budget_gb"), ("point_method", "point_method"),
                       ("receiver_resolution", "receiver_map_resolution")):
        value = getattr(args, flag, None)
        if value is not None:
            setattr(acc, attr, value)
    if getattr(args, "no_sun", False):
        settings.sun.enabled = False
    disp = settings.display
    for flag in ("view", "colormap", "contours", "width", "height", "caption"):
        value = getattr(args, flag, None)
        if value is not None:
            setattr(disp, flag, value)
    if getattr(args, "range", None):
        disp.lux_range = _parse_range(args.range)
    if getattr(args, "log", None):
        disp.log = True
    if scene is not None:
        apply_camera_arguments(args, settings, scene)
    settings.validate()
    return settings


def add_camera_arguments(parser: argparse.ArgumentParser) -> None:
    from render.scene.views import NAMED_VIEWS

    group = parser.add_argument_group("camera (default: the scene file's [camera], else a view framing the "
                                      "buildings from the south-east)")
    group.add_argument("--camera", choices=("scene", *NAMED_VIEWS), metavar="VIEW",
                       help="a named view framing the buildings (their walls, not the terrain): "
                            f"{', '.join(NAMED_VIEWS)}; or scene (the scene file's [camera])")
    group.add_argument("--eye", dest="camera_eye", metavar="X,Y,Z", type=_triple,
                       help="camera position in scene coordinates and units")
    group.add_argument("--target", dest="camera_target", metavar="X,Y,Z", type=_triple,
                       help="point looked at, scene coordinates and units")
    group.add_argument("--fov", dest="camera_fov", type=float, metavar="DEG", help="vertical field of view [°] (default 50)")


def _triple(text: str) -> tuple[float, float, float]:
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected three numbers X,Y,Z, got {text!r}") from None
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected three finite numbers X,Y,Z, got {text!r}")
    return values


def apply_camera_arguments(args: argparse.Namespace, settings: Settings, scene) -> None:
    """--camera VIEW, or --eye and --target (scene coordinates), and --fov, into ``settings.camera``."""
    import numpy as np

    from app.settings import CameraSettings
    from render.scene.views import named_view

    view, eye, target, fov = (getattr(args, name, None) for name in ("camera", "camera_eye", "camera_target",
                                                                     "camera_fov"))
    if (eye is None) != (target is None):
        raise InputError("--eye and --target go together: give both (scene coordinates), or --camera VIEW")
    if eye is not None and view is not None:
        raise InputError("give --camera VIEW or --eye/--target, not both")
    if fov is not None and not 1.0 <= fov <= 170.0:
        raise InputError(f"--fov must be from 1 to 170 degrees, got {fov:g}")
    if eye is not None:
        position, look_at = scene.points_to_local(np.array(eye)), scene.points_to_local(np.array(target))
        if np.allclose(position, look_at):
            raise InputError("--eye and --target coincide")
        camera = CameraSettings(position.tolist(), look_at.tolist(), [0.0, 0.0, 1.0], fov or 50.0)
    elif view is not None and view != "scene":
        c = named_view(scene, view, fov or 50.0)
        camera = CameraSettings(c.position.tolist(), c.target.tolist(), c.up.tolist(), c.fov_deg)
    elif fov is not None:
        base = None if view == "scene" else settings.camera      # --camera scene: the scene file's camera
        if base is None:
            c = scene.camera
            base = CameraSettings(c.position.tolist(), c.target.tolist(), c.up.tolist(), c.fov_deg)
        camera = CameraSettings(list(base.position), list(base.target), list(base.up), fov)
    elif view == "scene":
        camera = None
    else:
        return
    settings.camera = camera


def check_sun_position_given(args: argparse.Namespace, settings: Settings) -> None:
    """Refuse a sky or a direct sun that depends on the sun's position when the command line gives
    none (and no settings file does): the defaults' 35° / 180° would decide the result unseen."""
    from app.sky_options import SUN_POSITION_NEEDED
    from sky_models.registry import SKY_MODELS, sky_depends_on_sun, validate_parameters

    if settings.sky.model in SKY_MODELS:       # a CIE type 16 is out of range before it lacks a sun
        validate_parameters(SKY_MODELS[settings.sky.model], settings.sky.parameters)
    if settings.sun.source == "site" or any(getattr(args, flag, None) is not None
                                            for flag in ("sun_altitude", "sun_azimuth", "time", "weather")):
        return
    model = settings.sky.model
    spec = SKY_MODELS.get(model)
    needs = None
    if sky_depends_on_sun(model, settings.sky.parameters):
        needs = (f"CIE sky type {int(settings.sky.parameters.get('cie_type', spec.parameter('cie_type').default))} "
                 "(only types 1, 3, 5 do not depend on the sun)" if model == "cie" else f"the {spec.label}")
    if needs is None and settings.sun.enabled and not getattr(args, "no_sun", False) \
            and settings.sun.direct_normal_illuminance is not None:
        needs = "a direct sun (--sun-illuminance)"
    if needs is not None:
        raise InputError(f"{needs} {SUN_POSITION_NEEDED}")


def sun_requested_from_args(args) -> bool | None:
    """True where the command line gives a sun (position or illuminance); None: as the settings say."""
    flags = ("sun_altitude", "sun_azimuth", "latitude", "longitude", "time", "sun_illuminance")
    return True if any(getattr(args, f, None) is not None for f in flags) else None


def print_accuracy_notes(plan, settings: Settings, args=None, file=None, where: str = "pixel") -> None:
    """The accumulation error bound per ``where`` (pixel, probe, sensor), named as such; the
    mode's warning where its arithmetic loses much; a note where --slices/--bits do nothing."""
    if getattr(plan, "bound_note", ""):
        print(f"largest stated bound {plan.error_bound_lux:.4g} lx per {where}: {plan.bound_note}", file=file)
    elif plan.error_bound_lux:
        print(f"accumulation error bound {plan.error_bound_lux:.4g} lx per {where} (rounding of the sum only; "
              "the Δθ×Δφ discretisation error is separate: compare with a finer Δ)", file=file)
    if getattr(plan, "warning", ""):
        print(f"warning: {plan.warning}", file=file)
    note = sun_not_drawn_note(plan)
    if note:
        print(note, file=file)
    mode_note(settings, args, file=file)


def mode_note(settings: Settings, args=None, file=None) -> None:
    """One line where --slices/--bits were given for a mode other than bits (they are ignored)."""
    if args is None or settings.accuracy.mode == "bits":
        return
    given = [f"--{f}" for f in ("slices", "bits") if getattr(args, f, None) is not None]
    if given:
        print(f"note: {' and '.join(given)} apply to --mode bits only; ignored for --mode {settings.accuracy.mode}",
              file=file)


def load_scene_from_args(args, stem: str = "scene"):
    """The scene of ``args`` (SCENE, --up, --units), its loader's notes printed as ``note:`` lines."""
    from render.scene import load_scene

    scene = load_scene(args.scene, up=args.up, units=args.units, skip_instances=getattr(args, "skip_instances", False))
    print_scene_notes(scene, stem)
    return scene


def print_scene_notes(scene, stem: str = "scene", file=None) -> None:
    """What the loader did to the model (faces dropped or flipped, a local origin, an up axis or
    units taken by default), one ``note:`` line each on stderr."""
    for note in scene.report.notes:
        print(f"{stem}: note: {scene.name}: {note}", file=file or sys.stderr)


def sun_not_drawn_note(plan) -> str | None:
    """A note where a sun was asked for (a position given) but has no direct normal illuminance:
    the sky model defines none (CIE general skies, uniform), so only the sky is computed. (A
    direct normal illuminance of 0, as a weather file's overcast hour gives, is no such case.)"""
    for skipped in plan.skipped:
        if skipped.name == "sun" and "no direct normal illuminance" in skipped.reason:
            return ("note: the sun's position is given but no direct sun is computed: this sky model "
                    "gives no direct normal illuminance; add --sun-illuminance LUX (e.g. from a weather file's "
                    "DNI × luminous efficacy) to include it")
    return None


def print_measured_memory(plan, file=None) -> None:
    """The run's measured peak memory beside the plan's prediction (``render.gpu.memory``)."""
    from render.stages import peak_rss_bytes

    if plan.predicted_peak_bytes:
        print(f"memory: measured peak {peak_rss_bytes() / 1e6:.0f} MB (predicted {plan.predicted_peak_bytes / 1e6:.0f} MB)",
              file=file)


class ProgressLine:
    """A one-line progress bar on stderr with the time so far and the time left: redrawn in place at
    most every ``TTY_INTERVAL_S`` on a terminal; without one (a log, CI), a new line every
    ``LOG_INTERVAL_S`` whatever the progress, so a long run never looks hung."""

    TTY_INTERVAL_S = 0.2
    LOG_INTERVAL_S = 10.0

    def __init__(self, label: str, stream=None, clock=time.perf_counter):
        self.label = label
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.clock = clock
        self._start = clock()
        self._shown = None      # when the last line was written

    def __call__(self, fraction: float, message: str = "") -> None:
        now = self.clock()
        interval = self.TTY_INTERVAL_S if self.tty else self.LOG_INTERVAL_S
        if fraction < 1.0 and self._shown is not None and now - self._shown < interval:
            return
        self._shown = now
        fraction = max(0.0, min(1.0, fraction))
        elapsed = now - self._start
        width = 30
        filled = int(round(width * fraction))
        bar = "#" * filled + "-" * (width - filled)
        if fraction >= 1.0:
            timing = f"{elapsed:.1f} s"
        elif fraction > 0.02 and elapsed > 0.5:
            timing = f"{elapsed:.1f} s, about {_duration(elapsed * (1.0 - fraction) / fraction)} left"
        else:
            timing = f"{elapsed:.1f} s"
        text = f"{self.label} [{bar}] {100 * fraction:5.1f}% {message} ({timing})"
        end = "\r" if self.tty and fraction < 1.0 else "\n"
        self.stream.write(text.ljust(100) + end if self.tty else text + "\n")
        self.stream.flush()


def _duration(seconds: float) -> str:
    """``42 s``, ``3 min 5 s``, ``1 h 20 min``."""
    seconds = max(0.0, seconds)
    if seconds < 60:
        return f"{seconds:.0f} s"
    if seconds < 3600:
        return f"{int(seconds // 60)} min {int(seconds % 60)} s"
    return f"{int(seconds // 3600)} h {int(seconds % 3600 // 60)} min"


def apply_sky_arguments(args: argparse.Namespace, settings: Settings, site=None) -> None:
    """Apply the sky, sun and discretisation flags of ``app.sky_options`` to ``settings``.

    ``site`` (a scene's ``Site``, optional) is the place for --time without --latitude/--longitude.
    """
    from app.sky_options import _dest as sky_dest
    from app.sky_options import site_from_args, sun_from_args
    from sky_models.registry import SKY_MODELS

    name = getattr(args, "sky", None)
    if name is not None:
        # --sky on the command line: its parameters come from the command line alone.
        settings.sky.model = name
        settings.sky.parameters = {}
    name = settings.sky.model
    if name != "none":
        if name not in SKY_MODELS:
            raise InputError(f"unknown sky model {name!r} in the settings; choose one of {', '.join(SKY_MODELS)}")
        spec = SKY_MODELS[name]
        given = {p.name: getattr(args, sky_dest(p.cli_flag), None) for p in spec.parameters}
        for a, b in spec.exclusive:
            if given[a] is not None and given[b] is not None:
                raise InputError(f"--sky {name}: give {spec.parameter(a).cli_flag} or {spec.parameter(b).cli_flag}, "
                                 "not both")
        for p in spec.parameters:
            if given[p.name] is not None:
                settings.sky.parameters[p.name] = given[p.name]
                # One of a pair (a CIE sky's level: zenith luminance or diffuse illuminance) replaces
                # the other, e.g. the settings file's.
                twin = spec.twin(p.name)
                if twin is not None:
                    settings.sky.parameters.pop(twin, None)
        own_flags = {p.cli_flag for p in spec.parameters}
        for other in SKY_MODELS.values():
            for p in other.parameters:
                if p.cli_flag not in own_flags and getattr(args, sky_dest(p.cli_flag), None) is not None:
                    raise InputError(f"{p.cli_flag} does not apply to --sky {name}")
    position = sun_from_args(args, site)
    if getattr(args, "time", None) is not None:
        s = settings.sun
        s.latitude_deg, s.longitude_deg, s.elevation_m, s.local_time = site_from_args(args, site)
        s.source = "site"
        if settings.sky.model == "perez" and getattr(args, sky_dest("--day-of-year"), None) is None \
                and getattr(args, "weather", None) is None:
            # --time sets the date: the file's day of year (if any) gives way to it.
            settings.sky.parameters.pop("day_of_year", None)
    elif position is not None:
        settings.sun.source = "angles"
        settings.sun.altitude_deg, settings.sun.azimuth_deg = position.altitude_deg, position.azimuth_deg
    if getattr(args, "weather", None) is not None:
        if settings.sky.model != "perez":
            raise InputError("--weather drives only --sky perez")
        if args.date is None or args.hour is None:
            raise InputError("--weather needs --date and --hour")
        from app.sky_options import note_weather_hour
        from sky_models.weather import read_weather_hour

        hour = read_weather_hour(args.weather, args.date, args.hour)
        note_weather_hour(args, hour, site, sun_given=position is not None)
        settings.sky.parameters.update(dhi=hour.dhi, dni=hour.dni, day_of_year=hour.day_of_year)
        if hour.dew_point is not None:
            settings.sky.parameters.setdefault("dew_point", hour.dew_point)
        if position is None and hour.sun is not None:   # the file's place and the hour's middle: the same SPA
            s = settings.sun
            s.source, s.local_time = "site", hour.when.isoformat()
            s.latitude_deg, s.longitude_deg, s.elevation_m = hour.latitude_deg, hour.longitude_deg, hour.elevation_m
    if getattr(args, "sun_illuminance", None) is not None:
        settings.sun.direct_normal_illuminance = args.sun_illuminance
    for flag, attr in (("dtheta", "dtheta_deg"), ("dphi", "dphi_deg"), ("subsamples", "subsamples")):
        value = getattr(args, flag, None)
        if value is not None:
            setattr(settings.accuracy, attr, value)
