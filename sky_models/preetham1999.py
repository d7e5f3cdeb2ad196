"""Preetham, Shirley, Smits (1999) analytic daylight model: luminance and chromaticity.

Each of Y, x, y follows a Perez-type distribution (paper eq. 3 and Appendix A.2):

.. math::

    Y = Y_z \\frac{F(\\theta, \\gamma)}{F(0, \\theta_s)}, \\qquad
    F(\\theta, \\gamma) = (1 + A e^{B/\\cos\\theta})(1 + C e^{D\\gamma} + E \\cos^2\\gamma),

with coefficients linear in the turbidity T (paper Appendix A.2), the zenith luminance

.. math::

    Y_z = (4.0453 T − 4.9710) \\tan\\chi − 0.2155 T + 2.4192 \\quad [\\mathrm{kcd/m^2}],\\qquad
    \\chi = (4/9 − T/120)(\\pi − 2\\theta_s),

and the zenith chromaticities x_z, y_z as the cubic-in-θ_s, quadratic-in-T polynomials of the
paper. θ_s is the sun's zenith angle [rad]. Colour: xyY → XYZ → linear sRGB with colour-science
(no chromatic adaptation: the chromaticities are absolute).

Validity: the fit covers turbidity 2..10 and a sun above the horizon; outside that the model
returns nonsense (negative zenith values for T < 2). It is known to be unreliable for low suns
(altitude below about 10°) and high turbidity (T above about 6): Zotti, Wilkie, Purgathofer
(2007), "A critical review of the Preetham skylight model", WSCG 2007.

References
----------
Preetham, A. J., Shirley, P., Smits, B. (1999). A practical analytic model for daylight.
Proc. SIGGRAPH '99, 91–100, Appendix A.2. https://doi.org/10.1145/311535.311545
"""
from __future__ import annotations

import math

import numpy as np

from sky_models.base import SkyModel, angle_to_sun
from sky_models.errors import InputError
from sky_models.sun import Sun, check_finite

TURBIDITY_RANGE = (2.0, 10.0)

#: Appendix A.2: distribution coefficients (A, B, C, D, E) = slope · T + intercept.
PREETHAM_Y = np.array([[0.1787, -1.4630], [-0.3554, 0.4275], [-0.0227, 5.3251],
                       [0.1206, -2.5771], [-0.0670, 0.3703]])
PREETHAM_X = np.array([[-0.0193, -0.2592], [-0.0665, 0.0008], [-0.0004, 0.2125],
                       [-0.0641, -0.8989], [-0.0033, 0.0452]])
PREETHAM_YCHROMA = np.array([[-0.0167, -0.2608], [-0.0950, 0.0092], [-0.0079, 0.2102],
                             [-0.0441, -1.6537], [-0.0109, 0.0529]])

#: Appendix A.2: zenith chromaticity x_z = [T², T, 1] · M · [θs³, θs², θs, 1]ᵀ.
ZENITH_X_MATRIX = np.array([[0.00166, -0.00375, 0.00209, 0.0],
                            [-0.02903, 0.06377, -0.03202, 0.00394],
                            [0.11693, -0.21196, 0.06052, 0.25886]])
ZENITH_Y_MATRIX = np.array([[0.00275, -0.00610, 0.00317, 0.0],
                            [-0.04214, 0.08970, -0.04153, 0.00516],
                            [0.15346, -0.26756, 0.06670, 0.26688]])


def zenith_luminance_preetham(turbidity: float, sun_zenith_rad: float) -> float:
    """Zenith luminance Y_z [cd/m²] (the paper's formula gives kcd/m²; × 1000 here)."""
    chi = (4.0 / 9.0 - turbidity / 120.0) * (math.pi - 2.0 * sun_zenith_rad)
    return 1000.0 * ((4.0453 * turbidity - 4.9710) * math.tan(chi) - 0.2155 * turbidity + 2.4192)


def zenith_chromaticity_preetham(turbidity: float, sun_zenith_rad: float) -> tuple[float, float]:
    """Zenith chromaticity (x_z, y_z) of the paper's Appendix A.2."""
    t = np.array([turbidity ** 2, turbidity, 1.0])
    s = np.array([sun_zenith_rad ** 3, sun_zenith_rad ** 2, sun_zenith_rad, 1.0])
    return float(t @ ZENITH_X_MATRIX @ s), float(t @ ZENITH_Y_MATRIX @ s)


def perez_function(cos_theta, gamma, coefficients) -> np.ndarray:
    """F(θ, γ) = (1 + A exp(B / cos θ))(1 + C exp(Dγ) + E cos²γ); cos θ → 0 gives exp(−∞) = 0 (B < 0)."""
    a, b, c, d, e = coefficients
    ct = np.asarray(cos_theta, dtype=np.float64)
    g = np.asarray(gamma, dtype=np.float64)
    with np.errstate(divide="ignore"):
        grad = 1.0 + a * np.exp(b / ct)
    return grad * (1.0 + c * np.exp(d * g) + e * np.cos(g) ** 2)


def distribution_coefficients(table: np.ndarray, turbidity: float) -> tuple[float, ...]:
    """(A, B, C, D, E) = slope · T + intercept for one of the Appendix A.2 tables."""
    return tuple(float(v) for v in table[:, 0] * turbidity + table[:, 1])


class PreethamSky(SkyModel):
    """Preetham, Shirley, Smits 1999 clear sky, with colour.

    Parameters
    ----------
    turbidity : float
        Atmospheric turbidity T, 2..10 [-].
    sun : Sun
        The sun, at or above the horizon. The model's own solar spectral radiance is not
        implemented: the sun's direct normal illuminance is the user's (or None).
    """

    name = "preetham"
    requires_sun = True

    def __init__(self, turbidity: float, sun: Sun):
        t = check_finite("turbidity", turbidity)
        lo, hi = TURBIDITY_RANGE
        if not lo <= t <= hi:
            raise InputError(
                f"Preetham sky: turbidity {t} is outside the model's valid range {lo:g}..{hi:g} "
                "(Preetham, Shirley, Smits 1999)")
        if sun is None:
            raise InputError("the Preetham sky needs a sun position")
        alt = sun.position.altitude_deg
        if alt < 0:
            raise InputError(
                f"the sun is below the horizon (altitude {alt:.3f}°); the Preetham sky is defined "
                "only for a sun at or above the horizon")
        self.turbidity = t
        self._ths = math.radians(sun.position.zenith_deg)
        self._sun_dir = sun.position.direction
        self.zenith_luminance = zenith_luminance_preetham(t, self._ths)
        self.zenith_x, self.zenith_y = zenith_chromaticity_preetham(t, self._ths)
        self._coef = {
            "Y": distribution_coefficients(PREETHAM_Y, t),
            "x": distribution_coefficients(PREETHAM_X, t),
            "y": distribution_coefficients(PREETHAM_YCHROMA, t),
        }
        self._den = {k: float(perez_function(1.0, self._ths, c)) for k, c in self._coef.items()}
        if not (self.zenith_luminance > 0 and self.zenith_x > 0 and self.zenith_y > 0):
            raise InputError(
                f"Preetham sky: turbidity {t} with the sun at {alt:.2f}° gives a non-positive zenith "
                "value; the model is not valid here")
        super().__init__(sun, {"turbidity": t})

    def _component(self, key: str, d: np.ndarray) -> np.ndarray:
        gamma = angle_to_sun(d, self._sun_dir)
        zen = {"Y": self.zenith_luminance, "x": self.zenith_x, "y": self.zenith_y}[key]
        return zen * perez_function(d[..., 2], gamma, self._coef[key]) / self._den[key]

    def _luminance_upper(self, d: np.ndarray) -> np.ndarray:
        return np.maximum(self._component("Y", d), 0.0)

    def chromaticity(self, directions) -> np.ndarray:
        """CIE 1931 (x, y) chromaticity (..., 2) of the sky; NaN below the horizon."""
        from sky_models.base import normalise_directions

        d = normalise_directions(directions)
        out = np.full(d.shape[:-1] + (2,), np.nan)
        above = d[..., 2] >= 0
        out[above, 0] = self._component("x", d[above])
        out[above, 1] = self._component("y", d[above])
        return out

    def rgb(self, directions) -> np.ndarray:
        """Linear sRGB (..., 3), scaled so that Y is the luminance [cd/m²]; 0 below the horizon."""
        import colour

        from sky_models.base import normalise_directions

        d = normalise_directions(directions)
        out = np.zeros(d.shape[:-1] + (3,))
        above = d[..., 2] >= 0
        if np.any(above):
            du = d[above]
            xy_y = np.stack([self._component("x", du), self._component("y", du),
                             self._luminance_upper(du)], axis=-1)
            xyz = colour.xyY_to_XYZ(xy_y)
            out[above] = colour.XYZ_to_RGB(xyz, colour.RGB_COLOURSPACES["sRGB"],
                                           apply_cctf_encoding=False)
        return out
