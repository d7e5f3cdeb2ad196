"""What a renderer keeps between requests: the last visibility bits and component sums.

A request that changes only the sun recomputes only the sun's sum, a sky at another level scales
the kept sky sum instead of forming it again (docs/design.md §6), and the edge refinement's
correction is kept or scaled with the sky.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from render.gpu.accumulation import SlicePlan
from render.gpu.visibility import Visibility


@dataclass
class KeptSum:
    """A component's last sum (the sky's or the sun's), what it depends on, and the V_k it was
    formed from."""

    key: str                 # visibility and the mode's arithmetic (not the V_k)
    vectors: np.ndarray      # (K,3) float64 V_k [lx] (the sun: its direction × direct normal illuminance)
    values: np.ndarray       # E per receiver [lx]
    slice_plan: SlicePlan | None

    def factor(self, key: str, vectors: np.ndarray) -> float | None:
        """α with ``vectors`` = α·(these V_k), if the sum can be scaled to theirs; else None."""
        return level_factor(vectors, self.vectors) if key == self.key else None


#: Largest |V_new − α·V_old| relative to max |V_new| at which a sky counts as the last one's
#: distribution at another level: float64 rounding of a model evaluated at two levels is ~1e-16.
LEVEL_TOLERANCE = 1e-12


def level_factor(new: np.ndarray, old: np.ndarray) -> float | None:
    """α > 0 with ``new`` = α·``old`` (to LEVEL_TOLERANCE), else None.

    Every mode's sum is linear in the V_k at a scale proportional to them (``plan_accumulation``:
    s ∝ max_k |V_k| or Σ_k |V_k|), so a sky that changes only its level needs no new sum: the
    integers q_k = round(f_k / s) are those of α·V_k at α·s (in exact arithmetic; the GPU's float32
    products may round a few of them the other way), and α times the last result is within α times
    its bound, the new plan's bound, of the new exact sum.
    """
    new, old = np.asarray(new, dtype=np.float64), np.asarray(old, dtype=np.float64)
    if new.shape != old.shape or not new.size:
        return None
    norm = float(np.vdot(old, old))
    if not np.isfinite(norm) or norm <= 0.0:
        return None
    alpha = float(np.vdot(new, old)) / norm
    peak = float(np.abs(new).max())
    if not (np.isfinite(alpha) and alpha > 0.0) or np.abs(new - alpha * old).max() > LEVEL_TOLERANCE * peak:
        return None
    return alpha

@dataclass
class KeptState:
    """A renderer's state between requests (released by ``forget``)."""

    sky_visibility: Visibility | None = None
    sun_visibility: Visibility | None = None
    sky_sum: KeptSum | None = None
    sun_sum: KeptSum | None = None
    refinement: object = None      # refinement.Refinement: the last edge refinement (kept, or scaled)
    sky_vectors: np.ndarray | None = None   # the last rendered sky's V_k [lx] (kept with its bits)

    def keep_sky_visibility(self, vis: Visibility) -> None:
        """Keep ``vis`` as the sky's bits if it can be kept (streamed bits are consumed)."""
        self.sky_visibility = vis if vis.cacheable else None

    def forget(self) -> None:
        """Release the kept bits and forget every kept sum."""
        for vis in (self.sky_visibility, self.sun_visibility):
            if vis is not None:
                vis.release()
        self.sky_visibility = self.sun_visibility = None
        self.sky_sum = self.sun_sum = None
        self.refinement = None
        self.sky_vectors = None
