"""The benchmark's skies: a uniform sky in closed form and the CIE standard overcast sky, both
at the same unobstructed horizontal illuminance, on Δθ × Δφ elements.
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from sky_models.discretisation import element_geometry

HORIZONTAL_LUX = 10000.0                      # unobstructed horizontal illuminance of the bench sky
LUMINANCE = HORIZONTAL_LUX / np.pi            # uniform sky [cd/m²]


def uniform_sky(luminance: float, dtheta_deg: float, dphi_deg: float | None = None):
    """Uniform sky elements in closed form: the app's visibility directions and V_k = L ∫_k ω dΩ
    [lx] (``sky_models.discretisation.element_geometry``), without evaluating a sky model."""
    dphi_deg = dphi_deg or dtheta_deg
    _, _, _, vectors, directions = element_geometry(dtheta_deg, dphi_deg)
    return SimpleNamespace(directions=directions, irradiance_vectors=luminance * vectors)


def overcast_sky(horizontal_lux: float, delta_deg: float):
    """The CIE standard overcast sky (``sky_models``) at ``horizontal_lux`` unobstructed, on the
    same elements as ``uniform_sky``: the bench's sky-model change."""
    from sky_models.discretisation import discretise_sky
    from sky_models.registry import create_sky_model

    return discretise_sky(create_sky_model("cie-overcast", diffuse_illuminance=horizontal_lux), delta_deg, delta_deg)

