"""Command-line options for the sky, the sun and the discretisation, shared by every subcommand.

``add_sky_arguments(parser)`` adds them (model flags come from the registry's schemas);
``sky_from_args``, ``sun_from_args`` and ``discretisation_from_args`` turn parsed arguments into
objects. ``--sky none`` means no sky (sun only): ``sky_from_args`` returns None then.
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

from sky_models.discretisation import DEFAULT_DELTA_DEG, DEFAULT_SUBSAMPLES
from sky_models.errors import InputError
from sky_models.registry import SKY_MODELS, create_sky_model
from sky_models.sun import SunPosition, day_of_year, parse_time, sun_position_from_site, utc_offset_note

#: Δθ [°], Δφ [°], sub-samples per axis
DEFAULT_DISCRETISATION = (DEFAULT_DELTA_DEG, DEFAULT_DELTA_DEG, DEFAULT_SUBSAMPLES)

_METAVARS = {"cd/m²": "CDM2", "lx": "LUX", "W/m²": "W/M2", "cm": "CM", "°C": "DEGC"}


def _dest(flag: str) -> str:
    return "sky_" + flag.lstrip("-").replace("-", "_")


def add_sky_arguments(parser: argparse.ArgumentParser, *, require_sky: bool = True,
                      scene_site: bool = False) -> None:
    """Add --sky, each model's flags, the sun flags and --dtheta/--dphi/--subsamples.

    Parameters
    ----------
    parser : argparse.ArgumentParser
    require_sky : bool
        Whether ``--sky`` must be given. With False, ``--sky`` and ``--dtheta/--dphi/--subsamples``
        default to None (so a settings file's values can stand); ``sky_from_args`` then refuses a
        missing --sky with a clear message and ``discretisation_from_args`` uses 5°, 5°, 4.
    scene_site : bool
        The command has a scene: --time alone takes the place from the scene's ``[site]`` (the
        help says so; --elevation then defaults to the site's).
    """
    g = parser.add_argument_group("sky")
    g.add_argument("--sky", required=require_sky, default=None, choices=[*SKY_MODELS, "none"],
                   help="sky model ('none': no sky, only the sun)")
    flags: dict[str, list] = {}
    for spec in SKY_MODELS.values():
        for p in spec.parameters:
            flags.setdefault(p.cli_flag, []).append((spec, p))
    for flag, uses in flags.items():
        p = uses[0][1]
        unit = f" [{p.unit}]" if p.unit else ""
        by_text: dict[str, list[str]] = {}   # models that share a parameter's wording are named together
        for spec, q in uses:
            by_text.setdefault(q.description.rstrip("."), []).append(spec.name)
        text = "; ".join(f"{', '.join(names)}: {words}" for words, names in by_text.items())
        limits = []
        if p.choices is None and p.minimum is not None and p.maximum is not None:
            limits.append(f"range {p.minimum:g}..{p.maximum:g}")
        defaults = {q.default for _, q in uses}
        if len(defaults) == 1 and p.default is not None:   # one default for every model that takes it
            limits.append(f"default {p.default:g}")
        rng = f" ({', '.join(limits)})" if limits else ""
        g.add_argument(flag, dest=_dest(flag), default=None, type=int if p.integer else float,
                       metavar="N" if p.integer else _METAVARS.get(p.unit, "X"),
                       help=f"{text}{unit}{rng}")
    g.add_argument("--weather", default=None, metavar="FILE",
                   help="perez: EPW or TMY3 weather file (with --date and --hour)")
    g.add_argument("--date", default=None, help="perez --weather: date YYYY-MM-DD or MM-DD")
    g.add_argument("--hour", type=int, default=None, help="perez --weather: hour-ending 1..24")
    s = parser.add_argument_group("sun")
    s.add_argument("--sun-altitude", type=float, default=None, metavar="DEG")
    s.add_argument("--sun-azimuth", type=float, default=None, metavar="DEG",
                   help="clockwise from north (N 0, E 90, S 180, W 270)")
    site_note = " (default: the scene's [site])" if scene_site else ""
    s.add_argument("--latitude", type=float, default=None, metavar="DEG", help="north positive" + site_note)
    s.add_argument("--longitude", type=float, default=None, metavar="DEG", help="east positive" + site_note)
    s.add_argument("--elevation", type=float, default=None if scene_site else 0.0, metavar="M",
                   help="site elevation [m]" + (" (default: the scene's [site], else 0)" if scene_site else " (default 0)"))
    s.add_argument("--time", default=None, metavar="ISO8601",
                   help="local time with offset, e.g. 2024-06-21T12:00+02:00"
                        + ("; without --latitude/--longitude the sun is placed from the scene's [site] "
                           "(latitude, longitude, elevation), and a time without an offset is the clock "
                           "time of its time zone (summer time included)" if scene_site else ""))
    s.add_argument("--sun-illuminance", type=float, default=None, metavar="LUX",
                   help="direct normal illuminance of the sun (overrides the model's)")
    d = parser.add_argument_group("discretisation")
    dflt = DEFAULT_DISCRETISATION if require_sky else (None, None, None)
    d.add_argument("--dtheta", type=float, default=dflt[0], metavar="DEG",
                   help=f"sky element size in zenith angle, divides 90 (default {DEFAULT_DISCRETISATION[0]:g})")
    d.add_argument("--dphi", type=float, default=dflt[1], metavar="DEG",
                   help=f"sky element size in azimuth, divides 360 (default {DEFAULT_DISCRETISATION[1]:g})")
    d.add_argument("--subsamples", type=int, default=dflt[2], metavar="N",
                   help=f"luminance sub-samples per axis in each element (default {DEFAULT_DISCRETISATION[2]})")


def site_from_args(args, site=None):
    """(latitude, longitude, elevation, time text) of --latitude/--longitude/--elevation/--time, or None.

    ``site`` (a scene's ``Site``) supplies latitude, longitude and elevation when --time is given
    without --latitude/--longitude; an unset --elevation is then the site's, else 0 m.
    """
    lat, lon, time = args.latitude, args.longitude, args.time
    if lat is None and lon is None and time is None:
        return None
    elevation = getattr(args, "elevation", None)
    if lat is None and lon is None and time is not None and site is not None:
        from sky_models.sun import in_time_zone

        lat, lon = site.latitude_deg, site.longitude_deg
        if elevation is None:
            elevation = site.elevation_m
        time = in_time_zone(time, site.timezone)   # a clock time without an offset: the site's zone
    if lat is None or lon is None or time is None:
        hint = "" if site is None else " (or --time alone, for the scene's [site])"
        raise InputError(f"give all of --latitude, --longitude and --time{hint}")
    return float(lat), float(lon), 0.0 if elevation is None else float(elevation), time


#: What an error says where a sky or a direct sun needs the sun's position and none is given.
SUN_POSITION_NEEDED = ("needs a sun position: give --sun-altitude and --sun-azimuth, or --time (at the scene's "
                       "[site], or with --latitude and --longitude)")


def sun_from_args(args, site=None) -> SunPosition | None:
    """The sun position from --sun-altitude/--sun-azimuth or --latitude/--longitude/--time.

    ``site`` (a scene's ``Site``, optional) is the default place for --time alone.
    """
    by_angle = args.sun_altitude is not None or args.sun_azimuth is not None
    by_site = args.latitude is not None or args.longitude is not None or args.time is not None
    if by_angle and by_site:
        raise InputError("give the sun either by --sun-altitude/--sun-azimuth or by "
                         "--latitude/--longitude/--time, not both")
    if by_angle:
        if args.sun_altitude is None or args.sun_azimuth is None:
            raise InputError("give both --sun-altitude and --sun-azimuth")
        return SunPosition(args.sun_altitude, args.sun_azimuth)
    if by_site:
        lat, lon, elevation, time = site_from_args(args, site)
        when = parse_time(time)
        note = utc_offset_note(lon, when.utcoffset().total_seconds() / 3600.0)
        if note and not getattr(args, "_utc_offset_noted", False):   # once, though asked twice (grid)
            args._utc_offset_noted = True
            print(f"note: --time {time}: {note}", file=sys.stderr)
        return sun_position_from_site(lat, lon, elevation, when)
    return None


def note_place(args, latitude: float, longitude: float, site, source: str, consequence: str | None = None) -> None:
    """Print once (``place_note``) where a place taken from ``source`` rather than from
    --latitude/--longitude lies far from the scene's ``site``."""
    from sky_models.sun import place_note

    if site is None or getattr(args, "_place_noted", False):
        return
    extra = {} if consequence is None else {"consequence": consequence}
    note = place_note(latitude, longitude, site.latitude_deg, site.longitude_deg, source, **extra)
    if note:
        args._place_noted = True
        print(f"note: {note}", file=sys.stderr)


def note_weather_hour(args, hour, site, sun_given: bool) -> None:
    """Notes on a --weather hour: its file's place far from the scene's ``site``; and, where the sun
    is placed otherwise (``sun_given``: --time or --sun-altitude), that only the irradiances are the file's."""
    name = Path(args.weather).name
    if sun_given:
        print(f"note: --weather {name}: the sky's DHI and DNI are the file's hour ({hour.when.isoformat()}); "
              "the sun is placed by --time or --sun-altitude/--sun-azimuth instead", file=sys.stderr)
    note_place(args, hour.latitude_deg, hour.longitude_deg, site, f"weather file {name}",
               "its irradiances are that place's" if sun_given else
               "the sun and the sky stand as they do there, not over the scene")


def sky_from_args(args, site=None):
    """The sky model the arguments describe, or None for ``--sky none``; ``site`` (a scene's
    ``Site``, optional) is the place for --time alone."""
    name = args.sky
    if name is None:
        raise InputError("give a sky model with --sky (" + ", ".join([*SKY_MODELS, "none"]) + ")")
    if name == "none":
        return None
    spec = SKY_MODELS[name]
    params = {}
    for p in spec.parameters:
        v = getattr(args, _dest(p.cli_flag), None)
        if v is not None:
            params[p.name] = v
    given = {_dest(p.cli_flag) for p in spec.parameters}
    for other in SKY_MODELS.values():
        for p in other.parameters:
            if _dest(p.cli_flag) not in given and getattr(args, _dest(p.cli_flag), None) is not None:
                raise InputError(f"{p.cli_flag} does not apply to --sky {name}")
    sun = sun_from_args(args, site)
    weather = getattr(args, "weather", None)
    if weather is not None:
        if name != "perez":
            raise InputError("--weather drives only --sky perez")
        if args.date is None or args.hour is None:
            raise InputError("--weather needs --date and --hour")
        if any(k in params for k in ("dhi", "dni", "epsilon", "delta")):
            raise InputError("give --weather or --dhi/--dni (or --epsilon/--delta), not both")
        from sky_models.weather import read_weather_hour

        hour = read_weather_hour(weather, args.date, args.hour)
        note_weather_hour(args, hour, site, sun_given=sun is not None)
        if sun is None:
            sun = hour.sun
        params.update(dhi=hour.dhi, dni=hour.dni)
        params.setdefault("day_of_year", hour.day_of_year)
        if hour.dew_point is not None and "precipitable_water" not in params:
            params.setdefault("dew_point", hour.dew_point)
    elif args.date is not None or args.hour is not None:
        raise InputError("--date and --hour need --weather")
    if name == "perez" and "day_of_year" not in params and args.time is not None:
        params["day_of_year"] = day_of_year(args.time)
    model = create_sky_model(name, sun, args.sun_illuminance, **params)
    if name == "perez" and "day_of_year" not in params:
        note_default_day_of_year()
    print_model_notes(model)
    return model


def print_model_notes(model) -> None:
    """The sky model's own notes (e.g. a Perez sky's inputs past BSRN's limits) as ``note:`` lines."""
    for note in getattr(model, "notes", ()):
        print(f"note: {note}", file=sys.stderr)


def describe_sky(model) -> list[str]:
    """The sky's lines for a log: its model and parameters, and what the model derived from them
    (a Perez sky's ε, Δ, efficacies and diffuse illuminance; a CIE sky's levels)."""
    spec = SKY_MODELS.get(model.name)
    units = {q.name: q.unit for q in spec.parameters} if spec is not None else {}
    given = ", ".join((f"{k} {v:g}" if isinstance(v, (int, float)) else f"{k} {v}")
                      + (f" {units[k]}" if units.get(k) else "") for k, v in model.parameters.items())
    lines = [f"sky: {model.name} ({given})"]
    derived = getattr(model, "derived", None)
    if derived:
        units = getattr(model, "derived_units", {})
        lines.append("derived: " + ", ".join(
            (f"{k} {v:.6g}" if isinstance(v, float) else f"{k} {v}") + (f" {units[k]}" if k in units else "")
            for k, v in derived.items() if k != "coefficients"))
    return lines


def note_default_day_of_year(file=None) -> None:
    """One line where a Perez sky takes its default day of year (no --day-of-year, --time or weather)."""
    day = SKY_MODELS["perez"].parameter("day_of_year").default
    print(f"note: --sky perez without --day-of-year (or --time): day {day:g} (21 June) is taken for the "
          "extraterrestrial irradiance in the sky brightness Δ, which shifts the sky's level by about 1 % "
          "over the year", file=file or sys.stderr)


@dataclass(frozen=True)
class DiscretisationOptions:
    """Δθ, Δφ [°] and sub-samples per axis of the sky elements."""

    dtheta_deg: float
    dphi_deg: float
    subsamples: int

    def __iter__(self):
        """Unpack as ``dtheta_deg, dphi_deg, subsamples = discretisation_from_args(args)``."""
        return iter((self.dtheta_deg, self.dphi_deg, self.subsamples))


def discretisation_from_args(args) -> DiscretisationOptions:
    """The --dtheta/--dphi/--subsamples values, validated (InputError on bad values)."""
    from sky_models.discretisation import element_geometry

    dt, dp, ns = (d if v is None else v for v, d in zip(
        (getattr(args, "dtheta", None), getattr(args, "dphi", None), getattr(args, "subsamples", None)),
        DEFAULT_DISCRETISATION))
    element_geometry(dt, dp)  # validates both steps
    if not 1 <= ns <= 256:
        raise InputError(f"--subsamples must be 1..256, got {ns}")
    return DiscretisationOptions(float(dt), float(dp), int(ns))
