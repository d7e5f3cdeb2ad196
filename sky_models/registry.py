"""The registry of sky models: one schema per model, from which the GUI and CLI build controls.

``create_sky_model(name, sun, sun_illuminance, **params)`` validates every parameter against its
schema (unknown, NaN, out of range, wrong choice → :class:`InputError` naming the parameter) and
builds the model.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from sky_models.base import SkyModel
from sky_models.errors import InputError
from sky_models.sun import Sun, SunPosition, check_finite


@dataclass(frozen=True)
class ParameterSpec:
    """One model parameter: what the GUI shows and the CLI accepts.

    ``default`` None means optional (not set unless given); ``choices`` lists the allowed values
    of a discrete parameter. ``example``: where a model needs inputs it has no default for
    (measured irradiances), a value the app's editors start from when the model is chosen; the
    command line never fills it in.
    """

    name: str
    label: str
    unit: str
    minimum: float | None
    maximum: float | None
    default: float | None
    description: str
    cli_flag: str
    choices: tuple | None = None
    integer: bool = False
    example: float | None = None


@dataclass(frozen=True)
class ModelSpec:
    """A sky model: its registry key, texts, parameters and whether it needs a sun."""

    name: str
    label: str
    description: str
    parameters: tuple[ParameterSpec, ...]
    requires_sun: bool
    reliability_note: str
    has_colour: bool = False
    defines_sun_illuminance: bool = False
    #: Pairs of parameters of which at most one may be given (two ways to set the same level).
    exclusive: tuple[tuple[str, str], ...] = ()

    def twin(self, name: str) -> str | None:
        """The parameter that ``name`` excludes, or None."""
        for a, b in self.exclusive:
            if name in (a, b):
                return b if name == a else a
        return None

    def parameter(self, name: str) -> ParameterSpec:
        for p in self.parameters:
            if p.name == name:
                return p
        raise KeyError(name)


#: The level of a CIE sky (general or overcast): its zenith luminance or its diffuse horizontal
#: illuminance, one or the other.
_CIE_LEVEL = (
    ParameterSpec("zenith_luminance", "Zenith luminance", "cd/m²", 0.0, 1e6, None,
                  "Zenith luminance L_z (instead of the diffuse horizontal illuminance).",
                  "--zenith-luminance"),
    ParameterSpec("diffuse_illuminance", "Diffuse horizontal illuminance", "lx", 0.0,
                  2e5, 10000.0,
                  "Unobstructed horizontal illuminance from the sky (default when no "
                  "zenith luminance is given).", "--diffuse-illuminance"),
)
_CIE_LEVEL_PAIR = ("zenith_luminance", "diffuse_illuminance")

SKY_MODELS: dict[str, ModelSpec] = {
    "uniform": ModelSpec(
        name="uniform", label="Uniform sky",
        description="The same luminance in every direction above the horizon; E_h = π·L.",
        parameters=(ParameterSpec("luminance", "Luminance", "cd/m²", 0.0, 1e6, 1000.0,
                                  "Sky luminance L.", "--luminance"),),
        requires_sun=False,
        reliability_note="Exact by definition; not a real sky.",
    ),
    "cie": ModelSpec(
        name="cie", label="CIE standard general sky (ISO 15469)",
        description=("CIE S 011/E:2003 = ISO 15469:2004 standard general sky, types 1–15 "
                     "(gradation a, b; indicatrix c, d, e of Table 1). Level by zenith luminance "
                     "or by diffuse horizontal illuminance."),
        parameters=(
            ParameterSpec("cie_type", "Sky type", "", 1, 15, 1,
                          "CIE standard sky type 1..15 (1 overcast … 12 clear … 15 turbid).",
                          "--cie-type", choices=tuple(range(1, 16)), integer=True),
            *_CIE_LEVEL,
        ),
        requires_sun=True,
        reliability_note=("Standard relative distributions; types 1, 3, 5 do not depend on the "
                          "sun. No direct sun illuminance is defined: give --sun-illuminance."),
        exclusive=(_CIE_LEVEL_PAIR,),
    ),
    "cie-overcast": ModelSpec(
        name="cie-overcast", label="CIE overcast sky (Moon & Spencer)",
        description=("The traditional CIE overcast sky L = L_z (1 + 2 cos Z)/3, kept by ISO 15469 beside "
                     "the 15 types as a separate formula; the sky of the daylight factor (Radiance's "
                     "gensky -c). E_h = 7π/9 · L_z."),
        parameters=(
            *_CIE_LEVEL,
        ),
        requires_sun=False,
        reliability_note="A standard distribution for overcast design conditions; no sun.",
        exclusive=(_CIE_LEVEL_PAIR,),
    ),
    "perez": ModelSpec(
        name="perez", label="Perez all-weather sky (1993)",
        description=("Perez, Seals, Michalsky 1993 all-weather sky from diffuse horizontal and "
                     "direct normal irradiance (or ε, Δ), photometric through the Perez 1990 "
                     "luminous efficacies; the sun gets the direct efficacy × DNI."),
        parameters=(
            # Examples: a clear sky (ε ≈ 5.2 with the sun at 35°: Perez 1990's bin 4.5–6.2).
            ParameterSpec("dhi", "Diffuse horizontal irradiance", "W/m²", 0.0, 1000.0, None,
                          "Diffuse horizontal irradiance D_h.", "--dhi", example=100.0),
            ParameterSpec("dni", "Direct normal irradiance", "W/m²", 0.0, 1400.0, None,
                          "Direct normal irradiance I.", "--dni", example=800.0),
            ParameterSpec("epsilon", "Sky clearness ε", "", 1.0, 50.0, None,
                          "Perez sky clearness (instead of dhi/dni).", "--epsilon"),
            ParameterSpec("delta", "Sky brightness Δ", "", 0.0, 2.0, None,
                          "Perez sky brightness (instead of dhi/dni).", "--delta"),
            ParameterSpec("day_of_year", "Day of year", "", 1, 366, 172,
                          "For the extraterrestrial irradiance in Δ (--time's date when given; 172 = "
                          "21 June).", "--day-of-year",
                          integer=False),
            ParameterSpec("precipitable_water", "Precipitable water", "cm", 0.0, 10.0, None,
                          "Atmospheric precipitable water W (default 2 cm).",
                          "--precipitable-water"),
            ParameterSpec("dew_point", "Dew point", "°C", -60.0, 40.0, None,
                          "Dew point T_d, W = exp(0.07 T_d − 0.075) (instead of W).",
                          "--dew-point"),
            ParameterSpec("diffuse_illuminance", "Diffuse horizontal illuminance", "lx", 0.0,
                          2e5, None, "Overrides D_h × diffuse efficacy.",
                          "--diffuse-illuminance"),
        ),
        requires_sun=True,
        reliability_note=("Fitted to data with 1 ≤ ε ≲ 12 and 0.01 ≲ Δ ≲ 0.6; outside that the "
                          "formula is applied as published (no clipping), with cos ζ floored at "
                          "0.01 and negative values set to 0, as Radiance's perezlum.cal does."),
        defines_sun_illuminance=True,
    ),
    "preetham": ModelSpec(
        name="preetham", label="Preetham 1999 analytic sky",
        description=("Preetham, Shirley, Smits 1999 clear-sky luminance and chromaticity from "
                     "turbidity; colour through colour-science (xyY → linear sRGB)."),
        parameters=(ParameterSpec("turbidity", "Turbidity", "", 2.0, 10.0, 3.0,
                                  "Atmospheric turbidity T (valid 2..10).", "--turbidity"),),
        requires_sun=True,
        reliability_note=("Valid only for turbidity 2..10 and the sun above the horizon; known to "
                          "be unreliable for low suns (altitude below about 10°) and high "
                          "turbidity (T above about 6), where its luminance is too high and its "
                          "colours wrong (Zotti, Wilkie, Purgathofer 2007). No sun illuminance "
                          "is computed: give --sun-illuminance."),
        has_colour=True,
    ),
}


def validate_parameters(spec: ModelSpec, params: dict) -> dict:
    """The parameters checked against the model's schema (names, finite, choices, ranges), as
    ``create_sky_model`` takes them; a clear ``InputError`` otherwise."""
    known = {p.name: p for p in spec.parameters}
    out = {}
    for key, value in params.items():
        if key not in known:
            raise InputError(
                f"unknown parameter {key!r} for sky model {spec.name!r}; "
                f"known: {', '.join(known)}")
        if value is None:
            continue
        p = known[key]
        v = check_finite(key, value, p.unit)
        if p.choices is not None:
            if v not in p.choices:
                raise InputError(
                    f"{key} must be one of {p.choices[0]}..{p.choices[-1]}, got {value!r}")
            v = int(v)
        lo = -math.inf if p.minimum is None else p.minimum
        hi = math.inf if p.maximum is None else p.maximum
        if not lo <= v <= hi:
            unit = f" {p.unit}" if p.unit else ""
            raise InputError(
                f"{spec.label}: {key} = {v:g}{unit} is outside the valid range "
                f"{lo:g}..{hi:g}{unit} ({p.cli_flag})")
        out[key] = v
    return out


def sky_depends_on_sun(name: str, parameters: dict | None = None) -> bool:
    """Whether the sky model ``name`` with ``parameters`` depends on the sun's position (CIE S 011
    types other than 1, 3 and 5; Perez; Preetham), i.e. is a sky with a sun in it."""
    from sky_models.cie_general_sky import SUN_INDEPENDENT_TYPES

    spec = SKY_MODELS.get(name)
    if spec is None:
        return False
    if name == "cie":
        sky_type = (parameters or {}).get("cie_type", spec.parameter("cie_type").default)
        return int(sky_type) not in SUN_INDEPENDENT_TYPES
    return bool(spec.requires_sun)


def create_sky_model(name: str, sun: SunPosition | None = None,
                     sun_illuminance: float | None = None, **params) -> SkyModel:
    """Build a sky model from its registry name and parameters.

    Parameters
    ----------
    name : str
        ``"uniform"``, ``"cie"``, ``"cie-overcast"``, ``"perez"`` or ``"preetham"``.
    sun : SunPosition, optional
        The sun's position (required by models that need it, except CIE types 1, 3, 5).
    sun_illuminance : float, optional
        Direct normal illuminance of the sun [lx], overriding the model's own.
    **params
        Model parameters, as in the model's :class:`ModelSpec`; None values mean "not given".

    Raises
    ------
    InputError
        Unknown model or parameter, NaN/inf, out of range, sun missing or below the horizon.
    """
    if name not in SKY_MODELS:
        raise InputError(f"unknown sky model {name!r}; choose one of {', '.join(SKY_MODELS)}")
    spec = SKY_MODELS[name]
    p = validate_parameters(spec, params)
    if sun is not None and not isinstance(sun, SunPosition):
        raise InputError(f"sun must be a SunPosition, got {type(sun).__name__}")
    ev = None
    if sun_illuminance is not None:
        ev = check_finite("sun illuminance", sun_illuminance, "lx")
        if not 0 <= ev <= 2e5:
            raise InputError(f"sun illuminance must be within 0..200000 lx, got {ev:g}")
    sun_obj = Sun(sun, ev) if sun is not None else None
    if spec.requires_sun and sun is not None and sun.altitude_deg < 0 and not (
            name == "cie" and int(p.get("cie_type", 1)) in (1, 3, 5)):
        raise InputError(
            f"the sun is below the horizon (altitude {sun.altitude_deg:.3f}°); "
            f"the {spec.label} needs a sun above it")
    if name == "uniform":
        from sky_models.uniform import UniformSky

        return UniformSky(p.get("luminance", 1000.0), sun_obj)
    if name == "cie":
        from sky_models.cie_general_sky import CIEGeneralSky

        zl, dv = p.get("zenith_luminance"), p.get("diffuse_illuminance")
        if zl is not None and dv is not None:
            raise InputError("CIE sky: give zenith_luminance or diffuse_illuminance, not both")
        if zl is None and dv is None:
            dv = 10000.0
        return CIEGeneralSky(p.get("cie_type", 1), sun_obj, zenith_luminance=zl,
                             diffuse_illuminance=dv)
    if name == "cie-overcast":
        from sky_models.cie_overcast import CIEOvercastSky

        zl, dv = p.get("zenith_luminance"), p.get("diffuse_illuminance")
        if zl is not None and dv is not None:
            raise InputError("CIE overcast sky: give zenith_luminance or diffuse_illuminance, not both")
        return CIEOvercastSky(sun_obj, zenith_luminance=zl,
                              diffuse_illuminance=10000.0 if zl is None and dv is None else dv)
    if name == "perez":
        from sky_models.perez1993 import PerezAllWeatherSky

        if sun_obj is None:
            raise InputError("the Perez sky needs a sun position")
        return PerezAllWeatherSky(sun_obj, **p)
    from sky_models.preetham1999 import PreethamSky

    if sun_obj is None:
        raise InputError("the Preetham sky needs a sun position")
    return PreethamSky(p.get("turbidity", 3.0), sun_obj)


def is_finite_number(x) -> bool:
    try:
        return math.isfinite(float(x))
    except (TypeError, ValueError):
        return False
