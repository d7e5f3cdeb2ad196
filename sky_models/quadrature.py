"""Hemisphere integrals ∫ g(ω) cos θ dΩ of sky luminance functions.

In the zenith angle θ and azimuth φ the integral is ∫₀^{2π} ∫₀^{π/2} g(θ, φ) cos θ sin θ dθ dφ.
The sky formulas have a cusp (a kink of exp(dχ) in the angle χ to the sun) at the sun, so both
rules split the domain there: φ runs from the sun's azimuth round to it again, and θ is split at
the sun's zenith angle (the fixed rule also grades its panels geometrically towards it).
"""
from __future__ import annotations

import math
from functools import lru_cache
from typing import Callable

import numpy as np


def unit_directions(theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Unit vectors at zenith angle ``theta`` and azimuth ``phi`` [rad] (docs/design.md §4: x east,
    y north, z up; azimuth clockwise from north)."""
    s = np.sin(theta)
    return np.stack([s * np.sin(phi), s * np.cos(phi), np.cos(theta)], axis=-1)


def _sun_angles(sun_direction) -> tuple[float, float]:
    if sun_direction is None:
        return 0.0, 0.0
    sd = np.asarray(sun_direction, dtype=np.float64)
    ths = math.acos(float(np.clip(sd[2], -1.0, 1.0)))
    return min(ths, math.pi / 2), (math.atan2(sd[0], sd[1]) if ths > 0 else 0.0)


@lru_cache(maxsize=8)
def _gauss_legendre(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.polynomial.legendre.leggauss(n)


def _graded_panels(lo: float, hi: float, at: float, levels: int = 10) -> list[tuple[float, float]]:
    """Panels of [lo, hi], geometrically refined towards the point ``at`` (one of lo, hi, inside)."""
    edges = {lo, hi}
    if lo < at < hi:
        edges.add(at)
    for side in ((lo, at), (at, hi)):
        a, b = side
        if b - a <= 0:
            continue
        for k in range(1, levels):
            f = 0.5 ** k
            edges.add(at + (a - at) * f if a < at else at + (b - at) * f)
    e = sorted(x for x in edges if lo <= x <= hi)
    return [(e[i], e[i + 1]) for i in range(len(e) - 1) if e[i + 1] > e[i]]


def _panel_nodes(panels, n: int) -> tuple[np.ndarray, np.ndarray]:
    x, w = _gauss_legendre(n)
    nodes, weights = [], []
    for a, b in panels:
        nodes.append(0.5 * (b - a) * x + 0.5 * (b + a))
        weights.append(0.5 * (b - a) * w)
    return np.concatenate(nodes), np.concatenate(weights)


def hemisphere_cosine_integral(g: Callable[[np.ndarray], np.ndarray],
                               sun_direction: np.ndarray | None = None, n: int = 24,
                               theta_breaks: tuple[float, ...] = ()) -> float:
    """∫ g(ω) cos θ dΩ over the upper hemisphere by a fixed, graded Gauss–Legendre product rule.

    Parameters
    ----------
    g : callable
        Maps unit directions (..., 3) to values (...).
    sun_direction : ndarray (3,), optional
        Where g has its cusp; the panels are graded towards it. None for a smooth g.
    n : int
        Gauss–Legendre nodes per panel.
    theta_breaks : tuple of float
        Further zenith angles [rad] where g has a kink (panels are split there).

    Returns
    -------
    float
        The integral (for g = 1 it is π to round-off).
    """
    ths, phis = _sun_angles(sun_direction)
    panels = _graded_panels(0.0, math.pi / 2, ths)
    for tb in theta_breaks:
        panels = [q for a, b in panels
                  for q in (((a, tb), (tb, b)) if a < tb < b else ((a, b),))]
    th, wt = _panel_nodes(panels, n)
    # φ relative to the sun's azimuth: the cusp sits at both ends of [0, 2π].
    p1 = _graded_panels(0.0, math.pi, 0.0)
    p2 = [(2 * math.pi - b, 2 * math.pi - a) for a, b in p1]
    p, wp = _panel_nodes(p1 + p2, n)
    tt, pp = np.meshgrid(th, p + phis, indexing="ij")
    vals = g(unit_directions(tt.ravel(), pp.ravel())).reshape(tt.shape)
    return float(np.einsum("i,j,ij->", wt * np.sin(th) * np.cos(th), wp, vals))


def hemisphere_cosine_integral_adaptive(g: Callable[[np.ndarray], np.ndarray],
                                        sun_direction: np.ndarray | None = None,
                                        rtol: float = 1e-8,
                                        theta_breaks: tuple[float, ...] = ()) -> float:
    """∫ g(ω) cos θ dΩ by scipy's adaptive cubature (Gauss–Kronrod product rule), split at the sun.

    Parameters
    ----------
    g : callable
        Maps unit directions (n, 3) to values (n,).
    sun_direction : ndarray (3,), optional
        The cusp of g; the domain is split through it.
    rtol : float
        Relative tolerance passed to :func:`scipy.integrate.cubature`.
    theta_breaks : tuple of float
        Further zenith angles [rad] where g has a kink (the domain is split there).
    """
    from scipy.integrate import cubature

    ths, phis = _sun_angles(sun_direction)

    def f(x):
        t = x[:, 0]
        return g(unit_directions(t, x[:, 1] + phis)) * np.sin(t) * np.cos(t)

    total = 0.0
    edges = sorted({0.0, math.pi / 2, ths, *[t for t in theta_breaks if 0 < t < math.pi / 2]})
    for a, b in zip(edges[:-1], edges[1:]):
        for pa, pb in ((0.0, math.pi), (math.pi, 2 * math.pi)):
            res = cubature(f, [a, pa], [b, pb], rtol=rtol, atol=0.0, max_subdivisions=20000)
            total += float(res.estimate)
    return total
