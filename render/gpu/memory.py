"""The memory a request will take, predicted before it runs, and the budget it must fit.

The prediction is the process's resident memory when the request is planned (libraries, the
scene, its copies on the GPU, the receivers: all already allocated) plus what the run allocates
after: the shadow-map atlas, the visibility bits, the receiver queue, the summation's targets, the
result arrays and the GL driver's working memory. On llvmpipe "GPU" buffers are host memory too;
on a GPU they are device memory, and the GPU rows say how much. A request over the budget
(default half the machine's memory, ``RenderSettings.memory_budget_bytes``) is planned again with
the visibility bits streamed in chunks, then smaller atlases, then coarser maps, each named in a
note; one that cannot fit even then is refused before any work.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field

from render.gpu.resources import MAX_WEDGES, MIB, SSBO_LIMIT_BYTES
from render.gpu.shadow_maps import tiles_per_batch
from render.gpu.visibility import chunk_size, visibility_bytes

#: The GL driver's working memory while a request runs (llvmpipe: its JIT-compiled shaders, its
#: tile bins and vertex buffers), measured on the sample scenes and the generated models: see
#: tests/render/gpu/test_memory.py.
DRIVER_WORKING_BYTES = 16 * MIB
#: llvmpipe's per-triangle working memory while it bins a draw of the occluders [bytes].
DRIVER_BYTES_PER_TRIANGLE = 160
#: Host bytes per receiver texel of the result: E, sky and sun as float64 and their kept copies,
#: the image's float32 planes, positions, normals, albedo and mask, the picture's RGB.
RESULT_BYTES_PER_TEXEL = 3 * 8 + 2 * 8 + 3 * 4 + 12 + 12 + 4 + 1 + 2 * 3 * 4


def machine_memory_bytes() -> int:
    """Physical memory of this machine [bytes] (0 where the system does not say)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 0


def default_budget_bytes() -> int:
    """Half this machine's memory (8 GiB where it cannot be read)."""
    total = machine_memory_bytes()
    return total // 2 if total else 8 << 30


@dataclass(frozen=True)
class MemoryItem:
    name: str
    bytes: int
    where: str          # "GPU" (device memory; host memory on llvmpipe) or "host"
    phase: str = "run"  # alive for the whole run, or only while the "visibility" or the "summation" phase runs


@dataclass
class MemoryEstimate:
    """The predicted peak of a request: the process now plus what the run adds (docs/design.md §8)."""

    now_bytes: int
    items: list[MemoryItem]
    budget_bytes: int
    notes: list[str] = field(default_factory=list)
    peak_so_far_bytes: int = 0      # the process's peak before the plan (e.g. while loading the model)

    def _phase(self, phase: str) -> int:
        return sum(item.bytes for item in self.items if item.phase == phase)

    @property
    def run_bytes(self) -> int:
        """What the run adds at its fullest: the whole run's buffers and the larger phase's."""
        return self._phase("run") + max(self._phase("visibility"), self._phase("summation"))

    @property
    def peak_bytes(self) -> int:
        return max(self.peak_so_far_bytes, self.now_bytes + self.run_bytes)

    @property
    def fits(self) -> bool:
        """What is still to come fits the budget (a higher peak while loading is past)."""
        return self.now_bytes + self.run_bytes <= self.budget_bytes

    def summary(self) -> str:
        """One line: the predicted peak, its largest parts, the budget."""
        largest = sorted(self.items, key=lambda i: -i.bytes)[:3]
        parts = ", ".join(f"{i.name} {_mb(i.bytes)}{' (GPU)' if i.where == 'GPU' else ''}" for i in largest if i.bytes)
        earlier = (f"; the loading's peak, {_mb(self.peak_so_far_bytes)}, is higher"
                   if self.peak_so_far_bytes > self.now_bytes + self.run_bytes else "")
        return (f"predicted peak {_mb(self.peak_bytes)}: {_mb(self.now_bytes)} now (scene, receivers, libraries) + "
                f"up to {_mb(self.run_bytes)} for the run (largest: {parts}){earlier}; budget {_mb(self.budget_bytes)}")


def _mb(value: int) -> str:
    return f"{value / 1e9:.2f} GB" if value >= 1e9 else f"{value / 1e6:.0f} MB"


def request_items(texels: int, valid_texels: int, size: tuple[int, int], occluder_triangles: int,
                  mapped: int, resolution: int, search: bool, sun_resolution: int | None, settings,
                  groups_per_pass: int, visibility_kept: bool) -> list[MemoryItem]:
    """What a run allocates after its plan: ``texels`` receiver texels (``valid_texels`` of them
    receivers) in a ``size`` buffer, ``mapped`` sky maps of ``resolution``² (``search``: with the
    blocker search's bits), the sun's map (``sun_resolution``, or None), the mode's targets;
    ``visibility_kept``: the kept bits serve (no atlas, no new bits)."""
    items = []
    w, h = size
    if mapped and not visibility_kept:
        tiles = tiles_per_batch(resolution, mapped, settings.atlas_bytes)
        items.append(MemoryItem("shadow-map atlas", 4 * tiles * resolution * resolution, "GPU"))
        bits = visibility_bytes(texels, mapped, search)
        if bits > settings.visibility_cache_bytes:    # streamed: one chunk at a time
            bits = visibility_bytes(texels, min(mapped, chunk_size(texels)), search)
        items.append(MemoryItem("visibility bits", bits, "GPU"))
        rows = min(MAX_WEDGES, -(-mapped // 32)) + 1
        items.append(MemoryItem("receiver queue and ceilings", (4 * rows + 8 * min(rows, 4)) * valid_texels, "host",
                                "visibility"))
        items.append(MemoryItem("GL driver (triangle bins)", DRIVER_BYTES_PER_TRIANGLE * occluder_triangles, "host",
                                "visibility"))
    if sun_resolution:
        items.append(MemoryItem("sun's shadow map", 4 * sun_resolution * sun_resolution, "GPU"))
    if settings.mode == "float":
        items.append(MemoryItem("summation buffers", 2 * 4 * texels, "GPU", "summation"))
    else:
        targets = -(-settings.slices // 4) if settings.mode == "bits" else 1
        per_pass = groups_per_pass if settings.mode == "bits" else 1
        items.append(MemoryItem("summation targets", w * h * (4 * per_pass * targets + 16 * targets), "GPU",
                                "summation"))
    items.append(MemoryItem("results", RESULT_BYTES_PER_TEXEL * texels, "host", "summation"))
    items.append(MemoryItem("GL driver (shaders, working memory)", DRIVER_WORKING_BYTES, "host"))
    return items


def degraded_settings(settings, step: int):
    """The ``step``-th cheaper variant of ``settings`` (None past the last) and the note naming it:
    stream the visibility bits, then quarter the atlas, then halve the maps' resolution (to 256²).
    Each step applies to the variant before it, so that the steps end."""
    from dataclasses import replace

    if step == 0:
        return (replace(settings, visibility_cache_bytes=0),
                "visibility bits streamed in chunks of at most "
                f"{SSBO_LIMIT_BYTES >> 20} MiB instead of kept (the next render recomputes them)")
    if step == 1:
        atlas = max(16 * MIB, settings.atlas_bytes // 4)
        return (replace(settings, atlas_bytes=atlas),
                f"shadow-map atlas cut to {atlas >> 20} MiB (more, smaller batches)")
    resolution = settings.shadow_resolution
    if resolution > 256:
        return (replace(settings, shadow_resolution=resolution // 2, probe_shadow_resolution=max(
                    resolution // 2, settings.probe_shadow_resolution // 2)),
                f"shadow maps coarsened to {resolution // 2}² texels (sharper shadow edges need more memory)")
    return None, ""
