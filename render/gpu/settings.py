"""How a render forms its sum: the accumulation mode and the shadow-map parameters (docs/design.md §3)."""
from __future__ import annotations

import math
from dataclasses import dataclass

from render.gpu.accumulation import MODES, validate_bits
from render.gpu.resources import MIB
from sky_models.errors import InputError
from sky_models.hemicube import check_resolution

#: How probes and grids are computed (docs/design.md §9): the planner's choice, or either path forced.
POINT_METHODS = ("auto", "elements", "receivers")

#: The shadow-map resolutions a render accepts [texels a side]: powers of two in this range.
RESOLUTION_RANGE = (16, 8192)


@dataclass(frozen=True)
class RenderSettings:
    """How the sum is formed (docs/design.md §3) and the shadow-map parameters."""

    mode: str = "bits"
    # 8 slices of 2 bits: the same s·Σq_k as the paper's 4 of 4 bits (the result does not depend on S),
    # in fewer passes (85 elements per group, 4 groups per pass, against 17 and 8; docs/design.md §3).
    slices: int = 8
    bits: int = 16
    shadow_resolution: int = 1024
    sun_resolution: int = 2048
    # Receiver offset along its normal and slope-scaled depth bias, in texels of each map: chosen
    # with tests/render/gpu/test_render_bias.py (no acne on roofs and facades, receivers 1 cm from a 0.3 m wall).
    normal_offset_texels: float = 0.5
    depth_bias_texels: float = 0.5
    atlas_bytes: int = 256 * MIB
    visibility_cache_bytes: int = 768 * MIB
    # Up to this many probes, each map is rasterised only in small windows around the probes'
    # projections, at probe_shadow_resolution at least: finer maps at a fraction of the cost. Each
    # window draws every occluder again, so past a dozen or two probes whole maps are cheaper: with
    # two levels of edge refinement at 2° (llvmpipe, 2026-12-18) windows took 17 s and whole maps
    # 20 s for 16 courtyard sensors, 22 s / 41 s for 12 of the house's, 115 s / 40 s for 24 of
    # them, 133 s / 50 s for 48 (the same values to 0.2 % against a 0.25° ray cast either way).
    sparse_probe_limit: int = 16
    probe_shadow_resolution: int = 2048
    # The sun's map for probes and grids, at least: one map fitted to the probes' spread, so its
    # texels set how near a sun-shadow edge a probe is still on its right side (2.4 cm at 2048²
    # over 50 m, 6 mm at 8192²; checked against Radiance). One map costs no measurable time on
    # llvmpipe (14 400 sensors: 5.04 s at 2048², 5.05 s at 8192²); its 256 MiB atlas is the size of
    # the probes' sky atlas (16 maps of 2048²), and it is kept within atlas_bytes.
    probe_sun_resolution: int = 8192
    # The edge refinement's children, at least: their maps are rasterised only in windows around the
    # probes that refine their parents, so finer texels cost little, and a window's strip of sky
    # seen at a grazing angle (0.6° between a sill and an overhang) keeps its width. House DF grid
    # (165 sensors, 2°, llvmpipe, 2026-12-22) against a 0.25° ray cast, mean / worst error, children
    # at the maps' 1024²: 0.22 % / 1.2 %, 70 s; at 2048²: 0.13 % / 0.63 %, 72 s; at 4096²: 0.11 % /
    # 0.80 %, 89 s (measured with a search rule since dropped; 4096² without it: 0.10 % / 0.82 %,
    # 83 s). Behind the house's SE window among 66 probes, against Radiance (with that rule): +5.0 %
    # at 2048², −1.5 % at 4096² (CIE 15). At levels that search, the search's reach sets the texels
    # (fit_light_frames): the finer resolution pays at the last level.
    refine_shadow_resolution: int = 4096
    # The most a request may take [bytes], predicted before it runs (render.gpu.memory); None: half
    # this machine's memory. A request over it is planned again more cheaply, with a note.
    memory_budget_bytes: int | None = None
    # Probes and grids: per-element shadow maps, per-receiver maps (a hemicube drawn from each
    # receiver, docs/design.md §9), or "auto", the planner's cheaper one (render.gpu.point_methods).
    # The renderer does as told, per-element by default; the application's settings ask for "auto"
    # (app.settings.Accuracy.point_method).
    point_method: str = "elements"
    # The per-receiver maps' texels a face side: 512 is 0.22° at a face's centre, and the tiles an
    # edge crosses are drawn again 8× finer (0.028°; receiver_maps.REFINE). Sample scenes' probes
    # against a 0.1° ray cast (llvmpipe, 2026-12-25), mean / worst: house 0.08 % / 0.39 %, atrium
    # 0.09 % / 0.36 %, courtyard 0.03 % / 0.12 %; at 1024: 0.04 / 0.34, 0.10 / 0.37, 0.02 / 0.05, in
    # twice the time.
    receiver_map_resolution: int = 512

    def map_resolution(self, base: int, sparse: bool) -> int:
        """The shadow-map resolution used: ``base``, raised for sparse probe requests."""
        return max(base, self.probe_shadow_resolution) if sparse else base

    def sun_map_resolution(self, probes: bool, sparse: bool) -> int:
        """The sun's shadow-map resolution: ``sun_resolution``, raised for probe requests to
        ``probe_sun_resolution`` as far as one map fits ``atlas_bytes``."""
        base = self.map_resolution(self.sun_resolution, sparse)
        if not probes:
            return base
        fits = 1 << int(math.floor(math.log2(math.sqrt(max(self.atlas_bytes, 4 * 16 * 16) / 4.0))))
        return max(base, min(self.probe_sun_resolution, fits))

    def validate(self) -> None:
        if self.mode not in MODES:
            raise InputError(f"unknown accumulation mode {self.mode!r}; choose one of {', '.join(MODES)}")
        if self.mode == "bits":
            validate_bits(self.bits, self.slices)
        if self.point_method not in POINT_METHODS:
            raise InputError(f"unknown point method {self.point_method!r}; choose one of {', '.join(POINT_METHODS)}")
        check_resolution(self.receiver_map_resolution)
        for name in ("shadow_resolution", "sun_resolution", "probe_shadow_resolution", "probe_sun_resolution",
                     "refine_shadow_resolution"):
            res = getattr(self, name)
            low, high = RESOLUTION_RANGE
            if not (low <= res <= high) or res & (res - 1):
                raise InputError(f"{name.replace('_', ' ')} must be a power of two from {low} to {high}, got {res}")

