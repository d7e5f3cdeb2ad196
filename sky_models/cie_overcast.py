"""The CIE standard overcast sky (Moon & Spencer 1942; CIE 1955), the daylight factor's sky.

ISO 15469:2004 / CIE S 011/E:2003 keep it beside the 15 general-sky types "as a separate formula"
(type 1 of Table 1 only approximates it):

.. math::

    L(Z) = L_z \\, \\frac{1 + 2\\cos Z}{3},

with Z the zenith angle of the sky element. It does not depend on the sun. Its unobstructed
horizontal illuminance is ∫ L cos Z dΩ = 7π/9 · L_z, which sets L_z when the level is given as a
diffuse horizontal illuminance. Radiance's ``gensky -c`` sky (skybright.cal ``cloudysky``) is the
same distribution, so daylight factors computed under it compare with Radiance's.

References
----------
Moon, P., Spencer, D. E. (1942). Illumination from a non-uniform sky. Illum. Eng. 37, 707–726.
ISO 15469:2004(E) / CIE S 011/E:2003, *Spatial distribution of daylight — CIE standard general sky*.
"""
from __future__ import annotations

import math

import numpy as np

from sky_models.base import SkyModel
from sky_models.errors import InputError
from sky_models.sun import Sun, check_finite

#: ∫ (1 + 2 cos Z)/3 · cos Z dΩ over the upper hemisphere: E_h = 7π/9 · L_z.
HORIZONTAL_ILLUMINANCE_PER_ZENITH_LUMINANCE = 7.0 * math.pi / 9.0


class CIEOvercastSky(SkyModel):
    """The traditional CIE standard overcast sky, L = L_z (1 + 2 cos Z)/3.

    Parameters
    ----------
    sun : Sun or None
        An optional sun carried along for the renderer's sun pass (it does not change the sky).
    zenith_luminance : float, optional
        Zenith luminance L_z [cd/m²].
    diffuse_illuminance : float, optional
        Unobstructed horizontal illuminance D_v [lx]; L_z = 9 D_v / (7π).
        Exactly one of ``zenith_luminance`` and ``diffuse_illuminance`` must be given.
    """

    name = "cie-overcast"
    requires_sun = False

    def __init__(self, sun: Sun | None = None, *, zenith_luminance: float | None = None,
                 diffuse_illuminance: float | None = None):
        if (zenith_luminance is None) == (diffuse_illuminance is None):
            raise InputError("CIE overcast sky: give exactly one of zenith_luminance and diffuse_illuminance")
        if zenith_luminance is not None:
            lz = check_finite("zenith luminance", zenith_luminance, "cd/m²")
            if lz < 0:
                raise InputError(f"zenith luminance must be >= 0 cd/m², got {lz}")
            params = {"zenith_luminance": lz}
        else:
            dv = check_finite("diffuse illuminance", diffuse_illuminance, "lx")
            if dv < 0:
                raise InputError(f"diffuse illuminance must be >= 0 lx, got {dv}")
            lz = dv / HORIZONTAL_ILLUMINANCE_PER_ZENITH_LUMINANCE
            params = {"diffuse_illuminance": dv}
        self.zenith_luminance = lz
        super().__init__(sun, params)

    def _luminance_upper(self, d: np.ndarray) -> np.ndarray:
        cos_z = np.clip(d[..., 2], 0.0, 1.0)
        return self.zenith_luminance * (1.0 + 2.0 * cos_z) / 3.0
