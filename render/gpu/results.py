"""What a render returns: illuminance, its effect plan and statistics; and how it is cancelled."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from render.gpu.accumulation import SlicePlan
from render.plan import EffectPlan

ProgressCallback = Callable[[float, str], None]
CancelCallback = Callable[[], bool]


class RenderCancelled(Exception):
    """The user cancelled a render; nothing partial is returned."""


@dataclass
class RenderStats:
    """What a render drew, reused and skipped, and how long each stage took [s]."""

    shadow_maps_drawn: int = 0
    element_passes: int = 0
    accumulations: int = 0
    visibility_reused: bool = False
    # The component's sum itself was reused: nothing it depends on changed since the last render
    # (a sun change leaves the sky's sum as it was, a sky change the sun's; docs/design.md §6).
    sky_reused: bool = False
    # The sky is the last one's distribution at another level (V_k = α·V_k,last): its sum was
    # scaled by α instead of formed again (every mode's integers are the same at the scale α·s).
    sky_rescaled: bool = False
    sun_reused: bool = False
    sun_rescaled: bool = False   # the same sun at another brightness: its sum scaled
    # Receiver × sky element pairs the visibility pass ran for (at most these read a shadow map),
    # of all pairs of valid receivers and mapped elements: for the others the element lies above
    # the receiver's occluder ceiling (occluder_ceiling.glsl).
    visibility_lookups: int = 0
    maps_not_needed: int = 0        # planned maps not drawn: no receiver's occluder ceiling reaches them
    visibility_pairs: int = 0
    seconds: dict = field(default_factory=dict)


@dataclass
class RenderResult:
    """Illuminance [lx]: an (H,W) float32 image (row 0 at the top) or (N,) float64 probe values."""

    illuminance: np.ndarray
    sky_illuminance: np.ndarray
    sun_illuminance: np.ndarray
    plan: EffectPlan
    stats: RenderStats
    slice_plan: SlicePlan | None
    mask: np.ndarray | None = None       # image: True where geometry was hit
    normals: np.ndarray | None = None    # image: (H,W,3) normal facing the camera
    positions: np.ndarray | None = None  # image: (H,W,3) local world position [m]
    albedo: np.ndarray | None = None     # image: (H,W) reflectance
    method: str = "elements"             # probes: "elements" (per-element maps) or "receivers" (per-receiver maps)
    error_bounds: np.ndarray | None = None  # per-receiver maps: (N,) each probe's stated bound [lx]
    receiver_visibility: object = None   # per-receiver maps: what each probe saw (receiver_maps.ReceiverVisibility)

