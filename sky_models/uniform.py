"""Uniform sky: the same luminance L in every direction above the horizon.

Its unobstructed horizontal illuminance is ∫ L cos θ dΩ = π·L (docs/design.md §2).
"""
from __future__ import annotations

import numpy as np

from sky_models.base import SkyModel
from sky_models.errors import InputError
from sky_models.sun import Sun, check_finite


class UniformSky(SkyModel):
    """Sky of uniform luminance.

    Parameters
    ----------
    luminance : float
        Sky luminance L [cd/m²], >= 0.
    sun : Sun or None
        An optional sun carried along for the renderer's sun pass (it does not change the sky).
    """

    name = "uniform"
    requires_sun = False

    def __init__(self, luminance: float, sun: Sun | None = None):
        lum = check_finite("luminance", luminance, "cd/m²")
        if lum < 0:
            raise InputError(f"luminance must be >= 0 cd/m², got {lum}")
        self.level = lum
        super().__init__(sun, {"luminance": lum})

    def _luminance_upper(self, d: np.ndarray) -> np.ndarray:
        return np.full(d.shape[:-1], self.level)
