"""What accuracy costs in time: the accumulation-mode sweep, the paper's experiment, update paths.

A command, not a test (docs/design.md §7): every number is measured in one run on one machine and
reported as a ratio where it is compared. Nothing here asserts a speed.

- ``sweep``: Δ × mode × shadow-map resolution on sample scenes; for each, wall time per frame
  (median of repeats and spread), passes and shadow maps drawn, GPU memory (estimated from the
  buffers the renderer allocates), error against a converged reference (``float`` at the finest
  Δ and a high shadow-map resolution, itself checked against the CPU ray cast on the probes).
- ``paper_row``: Takada et al.'s experiment, Δθ = Δφ = 5°, 512², 16 bits in 4 slices, ``bits``
  against ``accum`` side by side (paper: 343 s / 15.1 s ≈ 22.7 on a GeForce3, mean difference
  5.4 of 255).
- ``update_paths``: full render, a sky or sun change with visibility reused, a coarse preview.
- ``StraightforwardLoop``: the paper's plain method, kept as the speed baseline: for every sky
  element one depth pass (its shadow map) and one blended pass adding its contribution.
"""
from __future__ import annotations

import csv
import statistics
import time
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import Callable

import moderngl
import numpy as np

from render.gpu.camera import gl_matrix_bytes
from render.gpu.light_frames import fit_light_frames, occluder_face_mask
from render.gpu.renderer import Renderer, RenderSettings
from render.scene import load_probe_points, load_scene
from render.validation.cpu_reference import cpu_sky_illuminance
from sample_scenes import SAMPLES_DIR
from sky_models.discretisation import element_geometry
from sky_models.sun import Sun, SunPosition

PAPER_ACCUM_S = 343.0
PAPER_BITS_S = 15.1
PAPER_MEAN_DIFF_255 = 5.4
SAMPLES = SAMPLES_DIR
HORIZONTAL_LUX = 10000.0                      # unobstructed horizontal illuminance of the bench sky
LUMINANCE = HORIZONTAL_LUX / np.pi            # uniform sky [cd/m²]

Log = Callable[[str], None]


# ------------------------------------------------------------------------------------------ sky
def uniform_sky(luminance: float, dtheta_deg: float, dphi_deg: float | None = None):
    """Uniform sky elements in closed form: the app's visibility directions and V_k = L ∫_k ω dΩ
    [lx] (``sky_models.discretisation.element_geometry``), without evaluating a sky model."""
    dphi_deg = dphi_deg or dtheta_deg
    check_delta(dtheta_deg)
    check_delta(dphi_deg, 360.0)
    _, _, _, vectors, directions = element_geometry(dtheta_deg, dphi_deg)
    return SimpleNamespace(directions=directions, irradiance_vectors=luminance * vectors)


def overcast_sky(horizontal_lux: float, delta_deg: float):
    """The CIE standard overcast sky (``sky_models``) at ``horizontal_lux`` unobstructed, on the
    same elements as ``uniform_sky``: the bench's sky-model change."""
    from sky_models.discretisation import discretise_sky
    from sky_models.registry import create_sky_model

    return discretise_sky(create_sky_model("cie-overcast", diffuse_illuminance=horizontal_lux), delta_deg, delta_deg)


def check_delta(delta_deg: float, span: float = 90.0) -> None:
    """Refuse a Δ that does not divide ``span`` evenly (the last element would be cut short)."""
    n = span / float(delta_deg)
    if not (np.isfinite(n) and n >= 1 and abs(n - round(n)) < 1e-9):
        raise ValueError(f"Δ = {delta_deg}° does not divide {span:g}° evenly; choose a divisor such as 15, 10, 5, 2.5 or 1")


# ------------------------------------------------------------------------------------------ baseline
_BASELINE_SHADER = """
#version 430 core
#if defined VERTEX_SHADER
void main() {
    vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
#elif defined FRAGMENT_SHADER
uniform sampler2D receiver_position;
uniform sampler2D receiver_normal;
uniform sampler2D shadow_map;
uniform mat4 light_matrix;
uniform vec3 vector;        // V_k [lx]
uniform vec3 direction;     // d_k
uniform float texel;        // shadow-map texel [m]
uniform float depth_extent; // far - near [m]
uniform int use_map;
uniform float normal_offset_texels;   // the renderer's bias settings (RenderSettings)
uniform float depth_bias_texels;
out vec4 out0;
void main() {
    ivec2 pix = ivec2(gl_FragCoord.xy);
    vec4 p = texelFetch(receiver_position, pix, 0);
    if (p.w < 0.5) discard;
    vec3 n = texelFetch(receiver_normal, pix, 0).xyz;
    float f = max(0.0, dot(n, vector));
    if (f <= 0.0) discard;
    float lit = 1.0;
    if (use_map == 1) {
        float c = clamp(abs(dot(n, direction)), 0.05, 1.0);
        vec3 q = p.xyz + n * (normal_offset_texels * texel);
        vec4 clip = light_matrix * vec4(q, 1.0);
        vec2 uv = clip.xy * 0.5 + 0.5;
        if (all(greaterThanEqual(uv, vec2(0.0))) && all(lessThan(uv, vec2(1.0)))) {
            float stored = texture(shadow_map, uv).r;
            float depth = clip.z * 0.5 + 0.5;
            float slope = sqrt(1.0 - c * c) / c;
            float bias = texel * depth_bias_texels * (1.0 + min(slope, 3.0)) / depth_extent;
            if (stored < 1.0 && depth > stored + bias) lit = 0.0;
        }
    }
    out0 = vec4(lit * f, 0.0, 0.0, 0.0);
}
#endif
"""

_DEPTH_SHADER = """
#version 430 core
#if defined VERTEX_SHADER
uniform mat4 light_matrix;
in vec3 in_position;
void main() { gl_Position = light_matrix * vec4(in_position, 1.0); }
#elif defined FRAGMENT_SHADER
void main() {}
#endif
"""


def _program(ctx, source: str):
    head, body = source.strip().split("\n", 1)
    return ctx.program(vertex_shader=f"{head}\n#define VERTEX_SHADER\n{body}",
                       fragment_shader=f"{head}\n#define FRAGMENT_SHADER\n{body}")


class StraightforwardLoop:
    """The paper's plain method: per element, one depth pass and one blended pass (float32 target).

    Its own small GL code, independent of the renderer's atlas/bit-visibility pipeline; it takes
    the receivers (world position, normal) of a camera view from a renderer's result.
    """

    def __init__(self, ctx: moderngl.Context, scene):
        self.ctx = ctx
        self.scene = scene
        self.depth_prog = _program(ctx, _DEPTH_SHADER)
        self.pass_prog = _program(ctx, _BASELINE_SHADER)

    def render(self, positions: np.ndarray, normals: np.ndarray, mask: np.ndarray, sky, resolution: int):
        """Illuminance (H,W) [lx] (row 0 at the top, like ``render_image``) and stats."""
        ctx = self.ctx
        t0 = time.perf_counter()
        h, w = mask.shape
        pos = np.zeros((h, w, 4), "f4")
        nrm = np.zeros((h, w, 4), "f4")
        pos[..., :3], pos[..., 3] = positions, mask
        nrm[..., :3] = normals
        pos, nrm = pos[::-1].copy(), nrm[::-1].copy()
        tex_p = ctx.texture((w, h), 4, data=pos.tobytes(), dtype="f4")
        tex_n = ctx.texture((w, h), 4, data=nrm.tobytes(), dtype="f4")
        for t in (tex_p, tex_n):
            t.filter = (moderngl.NEAREST, moderngl.NEAREST)
        target = ctx.texture((w, h), 4, dtype="f4")
        fbo = ctx.framebuffer(color_attachments=[target])
        fbo.clear(0.0, 0.0, 0.0, 0.0)
        depth = ctx.depth_texture((resolution, resolution))
        depth.filter = (moderngl.NEAREST, moderngl.NEAREST)
        depth.compare_func = ""
        shadow_fbo = ctx.framebuffer(depth_attachment=depth)
        hit = positions[mask].astype(np.float64)
        lo, hi = hit.min(0), hit.max(0)
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        scene = self.scene
        occ = occluder_face_mask(scene.vertices, scene.faces, scene.face_normals, corners)
        # The same depth pass as the renderer's: faces of solids looking at the light, others both sides.
        closed = scene.face_closed if scene.face_closed is not None else np.zeros(len(scene.faces), bool)
        solid_faces, open_faces = np.nonzero(occ & closed)[0], np.nonzero(occ & ~closed)[0]
        tri = scene.vertices[scene.faces[np.concatenate([solid_faces, open_faces])]].reshape(-1, 3)
        solid_vertices = 3 * len(solid_faces)
        buf = ctx.buffer(tri.astype("f4").tobytes() if len(tri) else np.zeros(9, "f4").tobytes())
        vao = ctx.vertex_array(self.depth_prog, [(buf, "3f", "in_position")])
        quad = ctx.vertex_array(self.pass_prog, [])
        frames = fit_light_frames(sky.directions, tri if len(tri) else np.zeros((0, 3)), corners, resolution)
        matrices = frames.matrices()
        texels = frames.texel_size(resolution)
        extents = np.ptp(frames.depth_range, axis=1)
        prog = self.pass_prog
        prog["receiver_position"].value = 1
        prog["receiver_normal"].value = 2
        prog["shadow_map"].value = 0
        defaults = RenderSettings()
        prog["normal_offset_texels"].value = defaults.normal_offset_texels
        prog["depth_bias_texels"].value = defaults.depth_bias_texels
        tex_p.use(location=1)
        tex_n.use(location=2)
        passes = 0
        for k in range(len(sky.directions)):
            # depth pass: this element's shadow map
            shadow_fbo.use()
            shadow_fbo.clear(depth=1.0)
            ctx.enable(moderngl.DEPTH_TEST)
            ctx.disable(moderngl.BLEND)
            self.depth_prog["light_matrix"].write(gl_matrix_bytes(matrices[k]))
            if solid_vertices:
                ctx.enable(moderngl.CULL_FACE)
                vao.render(moderngl.TRIANGLES, vertices=solid_vertices)
                ctx.disable(moderngl.CULL_FACE)
            if len(tri) > solid_vertices:
                vao.render(moderngl.TRIANGLES, vertices=len(tri) - solid_vertices, first=solid_vertices)
            ctx.disable(moderngl.DEPTH_TEST)
            # blended pass: add its contribution
            fbo.use()
            ctx.enable(moderngl.BLEND)
            ctx.blend_func = moderngl.ONE, moderngl.ONE
            depth.use(location=0)
            prog["light_matrix"].write(gl_matrix_bytes(matrices[k]))
            prog["vector"].value = tuple(float(x) for x in sky.irradiance_vectors[k])
            prog["direction"].value = tuple(float(x) for x in sky.directions[k])
            prog["texel"].value = float(texels[k])
            prog["depth_extent"].value = float(extents[k])
            prog["use_map"].value = int(frames.needs_map[k])
            quad.render(moderngl.TRIANGLES, vertices=3)
            ctx.disable(moderngl.BLEND)
            passes += 2
        out = np.frombuffer(target.read(), "f4").reshape(h, w, 4)[::-1, :, 0].copy()
        # Bind framebuffer 0 before releasing the bound one: moderngl would rebind the deleted
        # framebuffer when the next is created (GL_INVALID_OPERATION; see Gpu.park).
        ctx.detect_framebuffer(0).use()
        for obj in (quad, vao, buf, shadow_fbo, depth, fbo, target, tex_p, tex_n):
            obj.release()
        return out, {"passes": passes, "shadow_maps": len(sky.directions), "seconds": time.perf_counter() - t0}

    def release(self):
        self.depth_prog.release()
        self.pass_prog.release()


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
            check_delta(delta)
        except ValueError as exc:
            return str(exc)
    for res in config.shadow_resolutions:
        if not (16 <= res <= 8192) or res & (res - 1):
            return f"shadow-map resolution must be a power of two from 16 to 8192, got {res}"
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


def _timed_frames(renderer: Renderer, camera, size: int, sky, settings: RenderSettings, repeats: int):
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
            _timed_frames(renderer, scene.camera, size, sky, warm, 1)
        runs = []
        for mode in ("bits", "accum", "bits"):
            res, times = _timed_frames(renderer, scene.camera, size, sky, RenderSettings(mode=mode, bits=16, slices=4,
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
        ffull, float_before = _timed_frames(renderer, scene.camera, size, sky, fsettings, 1)
        loop = StraightforwardLoop(ctx, scene)
        try:
            base, bstats = loop.render(ffull.positions, ffull.normals, ffull.mask, sky, 512)
        finally:
            loop.release()
        _, float_after = _timed_frames(renderer, scene.camera, size, sky, fsettings, 1)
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


# ------------------------------------------------------------------------------------------ output
COLUMNS = ["scene", "delta_deg", "elements", "mode", "shadow_res", "size", "time_s", "time_spread_s", "passes",
           "accumulations", "shadow_maps", "gpu_mib_est", "error_bound_lux", "mean_abs_lux", "max_abs_lux",
           "mean_rel", "max_rel", "mean_diff_255"]


def write_csv(rows: list[dict], path: Path, columns=None) -> None:
    columns = columns or list(rows[0].keys())
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=columns, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})


def format_table(rows: list[dict]) -> str:
    head = "| scene | Δ° | mode | res | time s (spread) | passes | accum. | maps | GPU MiB est | mean/max err lx | mean rel | diff /255 |"
    lines = [head, "|" + "---|" * 12]
    for r in rows:
        lines.append(f"| {r['scene']} | {r['delta_deg']:g} | {r['mode']} | {r['shadow_res']} | {r['time_s']:.3f} "
                     f"({r['time_spread_s']:.3f}) | {r['passes']} | {r['accumulations']} | {r['shadow_maps']} | "
                     f"{r['gpu_mib_est']:.0f} | {r['mean_abs_lux']:.1f} / {r['max_abs_lux']:.0f} | "
                     f"{r['mean_rel']:.2%} | {r['mean_diff_255']:.2f} |")
    return "\n".join(lines)


def draw_chart(rows: list[dict], path: Path, title: str) -> None:
    """Mean absolute error against time, one line per mode, points labelled by Δ (one panel per scene)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenes = list(dict.fromkeys(r["scene"] for r in rows))
    fig, axes = plt.subplots(1, len(scenes), figsize=(5 * len(scenes), 4.2), squeeze=False)
    for ax, name in zip(axes[0], scenes):
        sub = [r for r in rows if r["scene"] == name]
        res0 = max(r["shadow_res"] for r in sub)
        for mode in dict.fromkeys(r["mode"] for r in sub):
            pts = sorted((r for r in sub if r["mode"] == mode and r["shadow_res"] == res0), key=lambda r: -r["delta_deg"])
            x = [r["time_s"] for r in pts]
            y = [max(r["mean_abs_lux"], 1e-3) for r in pts]
            ax.plot(x, y, marker="o", label=mode)
            for r, xi, yi in zip(pts, x, y):
                ax.annotate(f"{r['delta_deg']:g}°", (xi, yi), fontsize=7, xytext=(2, 2), textcoords="offset points")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("wall time per frame [s]")
        ax.set_ylabel("mean |E − E_ref| [lx]")
        ax.set_title(f"{name} (shadow maps {res0}²)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].legend(fontsize=8)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def speed_goals(rows: list[dict], paper: dict, paths: dict, radiance: dict | None) -> list[dict]:
    """The issue's speed goals as measured ratios: met or missed, and by how much."""
    goals = []

    def goal(name, measured, target, unit="×"):
        met = measured >= target
        goals.append({"goal": name, "measured": measured, "target": target, "met": met,
                      "note": "met" if met else f"missed by {target / measured:.2f}{unit}"})

    full = min(paths["full_bits_s"], paths["full_float_s"]) if np.isfinite(paths["full_float_s"]) else paths["full_bits_s"]
    goal(f"5° frame at {paths['size']}² vs straightforward loop", paths["baseline_s"] / full, 4.0)
    goal("sky change with visibility reused vs full frame", paths["full_bits_s"] / paths["sky_change_s"], 20.0)
    goal("sky change (float summation) with visibility reused vs full frame", paths["full_bits_s"] / paths["sky_change_float_s"], 20.0)
    if np.isfinite(paths["full_float_s"]):
        goal("sky change (float summation) with visibility reused vs full float frame",
             paths["full_float_s"] / paths["sky_change_float_s"], 20.0)
    if "sky_change_default_s" in paths:
        goal(f"sky change with visibility reused vs full frame, app default (bits S={paths['default_slices']})",
             paths["full_default_s"] / paths["sky_change_default_s"], 20.0)
    goal("sun brightness change (sky sum kept) vs full frame", paths["full_bits_s"] / paths["sun_change_s"], 20.0)
    goal("sun move (sky sum kept, one new sun map) vs full frame", paths["full_bits_s"] / paths["sun_move_s"], 20.0)
    goal("bits vs accum (paper 22.7×)", paper["speed_ratio"], 10.0)
    if radiance and radiance.get("speed_ratio"):
        goal("64×64 grid vs Radiance at equal or lower error", radiance["speed_ratio"], 3.0)
    return goals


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
            res, times = _timed_frames(r, scene.camera, config.size, sky, RenderSettings(mode="float", shadow_resolution=res_px), 1)
            per_map[res_px] = res.stats.seconds.get("visibility", times[0]) / max(1, res.stats.shadow_maps_drawn)
        for mode, slices in dict.fromkeys(config.modes):
            res_m, times_m = _timed_frames(r, scene.camera, config.size, sky, _settings(mode, slices, 256), 1)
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


def _bracket(runs, around: str, lead: str) -> str:
    """How a bracketed time was formed, after ``lead`` (nothing for a single run, as in reports
    written before the brackets)."""
    if not runs or len(runs) < 2:
        return ""
    return f"{lead}mean of {runs[0]:.2f} s just before {around} and {runs[1]:.2f} s just after"


def format_report(rows, checks, paper, paths, radiance, goals, label: str) -> str:
    out = [f"machine: {label}", "", format_table(rows), ""]
    out.append("reference (float at the finest Δ, high shadow-map resolution) against the CPU ray cast at the probes:")
    for c in checks:
        out.append(f"  {c['scene']}: {c['probes']} probes, max |Δ| {c['max_abs_lux']:.1f} lx "
                   f"({c['max_rel_of_horizontal']:.2%} of the unobstructed horizontal {HORIZONTAL_LUX:g} lx)")
    out += ["", f"paper's experiment ({paper['scene']}, Δθ = Δφ = 5°, {paper['size']}², 16 bits in 4 slices):",
            f"  accum {paper['accum_s']:.2f} s ({paper['accum_accumulations']} accumulations), bits {paper['bits_s']:.2f} s "
            f"({paper['bits_accumulations']} accumulations{_bracket(paper.get('bits_runs_s'), 'accum', '; ')}): speed ratio {paper['speed_ratio']:.2f}× "
            f"(summation alone {paper['summation_ratio']:.2f}×); paper {PAPER_ACCUM_S:g} s / {PAPER_BITS_S:g} s = "
            f"{paper['paper_ratio']:.1f}× on a GeForce3",
            f"  mean difference bits vs accum: {paper['mean_diff_255']:.2f} of 255 (paper: {PAPER_MEAN_DIFF_255})"]
    fb = paths["full_bits_s"]
    out += ["", f"update paths ({paths['scene']}, 5°, {paths['size']}², the bits frame above as the full render):",
            f"  full render                        {fb:8.3f} s  1.00  ({paths['full_maps']} shadow maps; "
            f"{paths.get('full_lookup_share', 1.0):.0%} of the receiver × element pairs tested: the others see no "
            f"occluder that high)",
            f"  sky model change (→ CIE overcast) {paths['sky_change_s']:8.3f} s  {paths['sky_change_s'] / fb:.3f}  "
            f"({paths['sky_change_maps']} maps drawn)",
            *([f"  sky level change (×1.7), sum scaled {paths['sky_level_change_s']:8.3f} s  "
               f"{paths['sky_level_change_s'] / fb:.3f}  (the same distribution: no pass drawn)"]
              if paths.get("sky_level_rescaled") else []),
            f"  sky change, float summation        {paths['sky_change_float_s']:8.3f} s  {paths['sky_change_float_s'] / fb:.3f}"
            + (f"  ({paths['sky_change_float_s'] / paths['full_float_s']:.3f} of the full float frame below)"
               if np.isfinite(paths['full_float_s']) else ""),
            *([f"  the app's default, bits S={paths['default_slices']} (the same result, {paths['default_passes']} passes): "
               f"full render {paths['full_default_s']:.3f} s, sky change {paths['sky_change_default_s']:.3f} s  "
               f"{paths['sky_change_default_s'] / paths['full_default_s']:.3f} of its full render"]
              if "sky_change_default_s" in paths else []),
            f"  sun brightness change, sky sum kept {paths['sun_change_s']:8.3f} s  {paths['sun_change_s'] / fb:.3f}  "
            f"({paths['sun_change_maps']} maps drawn"
            + ("; the sun's sum scaled)" if paths.get("sun_change_rescaled") else ")"),
            f"  sun move (40° → 45°), sky sum kept {paths['sun_move_s']:8.3f} s  {paths['sun_move_s'] / fb:.3f}  "
            f"({paths['sun_move_maps']} map drawn: the sun's)",
            f"  coarse preview (15°, {paths['size'] // 4}², float) {paths['preview_s']:8.3f} s  {paths['preview_s'] / fb:.3f}",
            f"  straightforward loop (float, 1 depth + 1 blended pass per element) {paths['baseline_s']:.3f} s, "
            f"{paths['baseline_passes']} passes; "
            + (f"full float frame {paths['full_float_s']:.3f} s{_bracket(paths.get('full_float_runs_s'), 'the loop', ', ')}; "
               if np.isfinite(paths['full_float_s']) else "")
            + f"mean |loop − float frame| {paths['baseline_mean_abs_diff_lux']:.1f} lx"]
    if radiance:
        m = radiance["match"]
        out += ["", f"Radiance side by side ({radiance['grid']}×{radiance['grid']} work-plane grid, courtyard, uniform sky, "
                    f"black materials; errors against the closed form, mean {radiance['exact_mean_lux']:.0f} lx):"]
        for r in radiance["radiance"]:
            out.append(f"  rtrace -I -ab 1 -aa 0 -ad {r['ad']}: {r['time_s']:.2f} s (second run {r['time_s_run2']:.2f} s), "
                       f"mean/max |err| {r['mean_abs_lux']:.1f} / {r['max_abs_lux']:.0f} lx, noise rms {r['noise_rms_lux']:.1f} lx")
        for o in radiance["ours"]:
            out.append(f"  ours Δ={o['delta_deg']:g}° {o['mode']} maps {o.get('shadow_res', 1024)}²: {o['time_s']:.2f} s, "
                       f"mean/max |err| {o['mean_abs_lux']:.1f} / {o['max_abs_lux']:.0f} lx")
        out.append(f"  at equal or lower error than -ad {radiance['radiance_reference_ad']}: ours Δ={m['delta_deg']:g}° "
                   f"{m['mode']} maps {m.get('shadow_res', 1024)}² "
                   f"({'the fastest that matches' if radiance['match_equal_or_lower_error'] else 'NONE matched; closest'}), "
                   f"speed ratio (Radiance time / ours) {radiance['speed_ratio']:.2f}×")
    out += ["", "speed goals (ratios measured in this run):"]
    for g in goals:
        out.append(f"  [{'met' if g['met'] else 'MISSED'}] {g['goal']}: {g['measured']:.2f}× (goal ≥ {g['target']:g}×)"
                   + ("" if g["met"] else f" — {g['note']}"))
    return "\n".join(out)
