"""The paper's experiment, then the update paths on the same renderer (part of ``skylight bench``).

The experiment is Takada, Dobashi and Yamamoto's (*A Fast Method for Rendering Three-Dimensional
Objects Illuminated by Skylight on Graphics Hardware*): Δθ = Δφ = 5°, 512², 16 bits in 4 slices,
``bits`` against ``accum`` side by side, beside the paper's times and mean difference (the
``PAPER_*`` constants). The update paths: a sky or sun change with visibility reused, a coarse
preview, and the straightforward loop on the same receivers.
"""
from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np

from render.gpu.renderer import Renderer, RenderSettings
from render.scene import load_scene
from render.validation.bench_skies import HORIZONTAL_LUX, LUMINANCE, overcast_sky, uniform_sky
from render.validation.benchmark import SAMPLES, BenchConfig, Log, timed_frames, to_255
from render.validation.straightforward_loop import StraightforwardLoop
from sky_models.sun import Sun, SunPosition

PAPER_ACCUM_S = 343.0
PAPER_BITS_S = 15.1
PAPER_MEAN_DIFF_255 = 5.4


def paper_and_update_paths(ctx, config: BenchConfig, scene_name: str = "courtyard", log: Log = print) -> tuple[dict, dict]:
    """Takada et al.'s experiment (Δ = 5°, 512², 16 bits in 4 slices, bits vs accum side by side),
    then the update paths on the same renderer: sky change and sun change with visibility reused,
    a coarse preview, and the straightforward loop on the same receivers."""
    scene = load_scene(SAMPLES / scene_name / "scene.toml")
    renderer = Renderer(ctx, scene)
    size = config.paper_size
    sky = uniform_sky(LUMINANCE, 5.0)
    bits = RenderSettings(mode="bits", bits=16, slices=4, shadow_resolution=512)
    try:
        # bits, accum, bits: the bits time is the mean of the frames just before and just after
        # accum's, so that a drift of the machine's speed during the run (here up to ±20 % within
        # minutes) moves both sides of the ratio alike.
        # Untimed frames first (float, then bits): the renderer's first compiles its programs and
        # builds its receivers, which would weigh on one timed frame alone.
        for warm in (RenderSettings(mode="float", shadow_resolution=512), bits):
            timed_frames(renderer, scene.camera, size, sky, warm, 1)
        runs = []
        for mode in ("bits", "accum", "bits"):
            res, times = timed_frames(renderer, scene.camera, size, sky, RenderSettings(mode=mode, bits=16, slices=4,
                                                                                         shadow_resolution=512), 1)
            runs.append((mode, res, times[0]))
            log(f"  paper row: {mode} {times[0]:.2f} s ({res.stats.element_passes} passes, "
                f"{res.stats.accumulations} accumulations; summation {res.stats.seconds.get('summation', 0):.2f} s)")
        a, a_s = runs[1][1], runs[1][2]
        b = runs[2][1]
        bits_runs = [runs[0][2], runs[2][2]]
        bits_s = float(np.mean(bits_runs))
        mask = a.mask
        peak = float(a.illuminance[mask].max())
        diff255 = float(np.abs(to_255(a.illuminance[mask], peak) - to_255(b.illuminance[mask], peak)).mean())
        sum_a = a.stats.seconds.get("summation", 0.0)
        sum_b = float(np.mean([r.stats.seconds.get("summation", 0.0) for _, r, _ in (runs[0], runs[2])]))
        paper = {"scene": scene_name, "size": size, "accum_s": a_s, "bits_s": bits_s, "bits_runs_s": bits_runs,
                 "speed_ratio": a_s / bits_s,
                 "summation_ratio": sum_a / sum_b if sum_b > 0 else float("nan"),
                 "accum_accumulations": a.stats.accumulations, "bits_accumulations": b.stats.accumulations,
                 "mean_diff_255": diff255, "paper_ratio": PAPER_ACCUM_S / PAPER_BITS_S,
                 "paper_mean_diff_255": PAPER_MEAN_DIFF_255}

        # update paths: the bits frames above are the full render (the last one's visibility is cached now)
        t_full = bits_s
        # A sky-model change: the uniform sky becomes the CIE overcast sky at the same horizontal
        # illuminance (another distribution over the same elements: every sum formed again).
        overcast = overcast_sky(HORIZONTAL_LUX, 5.0)
        t = time.perf_counter()
        sky_change = renderer.render_image(scene.camera, size, size, overcast, None, bits)
        t_sky = time.perf_counter() - t
        # A level change (the overcast sky at 1.7× its diffuse illuminance): the sum is scaled.
        brighter = SimpleNamespace(directions=overcast.directions, irradiance_vectors=overcast.irradiance_vectors * 1.7)
        t = time.perf_counter()
        level_change = renderer.render_image(scene.camera, size, size, brighter, None, bits)
        t_level = time.perf_counter() - t
        t = time.perf_counter()
        renderer.render_image(scene.camera, size, size, overcast, None, RenderSettings(mode="float", shadow_resolution=512))
        t_sky_float = time.perf_counter() - t
        # The app's default bits arithmetic (8 slices of 2 bits: the same result in fewer passes),
        # its own full frame (visibility redrawn) and its sky change.
        default_bits = RenderSettings(shadow_resolution=512)
        renderer.invalidate_visibility()
        t = time.perf_counter()
        default_full = renderer.render_image(scene.camera, size, size, sky, None, default_bits)
        t_full_default = time.perf_counter() - t
        t = time.perf_counter()
        renderer.render_image(scene.camera, size, size, overcast, None, default_bits)
        t_sky_default = time.perf_counter() - t
        fsettings = RenderSettings(mode="float", shadow_resolution=512)
        # Sun changes on the bits frame's settings: the sky's sum is kept, only the sun is redone.
        renderer.render_image(scene.camera, size, size, brighter, Sun(SunPosition(40.0, 180.0), 60000.0), bits)  # sun map once
        t = time.perf_counter()
        sun_change = renderer.render_image(scene.camera, size, size, brighter, Sun(SunPosition(40.0, 180.0), 30000.0), bits)
        t_sun = time.perf_counter() - t
        t = time.perf_counter()
        sun_move = renderer.render_image(scene.camera, size, size, brighter, Sun(SunPosition(45.0, 180.0), 30000.0), bits)
        t_sun_move = time.perf_counter() - t
        # A full float frame (visibility redrawn), the straightforward loop's own kind of frame, just
        # before and just after the loop (their mean is the frame's time, as for bits above).
        ffull, float_before = timed_frames(renderer, scene.camera, size, sky, fsettings, 1)
        loop = StraightforwardLoop(ctx, scene)
        try:
            base, bstats = loop.render(ffull.positions, ffull.normals, ffull.mask, sky, 512)
        finally:
            loop.release()
        _, float_after = timed_frames(renderer, scene.camera, size, sky, fsettings, 1)
        float_runs = float_before + float_after
        t_full_float = float(np.mean(float_runs))
        # The coarse preview last: its 256² maps and 128² receivers would make the next 512²
        # frame rebuild its atlas and receivers.
        renderer.invalidate_visibility()
        t = time.perf_counter()
        renderer.render_image(scene.camera, size // 4, size // 4, uniform_sky(LUMINANCE, 15.0), None,
                              RenderSettings(mode="float", shadow_resolution=256))
        t_preview = time.perf_counter() - t
        m = ffull.mask
        base_err = float(np.abs(base[m] - ffull.illuminance[m]).mean())
        log(f"  update paths at {size}²: full {t_full:.2f} s, sky change {t_sky:.3f} s, level change {t_level:.3f} s "
            f"(reused: {sky_change.stats.visibility_reused}), sun change {t_sun:.3f} s, preview {t_preview:.3f} s, "
            f"straightforward loop {bstats['seconds']:.2f} s")
        paths = {"scene": scene_name, "size": size, "full_bits_s": t_full, "full_float_s": t_full_float,
                 "full_bits_runs_s": bits_runs, "full_float_runs_s": float_runs,
                 "sky_change_s": t_sky, "sky_change_float_s": t_sky_float, "sun_change_s": t_sun,
                 "sky_level_change_s": t_level, "sky_level_rescaled": bool(level_change.stats.sky_rescaled),
                 "sun_change_rescaled": bool(sun_change.stats.sun_rescaled),
                 "default_slices": default_bits.slices, "full_default_s": t_full_default,
                 "sky_change_default_s": t_sky_default, "default_passes": default_full.stats.element_passes,
                 "sun_move_s": t_sun_move, "sun_move_maps": sun_move.stats.shadow_maps_drawn,
                 "sun_change_sky_reused": bool(sun_change.stats.sky_reused and sun_move.stats.sky_reused),
                 "preview_s": t_preview, "sky_change_reused": bool(sky_change.stats.visibility_reused),
                 "sky_change_maps": sky_change.stats.shadow_maps_drawn, "sun_change_maps": sun_change.stats.shadow_maps_drawn,
                 "full_maps": b.stats.shadow_maps_drawn,
                 "full_lookup_share": b.stats.visibility_lookups / max(1, b.stats.visibility_pairs),
                 "baseline_s": bstats["seconds"], "baseline_passes": bstats["passes"],
                 "baseline_mean_abs_diff_lux": base_err}
        return paper, paths
    finally:
        renderer.release()
