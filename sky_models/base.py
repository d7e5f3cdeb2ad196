"""The one interface every sky model implements.

A sky model maps unit direction vectors in the world frame (+X east, +Y north, +Z up;
docs/design.md §4) to sky luminance [cd/m²]. Directions below the horizon (``dz < 0``) get 0:
only the upper hemisphere is sky (docs/design.md §2). The sun is not part of the sky luminance;
it is carried separately as :class:`sky_models.sun.Sun`.
"""
from __future__ import annotations

import abc
from typing import Any

import numpy as np

from sky_models.errors import InputError
from sky_models.sun import Sun


def as_directions(directions) -> np.ndarray:
    """Validate and return ``directions`` as a float64 array of shape (..., 3).

    Parameters
    ----------
    directions : array_like
        Unit vectors, last axis of length 3 (world frame).

    Raises
    ------
    InputError
        If the last axis is not 3, or any component is NaN or infinite.
    """
    d = np.asarray(directions, dtype=np.float64)
    if d.ndim == 0 or d.shape[-1] != 3:
        raise InputError(f"directions must have shape (..., 3), got {d.shape}")
    if not np.all(np.isfinite(d)):
        raise InputError("directions contain NaN or infinite values")
    return d


def normalise_directions(directions) -> np.ndarray:
    """Return ``directions`` scaled to unit length (zero vectors are refused)."""
    d = as_directions(directions)
    norm = np.linalg.norm(d, axis=-1, keepdims=True)
    if np.any(norm == 0.0):
        raise InputError("directions contain a zero vector")
    return d / norm


class SkyModel(abc.ABC):
    """Abstract base class of every sky luminance model.

    Attributes
    ----------
    name : str
        Registry key (``"uniform"``, ``"cie"``, ``"perez"``, ``"preetham"``).
    requires_sun : bool
        True when the luminance distribution depends on the sun position.
    """

    name: str = ""
    requires_sun: bool = False

    def __init__(self, sun: Sun | None = None, parameters: dict[str, Any] | None = None):
        self._sun = sun
        self._parameters = dict(parameters or {})

    @property
    def sun(self) -> Sun | None:
        """The sun the model was built with (position and direct normal illuminance), or None."""
        return self._sun

    @property
    def parameters(self) -> dict[str, Any]:
        """The parameter values the model was built with (JSON-serialisable copy)."""
        return dict(self._parameters)

    def luminance(self, directions) -> np.ndarray:
        """Sky luminance in the given directions.

        Parameters
        ----------
        directions : array_like, shape (..., 3)
            Unit vectors in the world frame. They are normalised here.

        Returns
        -------
        numpy.ndarray, shape (...)
            Luminance [cd/m²]; 0 for directions below the horizon (dz < 0).
        """
        d = normalise_directions(directions)
        out = np.zeros(d.shape[:-1], dtype=np.float64)
        above = d[..., 2] >= 0.0
        if np.any(above):
            out[above] = self._luminance_upper(d[above])
        return out

    @abc.abstractmethod
    def _luminance_upper(self, d: np.ndarray) -> np.ndarray:
        """Luminance [cd/m²] for unit directions ``d`` (n, 3) with dz >= 0."""

    def rgb(self, directions) -> np.ndarray | None:
        """Linear sRGB colour, scaled so that Y equals the luminance [cd/m²]; None without colour."""
        return None

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self._parameters!r})"


def sun_angles(sun: Sun | None) -> tuple[float, float]:
    """Zenith angle and azimuth of the sun [rad] (azimuth clockwise from north)."""
    if sun is None:
        raise InputError("this sky model needs a sun position")
    return np.radians(sun.position.zenith_deg), np.radians(sun.position.azimuth_deg)


def angle_to_sun(d: np.ndarray, sun_direction: np.ndarray) -> np.ndarray:
    """Angle χ between unit directions ``d`` (..., 3) and the sun [rad], robust near 0."""
    # atan2(|a×b|, a·b) is accurate for small angles, where arccos(a·b) loses digits.
    cross = np.cross(d, sun_direction)
    return np.arctan2(np.linalg.norm(cross, axis=-1), d @ sun_direction)
