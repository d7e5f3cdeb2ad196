"""Points: the two dual methods side by side, and Radiance in the same run (part of ``skylight bench``).

Three tasks (docs/design.md §9):

- **the roof-light room**: 14 probes in a 4 × 4 × 3 m room lit only by a 1 × 1 m opening in its
  roof; the reference is Gauss-Legendre quadrature of the sky model over the opening (exact for
  a room with black walls). Under a CIE clear sky: per-receiver maps (the first request, then a sky
  change on the kept maps) and per-element maps at Δ = 2° with two levels of edge refinement (the
  probe defaults); under a uniform sky (the sky both programs draw alike), per-receiver maps
  against Radiance's ``rtrace -I -ab 1 -aa 0`` on the same points;
- **a probe click**: one probe on the courtyard, per-receiver maps, the sky already set;
- **the house DF grid**: the house's work plane at 0.5 m under the CIE overcast sky, the planner's
  choice, against the CPU ray cast at 0.25° (mean / p90 / worst of |ΔDF| relative to DF).
"""
from __future__ import annotations

import time

import numpy as np

from render.gpu.renderer import Renderer, RenderSettings
from render.scene import load_scene, scene_from_arrays
from render.validation.benchmark import SAMPLES, Log
from sky_models.discretisation import discretise_sky
from sky_models.registry import create_sky_model
from sky_models.sun import SunPosition

ROOM = (4.0, 4.0, 3.0)        # [m] the roof-light room
#: The per-receiver maps' resolutions set against Radiance (the default, 512, and two coarser).
RADIANCE_RESOLUTIONS = (128, 256, 512)
OPENING = 1.0                 # [m] its roof opening, centred


def _quad(corner, u, v):
    c, u, v = (np.asarray(x, float) for x in (corner, u, v))
    return np.array([c, c + u, c + u + v, c + v]), np.array([[0, 1, 2], [0, 2, 3]])


def roof_light_room():
    """The room (open quads: walls, floor, and a roof with a centred square opening) and its 14
    probes: 9 on the floor, 4 at mid-height on the walls facing in, 1 under the opening at 0.8 m."""
    wx, wy, h = ROOM
    a = OPENING / 2
    x0, y0 = -wx / 2, -wy / 2
    parts = [_quad((x0, y0, 0), (wx, 0, 0), (0, wy, 0)),
             _quad((x0, y0, 0), (wx, 0, 0), (0, 0, h)), _quad((x0, -y0, 0), (wx, 0, 0), (0, 0, h)),
             _quad((x0, y0, 0), (0, wy, 0), (0, 0, h)), _quad((-x0, y0, 0), (0, wy, 0), (0, 0, h)),
             _quad((x0, y0, h), (wx / 2 - a, 0, 0), (0, wy, 0)), _quad((a, y0, h), (wx / 2 - a, 0, 0), (0, wy, 0)),
             _quad((-a, y0, h), (2 * a, 0, 0), (0, wy / 2 - a, 0)), _quad((-a, a, h), (2 * a, 0, 0), (0, wy / 2 - a, 0))]
    vertices, faces, offset = [], [], 0
    for v, f in parts:
        vertices.append(v)
        faces.append(f + offset)
        offset += len(v)
    scene = scene_from_arrays(np.vstack(vertices), np.vstack(faces), name="roof-light room")
    g = np.array([-1.2, 0.0, 1.2])
    floor = np.array([[x, y, 0.01] for x in g for y in g])
    walls = np.array([[x0 + 0.01, 0.5, 1.5], [-x0 - 0.01, -0.5, 1.5], [0.3, y0 + 0.01, 1.5], [-0.3, -y0 - 0.01, 1.5]])
    wall_normals = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0], [0, -1.0, 0]])
    points = np.vstack([floor, walls, [[0.0, 0.0, 0.8]]])
    normals = np.vstack([np.tile([0.0, 0.0, 1.0], (9, 1)), wall_normals, [[0.0, 0.0, 1.0]]])
    return scene, points, normals


def opening_illuminance(model, points, normals, n: int = 400) -> np.ndarray:
    """[lx] ∫ L max(0, n·ω) dΩ through the roof opening, by Gauss-Legendre over its square."""
    x, w = np.polynomial.legendre.leggauss(n)
    a = OPENING / 2
    s, ws = a * x, a * w
    X, Y = np.meshgrid(s, s, indexing="ij")
    W = np.outer(ws, ws)
    out = []
    for p, nrm in zip(points, normals):
        d = np.stack([X - p[0], Y - p[1], np.full_like(X, ROOM[2] - p[2])], axis=-1)
        r = np.linalg.norm(d, axis=-1)
        omega = d / r[..., None]
        weight = np.maximum(0.0, omega @ nrm) * omega[..., 2] / r ** 2 * W
        out.append(float((model.luminance(omega.reshape(-1, 3)).reshape(weight.shape) * weight).sum()))
    return np.array(out)


def _errors(values, reference) -> dict:
    rel = np.abs(values - reference) / reference * 100.0
    return {"mean_pct": float(rel.mean()), "p90_pct": float(np.percentile(rel, 90)), "worst_pct": float(rel.max())}


def points_bench(ctx, log: Log = print, radiance: bool = True, quick: bool = False) -> dict:
    """The three point tasks (module doc): times [s] and errors [%], measured in this run
    (``quick``: the house grid by the planner's choice only, not by both methods)."""
    model = create_sky_model("cie", SunPosition(45.0, 180.0), cie_type=12)
    overcast = create_sky_model("cie", cie_type=1)
    scene, points, normals = roof_light_room()
    exact = opening_illuminance(model, points, normals)
    rows = {}
    sky = discretise_sky(model, 2.0, 2.0)
    refined = [discretise_sky(model, 1.0, 1.0, stratify_zenith=True), discretise_sky(model, 0.5, 0.5, stratify_zenith=True)]
    renderer = Renderer(ctx, scene)
    try:
        for name, settings, refine in (("per-receiver maps", RenderSettings(point_method="receivers"), None),
                                       ("per-element maps, Δ 2°, 2 levels of edge refinement",
                                        RenderSettings(point_method="elements", mode="float"), refined)):
            t = time.perf_counter()
            result = renderer.render_probes(points, normals, sky, None, settings, refined=refine)
            seconds = time.perf_counter() - t
            rows[name] = {"time_s": seconds, **_errors(result.illuminance, exact)}
            log(f"  roof-light room, {name}: {seconds:.2f} s, mean error {rows[name]['mean_pct']:.3f} %")
        renderer.render_probes(points, normals, sky, None, RenderSettings(point_method="receivers"))
        other = discretise_sky(overcast, 2.0, 2.0)
        t = time.perf_counter()
        changed = renderer.render_probes(points, normals, other, None, RenderSettings(point_method="receivers"))
        rows["per-receiver maps, a sky change (kept maps)"] = {
            "time_s": time.perf_counter() - t, **_errors(changed.illuminance, opening_illuminance(overcast, points, normals))}
    finally:
        renderer.release()
    if radiance:
        rows.update(_room_against_radiance(ctx, scene, points, normals, log))
    click = _probe_click(ctx, model)
    log(f"  probe click (courtyard, per-receiver maps, sky set): {click:.3f} s")
    house = _house_grid(ctx, overcast, log, ("auto",) if quick else ("auto", "elements", "receivers"))
    return {"room": rows, "room_probes": len(points), "probe_click_s": click, "house_grid": house}


def _room_against_radiance(ctx, scene, points, normals, log: Log) -> dict:
    """The room under a uniform sky (the one sky both programs draw alike): per-receiver maps at
    RADIANCE_RESOLUTIONS (each on a fresh renderer, after one untimed request that builds the
    texel geometry) against ``rtrace -I -ab 1 -aa 0`` on the same points, both timed here and both
    against the quadrature."""
    try:
        from render.validation.radiance_compare import radiance_uniform_sky, run_rtrace
    except ImportError as exc:
        log(f"  Radiance skipped: {exc}")
        return {}
    uniform = create_sky_model("uniform", luminance=10000.0 / np.pi)
    exact = opening_illuminance(uniform, points, normals)
    rows = {}
    sky = discretise_sky(uniform, 2.0, 2.0)
    for resolution in RADIANCE_RESOLUTIONS:
        renderer = Renderer(ctx, scene)
        settings = RenderSettings(point_method="receivers", receiver_map_resolution=resolution)
        try:
            renderer.render_probes(points[:1], normals[:1], sky, None, settings)
            t = time.perf_counter()
            result = renderer.render_probes(points, normals, sky, None, settings)
            name = f"uniform sky: per-receiver maps, {resolution}² a face"
            rows[name] = {"time_s": time.perf_counter() - t, **_errors(result.illuminance, exact)}
            log(f"  roof-light room, {name}: {rows[name]['time_s']:.2f} s, mean error {rows[name]['mean_pct']:.3f} %")
        finally:
            renderer.release()
    triangles = scene.vertices[scene.faces]
    try:
        for ad in (16384, 65536):
            values, seconds = run_rtrace(triangles, points, normals, radiance_uniform_sky(10000.0 / np.pi), ad)
            name = f"uniform sky: Radiance rtrace -ab 1 -aa 0 -ad {ad}"
            rows[name] = {"time_s": seconds, **_errors(values, exact)}
            log(f"  roof-light room, {name}: {seconds:.2f} s, mean error {rows[name]['mean_pct']:.3f} %")
    except (RuntimeError, OSError) as exc:
        log(f"  Radiance skipped: {exc}")
    return rows


def _probe_click(ctx, model) -> float:
    """[s] one probe on the courtyard by per-receiver maps, after a first probe set the sky up."""
    scene = load_scene(SAMPLES / "courtyard" / "scene.toml")
    renderer = Renderer(ctx, scene)
    sky = discretise_sky(model, 5.0, 5.0)
    settings = RenderSettings(point_method="receivers")
    try:
        renderer.render_probes(np.array([[1.0, 1.0, 0.8]]), np.array([[0.0, 0.0, 1.0]]), sky, None, settings)
        t = time.perf_counter()
        renderer.render_probes(np.array([[-3.0, 2.0, 0.01]]), np.array([[0.0, 0.0, 1.0]]), sky, None, settings)
        return time.perf_counter() - t
    finally:
        renderer.release()


def _house_grid(ctx, model, log: Log, methods=("auto", "elements", "receivers")) -> dict:
    """The house's DF grid (work plane 0.85 m, 0.5 m spacing) by the planner's choice, against the
    CPU ray cast at 0.25°: time and |ΔDF|/DF."""
    from render.analysis.placement import work_plane_grid
    from render.validation.cpu_reference import cpu_sky_illuminance

    from render.analysis.outdoor import drop_outdoor

    scene = load_scene(SAMPLES / "house" / "scene.toml")
    grid, _, _ = drop_outdoor(scene, work_plane_grid(scene, 0.85, 0.5))     # as `skylight df` does
    points, normals = grid.points, grid.normals
    sky = discretise_sky(model, 2.0, 2.0)
    refined = [discretise_sky(model, 1.0, 1.0, stratify_zenith=True), discretise_sky(model, 0.5, 0.5, stratify_zenith=True)]
    renderer = Renderer(ctx, scene)
    out = {"sensors": len(points)}
    try:
        for method in methods:
            t = time.perf_counter()
            result = renderer.render_probes(points, normals, sky, None, RenderSettings(point_method=method, mode="float"),
                                            refined=refined)
            out[method] = {"time_s": time.perf_counter() - t, "values": result.illuminance, "chosen": result.method}
            log(f"  house DF grid ({len(points)} sensors), point method {method} ({result.method}): "
                f"{out[method]['time_s']:.1f} s")
    finally:
        renderer.release()
    fine = discretise_sky(model, 0.25, 0.25, subsamples=1)
    reference = cpu_sky_illuminance(scene, points, normals, fine.directions, fine.irradiance_vectors)
    seen = reference > 1e-3 * fine.horizontal_illuminance()
    for method in methods:
        values = out[method].pop("values")
        out[method].update(_errors(values[seen], reference[seen]))
    return out


def format_points(points: dict) -> list[str]:
    """The report's lines for ``points_bench``'s result."""
    room = points["room"]
    lines = ["", f"points: the roof-light room ({points['room_probes']} probes, 4 × 4 × 3 m, a 1 × 1 m roof opening; "
                 "CIE clear sky unless named; errors against quadrature over the opening):",
             f"  {'method':58s} {'time':>9s}  {'mean':>7s} {'p90':>7s} {'worst':>7s}"]
    for name, row in room.items():
        lines.append(f"  {name:58s} {row['time_s']:7.2f} s  {row['mean_pct']:6.3f}% {row['p90_pct']:6.3f}% "
                     f"{row['worst_pct']:6.3f}%")
    radiance = [r for n, r in room.items() if n.startswith("uniform sky: Radiance")]
    ours = [r for n, r in room.items() if n.startswith("uniform sky: per-receiver")]
    for theirs in sorted(radiance, key=lambda r: r["time_s"]):
        matching = [r for r in ours if r["mean_pct"] <= theirs["mean_pct"]]
        if matching:
            fastest = min(matching, key=lambda r: r["time_s"])
            lines.append(f"  uniform sky: at a mean error of at most Radiance's {theirs['mean_pct']:.3f} % "
                         f"({theirs['time_s']:.2f} s), our fastest per-receiver row takes {fastest['time_s']:.2f} s: "
                         f"{theirs['time_s'] / fastest['time_s']:.1f}× faster")
        else:
            lines.append(f"  uniform sky: no per-receiver row is at or below Radiance's {theirs['mean_pct']:.3f} %")
    lines.append(f"  a probe click (courtyard, per-receiver maps, the sky set): {points['probe_click_s'] * 1000:.0f} ms")
    house = points["house_grid"]
    lines.append(f"  house DF grid ({house['sensors']} sensors, CIE overcast, Δ 2°; |ΔDF|/DF against the 0.25° ray cast):")
    for method in [m for m in ("auto", "elements", "receivers") if m in house]:
        row = house[method]
        lines.append(f"    point method {method:9s} ({'per-receiver' if row['chosen'] == 'receivers' else 'per-element'}): "
                     f"{row['time_s']:6.1f} s  mean {row['mean_pct']:.3f} %, p90 {row['p90_pct']:.3f} %, "
                     f"worst {row['worst_pct']:.3f} %")
    return lines
