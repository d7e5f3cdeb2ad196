"""Sky element sets built in the tests from closed forms, independent of ``sky_models``.

For element θ∈[a,b], φ∈[c,d] (φ clockwise from north, ω = (sinθ sinφ, sinθ cosφ, cosθ)):
∫ω dΩ = ((∫sin²θ dθ)(cos c − cos d), (∫sin²θ dθ)(sin d − sin c), (sin²b − sin²a)/2 · (d − c)).
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np


def vector_solid_angles(dtheta_deg: float, dphi_deg: float) -> np.ndarray:
    th = np.radians(np.arange(0.0, 90.0, dtheta_deg))
    ph = np.radians(np.arange(0.0, 360.0, dphi_deg))
    a, c = (x.ravel() for x in np.meshgrid(th, ph, indexing="ij"))
    b, d = a + np.radians(dtheta_deg), c + np.radians(dphi_deg)
    sin2 = (b / 2 - np.sin(2 * b) / 4) - (a / 2 - np.sin(2 * a) / 4)
    return np.stack([sin2 * (np.cos(c) - np.cos(d)), sin2 * (np.sin(d) - np.sin(c)),
                     (np.sin(b) ** 2 - np.sin(a) ** 2) / 2 * (d - c)], axis=1)


def uniform_sky(luminance: float, dtheta_deg: float, dphi_deg: float | None = None):
    """A uniform sky of ``luminance`` [cd/m²]: directions and irradiance vectors V_k [lx]."""
    w = vector_solid_angles(dtheta_deg, dphi_deg or dtheta_deg)
    return SimpleNamespace(directions=w / np.linalg.norm(w, axis=1, keepdims=True),
                           irradiance_vectors=luminance * w)


def gradient_sky(delta: float, luminance: float = 10000.0 / np.pi):
    """A sky whose luminance varies 50× over the dome, so contributions span many magnitudes."""
    sky = uniform_sky(luminance, delta)
    weight = 0.1 + 4.9 * np.clip(sky.directions[:, 2], 0, 1) ** 2 * (1 + sky.directions[:, 0]) / 2
    sky.irradiance_vectors = sky.irradiance_vectors * weight[:, None]
    return sky
