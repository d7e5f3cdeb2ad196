"""Discretisation of the sky dome into Δθ × Δφ sky elements (docs/design.md §2; the paper's eq. 3).

Element k spans θ ∈ [θ_lo, θ_hi] (zenith angle) and φ ∈ [φ_lo, φ_hi] (azimuth clockwise from
north). With ω = (sin θ sin φ, sin θ cos φ, cos θ) and dΩ = sin θ dθ dφ, the closed forms are

.. math::

    \\Delta\\Omega_k = \\Delta\\varphi\\,(\\cos\\theta_{lo} - \\cos\\theta_{hi}),\\qquad
    \\mathbf V_k = \\int_k \\omega\\,d\\Omega = \\Big(S\\,(\\cos\\varphi_{lo} - \\cos\\varphi_{hi}),\\;
    S\\,(\\sin\\varphi_{hi} - \\sin\\varphi_{lo}),\\; \\tfrac12 \\Delta\\varphi\\,
    (\\sin^2\\theta_{hi} - \\sin^2\\theta_{lo})\\Big),

with S = ∫ sin²θ dθ = [θ/2 − sin 2θ / 4]. A receiver with normal n gets max(0, n·V_k)·L_k from
element k, unobstructed; for a horizontal receiver Σ V_k,z = π, so a uniform sky gives π·L for
any Δθ, Δφ (to round-off).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sky_models.base import SkyModel
from sky_models.errors import InputError
from sky_models.quadrature import hemisphere_cosine_integral_adaptive, unit_directions
from sky_models.sun import check_finite


def _divisor_hint(total: float) -> str:
    divisors = [d for d in range(1, int(total) + 1) if total % d == 0 and 2 <= d <= 30]
    return ", ".join(str(d) for d in divisors[:6])


def element_steps(total: float, smallest: float, largest: float, decimals: int = 2) -> list[float]:
    """The steps Δ in [smallest, largest] that divide ``total`` [°] into whole elements and are
    written exactly with ``decimals`` decimals (90° → …, 0.75, 1, 1.25, …, 11.25, 15, 18, 22.5, 30, 45)."""
    steps = set()
    for count in range(1, int(total / smallest) + 1):
        step = total / count
        if smallest <= step <= largest and abs(round(step, decimals) - step) < 1e-9:
            steps.add(round(step, decimals))
    return sorted(steps)


#: The sky elements' size Δθ = Δφ by default [°], and the luminance sub-samples per axis in each.
DEFAULT_DELTA_DEG = 5.0
DEFAULT_SUBSAMPLES = 4
#: The element sizes offered interactively [°] (any Δ that divides 90° or 360° is accepted).
DELTA_RANGE_DEG = (0.5, 45.0)


def check_step(name: str, value, total: float) -> float:
    """The element size ``value`` [°] if it is finite, positive and divides ``total`` [°]."""
    v = check_finite(name, value, "°")
    if v <= 0:
        raise InputError(f"{name} must be > 0°, got {v}°")
    if v > total:
        raise InputError(f"{name} = {v:g}° is larger than {total:g}°")
    n = total / v
    if abs(n - round(n)) > 1e-9 * max(1.0, n):
        raise InputError(
            f"{name} = {v:g}° does not divide {total:g}°; choose e.g. {_divisor_hint(total)}")
    return v


@dataclass(frozen=True)
class SkyElements:
    """A discretised sky: one row per Δθ × Δφ element.

    Attributes
    ----------
    dtheta_deg, dphi_deg : float
        Element size [°].
    theta_bounds : ndarray (N, 2)
        Zenith-angle bounds [rad].
    phi_bounds : ndarray (N, 2)
        Azimuth bounds, clockwise from north [rad].
    directions : ndarray (N, 3)
        Unit direction the element's shadow map looks along: a stratified sample inside the
        element (``stratified_offsets``), not its centre.
    solid_angles : ndarray (N,)
        Exact ΔΩ_k = Δφ (cos θ_lo − cos θ_hi) [sr].
    vector_solid_angles : ndarray (N, 3)
        Exact V_k = ∫_k ω dΩ [sr].
    luminance : ndarray (N,)
        Mean luminance over the element [cd/m²].
    subsamples : ndarray (N,)
        Sub-samples per axis used for each element's mean.
    luminous_vectors : ndarray (N, 3)
        W_k = ∫_k L ω dΩ [lx], summed over the sub-cells (sub-cell luminance × the sub-cell's
        exact vector solid angle). Equals ``luminance[:, None] * vector_solid_angles`` exactly
        for a uniform sky; for a graded sky it keeps where inside the element the light comes
        from, which the product L_k V_k loses (an O(Δ²) error of about 0.1–0.3 % of the
        horizontal illuminance at Δ = 5° for the CIE clear skies).
    model : SkyModel or None
        The model the elements were cut from: the per-receiver maps integrate it texel by
        texel (docs/design.md §9) instead of element by element.
    """

    dtheta_deg: float
    dphi_deg: float
    theta_bounds: np.ndarray
    phi_bounds: np.ndarray
    directions: np.ndarray
    solid_angles: np.ndarray
    vector_solid_angles: np.ndarray
    luminance: np.ndarray
    subsamples: np.ndarray
    luminous_vectors: np.ndarray
    model: SkyModel | None = field(default=None, compare=False, repr=False)

    def __len__(self) -> int:
        return int(self.luminance.shape[0])

    @property
    def irradiance_vectors(self) -> np.ndarray:
        """(N, 3) [lx]: element k gives max(0, n·F_k) to a receiver of normal n, unobstructed.

        F_k = W_k = ∫_k L ω dΩ (``luminous_vectors``), sub-sampled inside the element. For a
        uniform sky this is L·V_k exactly (π·L horizontal for any Δθ, Δφ); for a graded sky it
        is the second-order-accurate version of the paper's L_k V_k (``paper_irradiance_vectors``).
        """
        return self.luminous_vectors

    @property
    def paper_irradiance_vectors(self) -> np.ndarray:
        """L_k V_k (N, 3) [lx]: mean luminance times the exact vector solid angle."""
        return self.luminance[:, None] * self.vector_solid_angles

    def angular_radius(self) -> np.ndarray:
        """(N,) [rad]: the largest angle between each element's direction and a point of the element.

        The farthest points are corners: along a meridian the angle grows monotonically from the
        nearest point, and along a parallel it grows with |φ − φ_d|.
        """
        t, p = np.asarray(self.theta_bounds), np.asarray(self.phi_bounds)
        d = np.asarray(self.directions, dtype=np.float64)
        cosine = np.ones(len(d))
        for a in (0, 1):
            for b in (0, 1):
                cosine = np.minimum(cosine, np.einsum("ij,ij->i", d, unit_directions(t[:, a], p[:, b])))
        return np.arccos(np.clip(cosine, -1.0, 1.0))

    def horizontal_illuminance(self) -> float:
        """Unobstructed horizontal illuminance Σ_k F_k,z [lx] (π·L for a uniform sky)."""
        return float(np.sum(self.irradiance_vectors[:, 2]))

    def illuminance(self, normals) -> np.ndarray:
        """Unobstructed illuminance Σ_k max(0, n·F_k) [lx] for normals (..., 3) (normalised here)."""
        n = np.asarray(normals, dtype=np.float64)
        if n.ndim == 0 or n.shape[-1] != 3 or not np.all(np.isfinite(n)):
            raise InputError("normals must be finite vectors of shape (..., 3)")
        norm = np.linalg.norm(n, axis=-1, keepdims=True)
        if np.any(norm == 0):
            raise InputError("normals contain a zero vector")
        n = n / norm
        return np.maximum(0.0, n @ self.irradiance_vectors.T).sum(axis=-1)


def element_geometry(dtheta_deg: float, dphi_deg: float, stratify_zenith: bool = False):
    """Bounds, exact solid angles, vector solid angles and visibility directions of the elements
    (``stratified_offsets``).

    Returns
    -------
    theta_bounds, phi_bounds : ndarray (N, 2) [rad]
    solid_angles : ndarray (N,) [sr]
    vector_solid_angles : ndarray (N, 3) [sr]
    directions : ndarray (N, 3)
    """
    dtheta_deg = check_step("Δθ", dtheta_deg, 90.0)
    dphi_deg = check_step("Δφ", dphi_deg, 360.0)
    nt = int(round(90.0 / dtheta_deg))
    npf = int(round(360.0 / dphi_deg))
    t_edges = np.radians(np.linspace(0.0, 90.0, nt + 1))
    p_edges = np.radians(np.linspace(0.0, 360.0, npf + 1))
    t0, p0 = np.meshgrid(t_edges[:-1], p_edges[:-1], indexing="ij")
    t1, p1 = np.meshgrid(t_edges[1:], p_edges[1:], indexing="ij")
    t0, t1, p0, p1 = (a.ravel() for a in (t0, t1, p0, p1))
    dp = p1 - p0
    solid = dp * (np.cos(t0) - np.cos(t1))
    vec = _vector_solid_angles(t0, t1, p0, p1)
    u_theta, u_phi = stratified_offsets(nt, npf, stratify_zenith)
    dirs = unit_directions(t0 + u_theta * (t1 - t0), p0 + u_phi * dp)
    return (np.stack([t0, t1], -1), np.stack([p0, p1], -1), solid, vec, dirs)


#: Additive recurrences of the stratified visibility samples: the golden ratio's conjugate and
#: the plastic number's inverse (Roberts' R2 sequence), irrational and far from each other.
_GOLDEN = 0.6180339887498949
_PLASTIC = 0.7548776662466927


def stratified_offsets(rings: int, steps: int, stratify_zenith: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Where in each element its visibility is sampled: fractions (u_θ, u_φ) in (0, 1), ring-major.

    A shadow map sees its element from one direction, so an occluder's edge inside an element
    counts it wholly seen or wholly hidden. Sampling every element at its centre lines those
    choices up: a vertical edge (a window jamb, a building's corner) is a line of constant
    azimuth, and every element of its column makes the same choice, so the column's error adds
    up to a whole fraction of an element along the edge (about 1–3 % of the sky seen through a
    window at Δ/4 = 0.5°). Jittered sampling (Cook, "Stochastic sampling in computer graphics",
    ACM TOG 5(1), 1986) breaks the alignment; here the azimuth offset steps by the golden ratio
    from ring to ring (a Kronecker sequence, evenly spread down any column by Weyl's
    equidistribution), the same in every run.

    The zenith angle stays at the ring's middle unless ``stratify_zenith``: a ring's elements at
    one altitude let the occluder ceiling skip them together (``occluder_ceiling.glsl``;
    jittered altitudes cost a frame 65 % more lookups). The edge refinement's children stratify
    it too (``app.settings.halved_skies``), at no measurable cost there: a horizontal edge seen
    nearly face-on just above the receiver (a window's head from the room's back wall, the sky a
    1.35° sliver at the horizon) is a line of nearly constant altitude, and ring-middle samples
    at Δ/4 = 0.5° put that sliver 11 % high. Its offset steps by the golden ratio along the ring
    and by the plastic number's inverse from ring to ring (Roberts' R2 pair). The irradiance
    vector of each element is unchanged (its exact ∫ L ω dΩ): only the direction its map looks
    along moves.
    """
    ring, step = np.meshgrid(np.arange(rings), np.arange(steps), indexing="ij")
    ring, step = ring.ravel(), step.ravel()
    # 2 % off the element's edges (a sample on a bound would be its neighbour's too)
    u_phi = 0.02 + 0.96 * np.mod(0.5 + _GOLDEN * ring + _GOLDEN ** 2 * step, 1.0)
    if not stratify_zenith:
        return np.full(rings * steps, 0.5), u_phi
    return 0.02 + 0.96 * np.mod(0.5 + _GOLDEN * step + _PLASTIC * ring, 1.0), u_phi


def _vector_solid_angles(t0, t1, p0, p1) -> np.ndarray:
    """Closed form of ∫ ω dΩ over θ ∈ [t0, t1], φ ∈ [p0, p1] (arrays broadcast) [sr]."""
    s2 = (t1 - t0) / 2.0 - (np.sin(2 * t1) - np.sin(2 * t0)) / 4.0
    return np.stack([s2 * (np.cos(p0) - np.cos(p1)), s2 * (np.sin(p1) - np.sin(p0)),
                     0.5 * (p1 - p0) * (np.sin(t1) ** 2 - np.sin(t0) ** 2)], axis=-1)


def _element_integrals(model: SkyModel, tb: np.ndarray, pb: np.ndarray, s: int):
    """Mean luminance and ∫ L ω dΩ of each element on an s × s equal-solid-angle sub-grid.

    The sub-cells are uniform in cos θ and φ (equal solid angles); each sub-cell's luminance is
    sampled at its centre in (cos θ, φ) and multiplied by the sub-cell's exact vector solid angle.
    """
    n = len(tb)
    if n == 0:
        return np.zeros(0), np.zeros((0, 3))
    f_edges = np.arange(s + 1) / s
    c0, c1 = np.cos(tb[:, 0]), np.cos(tb[:, 1])
    u_edges = c0[:, None] + (c1 - c0)[:, None] * f_edges[None, :]           # (N, s+1)
    t_edges = np.arccos(np.clip(u_edges, -1.0, 1.0))
    p_edges = pb[:, :1] + (pb[:, 1] - pb[:, 0])[:, None] * f_edges[None, :]  # (N, s+1)
    u_mid = 0.5 * (u_edges[:, :-1] + u_edges[:, 1:])
    p_mid = 0.5 * (p_edges[:, :-1] + p_edges[:, 1:])
    uu = np.repeat(u_mid[:, :, None], s, axis=2)                             # (N, s, s)
    pp = np.repeat(p_mid[:, None, :], s, axis=1)
    sn = np.sqrt(np.clip(1.0 - uu * uu, 0.0, 1.0))
    d = np.stack([sn * np.sin(pp), sn * np.cos(pp), uu], axis=-1)
    lum = model.luminance(d)                                                 # (N, s, s)
    vsub = _vector_solid_angles(t_edges[:, :-1, None], t_edges[:, 1:, None],
                                p_edges[:, None, :-1], p_edges[:, None, 1:])  # (N, s, s, 3)
    w = np.einsum("nij,nijk->nk", lum, vsub)
    return lum.reshape(n, s * s).mean(axis=1), w


def discretise_sky(model: SkyModel, dtheta_deg: float, dphi_deg: float,
                   subsamples: int = DEFAULT_SUBSAMPLES, stratify_zenith: bool = False) -> SkyElements:
    """Cut the sky into Δθ × Δφ elements and average the model's luminance over each.

    The mean luminance of an element is the plain average over an s × s sub-grid uniform in
    cos θ and φ (equal solid angles). Elements within 3 element-sizes (and at least 10°) of the
    sun use 4·s (at least 16) sub-samples per axis, since the circumsolar peak is where a coarse
    average errs most.

    Parameters
    ----------
    model : SkyModel
    dtheta_deg, dphi_deg : float
        Element size [°]; Δθ must divide 90° and Δφ 360°.
    subsamples : int
        Sub-samples per axis, >= 1.
    stratify_zenith : bool
        Sample each element's visibility at a stratified zenith angle too, not only a stratified
        azimuth (``stratified_offsets``): for the edge refinement's children.

    Returns
    -------
    SkyElements
    """
    try:
        s = int(subsamples)
    except (TypeError, ValueError):
        raise InputError(f"subsamples must be an integer >= 1, got {subsamples!r}") from None
    if s != subsamples or s < 1 or s > 256:
        raise InputError(f"subsamples must be an integer 1..256, got {subsamples!r}")
    tb, pb, solid, vec, dirs = element_geometry(dtheta_deg, dphi_deg, stratify_zenith)
    counts = np.full(len(solid), s)
    sun = model.sun
    if sun is not None and getattr(model, "requires_sun", False):
        radius = math.radians(max(10.0, 3.0 * max(dtheta_deg, dphi_deg)))
        near = (dirs @ sun.position.direction) > math.cos(radius)
        counts[near] = max(16, 4 * s)
    lum = np.empty(len(solid))
    wvec = np.empty((len(solid), 3))
    for c in np.unique(counts):
        sel = counts == c
        lum[sel], wvec[sel] = _element_integrals(model, tb[sel], pb[sel], int(c))
    return SkyElements(float(dtheta_deg), float(dphi_deg), tb, pb, dirs, solid, vec, lum, counts,
                       wvec, model)


def horizontal_illuminance_quadrature(model: SkyModel, rtol: float = 1e-8) -> float:
    """Unobstructed horizontal illuminance ∫ L cos θ dΩ [lx] by adaptive 2-D cubature.

    Uses :func:`scipy.integrate.cubature` (Gauss–Kronrod product rule), split at the sun.
    """
    r = check_finite("rtol", rtol)
    if not 0 < r < 1:
        raise InputError(f"rtol must be within (0, 1), got {r}")
    sun = model.sun
    sd = sun.position.direction if (sun is not None and model.requires_sun) else None
    return hemisphere_cosine_integral_adaptive(model.luminance, sd, rtol=r,
                                               theta_breaks=getattr(model, "theta_breaks", ()))
