"""sky_models: sky luminance distributions, the sun, and the discretisation of the sky dome.

numpy, scipy, colour-science and pvlib only: no GL, no Qt (import-linter contracts in
pyproject.toml). One module per published model:

- :mod:`sky_models.uniform` — uniform sky
- :mod:`sky_models.cie_general_sky` — CIE S 011 / ISO 15469 standard general sky, 15 types
- :mod:`sky_models.perez1993` — Perez all-weather sky with Perez 1990 luminous efficacy
- :mod:`sky_models.preetham1999` — Preetham, Shirley, Smits 1999 analytic sky, with colour
- :mod:`sky_models.sun` — sun position (NREL SPA through pvlib) and the sun as a light
- :mod:`sky_models.weather` — one EPW/TMY3 hour as Perez inputs
- :mod:`sky_models.discretisation` — Δθ × Δφ sky elements, horizontal illuminance
- :mod:`sky_models.registry` — model schemas and ``create_sky_model``
"""
from sky_models.base import SkyModel
from sky_models.discretisation import SkyElements, discretise_sky, horizontal_illuminance_quadrature
from sky_models.errors import InputError
from sky_models.registry import SKY_MODELS, ModelSpec, ParameterSpec, create_sky_model
from sky_models.sun import Sun, SunPosition, sun_position_from_site

__all__ = [
    "SKY_MODELS", "InputError", "ModelSpec", "ParameterSpec", "SkyElements", "SkyModel", "Sun",
    "SunPosition", "create_sky_model", "discretise_sky", "horizontal_illuminance_quadrature",
    "sun_position_from_site",
]
