"""CIE S 011/E:2003 = ISO 15469:2004 spatial distribution of daylight: the CIE standard general sky.

Relative luminance (clause 3 of the standard):

.. math::

    \\frac{L_a}{L_z} = \\frac{f(\\chi)\\,\\varphi(Z)}{f(Z_s)\\,\\varphi(0)},\\qquad
    \\varphi(Z) = 1 + a\\,\\exp\\!\\left(\\frac{b}{\\cos Z}\\right),\\quad \\varphi(0) = 1 + a e^{b},

    f(\\chi) = 1 + c\\left(e^{d\\chi} - e^{d\\pi/2}\\right) + e\\cos^2\\chi,

with Z the zenith angle of the sky element, Z_s that of the sun and χ the angle between the
element and the sun. At the horizon (cos Z → 0, b < 0 for all 15 types) φ → 1.

The absolute level is set by the zenith luminance L_z [cd/m²], or by a diffuse horizontal
illuminance D_v [lx]: L_z is then chosen so that ∫ L cos Z dΩ over the hemisphere equals D_v.

References
----------
CIE S 011/E:2003 / ISO 15469:2004(E), *Spatial distribution of daylight — CIE standard general
sky*, Table 1 (parameters a, b, c, d, e of the 15 types).
Darula, S., Kittler, R. (2002). CIE general sky standard defining luminance distributions.
Proc. eSim 2002, Montreal.
"""
from __future__ import annotations

import math

import numpy as np

from sky_models.base import SkyModel, angle_to_sun
from sky_models.errors import InputError
from sky_models.quadrature import hemisphere_cosine_integral
from sky_models.sun import Sun, check_finite

#: CIE S 011 / ISO 15469 Table 1: type -> (a, b, c, d, e, description).
CIE_STANDARD_SKY_TYPES: dict[int, tuple[float, float, float, float, float, str]] = {
    1: (4.0, -0.70, 0.0, -1.0, 0.00, "CIE standard overcast sky, steep gradation, azimuthal uniformity"),
    2: (4.0, -0.70, 2.0, -1.5, 0.15, "Overcast, steep gradation, slight brightening towards the sun"),
    3: (1.1, -0.80, 0.0, -1.0, 0.00, "Overcast, moderately graded, azimuthal uniformity"),
    4: (1.1, -0.80, 2.0, -1.5, 0.15, "Overcast, moderately graded, slight brightening towards the sun"),
    5: (0.0, -1.00, 0.0, -1.0, 0.00, "Sky of uniform luminance"),
    6: (0.0, -1.00, 2.0, -1.5, 0.15, "Partly cloudy, no gradation towards zenith, slight brightening towards the sun"),
    7: (0.0, -1.00, 5.0, -2.5, 0.30, "Partly cloudy, no gradation towards zenith, brighter circumsolar region"),
    8: (0.0, -1.00, 10.0, -3.0, 0.45, "Partly cloudy, no gradation towards zenith, distinct solar corona"),
    9: (-1.0, -0.55, 2.0, -1.5, 0.15, "Partly cloudy, with the obscured sun"),
    10: (-1.0, -0.55, 5.0, -2.5, 0.30, "Partly cloudy, with brighter circumsolar region"),
    11: (-1.0, -0.55, 10.0, -3.0, 0.45, "White-blue sky with distinct solar corona"),
    12: (-1.0, -0.32, 10.0, -3.0, 0.45, "CIE standard clear sky, low luminance turbidity"),
    13: (-1.0, -0.32, 16.0, -3.0, 0.30, "CIE standard clear sky, polluted atmosphere"),
    14: (-1.0, -0.15, 16.0, -3.0, 0.30, "Cloudless turbid sky with broad solar corona"),
    15: (-1.0, -0.15, 24.0, -2.8, 0.15, "White-blue turbid sky with broad solar corona"),
}

#: Types whose indicatrix is constant (c = e = 0): the distribution does not depend on the sun.
SUN_INDEPENDENT_TYPES = frozenset(t for t, p in CIE_STANDARD_SKY_TYPES.items() if p[2] == 0 and p[4] == 0)


def gradation(cos_z, a: float, b: float) -> np.ndarray:
    """Gradation function φ(Z) = 1 + a exp(b / cos Z) (CIE S 011 eq. 2), → 1 at the horizon.

    Parameters
    ----------
    cos_z : array_like
        Cosine of the zenith angle of the sky element, 0..1 [-].
    a, b : float
        Gradation parameters (Table 1), b < 0.
    """
    cz = np.asarray(cos_z, dtype=np.float64)
    with np.errstate(divide="ignore", over="ignore"):
        ratio = np.where(cz > 0.0, b / np.where(cz > 0.0, cz, 1.0), -np.inf if b < 0 else np.inf)
        return 1.0 + a * np.exp(ratio)


def indicatrix(chi, c: float, d: float, e: float) -> np.ndarray:
    """Scattering indicatrix f(χ) = 1 + c (exp(dχ) − exp(dπ/2)) + e cos²χ (CIE S 011 eq. 3).

    Parameters
    ----------
    chi : array_like
        Angular distance between the sky element and the sun [rad].
    c, d, e : float
        Indicatrix parameters (Table 1).
    """
    x = np.asarray(chi, dtype=np.float64)
    return 1.0 + c * (np.exp(d * x) - math.exp(d * math.pi / 2.0)) + e * np.cos(x) ** 2


def relative_luminance_cie(cos_z, chi, sun_zenith_rad: float, sky_type: int) -> np.ndarray:
    """L/L_z of the CIE standard general sky of type ``sky_type`` (1..15).

    Parameters
    ----------
    cos_z : array_like
        Cosine of the zenith angle of the sky element [-].
    chi : array_like
        Angle between the sky element and the sun [rad].
    sun_zenith_rad : float
        Zenith angle of the sun Z_s [rad].
    sky_type : int
        1..15 (Table 1).

    Examples
    --------
    >>> float(relative_luminance_cie(1.0, 0.5, 0.5, 12))  # at the zenith: 1
    1.0
    """
    a, b, c, d, e, _ = CIE_STANDARD_SKY_TYPES[sky_type]
    return (indicatrix(chi, c, d, e) * gradation(cos_z, a, b)) / (
        indicatrix(sun_zenith_rad, c, d, e) * gradation(1.0, a, b))


def validate_cie_type(value) -> int:
    """Return ``value`` as an int CIE sky type 1..15, or raise InputError."""
    try:
        f = float(value)
    except (TypeError, ValueError):
        raise InputError(f"CIE sky type must be an integer 1..15, got {value!r}") from None
    if not math.isfinite(f) or f != int(f) or not 1 <= int(f) <= 15:
        raise InputError(
            f"CIE sky type must be an integer 1..15 (CIE S 011 / ISO 15469 Table 1), got {value!r}")
    return int(f)


class CIEGeneralSky(SkyModel):
    """CIE S 011 / ISO 15469 standard general sky.

    Parameters
    ----------
    sky_type : int
        Standard sky type 1..15 (Table 1).
    sun : Sun or None
        The sun; required except for the sun-independent types 1, 3 and 5.
    zenith_luminance : float, optional
        Zenith luminance L_z [cd/m²].
    diffuse_illuminance : float, optional
        Unobstructed diffuse horizontal illuminance D_v [lx]; L_z is derived from it.
        Exactly one of ``zenith_luminance`` and ``diffuse_illuminance`` must be given.
    """

    name = "cie"

    def __init__(self, sky_type: int, sun: Sun | None, *, zenith_luminance: float | None = None,
                 diffuse_illuminance: float | None = None):
        t = validate_cie_type(sky_type)
        if (zenith_luminance is None) == (diffuse_illuminance is None):
            raise InputError("CIE sky: give exactly one of zenith_luminance and diffuse_illuminance")
        self.sky_type = t
        self.coefficients = CIE_STANDARD_SKY_TYPES[t][:5]
        self.requires_sun = t not in SUN_INDEPENDENT_TYPES
        if sun is None and self.requires_sun:
            raise InputError(f"CIE sky type {t} needs a sun position (only types 1, 3, 5 do not)")
        if sun is not None and sun.position.altitude_deg < 0:
            if self.requires_sun:
                raise InputError(
                    f"the sun is below the horizon (altitude {sun.position.altitude_deg:.3f}°); "
                    f"CIE sky type {t} needs a sun at or above the horizon")
        self._zs = math.radians(sun.position.zenith_deg) if sun is not None else 0.0
        self._sun_dir = sun.position.direction if sun is not None else np.array([0.0, 0.0, 1.0])
        if zenith_luminance is not None:
            lz = check_finite("zenith luminance", zenith_luminance, "cd/m²")
            if lz < 0:
                raise InputError(f"zenith luminance must be >= 0 cd/m², got {lz}")
            self.zenith_luminance = lz
        else:
            dv = check_finite("diffuse illuminance", diffuse_illuminance, "lx")
            if dv < 0:
                raise InputError(f"diffuse illuminance must be >= 0 lx, got {dv}")
            rel_integral = hemisphere_cosine_integral(
                lambda d: self._relative(d), self._sun_dir if self.requires_sun else None)
            self.zenith_luminance = dv / rel_integral
        params = {"cie_type": t}
        if zenith_luminance is not None:
            params["zenith_luminance"] = self.zenith_luminance
        else:
            params["diffuse_illuminance"] = float(diffuse_illuminance)
        super().__init__(sun, params)

    def _relative(self, d: np.ndarray) -> np.ndarray:
        chi = angle_to_sun(d, self._sun_dir)
        return relative_luminance_cie(np.clip(d[..., 2], 0.0, 1.0), chi, self._zs, self.sky_type)

    def _luminance_upper(self, d: np.ndarray) -> np.ndarray:
        return self.zenith_luminance * self._relative(d)
