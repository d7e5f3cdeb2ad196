"""The four accumulation modes of docs/design.md §3 and the `bits` slice planner.

All modes form the same sum E = Σ_k f_k with f_k = H_k · max(0, n·V_k) [lx]; they differ in the
arithmetic. Every mode's error bound is stated here and reported by the planner before rendering:

``float``   float32 compensated accumulation; error ≤ (12 + 2n·u)·u·Σ_k |V_k|, u = 2⁻²⁴.
``naive8``  every f_k written with additive blending into an 8-bit UNORM target at the scale
            s = (Σ_k |V_k|)/255, at which the exact sum stays ≤ 255 units. Each write rounds to the
            nearest unit: the paper's problem (Takada et al. §3.2): error up to n/2 · s, small terms
            vanish (and terms rounded up can clip the sum at 255, within the same bound).
``accum``   each element drawn into 8 bits, q_k = round(f_k / s), s = max_k |V_k| / 255, and added
            into a float32 buffer (the paper's accumulation-buffer baseline). Error ≤ n/2 · s.
``bits``    the paper's bit decomposition (eq. 4): q_k = round(f_k / s) in B-bit fixed point,
            s = max_k |V_k| / (2^B − 1), split into S slices of b = B/S bits; each slice is summed
            over a group of elements in an 8-bit target, groups chosen so that no 8-bit sum can
            exceed 255, then the slice images are added into float32 slice totals (exact integers
            below 2^24) and recombined as Σ_j 2^(b·j) T_j on the host in float64. The result is
            exactly s · Σ_k q_k: the only error is the rounding of each f_k, at most n/2 · s.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sky_models.errors import InputError

MODES = ("float", "naive8", "accum", "bits")
# Relative safety margin on the bound |V_k| ≥ f_k, covering float32 rounding of n·V_k.
BOUND_MARGIN = 1e-5
FLOAT_EXACT_LIMIT = 2 ** 24


@dataclass(frozen=True)
class SlicePlan:
    """The `bits` (or `accum`/`naive8`) arithmetic: scale, groups and the error bound."""

    mode: str
    total_bits: int
    slices: int
    slice_bits: int
    scale: float                       # s [lx per unit]
    groups: tuple[tuple[int, int], ...] = field(repr=False)  # [start, stop) over the active elements
    element_passes: int                # draws into the 8-bit targets (bits: up to groups_per_pass groups each)
    accumulations: int                 # additions of an 8-bit target into the float32 buffer
    error_bound_lux: float             # worst-case |E_mode − E_exact| per pixel [lx]
    max_group_sum: int                 # the largest 8-bit channel sum the planner allows (≤ 255)
    groups_per_pass: int = 1           # bits: groups summed in one pass (one 8-bit target set each)
    warning: str = ""                  # what this arithmetic loses, where it loses much (naive8)

    @property
    def inv_scale(self) -> float:
        return 1.0 / self.scale if self.scale > 0 else 0.0

    def summary(self) -> str:
        if self.mode == "bits":
            return (f"bits: B = {self.total_bits}, S = {self.slices} slices of {self.slice_bits} bits, "
                    f"{len(self.groups)} groups, {_count(self.element_passes, 'pass', 'passes')} (up to {self.groups_per_pass} "
                    f"groups each) + "
                    f"{_count(self.accumulations, 'accumulation')}, s = {self.scale:.4g} lx, "
                    f"accumulation error bound {self.error_bound_lux:.4g} lx")
        return (f"{self.mode}: {_count(self.element_passes, 'element pass', 'element passes')} + "
                f"{_count(self.accumulations, 'accumulation')}, "
                f"s = {self.scale:.4g} lx, accumulation error bound {self.error_bound_lux:.4g} lx")


def _count(n: int, one: str, many: str | None = None) -> str:
    return f"{n} {one if n == 1 else (many or one + 's')}"


def naive8_warning(largest_units: float, scale: float, n: int) -> str:
    """What naive8 loses: each f_k is rounded to a whole unit of s = Σ|V_k|/255 as it is blended
    (Takada et al. §3.2); a term under half a unit rounds to 0. ``largest_units``: the largest
    bound max_k |V_k| / s."""
    if n == 0:
        return ""
    if largest_units < 0.5:
        return (f"naive8 with {n} elements: every contribution is under half an 8-bit unit (s = Σ|V_k|/255 = "
                f"{scale:.4g} lx; the largest is {largest_units:.2f} units), so each rounds to 0 and the result "
                "is 0 lx: all the light is lost (the paper's problem). Use bits or float.")
    return (f"naive8 with {n} elements: each contribution is rounded to a whole 8-bit unit (s = Σ|V_k|/255 = "
            f"{scale:.4g} lx; the largest is {largest_units:.1f} units), so small ones round to 0 and this mode "
            "loses light. Use bits or float.")


#: Slices S a `bits` sum accepts (two RGBA8 targets hold 8) and fixed-point bits B (float32 keeps 24).
SLICES_RANGE = (1, 8)
BITS_RANGE = (2, 24)


def validate_bits(total_bits: int, slices: int) -> int:
    """Check B and S; return the slice width b = B/S."""
    if not (SLICES_RANGE[0] <= slices <= SLICES_RANGE[1]):
        raise InputError(f"slices must be between {SLICES_RANGE[0]} and {SLICES_RANGE[1]} (two RGBA8 targets), "
                         f"got {slices}")
    if not (BITS_RANGE[0] <= total_bits <= BITS_RANGE[1]):
        raise InputError(f"total bits must be between {BITS_RANGE[0]} and {BITS_RANGE[1]} (float32 keeps 24), "
                         f"got {total_bits}")
    if total_bits % slices:
        raise InputError(f"{total_bits} bits do not split into {slices} equal slices")
    b = total_bits // slices
    if b > 8:
        raise InputError(f"{slices} slice(s) of {total_bits} bits are {b} bits wide; an 8-bit target holds at "
                         f"most 8 (use at least {-(-total_bits // 8)} slices)")
    return b


def slice_digit_bounds(q_max: np.ndarray, slice_bits: int, slices: int) -> np.ndarray:
    """(K,S) upper bound of slice j of any q ≤ q_max: min(2^b − 1, q_max >> b·j)."""
    q_max = np.asarray(q_max, dtype=np.int64)
    mask = (1 << slice_bits) - 1
    shifts = slice_bits * np.arange(slices)
    return np.minimum(mask, q_max[:, None] >> shifts[None, :])


def plan_groups(digit_bounds: np.ndarray, capacity: int = 255, breaks=()) -> list[tuple[int, int]]:
    """Greedy consecutive groups whose per-channel bound sums never exceed ``capacity``.

    A group also ends at each position in ``breaks`` (the renderer's segment boundaries: a group
    is then summed from one segment's visibility).
    """
    groups = []
    start = 0
    breaks = set(int(b) for b in breaks)
    running = np.zeros(digit_bounds.shape[1], dtype=np.int64)
    for k, bound in enumerate(digit_bounds):
        if k > start and (k in breaks or np.any(running + bound > capacity)):
            groups.append((start, k))
            start, running = k, np.zeros_like(running)
        running += bound
    if len(digit_bounds):
        groups.append((start, len(digit_bounds)))
    return groups


def passes_for(groups, segments=None, groups_per_pass: int = 1) -> int:
    """Passes that sum ``groups``, ``groups_per_pass`` at a time, never mixing two segments.

    ``segments`` are the lengths of the consecutive segments of the summation order (None: one).
    """
    if segments is None:
        return -(-len(groups) // groups_per_pass)
    ends = np.cumsum(segments)
    per_segment = np.bincount(np.searchsorted(ends, [start for start, _ in groups], side="right"),
                              minlength=len(ends))
    return int(sum(-(-int(g) // groups_per_pass) for g in per_segment))


def plan_accumulation(mode: str, max_contributions: np.ndarray, total_bits: int = 16, slices: int = 4,
                      segments=None, groups_per_pass: int = 1) -> SlicePlan:
    """Plan a quantised mode for elements whose contributions are bounded by ``max_contributions``.

    ``max_contributions`` [lx] are upper bounds of f_k over every receiver (|V_k| is one).
    ``bits``: groups never cross the boundaries of ``segments`` (lengths in summation order), and
    one pass sums up to ``groups_per_pass`` groups of a segment (one 8-bit target set per group,
    several render targets), then one accumulation adds them all into the float32 buffer.
    """
    bound = np.asarray(max_contributions, dtype=np.float64) * (1.0 + BOUND_MARGIN)
    n = len(bound)
    peak = float(bound.max()) if n else 0.0
    if mode == "float":
        # Compensated (Kahan) float32 summation: |error| ≤ (2u + O(n·u²))·Σ|terms| with u = 2⁻²⁴
        # (Higham, Accuracy and Stability of Numerical Algorithms, 2nd ed., §4.3), plus the float32
        # rounding of each term's vector and of its dot product with n (≤ 4u·|vector|). The terms
        # (sum_float.glsl) are f_k, or a word's n·ΣV_k and its hidden −max(0, n·V_k): Σ|terms| ≤
        # 2·Σ|V_k|; for a table normal, the segment's Σ max(0, n·V_k), a flagged word's −Σ and
        # ± its elements: Σ|terms| ≤ 3·Σ|V_k|, the two sums formed in float64 and rounded once
        # (≤ u·Σ|V_k| each). Either way 2u·3 + 2u + 4u = 12u of Σ|V_k|. A result below 0 is set to 0.
        u = 2.0 ** -24
        return SlicePlan("float", 32, 1, 32, 0.0, ((0, n),), 0, 0, (12.0 + 2.0 * n * u) * u * float(bound.sum()), 0)
    if mode == "naive8":
        scale = float(bound.sum()) / 255.0
        return SlicePlan("naive8", 8, 1, 8, scale, ((0, n),), n, 0, n * scale / 2.0, 255,
                         warning=naive8_warning(peak / scale if scale > 0 else 0.0, scale, n))
    if mode == "accum":
        scale = peak / 255.0
        if n * 255 >= FLOAT_EXACT_LIMIT:
            raise InputError(f"accum with {n} elements could exceed 2^24 in the float32 buffer")
        return SlicePlan("accum", 8, 1, 8, scale, tuple((k, k + 1) for k in range(n)), n, n, n * scale / 2.0, 255)
    if mode != "bits":
        raise InputError(f"unknown accumulation mode {mode!r}; choose one of {', '.join(MODES)}")
    b = validate_bits(total_bits, slices)
    scale = peak / float((1 << total_bits) - 1)
    inv = 1.0 / scale if scale > 0 else 0.0
    q_max = np.floor(bound * inv + 0.5).astype(np.int64) + 1 if n else np.zeros(0, np.int64)
    q_max = np.minimum(q_max, (1 << total_bits) - 1)
    digits = slice_digit_bounds(q_max, b, slices)
    breaks = np.cumsum(segments)[:-1] if segments is not None and len(segments) else ()
    groups = plan_groups(digits, breaks=breaks)
    if len(groups) * 255 >= FLOAT_EXACT_LIMIT:
        raise InputError(f"{len(groups)} groups could exceed 2^24 in a float32 slice total")
    max_sum = max((int(digits[a:z].sum(axis=0).max()) for a, z in groups), default=0)
    # Each q_k is rounded from a float32 product: half a unit, plus that product's own rounding
    # (its ulp is 2^(B−24) units at the top of the range).
    per_element = 0.5 + 2.0 ** (total_bits - 24)
    passes = passes_for(groups, segments, groups_per_pass)
    return SlicePlan("bits", total_bits, slices, b, scale, tuple(groups), passes, passes,
                     n * scale * per_element, max_sum, groups_per_pass)


def exact_bits_sum(contributions: np.ndarray, plan: SlicePlan) -> np.ndarray:
    """The planner's arithmetic on the CPU: s · Σ_k round(f_k / s), for checking the GPU.

    ``contributions`` (K, ...) float32 f_k as the GPU computed them; rounding mirrors the shader
    (float32 product, then floor(x + 0.5)).
    """
    f = np.asarray(contributions, dtype=np.float32)
    scaled = f * np.float32(plan.inv_scale)
    q = np.floor(scaled + np.float32(0.5)).astype(np.int64)
    return plan.scale * q.sum(axis=0).astype(np.float64)
