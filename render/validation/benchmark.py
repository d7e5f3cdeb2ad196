"""What accuracy costs in time: the accumulation-mode sweep, the paper's experiment, update paths.

A command, not a test (docs/design.md §7): every number is measured in one run on one machine and
reported as a ratio where it is compared. Nothing here asserts a speed.

- ``sweep`` (this module): Δ × mode × shadow-map resolution on sample scenes; for each, wall time
  per frame (median of repeats and spread), passes and shadow maps drawn, GPU memory (estimated
  from the buffers the renderer allocates), error against a converged reference (``float`` at the
  finest Δ and a high shadow-map resolution, itself checked against the CPU ray cast on the probes).
- ``paper_row`` (:mod:`render.validation.paper_and_update_paths`): Takada et al.'s experiment,
  Δθ = Δφ = 5°, 512², 16 bits in 4 slices, ``bits`` against ``accum`` side by side (paper: 343 s /
  15.1 s ≈ 22.7 on a GeForce3, mean difference 5.4 of 255).
- ``update_paths`` (the same module): full render, a sky or sun change with visibility reused, a
  coarse preview.
- ``StraightforwardLoop`` (:mod:`render.validation.straightforward_loop`): the paper's plain
  method, kept as the speed baseline: for every sky element one depth pass (its shadow map) and one
  blended pass adding its contribution.

The bench's skies are in :mod:`render.validation.bench_skies`; its CSV, table, chart, speed goals
and report in :mod:`render.validation.bench_report`. This module holds the configuration, the
sweep and the time estimate of a full sweep.
"""
from __future__ import annotations

import statistics
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from render.gpu.renderer import Renderer, RenderSettings
from render.gpu.settings import RESOLUTION_RANGE
from render.scene import load_probe_points, load_scene
from render.validation.bench_skies import HORIZONTAL_LUX, LUMINANCE, uniform_sky
from render.validation.cpu_reference import cpu_sky_illuminance
from sample_scenes import SAMPLES_DIR
from sky_models.discretisation import check_step
from sky_models.errors import InputError

SAMPLES = SAMPLES_DIR

Log = Callable[[str], None]


# ------------------------------------------------------------------------------------------ sweep
@dataclass
class BenchConfig:
    quick: bool = True
    size: int = 128
    deltas: tuple = (15.0, 10.0, 5.0)
    modes: tuple = (("float", 4), ("naive8", 4), ("accum", 4), ("bits", 1), ("bits", 2), ("bits", 4), ("bits", 8))
    shadow_resolutions: tuple = (512,)
    scenes: tuple = ("open_ground", "courtyard", "atrium")
    repeats: int = 1
    reference_delta: float = 2.5
    reference_resolution: int = 1024
    paper_size: int = 512
    baseline_size: int = 512

    @classmethod
    def make(cls, quick: bool) -> "BenchConfig":
        if quick:
            return cls(modes=(("float", 4), ("naive8", 4), ("accum", 4), ("bits", 4)), reference_resolution=512)
        return cls(quick=False, size=512, deltas=(15.0, 10.0, 5.0, 2.5, 1.0), shadow_resolutions=(256, 512, 1024),
                   repeats=3, reference_delta=1.0, reference_resolution=2048)


MIN_SWEEP_DELTA = 0.5   # [°] 259 200 elements: hours per frame on llvmpipe


def config_problem(config: BenchConfig) -> str | None:
    """Why ``config`` cannot run (a clear message), or None."""
    for name in config.scenes:
        if not (SAMPLES / name / "scene.toml").is_file():
            known = ", ".join(sorted(p.parent.name for p in SAMPLES.glob("*/scene.toml")))
            return f"unknown sample scene {name!r}; choose from {known}"
    for delta in config.deltas:
        if delta < MIN_SWEEP_DELTA:
            return f"Δ = {delta:g}° is finer than the sweep's {MIN_SWEEP_DELTA:g}° ({_elements(delta)} elements)"
        try:
            check_step("Δ", delta, 90.0)   # the discretisation's own check (elements of Δθ = Δφ = Δ)
        except InputError as exc:
            return str(exc)
    low, high = RESOLUTION_RANGE
    for res in config.shadow_resolutions:
        if not (low <= res <= high) or res & (res - 1):
            return f"shadow-map resolution must be a power of two from {low} to {high}, got {res}"
    if config.repeats < 1:
        return f"repeats must be at least 1, got {config.repeats}"
    return None


def _bits_label(mode: str, slices: int) -> str:
    return f"bits S={slices}" if mode == "bits" else mode


# The sweep keeps visibility up to this size (1° at 512²: 1.1 GB), so that the modes of one
# (scene, Δ, resolution) share it; the renderer's default (768 MiB) would stream it instead.
SWEEP_VISIBILITY_CACHE_BYTES = 2 << 30


def _settings(mode: str, slices: int, resolution: int) -> RenderSettings:
    bits = 8 if mode == "bits" and slices == 1 else 16   # one slice holds at most 8 bits
    return RenderSettings(mode=mode, slices=slices if mode == "bits" else 4, bits=bits,
                          shadow_resolution=resolution, visibility_cache_bytes=SWEEP_VISIBILITY_CACHE_BYTES)


def gpu_bytes_estimate(elements: int, texels: int, mode: str, slices: int, resolution: int) -> int:
    """Bytes the renderer allocates: visibility bits, shadow atlas (≤128 tiles), G-buffer, targets."""
    vis = 4 * (-(-elements // 32)) * texels
    atlas = 4 * resolution * resolution * min(128, max(1, elements))
    gbuffer = 2 * 16 * texels
    targets = {"float": 4 * texels, "naive8": 20 * texels, "accum": 20 * texels}.get(mode, 20 * texels * -(-slices // 4))
    return vis + atlas + gbuffer + targets


def to_255(values: np.ndarray, peak: float) -> np.ndarray:
    """The paper's 8-bit image scale: 0..255 with 255 at the reference's peak."""
    return np.clip(np.asarray(values, dtype=np.float64) / peak * 255.0, 0.0, 255.0) if peak > 0 else np.zeros_like(values)


def errors(values: np.ndarray, reference: np.ndarray, peak: float) -> dict:
    diff = np.abs(np.asarray(values, np.float64) - reference)
    rel = diff / np.maximum(np.abs(reference), 0.01 * max(peak, 1e-12))
    return {"mean_abs_lux": float(diff.mean()), "max_abs_lux": float(diff.max()),
            "mean_rel": float(rel.mean()), "max_rel": float(rel.max()),
            "mean_diff_255": float(np.abs(to_255(values, peak) - to_255(reference, peak)).mean())}


def timed_frames(renderer: Renderer, camera, size: int, sky, settings: RenderSettings, repeats: int):
    times, result = [], None
    for _ in range(repeats):
        renderer.invalidate_visibility()
        t = time.perf_counter()
        result = renderer.render_image(camera, size, size, sky, None, settings)
        times.append(time.perf_counter() - t)
    return result, times


def reference_check(ctx, scene_name: str, delta: float, resolution: int) -> dict:
    """The converged reference at the probes against the CPU ray cast (same elements)."""
    scene = load_scene(SAMPLES / scene_name / "scene.toml")
    points, normals = load_probe_points(scene, SAMPLES / scene_name / "probes.csv")
    sky = uniform_sky(LUMINANCE, delta)
    r = Renderer(ctx, scene)
    try:
        gpu = r.render_probes(points, normals, sky, None, RenderSettings(mode="float", shadow_resolution=resolution)).illuminance
    finally:
        r.release()
    cpu = cpu_sky_illuminance(scene, points, normals, sky.directions, sky.irradiance_vectors)
    diff = np.abs(gpu - cpu)
    return {"scene": scene_name, "probes": len(points), "max_abs_lux": float(diff.max()),
            "max_rel_of_horizontal": float(diff.max() / HORIZONTAL_LUX)}


class _SweepProgress:
    """A line after every frame of the sweep: frames done, elapsed and time left, the time left
    extrapolated from the work done so far, a frame's work counted as its number of elements
    (its maps and its passes grow with them) and each scene's reference as its own."""

    def __init__(self, config: BenchConfig, log: Log):
        self.log = log
        self.frames = len(config.scenes) * len(config.deltas) * len(config.modes) * len(config.shadow_resolutions) \
            * config.repeats
        self.reference_work = _elements(config.reference_delta)
        per_scene = self.reference_work + sum(_elements(d) for d in config.deltas) * len(config.modes) \
            * len(config.shadow_resolutions) * config.repeats
        self.work = per_scene * len(config.scenes)
        self.done_frames, self.done_work = 0, 0
        self.start = time.perf_counter()

    def reference_done(self) -> None:
        self.done_work += self.reference_work

    def frame_done(self, what: str, seconds: float, elements: int) -> None:
        self.done_frames += 1
        self.done_work += elements
        elapsed = time.perf_counter() - self.start
        left = elapsed / self.done_work * (self.work - self.done_work)
        self.log(f"  [{self.done_frames}/{self.frames}] {what}: {seconds:.3f} s "
                 f"(elapsed {elapsed / 60:.1f} min, ~{left / 60:.1f} min left)")


def _elements(delta: float) -> int:
    """Sky elements at Δθ = Δφ = delta [°]."""
    return round(90 / delta) * round(360 / delta)


def sweep(ctx, config: BenchConfig, log: Log = print) -> tuple[list[dict], list[dict]]:
    """The Δ × mode × resolution sweep: rows of the table, and the reference checks.

    Per (scene, Δ, resolution) and repeat, the visibility is drawn once, by the ``float`` frame
    (timed whole); every other mode then renders with that visibility reused. A mode's frame time
    is the float frame's time without its summation (receivers, fit, plan, maps, visibility) plus
    the mode's own render time (receivers and plan reused, its summation):
    the time a frame in that mode costs, without drawing the same shadow maps once per mode.
    """
    rows, checks = [], []
    progress = _SweepProgress(config, log)
    for name in config.scenes:
        scene = load_scene(SAMPLES / name / "scene.toml")
        renderer = Renderer(ctx, scene)
        try:
            t = time.perf_counter()
            ref_sky = uniform_sky(LUMINANCE, config.reference_delta)
            ref = renderer.render_image(scene.camera, config.size, config.size, ref_sky, None,
                                        RenderSettings(mode="float", shadow_resolution=config.reference_resolution))
            renderer.invalidate_visibility()
            mask = ref.mask
            reference = ref.illuminance[mask].astype(np.float64)
            peak = float(reference.max()) if reference.size else 0.0
            checks.append(reference_check(ctx, name, config.reference_delta, config.reference_resolution))
            progress.reference_done()
            log(f"  {name}: reference float Δ={config.reference_delta:g}° {config.reference_resolution}² in "
                f"{time.perf_counter() - t:.1f} s; vs CPU ray cast at the probes: max |Δ| "
                f"{checks[-1]['max_abs_lux']:.1f} lx")
            for delta in config.deltas:
                sky = uniform_sky(LUMINANCE, delta)
                for res in config.shadow_resolutions:
                    times = {mode: [] for mode in config.modes}
                    results = {}
                    for repeat in range(config.repeats):
                        renderer.invalidate_visibility()
                        visibility_s, maps = 0.0, 0
                        for mode, slices in sorted(config.modes, key=lambda m: m[0] != "float"):
                            t = time.perf_counter()
                            result = renderer.render_image(scene.camera, config.size, config.size, sky, None,
                                                           _settings(mode, slices, res))
                            own = time.perf_counter() - t
                            if not result.stats.visibility_reused:
                                # everything but its own summation: receivers, fit, plan, maps, visibility
                                visibility_s = own - result.stats.seconds.get("summation", 0.0)
                                maps = result.stats.shadow_maps_drawn
                                times[(mode, slices)].append(own)
                            else:
                                times[(mode, slices)].append(visibility_s + own)
                            results[(mode, slices)] = (result, maps)
                            progress.frame_done(f"{name} Δ={delta:g}° {_bits_label(mode, slices)} res {res}"
                                                f"{f' (repeat {repeat + 1})' if config.repeats > 1 else ''}",
                                                times[(mode, slices)][-1], len(sky.directions))
                    for mode, slices in config.modes:
                        (result, maps), frame_times = results[(mode, slices)], times[(mode, slices)]
                        values = result.illuminance[mask]
                        err = errors(values, reference, peak)
                        rows.append({
                            "scene": name, "delta_deg": delta, "elements": len(sky.directions), "mode": _bits_label(mode, slices),
                            "shadow_res": res, "size": config.size, "time_s": statistics.median(frame_times),
                            "time_spread_s": (max(frame_times) - min(frame_times)) if len(frame_times) > 1 else 0.0,
                            "passes": result.stats.element_passes, "accumulations": result.stats.accumulations,
                            "shadow_maps": maps,
                            "gpu_mib_est": gpu_bytes_estimate(len(sky.directions), config.size ** 2, mode, slices, res) / 2 ** 20,
                            "error_bound_lux": result.slice_plan.error_bound_lux if result.slice_plan else 0.0,
                            **err})
                        log(f"    {name} Δ={delta:g}° {_bits_label(mode, slices)} res {res}: median "
                            f"{rows[-1]['time_s']:.3f} s, mean |err| {err['mean_abs_lux']:.1f} lx")
        finally:
            renderer.release()
    return rows, checks


def estimate_full_seconds(ctx, config: BenchConfig) -> float:
    """Seconds the full sweep will take, from a calibration: 15° frames at the sweep's size.

    Cost model (as ``sweep`` runs): per (scene, Δ, resolution) and repeat, one visibility pass
    (shadow maps × per-map cost, growing with the resolution squared beyond 512²), then each mode's
    summation (elements × that mode's per-element cost), all measured here.
    """
    scene = load_scene(SAMPLES / "courtyard" / "scene.toml")
    r = Renderer(ctx, scene)
    sky = uniform_sky(LUMINANCE, 15.0)
    k15 = len(sky.directions)
    per_element, per_map = {}, {}
    try:
        for res_px in (256, 1024):     # per-map cost = a + b·res² (compute per receiver, raster per texel)
            res, times = timed_frames(r, scene.camera, config.size, sky, RenderSettings(mode="float", shadow_resolution=res_px), 1)
            per_map[res_px] = res.stats.seconds.get("visibility", times[0]) / max(1, res.stats.shadow_maps_drawn)
        for mode, slices in dict.fromkeys(config.modes):
            res_m, times_m = timed_frames(r, scene.camera, config.size, sky, _settings(mode, slices, 256), 1)
            per_element[(mode, slices)] = res_m.stats.seconds.get("summation", times_m[0]) / k15
    finally:
        r.release()
    b = max(0.0, (per_map[1024] - per_map[256]) / (1024 ** 2 - 256 ** 2))
    a = max(0.0, per_map[256] - b * 256 ** 2)

    def map_cost(res_px: int) -> float:
        return a + b * res_px ** 2

    total = 0.0
    for delta in config.deltas:
        k = _elements(delta)
        for res_px in config.shadow_resolutions:
            sums = sum(k * per_element[(mode, slices)] for mode, slices in config.modes)
            total += config.repeats * len(config.scenes) * (k * map_cost(res_px) + sums)
    ref_k = _elements(config.reference_delta)
    float_cost = per_element.get(("float", 4), min(per_element.values()) if per_element else 0.0)
    total += len(config.scenes) * ref_k * (map_cost(config.reference_resolution) + float_cost)
    return total
