"""Side by side with Radiance (the field's reference simulator) on a 64×64 work-plane grid.

Same scene, same sky, same question: the sky component on a horizontal work plane in the
courtyard sample (a 20 m × 20 m court inside 10 m tall blocks), with every surface black, so only
the directly seen sky counts. Radiance gets the scene as polygons of black (zero reflectance)
plastic and the uniform sky as a ``glow`` sphere of constant radiance R = L / 179 W/(sr·m²)
(179 lm/W, Radiance's luminous efficacy), and computes irradiance with
``rtrace -I -ab 1 -aa 0 -ad N`` (no ambient cache: every point samples its own hemisphere).
Illuminance = 179 · (0.265 R + 0.670 G + 0.065 B) lx.

Both are judged against an expected value from outside either code: the closed-form view of a
uniform sky through the court's rectangular opening (the four-corner form factor of a point to a
parallel rectangle), exact for this scene because the walls hide everything below their tops.
Radiance's noise is measured by two runs with different sampling (the scene and grid rotated
about the vertical by an arbitrary angle: the uniform sky is invariant, Radiance's sampling
pattern is not).

Needs the optional ``bench`` extra (``pyradiance``, which ships Radiance's binaries).
"""
from __future__ import annotations

import os
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from render.gpu.renderer import Renderer, RenderSettings
from render.scene import load_scene
from sample_scenes import SAMPLES_DIR

EFFICACY = 179.0
COURT_HALF = 10.0       # courtyard: |x|, |y| < 10 m (file coordinates)
COURT_HEIGHT = 10.0     # its walls [m]
WORKPLANE = 0.8         # [m]


def radiance_bin() -> Path:
    """Radiance's binaries shipped with pyradiance; RuntimeError if the ``bench`` extra is missing."""
    try:
        import pyradiance
    except ImportError as exc:
        raise RuntimeError("the Radiance comparison needs the optional `bench` extra: pip install -e '.[bench]' "
                           "(pyradiance ships Radiance's binaries)") from exc
    path = Path(getattr(pyradiance, "BINPATH", Path(pyradiance.__file__).parent / "bin"))
    if not (path / "rtrace").exists():
        raise RuntimeError(f"pyradiance is installed but has no rtrace in {path}")
    return path


def _corner_factor(a: np.ndarray, b: np.ndarray, h: float) -> np.ndarray:
    """π × the form factor from a point to an a×b rectangle above one of its corners, at height h.

    ∫ cosθ dΩ over the rectangle (signed in a and b, so corners outside the rectangle subtract).
    """
    x, y = np.asarray(a) / h, np.asarray(b) / h
    sx, sy = np.sqrt(1 + x * x), np.sqrt(1 + y * y)
    return 0.5 * (x / sx * np.arctan(y / sx) + y / sy * np.arctan(x / sy))


def rectangle_view(points_xy: np.ndarray, half_x: float, half_y: float, height: float) -> np.ndarray:
    """∫ cosθ dΩ [sr] of the rectangle |x| < half_x, |y| < half_y seen from below at ``height``."""
    px, py = points_xy[:, 0], points_xy[:, 1]
    total = np.zeros(len(px))
    for sx in (1, -1):
        for sy in (1, -1):
            total += _corner_factor(half_x - sx * px, half_y - sy * py, height) * 1.0
    return total


def closed_form_courtyard(points_xy: np.ndarray, luminance: float, z: float = WORKPLANE) -> np.ndarray:
    """Sky illuminance [lx] of a uniform sky ``luminance`` on a horizontal plane at ``z`` in the court."""
    return luminance * rectangle_view(points_xy, COURT_HALF, COURT_HALF, COURT_HEIGHT - z)


def workplane_grid(n: int = 64) -> np.ndarray:
    """(n², 3) cell centres of an n×n grid over the court floor at the work-plane height (file coordinates)."""
    edge = COURT_HALF - 0.2
    c = (np.arange(n) + 0.5) / n * 2 * edge - edge
    x, y = np.meshgrid(c, c, indexing="xy")
    return np.stack([x.ravel(), y.ravel(), np.full(n * n, WORKPLANE)], axis=1)


def radiance_env() -> dict:
    """The environment Radiance's programs need: its binaries on PATH, its .cal files on RAYPATH."""
    bin_dir = radiance_bin()
    lib_dir = bin_dir.parent / "lib"
    return dict(os.environ, PATH=f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}",
                RAYPATH=f".{os.pathsep}{lib_dir}")


def run_sky_generator(arguments: list[str]) -> str:
    """The Radiance scene text that ``gensky`` or ``gendaylit`` prints for ``arguments``.

    Radiance's sky frame is ours (+X east, +Y north, +Z up), but its ``-ang`` azimuth is measured
    from south towards west: pass ``azimuth_ours − 180``.
    """
    return subprocess.run([str(radiance_bin() / arguments[0]), *arguments[1:]], env=radiance_env(),
                          capture_output=True, text=True, check=True).stdout


def radiance_uniform_sky(luminance: float) -> str:
    """A sky of constant luminance L as a Radiance glow sphere (radiance L / 179)."""
    r = luminance / EFFICACY
    return f"void glow sky_glow 0 0 4 {r:.9g} {r:.9g} {r:.9g} 0\nsky_glow source sky 0 0 4 0 0 1 180\n"


def sky_as_glow(sky_text: str) -> str:
    """A generated sky (its ``skyfunc`` pattern, and the sun if it has one) on a glow sphere."""
    return sky_text + "\nskyfunc glow sky_glow 0 0 4 1 1 1 0\nsky_glow source sky 0 0 4 0 0 1 180\n"


def _illuminance(rgb_text: bytes | str) -> np.ndarray:
    rgb = np.array(rgb_text.split(), dtype=np.float64).reshape(-1, 3)
    return EFFICACY * (0.265 * rgb[:, 0] + 0.670 * rgb[:, 1] + 0.065 * rgb[:, 2])


def sky_luminance(sky_scene: str, directions: np.ndarray) -> np.ndarray:
    """Radiance's luminance [cd/m²] of a sky scene in the given unit directions (rays into an empty scene)."""
    env = radiance_env()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "sky.rad").write_text(sky_scene)
        with open(tmp / "sky.oct", "wb") as oct_file:
            subprocess.run(["oconv", str(tmp / "sky.rad")], stdout=oct_file, check=True, env=env, stderr=subprocess.PIPE)
        rays = "".join(f"0 0 0 {d[0]:.12g} {d[1]:.12g} {d[2]:.12g}\n" for d in np.asarray(directions, float))
        out = subprocess.run(["rtrace", "-h", "-ov", "-ab", "0", str(tmp / "sky.oct")], input=rays,
                             capture_output=True, text=True, check=True, env=env).stdout
    return _illuminance(out)


def write_rad_scene(path: Path, triangles: np.ndarray, sky_scene: str) -> None:
    """Triangles (F,3,3) [m] as black plastic polygons under a sky scene (``radiance_uniform_sky``, ``sky_as_glow``)."""
    lines = ["void plastic black 0 0 5 0 0 0 0 0", sky_scene]
    for i, t in enumerate(triangles):
        coords = " ".join(f"{v:.9g}" for v in t.ravel())
        lines.append(f"black polygon t{i} 0 0 9 {coords}")
    path.write_text("\n".join(lines) + "\n")


def _rotation(angle_deg: float) -> np.ndarray:
    a = np.radians(angle_deg)
    return np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])


def run_rtrace(triangles: np.ndarray, points: np.ndarray, normals: np.ndarray, sky_scene: str,
               ambient_divisions: int, rotation_deg: float = 0.0, workdir: Path | None = None,
               repeatable: bool = False) -> tuple[np.ndarray, float]:
    """Radiance's illuminance [lx] at the points and the wall time of oconv + rtrace [s].

    ``rtrace -I -ab 1 -aa 0``: each point samples its own hemisphere with ``ambient_divisions``
    rays (no ambient cache), every surface black, so only the directly seen sky counts (a sun in
    ``sky_text`` adds its direct light). Sampling is uncorrelated (``-u+``: a new pattern each
    run, the lower error of the two); ``repeatable`` asks for the correlated ``-u-`` instead, the
    same answer on every run, for tests near their tolerance (``-u+`` moved 3854–3882 lx at one
    court point over four runs). ``-u+`` seeds from the clock's second: two runs started within
    one second give the same numbers, so the noise estimate rotates the scene instead.
    ``rotation_deg`` turns the scene and the points about the vertical (not the sky): only for
    azimuth-invariant skies, to sample another pattern.
    """
    env = radiance_env()
    rot = _rotation(rotation_deg)
    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        tmp = Path(tmp)
        write_rad_scene(tmp / "scene.rad", triangles @ rot.T, sky_scene)
        rays = np.hstack([points @ rot.T, normals @ rot.T])
        ray_text = "\n".join(" ".join(f"{v:.9g}" for v in row) for row in rays) + "\n"
        t = time.perf_counter()
        with open(tmp / "scene.oct", "wb") as oct_file:
            subprocess.run(["oconv", str(tmp / "scene.rad")], stdout=oct_file, check=True, env=env,
                           stderr=subprocess.PIPE)
        out = subprocess.run(["rtrace", "-h", "-I", "-ab", "1", "-aa", "0", "-ad", str(ambient_divisions),
                              "-as", "0", "-lw", f"{0.1 / ambient_divisions:.3g}", "-u-" if repeatable else "-u+", "-n", "2", str(tmp / "scene.oct")],
                             input=ray_text.encode(), capture_output=True, check=True, env=env)
        seconds = time.perf_counter() - t
    return _illuminance(out.stdout), seconds


def compare(ctx, luminance: float, deltas=(15.0, 10.0, 5.0, 2.5), ambient_divisions=(256, 1024), n: int = 64,
            modes=("float", "bits"), resolutions=(256, 512, 1024), log=print) -> dict:
    """Our grid (each mode, Δ and shadow-map resolution) against Radiance (two runs each -ad), both
    vs the closed form; the match is our fastest setting at or below Radiance's finest error."""
    from render.validation.bench_skies import uniform_sky

    root = SAMPLES_DIR / "courtyard" / "scene.toml"
    scene = load_scene(root)
    world = workplane_grid(n)
    points = scene.points_to_local(world)
    normals = np.tile([0.0, 0.0, 1.0], (len(points), 1))
    exact = closed_form_courtyard(world[:, :2], luminance)
    triangles = scene.vertices[scene.faces]
    ours = []
    renderer = Renderer(ctx, scene)
    try:
        for delta in deltas:
            sky = uniform_sky(luminance, delta)
            for resolution in resolutions:
                for mode in modes:
                    renderer.invalidate_visibility()
                    t = time.perf_counter()
                    res = renderer.render_probes(points, normals, sky, None,
                                                 RenderSettings(mode=mode, shadow_resolution=resolution))
                    seconds = time.perf_counter() - t
                    err = np.abs(res.illuminance - exact)
                    ours.append({"delta_deg": delta, "mode": mode, "shadow_res": resolution, "time_s": seconds,
                                 "mean_abs_lux": float(err.mean()), "max_abs_lux": float(err.max())})
                    log(f"  grid {n}×{n} ours Δ={delta:g}° {mode} maps {resolution}²: {seconds:.2f} s, "
                        f"mean |err| {err.mean():.1f} lx")
    finally:
        renderer.release()
    theirs = []
    for ad in ambient_divisions:
        e1, t1 = run_rtrace(triangles, points, normals, radiance_uniform_sky(luminance), ad, 0.0)
        e2, t2 = run_rtrace(triangles, points, normals, radiance_uniform_sky(luminance), ad, 37.0)
        err = np.abs(e1 - exact)
        theirs.append({"ad": ad, "time_s": t1, "time_s_run2": t2, "mean_abs_lux": float(err.mean()),
                       "max_abs_lux": float(err.max()),
                       "noise_rms_lux": float(np.sqrt(np.mean((e1 - e2) ** 2) / 2.0))})
        log(f"  grid {n}×{n} Radiance -ad {ad}: {t1:.2f} s, mean |err| {err.mean():.1f} lx, "
            f"noise (rms, two runs) {theirs[-1]['noise_rms_lux']:.1f} lx")
    best = theirs[-1]
    matches = [o for o in ours if o["mean_abs_lux"] <= best["mean_abs_lux"]]
    match = min(matches, key=lambda o: o["time_s"]) if matches else min(ours, key=lambda o: o["mean_abs_lux"])
    return {"grid": n, "exact_mean_lux": float(exact.mean()), "ours": ours, "radiance": theirs,
            "radiance_reference_ad": best["ad"], "match": match, "match_equal_or_lower_error": bool(matches),
            "speed_ratio": best["time_s"] / match["time_s"]}
