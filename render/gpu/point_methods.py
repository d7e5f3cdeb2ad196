"""Which of the two dual methods computes a probe or grid request (docs/design.md §9).

Per-element shadow maps (the paper's method) cost about one map per sky element, whatever the
receivers; per-receiver maps cost five windows per receiver, whatever the elements. The planner
predicts both from counts and the constants below, measured on this machine, and runs the
cheaper; ``RenderSettings.point_method`` forces either.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from sky_models.errors import InputError


@dataclass(frozen=True)
class PointCosts:
    """Seconds per unit of work on llvmpipe with 2 cores (2026-12-25), fitted to probe requests on
    the sample scenes and a 256-sensor grid (docs/benchmarks.md, "Points: two methods"). Each
    prediction is a sum of counts times these; the choice needs the ratio right, not the seconds."""

    element_map: float = 4.5e-4            # per shadow map drawn (setup, clear, one batch's share)
    element_triangle: float = 5.6e-7       # per occluding triangle per shadow map
    element_pair: float = 3.1e-6           # per receiver × element past the sparse probes (whole maps, lookups)
    element_refinement: float = 3.5        # the edge refinement's extra, per unit of the unrefined time
    receiver_probe: float = 0.02           # per receiver at 512² faces: its texels' fill and integration
    # per receiver and √(occluding triangles): its windows and refined edge tiles draw only the
    # clusters of faces they see, and a larger model has more edges (fitted to 10k, 100k and 700k
    # triangle districts: 0.08, 0.22 and 0.49 s a probe)
    receiver_sqrt_triangles: float = 5.2e-4
    receiver_setup: float = 0.4            # per process and sky at 512² faces: texel geometry, sky luminance


COSTS = PointCosts()


@dataclass(frozen=True)
class PointPlan:
    """The chosen method, its reason and both predictions [s]."""

    method: str                 # "elements" or "receivers"
    reason: str
    elements_seconds: float
    receivers_seconds: float


def predict_elements(receivers: int, elements: int, triangles: int, refine_levels: int,
                     costs: PointCosts = COSTS, sparse_limit: int = 16) -> float:
    """[s] per-element maps for ``receivers`` × ``elements`` (all elements mapped: the most); past
    ``sparse_limit`` receivers (``RenderSettings.sparse_probe_limit``) whole maps are drawn."""
    unrefined = elements * (costs.element_map + triangles * costs.element_triangle) + \
        max(0, receivers - sparse_limit) * elements * costs.element_pair
    return unrefined * (1.0 + (costs.element_refinement if refine_levels else 0.0))


def predict_receivers(receivers: int, triangles: int, resolution: int, costs: PointCosts = COSTS,
                      warm: bool = False) -> float:
    """[s] per-receiver maps: the windows and refined edge tiles of each receiver, and (unless
    ``warm``: the texel geometry and this sky's luminances are there already) the set-up."""
    scale = (resolution / 512) ** 2
    per_receiver = costs.receiver_probe * scale + costs.receiver_sqrt_triangles * math.sqrt(triangles)
    return (0.0 if warm else costs.receiver_setup * scale) + receivers * per_receiver


def choose(requested: str, receivers: int, elements: int, triangles: int, resolution: int, refine_levels: int,
           sky_model_known: bool, warm: bool = False) -> PointPlan:
    """The method for a probe request: ``requested`` ("auto", "elements", "receivers"); ``warm``:
    the per-receiver maps' set-up for this sky is done."""
    by_elements = predict_elements(receivers, elements, triangles, refine_levels)
    by_receivers = predict_receivers(receivers, triangles, resolution, warm=warm)
    figures = (f"predicted {by_receivers:.2g} s with per-receiver maps ({receivers} receivers × 5 windows of "
               f"{resolution}² texels, {triangles} triangles) against {by_elements:.2g} s with "
               f"per-element maps ({elements} elements{', edge refinement' if refine_levels else ''})")
    if not sky_model_known:
        if requested == "receivers":
            raise InputError("per-receiver maps integrate the sky model texel by texel, and this sky was given as "
                             "elements only: use point method 'elements' or 'auto'")
        return PointPlan("elements", "per-element maps: the sky was given as elements only (no sky model to "
                         "integrate per texel)", by_elements, by_receivers)
    if requested == "elements":
        return PointPlan("elements", f"per-element maps, as asked (point method 'elements'; {figures})",
                         by_elements, by_receivers)
    if requested == "receivers":
        return PointPlan("receivers", f"per-receiver maps, as asked (point method 'receivers'; {figures})",
                         by_elements, by_receivers)
    method = "receivers" if by_receivers < by_elements else "elements"
    return PointPlan(method, f"{'per-receiver' if method == 'receivers' else 'per-element'} maps, the cheaper: "
                     f"{figures}", by_elements, by_receivers)
