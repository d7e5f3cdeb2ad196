"""The one settings model (docs/design.md §5): sky, sun, discretisation, mode, slices, display.

The GUI, the CLI and the tests all drive a ``Settings`` object; it serialises to JSON, so a GUI
state replays headless (``skylight render SCENE --settings FILE``).
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

from render.gpu.refinement import MAX_REFINE_LEVELS, REFINE_LEVELS
from render.gpu.settings import RenderSettings
from render.output.atomic_files import atomic_write
from render.output.colour_scale import FalseColourSettings
from sky_models.discretisation import DEFAULT_DELTA_DEG, DEFAULT_SUBSAMPLES, check_step
from sky_models.errors import InputError

REFINE_OFF = "off (--no-refine, or refine_levels 0 in the settings)"   # the plan's line when levels are 0


def halved_skies(model, dtheta_deg: float, dphi_deg: float, subsamples: int, levels: int):
    """The skies at Δ/2, Δ/4, … (``levels`` of them), or None: the edge refinement's children,
    sampled at a stratified zenith angle as well as azimuth (``stratified_offsets``)."""
    from sky_models.discretisation import discretise_sky

    if model is None or levels <= 0:
        return None
    return [discretise_sky(model, dtheta_deg / 2 ** level, dphi_deg / 2 ** level, subsamples=subsamples,
                           stratify_zenith=True)
            for level in range(1, levels + 1)]

SETTINGS_VERSION = 1


@dataclass
class SkySettings:
    model: str = "cie"                                  # registry key, or "none" (sun only)
    parameters: dict = field(default_factory=lambda: {"cie_type": 1, "diffuse_illuminance": 10000.0})


@dataclass
class SunSettings:
    enabled: bool = True                                # False: no direct-sun pass (the sky still uses its position)
    source: str = "angles"                              # "angles" or "site"
    altitude_deg: float = 35.0                          # [°] above the horizon (source "site": the position it gave)
    azimuth_deg: float = 180.0                          # [°] clockwise from north
    latitude_deg: float | None = None
    longitude_deg: float | None = None
    elevation_m: float = 0.0
    local_time: str | None = None                       # ISO 8601 with UTC offset, e.g. 2026-06-21T12:00:00+01:00
    direct_normal_illuminance: float | None = None      # [lx]; None: from the sky model where it defines one


@dataclass
class AccuracySettings:
    """Discretisation and the renderer's accuracy settings; the defaults are the ones defined with
    them (``sky_models.discretisation``, ``RenderSettings``, ``render.gpu.refinement``)."""

    dtheta_deg: float = DEFAULT_DELTA_DEG
    dphi_deg: float = DEFAULT_DELTA_DEG
    subsamples: int = DEFAULT_SUBSAMPLES
    mode: str = RenderSettings.mode
    slices: int = RenderSettings.slices
    bits: int = RenderSettings.bits
    shadow_resolution: int = RenderSettings.shadow_resolution
    sun_resolution: int = RenderSettings.sun_resolution
    refine_levels: int = REFINE_LEVELS       # edge refinement of probes and grids (0: none)
    memory_budget_gb: float | None = None    # the most a request may take [GB]; None: half the machine's memory
    # probes and grids: "auto" (the planner's cheaper method), "elements" or "receivers" (docs/design.md §9)
    point_method: str = "auto"
    receiver_map_resolution: int = RenderSettings.receiver_map_resolution


@dataclass
class DisplaySettings:
    view: str = "falsecolor"                            # "falsecolor" or "shaded"
    colormap: str = "viridis"
    lux_range: list | None = None                       # [lo, hi] in lx, None: automatic
    log: bool = False
    contours: int = 0
    width: int = 640
    height: int = 480
    caption: bool = True                                # exported PNG: a band under the view saying what it shows


@dataclass
class CameraSettings:
    position: list
    target: list
    up: list = field(default_factory=lambda: [0.0, 0.0, 1.0])
    fov_deg: float = 50.0


@dataclass
class Settings:
    sky: SkySettings = field(default_factory=SkySettings)
    sun: SunSettings = field(default_factory=SunSettings)
    accuracy: AccuracySettings = field(default_factory=AccuracySettings)
    display: DisplaySettings = field(default_factory=DisplaySettings)
    camera: CameraSettings | None = None                # local frame [m]; None: the scene's default view

    # ------------------------------------------------------------ serialisation
    def to_dict(self) -> dict:
        return {"version": SETTINGS_VERSION, **asdict(self)}

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)

    @classmethod
    def from_dict(cls, data: dict, where: str = "settings") -> "Settings":
        if not isinstance(data, dict):
            raise InputError(f"{where}: expected a JSON object")
        data = dict(data)
        version = data.pop("version", SETTINGS_VERSION)
        if version != SETTINGS_VERSION:
            raise InputError(f"{where}: settings version {version} is not supported (expected {SETTINGS_VERSION})")
        parts = {"sky": SkySettings, "sun": SunSettings, "accuracy": AccuracySettings, "display": DisplaySettings,
                 "camera": CameraSettings}
        unknown = set(data) - set(parts)
        if unknown:
            raise InputError(f"{where}: unknown section(s) {', '.join(sorted(unknown))}")
        built = {}
        for name, kind in parts.items():
            section = data.get(name)
            if section is None:
                if name != "camera":
                    built[name] = kind()
                continue
            if not isinstance(section, dict):
                raise InputError(f"{where}: section {name!r} must be an object")
            allowed = {f.name for f in fields(kind)}
            bad = set(section) - allowed
            if bad:
                raise InputError(f"{where}: unknown key(s) in {name!r}: {', '.join(sorted(bad))}")
            try:
                built[name] = kind(**section)
            except TypeError as exc:
                raise InputError(f"{where}: section {name!r}: {exc}") from exc
        settings = cls(**built)
        try:
            settings.validate()
        except InputError as exc:
            raise InputError(f"{where}: {exc}") from exc
        return settings

    @classmethod
    def load(cls, path) -> "Settings":
        """A settings .json file, or the settings an exported PNG or EXR view carries (by its first
        bytes, whatever its name; an EXR's header only)."""
        from render.output.image_files import image_kind, read_embedded_settings

        path = Path(path)
        if path.suffix.lower() in (".png", ".exr") or image_kind(path) is not None:
            return cls.from_dict(read_embedded_settings(path), where=str(path))
        return cls.from_dict(cls._read_json(path), where=str(path))

    @staticmethod
    def _read_json(path: Path) -> dict:
        try:
            text = path.read_text()
        except OSError as exc:
            raise InputError(f"cannot read settings file {path}: {exc.strerror or exc}") from exc
        except UnicodeDecodeError:
            raise InputError(f"{path}: not a settings file (not UTF-8 text; give a .json file, or an exported "
                             ".png/.exr view)") from None
        try:
            return json.loads(text)
        except json.JSONDecodeError as exc:
            raise InputError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from exc

    def save(self, path) -> Path:
        with atomic_write(path, "w", encoding="utf-8") as handle:
            handle.write(self.to_json() + "\n")
        return Path(path)

    def copy(self, **changes) -> "Settings":
        return replace(Settings.from_dict(self.to_dict()), **changes)

    # ------------------------------------------------------------ validation
    def validate(self) -> None:
        from sky_models.registry import SKY_MODELS, validate_parameters

        if self.sky.model != "none" and self.sky.model not in SKY_MODELS:
            raise InputError(f"unknown sky model {self.sky.model!r}; choose one of {', '.join(SKY_MODELS)} or none")
        if not isinstance(self.sky.parameters, dict):
            raise InputError("sky parameters must be an object of name: value")
        if self.sky.model != "none":
            validate_parameters(SKY_MODELS[self.sky.model], self.sky.parameters)   # e.g. a CIE type of 99
        if self.sun.local_time:
            from sky_models.sun import parse_time

            parse_time(self.sun.local_time)
        acc = self.accuracy
        for name, total in (("dtheta_deg", 90.0), ("dphi_deg", 360.0)):
            value = getattr(acc, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise InputError(f"{name.replace('_deg', '')} must be a number of degrees, got {json.dumps(value)}")
            check_step(name.replace("_deg", ""), value, total)
        levels = acc.refine_levels
        if isinstance(levels, bool) or not isinstance(levels, int) or not 0 <= levels <= MAX_REFINE_LEVELS:
            raise InputError(f"refine_levels must be an integer from 0 to {MAX_REFINE_LEVELS}, got {json.dumps(levels)}")
        budget = acc.memory_budget_gb
        if budget is not None and (isinstance(budget, bool) or not isinstance(budget, (int, float))
                                   or not math.isfinite(budget) or budget <= 0):
            raise InputError(f"memory_budget_gb must be a positive number of gigabytes, got {json.dumps(budget)}")
        self.render_settings().validate()
        if self.display.view not in ("falsecolor", "shaded"):
            raise InputError(f"view must be 'falsecolor' or 'shaded', got {self.display.view!r}")
        self.false_colour_settings()
        if self.sun.source not in ("angles", "site"):
            raise InputError(f"sun source must be 'angles' or 'site', got {self.sun.source!r}")
        if not isinstance(self.display.caption, bool):
            raise InputError(f"caption must be true or false, got {json.dumps(self.display.caption)}")
        for name in ("width", "height"):
            value = getattr(self.display, name)
            if not isinstance(value, int) or not 1 <= value <= 8192:
                raise InputError(f"image {name} must be an integer from 1 to 8192 pixels, got {value!r}")

    # ------------------------------------------------------------ builders
    def render_settings(self) -> RenderSettings:
        acc = self.accuracy
        return RenderSettings(mode=acc.mode, slices=int(acc.slices), bits=int(acc.bits),
                              shadow_resolution=int(acc.shadow_resolution), sun_resolution=int(acc.sun_resolution),
                              memory_budget_bytes=None if acc.memory_budget_gb is None
                              else int(float(acc.memory_budget_gb) * 1e9),
                              point_method=acc.point_method, receiver_map_resolution=acc.receiver_map_resolution)

    def false_colour_settings(self) -> FalseColourSettings:
        d = self.display
        lux_range = tuple(float(x) for x in d.lux_range) if d.lux_range else None
        return FalseColourSettings(colormap=d.colormap, lux_range=lux_range, log=bool(d.log), contours=int(d.contours))

    def sun_position(self):
        """The sun's position from angles or from site and time (pvlib SPA), or None."""
        from sky_models.sun import SunPosition, parse_time, sun_position_from_site

        sun = self.sun
        if sun.source == "site":
            if sun.latitude_deg is None or sun.longitude_deg is None or not sun.local_time:
                raise InputError("sun from site needs latitude, longitude and a local time with UTC offset")
            return sun_position_from_site(sun.latitude_deg, sun.longitude_deg, sun.elevation_m, parse_time(sun.local_time))
        if sun.altitude_deg is None or sun.azimuth_deg is None:
            return None
        return SunPosition(float(sun.altitude_deg), float(sun.azimuth_deg))

    def record_site_position(self) -> None:
        """With the sun from site and time, store the position that gives in ``altitude_deg`` and
        ``azimuth_deg`` (what a file's reader sees; loading recomputes it from the site)."""
        sun = self.sun
        if sun.source == "site" and sun.local_time and sun.latitude_deg is not None and sun.longitude_deg is not None:
            position = self.sun_position()
            sun.altitude_deg, sun.azimuth_deg = float(position.altitude_deg), float(position.azimuth_deg)

    def sky_model(self):
        """The sky model, or None for ``model = "none"`` (sun only)."""
        from sky_models.registry import SKY_MODELS, create_sky_model

        if self.sky.model == "none":
            return None
        if self.sky.model not in SKY_MODELS:
            raise InputError(f"unknown sky model {self.sky.model!r}; choose one of {', '.join(SKY_MODELS)} or none")
        spec = SKY_MODELS[self.sky.model]
        position = self.sun_position()
        if position is not None and position.altitude_deg <= 0 and not spec.requires_sun:
            position = None
        parameters = dict(self.sky.parameters)
        if self.sky.model == "perez" and "day_of_year" not in parameters and self.sun.source == "site" \
                and self.sun.local_time:
            from sky_models.sun import day_of_year

            # The extraterrestrial irradiance follows the local time's date.
            parameters["day_of_year"] = day_of_year(self.sun.local_time)
        return create_sky_model(self.sky.model, sun=position, sun_illuminance=self.sun.direct_normal_illuminance,
                                **parameters)

    def fill_site(self, site) -> None:
        """Take latitude, longitude and elevation from ``site`` (a scene's ``Site``) where the sun
        comes from site and time but the settings name no place."""
        sun = self.sun
        if site is None or sun.source != "site" or (sun.latitude_deg is not None and sun.longitude_deg is not None):
            return
        sun.latitude_deg, sun.longitude_deg = float(site.latitude_deg), float(site.longitude_deg)
        sun.elevation_m = float(site.elevation_m)

    def sun_requested(self, model=None) -> bool:
        """Whether these settings ask for a direct sun: an illuminance given, a place and time, or a
        sky model that defines the sun's illuminance or needs a sun position (not CIE, uniform)."""
        from sky_models.registry import SKY_MODELS

        sun = self.sun
        if not sun.enabled:
            return False
        if sun.direct_normal_illuminance is not None or sun.source == "site":
            return True
        if model is not None and getattr(model, "sun", None) is not None \
                and model.sun.direct_normal_illuminance is not None:
            return True
        spec = SKY_MODELS.get(self.sky.model)
        return bool(spec is not None and spec.requires_sun and spec.name != "cie")

    def sky_elements(self, model=None):
        """The discretised sky at the accuracy settings' Δθ × Δφ."""
        from sky_models.discretisation import discretise_sky

        model = model if model is not None else self.sky_model()
        if model is None:
            return None
        acc = self.accuracy
        return discretise_sky(model, float(acc.dtheta_deg), float(acc.dphi_deg), subsamples=int(acc.subsamples))

    def refined_sky_elements(self, model=None, levels: int | None = None):
        """The skies at Δ/2, Δ/4, … (``levels`` of them, default ``accuracy.refine_levels``; None
        for 0): the children that the edge refinement of probes and grids draws from, level by level."""
        acc = self.accuracy
        model = model if model is not None else self.sky_model()
        return halved_skies(model, float(acc.dtheta_deg), float(acc.dphi_deg), int(acc.subsamples),
                            acc.refine_levels if levels is None else int(levels))

    def sun_light(self, model=None, requested: bool | None = None):
        """The direct sun for the renderer's sun pass, or None (disabled, none given, below horizon).

        ``requested`` False (default: ``sun_requested(model)``): a sun without a direct normal
        illuminance is no sun at all (nothing to ask a --sun-illuminance for).
        """
        from sky_models.sun import Sun

        if not self.sun.enabled:
            return None
        if requested is None:
            requested = self.sun_requested(model)
        sun = model.sun if model is not None else None
        if sun is None:
            position = self.sun_position()
            if position is None:
                return None
            sun = Sun(position, self.sun.direct_normal_illuminance)
        elif self.sun.direct_normal_illuminance is not None:
            sun = Sun(sun.position, float(self.sun.direct_normal_illuminance))
        if not requested and sun.direct_normal_illuminance is None:
            return None
        return sun
