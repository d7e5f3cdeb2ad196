"""The upper hemisphere cut into the texels of a world-aligned hemicube (Cohen & Greenberg,
"The hemi-cube: a radiosity solution for complex environments", SIGGRAPH '85).

A receiver's per-receiver map (docs/design.md §9) is five windows of a cube of half-width 1
around the receiver, each a perspective view of R columns: the top face (looking up, R rows) and
the upper halves of the four side faces (looking N, E, S, W, R/2 rows above the horizon). The
windows are aligned with the world, not with the receiver's normal, so every receiver's texel t
looks along the same direction ω_t and the sky's luminance L(ω_t) is evaluated once per sky.

Per texel (all closed forms, no sampling):

- the solid angle ΔΩ_t of the square [s0, s1] × [t0, t1] on the face plane at distance 1,
  F(s1, t1) − F(s0, t1) − F(s1, t0) + F(s0, t0) with F(x, y) = atan2(x·y, √(x² + y² + 1));
- the vector solid angle Φ_t = ∫_t ω dΩ of the texel (a spherical quadrilateral), by
  Lambert's formula for a polygon: ½ Σ_i γ_i m_i over its edges, γ_i the arc between corners
  c_i and c_{i+1} and m_i the unit normal of their great circle (Arvo, "Applications of
  irradiance tensors", SIGGRAPH '95, eq. 1).

A receiver of normal n sees E = Σ_t open_t · L(ω_t) · max(0, n·Φ_t): exact for each texel wholly
in front of its plane with the luminance at the texel's centre; Σ_t Φ_t,z = π (the cosine
integral of the hemisphere) to round-off.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from sky_models.errors import InputError

#: The windows of the hemicube: (name, looking along, up in the window, lowest v, rows per R).
#: The right-hand vector is along × up, so that each window's view is a proper rotation (its
#: triangles keep their winding).
WINDOWS = (
    ("up", (0.0, 0.0, 1.0), (0.0, 1.0, 0.0), -1.0, 1.0),
    ("north", (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), 0.0, 0.5),
    ("east", (1.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0.0, 0.5),
    ("south", (0.0, -1.0, 0.0), (0.0, 0.0, 1.0), 0.0, 0.5),
    ("west", (-1.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0.0, 0.5),
)

#: Texels a window side may have (powers of two): 512 resolves 0.22° at a face's centre.
RESOLUTION_RANGE = (16, 4096)


@dataclass(frozen=True)
class Window:
    """One window of the hemicube: a face (or its upper half) seen in perspective."""

    name: str
    along: np.ndarray      # (3,) the view direction (the face's centre)
    right: np.ndarray      # (3,) the window's +s axis
    up: np.ndarray         # (3,) the window's +t axis
    t_low: float           # the window covers s ∈ [−1, 1], t ∈ [t_low, t_high] on the face plane
    t_high: float
    columns: int
    rows: int
    first: int             # index of its first texel in the hemicube's texel arrays (row-major, row 0 lowest t)


@dataclass(frozen=True)
class Hemicube:
    """The texels of a hemicube of ``resolution`` texels per face side (see the module doc)."""

    resolution: int
    windows: tuple
    directions: np.ndarray           # (T,3) unit direction of each texel's centre
    solid_angles: np.ndarray         # (T,) [sr]
    vector_solid_angles: np.ndarray  # (T,3) [sr]

    def __len__(self) -> int:
        return len(self.solid_angles)

    def luminance(self, model, finest: int = 512) -> np.ndarray:
        """(T,) [cd/m²] the sky model's luminance: at each texel's centre up to ``finest``
        texels a face side; on a finer hemicube, at the centre of each block of texels that
        makes up one texel of the ``finest`` one (a midpoint rule over 0.22° blocks, second
        order like the texels')."""
        if self.resolution <= finest:
            return np.asarray(model.luminance(self.directions), dtype=np.float64)
        coarse = hemicube(finest)
        return coarse.luminance(model)[self.parent_index(coarse)]

    def parent_index(self, coarse: "Hemicube") -> np.ndarray:
        """(T,) the texel of the coarser hemicube ``coarse`` that holds each texel."""
        step = self.resolution // coarse.resolution
        out = np.empty(len(self), dtype=np.int64)
        for fine, parent in zip(self.windows, coarse.windows):
            rows, columns = np.divmod(np.arange(fine.rows * fine.columns), fine.columns)
            out[fine.first:fine.first + fine.rows * fine.columns] = \
                parent.first + (rows // step) * parent.columns + columns // step
        return out

    def element_index(self, dtheta_deg: float, dphi_deg: float) -> np.ndarray:
        """(T,) the sky element (``discretisation.element_geometry``'s ring-major order) holding
        each texel's centre."""
        d = self.directions
        rings, steps = int(round(90.0 / dtheta_deg)), int(round(360.0 / dphi_deg))
        theta = np.arccos(np.clip(d[:, 2], -1.0, 1.0))
        phi = np.mod(np.arctan2(d[:, 0], d[:, 1]), 2.0 * math.pi)
        ring = np.minimum((theta / math.radians(dtheta_deg)).astype(np.int64), rings - 1)
        step = np.minimum((phi / math.radians(dphi_deg)).astype(np.int64), steps - 1)
        return ring * steps + step


def largest_texel_deg(resolution: int) -> float:
    """[°] the side of a hemicube's largest texel, at a face's centre (2/R on the face plane)."""
    return math.degrees(2.0 * math.atan(1.0 / resolution))


def check_resolution(resolution) -> int:
    """``resolution`` if it is a power of two within RESOLUTION_RANGE."""
    low, high = RESOLUTION_RANGE
    try:
        r = int(resolution)
    except (TypeError, ValueError):
        raise InputError(f"per-receiver map resolution must be an integer, got {resolution!r}") from None
    if r != resolution or not (low <= r <= high) or r & (r - 1):
        raise InputError(f"per-receiver map resolution must be a power of two from {low} to {high}, got {resolution!r}")
    return r


def _face_solid_angle(s0, s1, t0, t1) -> np.ndarray:
    f = lambda x, y: np.arctan2(x * y, np.sqrt(x * x + y * y + 1.0))  # noqa: E731
    return f(s1, t1) - f(s0, t1) - f(s1, t0) + f(s0, t0)


def polygon_vector_solid_angle(corners: np.ndarray) -> np.ndarray:
    """(..., 3) ∫ ω dΩ over spherical polygons with unit corners (..., V, 3) given in order
    (Lambert's formula, Arvo 1995 eq. 1), pointing towards the polygon."""
    c = corners / np.linalg.norm(corners, axis=-1, keepdims=True)
    nxt = np.roll(c, -1, axis=-2)
    cross = np.cross(c, nxt)
    sine = np.linalg.norm(cross, axis=-1)
    arc = np.arctan2(sine, np.einsum("...i,...i->...", c, nxt))
    m = cross / np.maximum(sine, 1e-300)[..., None]
    phi = 0.5 * np.einsum("...v,...vi->...i", arc, m)
    toward = np.sign(np.einsum("...i,...i->...", phi, c.sum(axis=-2)))
    return phi * toward[..., None]


def _edge_vectors(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """γ·m of the arcs from unit corners a to b (..., 3): the arc's angle times the unit normal of
    its great circle (Lambert's formula's term)."""
    cross = np.cross(a, b)
    sine = np.linalg.norm(cross, axis=-1)
    arc = np.arctan2(sine, np.einsum("...i,...i->...", a, b))
    return cross * (arc / np.maximum(sine, 1e-300))[..., None]


def _window_texels(along, right, up, t_low: float, columns: int, rows: int):
    """Centre directions, solid angles and vector solid angles of one window's texels (row-major,
    row 0 at the lowest t). Each edge between two corners is shared by two texels: its term of
    Lambert's formula is computed once."""
    h = 2.0 / columns
    s = -1.0 + h * np.arange(columns + 1)
    t = t_low + h * np.arange(rows + 1)
    corner = along + s[None, :, None] * right + t[:, None, None] * up          # (rows+1, columns+1, 3)
    corner /= np.linalg.norm(corner, axis=-1, keepdims=True)
    horizontal = _edge_vectors(corner[:, :-1], corner[:, 1:])                  # (rows+1, columns, 3)
    vertical = _edge_vectors(corner[:-1, :], corner[1:, :])                    # (rows, columns+1, 3)
    # the texel's boundary in order: bottom, right, top (reversed), left (reversed)
    vector = 0.5 * (horizontal[:-1] + vertical[:, 1:] - horizontal[1:] - vertical[:, :-1])
    sc, tc = s[:-1] + h / 2, t[:-1] + h / 2
    centre = along + sc[None, :, None] * right + tc[:, None, None] * up
    centre /= np.linalg.norm(centre, axis=-1, keepdims=True)
    vector *= np.sign(np.einsum("...i,...i->...", vector, centre))[..., None]
    solid = _face_solid_angle(s[None, :-1], s[None, 1:], t[:-1, None], t[1:, None])
    return centre.reshape(-1, 3), solid.reshape(-1), vector.reshape(-1, 3)


def _turned(vectors: np.ndarray, turn: np.ndarray) -> np.ndarray:
    """(N,3) vectors @ turn.T for a quarter turn about z (a signed permutation of the axes)."""
    out = np.empty_like(vectors)
    for i in range(3):
        j = int(np.argmax(np.abs(turn[i])))
        out[:, i] = turn[i, j] * vectors[:, j]
    return out


@lru_cache(maxsize=4)
def hemicube(resolution: int) -> Hemicube:
    """The hemicube of ``resolution`` texels per face side (kept: receivers share it). The side
    windows are the north one turned about the zenith."""
    r = check_resolution(resolution)
    windows, dirs, solids, vectors = [], [], [], []
    first = 0
    h = 2.0 / r
    side = None
    for name, along, up, t_low, rows_per in WINDOWS:
        a, u = np.array(along), np.array(up)
        right = np.cross(a, u)
        rows = int(r * rows_per)
        if name == "up":
            texels = _window_texels(a, right, u, t_low, r, rows)
        else:
            if side is None:
                side = (a, right, _window_texels(a, right, u, t_low, r, rows))
            # the rotation about z taking the first side window's frame to this one's
            a0, r0, (d0, s0, v0) = side
            turn = np.rint(np.stack([right, a, u], axis=1) @ np.stack([r0, a0, u], axis=0))
            texels = (_turned(d0, turn), s0, _turned(v0, turn))
        windows.append(Window(name, a, right, u, t_low, t_low + rows * h, r, rows, first))
        dirs.append(texels[0])
        solids.append(texels[1])
        vectors.append(texels[2])
        first += r * rows
    return Hemicube(r, tuple(windows), np.concatenate(dirs), np.concatenate(solids), np.concatenate(vectors))
