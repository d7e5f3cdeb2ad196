"""A grey Lambertian view of an illuminance image (no GL): luminance ``albedo / π · E``, tone-mapped
by the extended Reinhard curve (Reinhard et al., "Photographic tone reproduction for digital
images", SIGGRAPH 2002, eq. 4, with a white point) and encoded with the sRGB transfer function
(IEC 61966-2-1).
"""
from __future__ import annotations

import math

import numpy as np

from render.output.colour_scale import valid_pixels
from sky_models.errors import InputError

__all__ = [
    "shaded_view",
]


#: White point of the extended Reinhard curve, in units of the exposure luminance [-].
_REINHARD_WHITE = 2.0
#: Percentile of the masked luminance used as the exposure when none is given [%].
EXPOSURE_PERCENTILE = 99.0


def _srgb_encode(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


def shaded_view(
    E: np.ndarray,
    albedo: np.ndarray,
    mask: np.ndarray,
    exposure_lux: float | None = None,
    background: tuple[int, int, int] = (40, 40, 40),
) -> tuple[np.ndarray, np.ndarray]:
    """A grey Lambertian view: luminance ``albedo / π · E``, tone-mapped for display.

    Parameters
    ----------
    E : ndarray, shape (H, W)
        Illuminance [lx].
    albedo : array_like, shape (H, W) or broadcastable
        Diffuse reflectance [-].
    mask : ndarray of bool, shape (H, W)
    exposure_lux : float or None
        Illuminance on a white surface (albedo 1) that maps to the curve's mid-tone
        (Reinhard x = 1) [lx]. None: π × the 99th percentile of the masked luminance.
    background : tuple of int
        sRGB colour of pixels without geometry or with a non-finite value.

    Returns
    -------
    display : ndarray of uint8, shape (H, W, 3)
        Extended Reinhard curve (white at 2 × exposure), sRGB transfer.
    linear : ndarray of float32, shape (H, W, 3)
        ``albedo / π · E`` in each channel [cd/m²]; 0 outside the mask or for non-finite E.

    Raises
    ------
    InputError
        Mismatched shapes or an exposure that is not a finite number > 0.
    """
    E, valid = valid_pixels(E, mask)
    albedo = np.asarray(albedo, dtype=np.float32)
    try:
        albedo = np.broadcast_to(albedo, E.shape)
    except ValueError as exc:
        raise InputError(f"albedo shape {albedo.shape} does not fit image shape {E.shape}") from exc
    with np.errstate(invalid="ignore"):
        valid = valid & np.isfinite(albedo)
    L = np.where(valid, albedo * np.float32(1.0 / math.pi) * E.astype(np.float32), np.float32(0))
    L = L.astype(np.float32)
    if exposure_lux is None:
        Lv = L[valid]
        ref = float(np.percentile(Lv, EXPOSURE_PERCENTILE)) if Lv.size else 0.0
        if not (ref > 0.0 and math.isfinite(ref)):
            ref = 1.0
    else:
        try:
            exposure = float(exposure_lux)
        except (TypeError, ValueError) as exc:
            raise InputError(f"exposure_lux must be a number [lx], got {exposure_lux!r}") from exc
        if not (math.isfinite(exposure) and exposure > 0.0):
            raise InputError(f"exposure_lux must be finite and > 0 [lx], got {exposure_lux!r}")
        ref = exposure / math.pi
    x = np.maximum(L.astype(np.float64) / ref, 0.0)
    w2 = _REINHARD_WHITE**2
    y = x * (1.0 + x / w2) / (1.0 + x)
    grey = np.round(_srgb_encode(y) * 255.0).astype(np.uint8)
    display = np.repeat(grey[..., None], 3, axis=2)
    display[~valid] = np.array(background, dtype=np.uint8)
    linear = np.repeat(L[..., None], 3, axis=2)
    return display, linear
