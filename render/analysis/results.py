"""Grid analysis for architects: illuminance and daylight factor on sensor grids, their statistics,
and result files (CSV, VTK via pyvista, an off-screen 3D picture).

Daylight factor, honestly named (docs/design.md §2)
----------------------------------------------
``DF = E_inside / E_unobstructed-horizontal × 100 %`` under the CIE standard overcast sky
(CIE S 011 type 1). The denominator is the unobstructed horizontal illuminance *of the same
discretised sky* (``SkyElements.horizontal_illuminance()``), so a sensor on open ground is exactly
100 % whatever the discretisation. No reflected light is computed, so the ratio is the **sky
component** of the DF; every output calls it :data:`DF_NAME`.

Files
-----
- CSV: one row per sensor, ``x,y,z,nx,ny,nz`` in the scene's file coordinates (as ``skylight
  probe`` reads and writes them, so a grid CSV can be fed back as probe points), then the values.
- VTK (``.vtp`` XML or ``.vtk`` legacy, chosen by the suffix): a pyvista ``PolyData`` of the
  sensors (one vertex cell per sensor) with the values as point data, in the **world frame**
  (metres, +X east, +Y north, +Z up; local + origin, float64). Field data ``origin`` holds the
  scene's local origin [m].
- Surface VTK (optional): the model's triangles, unshared, with illuminance at each corner.
- Picture (PNG): the model in grey and the grid as false-colour tiles with a scalar bar, from the
  scene's camera, rendered off screen by pyvista/VTK in a worker process (VTK's EGL window
  terminates the shared EGL display on close, which would kill the renderer's context here),
  through an EGL render window where VTK's build has one (no X display needed), else VTK's
  default window (OSMesa, or an X display such as ``xvfb-run``). Without a usable off-screen
  OpenGL it raises :class:`PictureError`; the CSV and VTK writers need no GL.
Every file is written through :func:`render.output.atomic_files.atomic_path`: a failure leaves nothing
half-written.
"""
from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass

import numpy as np

from render.output.atomic_files import ExportError, atomic_path
from render.output.caption import with_caption
from render.output.csv_files import write_csv
from render.output.image_files import write_png
from sky_models.errors import InputError

__all__ = [
    "DF_NAME",
    "DF_SHORT",
    "PictureError",
    "GridStatistics",
    "GridResult",
    "grid_statistics",
    "daylight_factor",
    "compute_grid",
    "format_statistics",
    "grid_polydata",
    "write_grid_csv",
    "write_grid_vtk",
    "surface_samples",
    "surface_polydata",
    "write_surface_vtk",
    "render_picture",
    "ILLUMINANCE_TITLE",
    "DF_TITLE",
]

#: The honest name of the ratio computed without reflected light.
DF_NAME = "daylight factor (sky component only: no reflected light)"
#: Short label for columns and scalar bars.
DF_SHORT = "DF (sky component)"


class PictureError(ExportError):
    """The 3D picture could not be rendered (no off-screen OpenGL for VTK)."""


# ------------------------------------------------------------------ statistics
@dataclass(frozen=True)
class GridStatistics:
    """Statistics of one quantity over a grid.

    Attributes
    ----------
    quantity : str
        What the values are (e.g. :data:`DF_NAME`, ``"illuminance"``).
    unit : str
        ``"%"`` or ``"lx"``.
    count : int
        Number of sensors.
    mean, minimum, median, maximum : float
        In ``unit``.
    uniformity : float
        minimum / mean [-] (NaN where the mean is 0).
    target : float or None
        Threshold in ``unit``.
    share_above : float or None
        Fraction of the sensors with a value >= ``target`` [-], 0..1.
    """

    quantity: str
    unit: str
    count: int
    mean: float
    minimum: float
    median: float
    maximum: float
    uniformity: float
    target: float | None = None
    share_above: float | None = None

    def rows(self) -> list[tuple[str, str]]:
        """(label, value with unit) rows for a table."""
        u = self.unit
        sep = "" if u == "%" else " "
        fmt = (lambda v: f"{v:.2f}{sep}{u}") if u == "%" else (lambda v: f"{v:.1f}{sep}{u}")
        rows = [("sensors", f"{self.count}"), ("mean", fmt(self.mean)), ("minimum", fmt(self.minimum)),
                ("median", fmt(self.median)), ("maximum", fmt(self.maximum)),
                ("uniformity (min/mean)", "n/a" if math.isnan(self.uniformity) else f"{self.uniformity:.3f}")]
        if self.target is not None:
            rows.append((f"share >= {fmt(self.target)}", f"{100.0 * self.share_above:.1f} %"))
        return rows


def illuminance_quantity(plan, with_sky: bool) -> str:
    """The statistics' name for an illuminance grid: what it summed, as the plan ran it
    ("illuminance (sky + sun)", or the sky or the sun alone)."""
    parts = [part for part, ran in (("sky", with_sky), ("sun", plan.includes("sun"))) if ran]
    return f"illuminance ({' + '.join(parts)})"


def grid_statistics(values, *, quantity: str = "illuminance", unit: str = "lx",
                    target: float | None = None) -> GridStatistics:
    """Mean, minimum, median, maximum, uniformity (min/mean) and share at or above ``target``.

    Raises
    ------
    InputError
        No values, a non-finite value, or a non-finite target.
    """
    v = np.asarray(values, dtype=np.float64).ravel()
    if v.size == 0:
        raise InputError("no sensor values to summarise")
    if not np.all(np.isfinite(v)):
        raise InputError(f"{int((~np.isfinite(v)).sum())} sensor values are not finite")
    mean = float(v.mean())
    minimum = float(v.min())
    share = None
    if target is not None:
        target = float(target)
        if not math.isfinite(target):
            raise InputError(f"target must be finite, got {target!r}")
        share = float(np.count_nonzero(v >= target) / v.size)
    return GridStatistics(quantity, unit, int(v.size), mean, minimum, float(np.median(v)), float(v.max()),
                          minimum / mean if mean > 0 else float("nan"), target, share)


def daylight_factor(illuminance, unobstructed_horizontal: float) -> np.ndarray:
    """E / E_unobstructed-horizontal × 100 [%] (the sky component when no reflection is computed)."""
    e0 = float(unobstructed_horizontal)
    if not math.isfinite(e0) or e0 <= 0.0:
        raise InputError(f"unobstructed horizontal illuminance must be > 0 lx, got {e0:g} lx")
    return 100.0 * np.asarray(illuminance, dtype=np.float64) / e0


def format_statistics(*stats: GridStatistics, title: str | None = None) -> str:
    """A plain-text table (one column per statistics object)."""
    lines = [title] if title else []
    for s in stats:
        lines.append(f"{s.quantity} [{s.unit}]")
        width = max(len(label) for label, _ in s.rows())
        lines.extend(f"  {label:<{width}}  {value:>12}" for label, value in s.rows())
    return "\n".join(lines)


# ------------------------------------------------------------------ computation
@dataclass
class GridResult:
    """Values on one grid.

    Attributes
    ----------
    grid : SensorGrid
    illuminance : ndarray (N,) [lx]
        Total (sky + sun) illuminance.
    sky_illuminance, sun_illuminance : ndarray (N,) [lx]
    unobstructed_horizontal : float or None
        Unobstructed horizontal illuminance of the discretised sky [lx] (None without a sky).
    daylight_factor : ndarray (N,) or None
        Sky illuminance / unobstructed horizontal × 100 [%] (sky component only).
    plan : EffectPlan
    """

    grid: object
    illuminance: np.ndarray
    sky_illuminance: np.ndarray
    sun_illuminance: np.ndarray
    unobstructed_horizontal: float | None
    daylight_factor: np.ndarray | None
    plan: object

    def arrays(self) -> dict[str, np.ndarray]:
        """Named value arrays for files: ``illuminance_lx`` (+ ``df_sky_component_pct``)."""
        out = {"illuminance_lx": np.asarray(self.illuminance, dtype=np.float64)}
        if self.daylight_factor is not None:
            out["df_sky_component_pct"] = np.asarray(self.daylight_factor, dtype=np.float64)
        return out


def compute_grid(renderer, grid, sky_elements, sun=None, settings=None, progress=None, cancel=None,
                 refined=None) -> GridResult:
    """Render the grid's sensors through the renderer's probe path.

    ``refined``: the skies at Δ/2, Δ/4, … (or one at Δ/2), for the edge refinement of the elements
    a sensor sees partly (``Renderer.render_probes``). The daylight factor column is computed from the sky part
    only, against ``sky_elements.horizontal_illuminance()`` (when the sky elements provide it).
    """
    result = renderer.render_probes(grid.points, grid.normals, sky_elements, sun, settings, progress, cancel,
                                    refined=refined)
    e0 = None
    df = None
    if sky_elements is not None and hasattr(sky_elements, "horizontal_illuminance"):
        e0 = float(sky_elements.horizontal_illuminance())
        if e0 > 0.0:
            df = daylight_factor(result.sky_illuminance, e0)
    return GridResult(grid, np.asarray(result.illuminance, float), np.asarray(result.sky_illuminance, float),
                      np.asarray(result.sun_illuminance, float), e0, df, result.plan)


# ------------------------------------------------------------------ files
def _check_arrays(grid, arrays: dict) -> dict[str, np.ndarray]:
    out = {}
    for name, values in arrays.items():
        v = np.asarray(values, dtype=np.float64).ravel()
        if v.shape != (len(grid.points),):
            raise InputError(f"array {name!r} has {v.size} values for {len(grid.points)} sensors")
        out[str(name)] = v
    return out


def write_grid_csv(path, scene, grid, arrays: dict):
    """CSV: ``x,y,z,nx,ny,nz`` (scene file coordinates) then one column per array."""
    arrays = _check_arrays(grid, arrays)
    pts = scene.points_from_local(grid.points)
    # directions: rotate back to the file frame (no translation or scaling)
    nrm = scene.points_from_local(grid.normals + 0.0) - scene.points_from_local(np.zeros((1, 3)))
    nrm = nrm / np.linalg.norm(nrm, axis=1, keepdims=True)
    rows = np.column_stack([pts, nrm, *arrays.values()]) if arrays else np.column_stack([pts, nrm])
    return write_csv(path, ["x", "y", "z", "nx", "ny", "nz", *arrays.keys()], rows, float_format="%.6f")


def grid_polydata(scene, grid, arrays: dict):
    """pyvista PolyData of the sensors in the world frame with the arrays as point data."""
    import pyvista as pv

    arrays = _check_arrays(grid, arrays)
    mesh = pv.PolyData(np.asarray(grid.points, dtype=np.float64) + np.asarray(scene.origin, dtype=np.float64))
    mesh.point_data["normals"] = np.asarray(grid.normals, dtype=np.float64)
    for name, values in arrays.items():
        mesh.point_data[name] = values
    mesh.field_data["origin"] = np.asarray(scene.origin, dtype=np.float64)
    mesh.field_data["spacing_m"] = np.array([float(grid.spacing)])
    return mesh


def _write_vtk(path, mesh):
    """Write a pyvista PolyData atomically; the writer follows the suffix (.vtp XML, .vtk legacy)."""
    from pathlib import Path

    import vtk

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".vtp":
        writer = vtk.vtkXMLPolyDataWriter()
        writer.SetDataModeToBinary()
    elif suffix == ".vtk":
        writer = vtk.vtkPolyDataWriter()
        writer.SetFileTypeToBinary()
    else:
        raise ExportError(f"cannot write {path}: use a .vtp or .vtk file name")
    with atomic_path(path) as tmp:
        writer.SetFileName(str(tmp))
        writer.SetInputData(mesh)
        if writer.Write() != 1:
            raise ExportError(f"cannot write {path}: VTK's writer failed")
    return path


def write_grid_vtk(path, scene, grid, arrays: dict):
    """The grid as VTK PolyData (world frame, values as point data); returns the path."""
    return _write_vtk(path, grid_polydata(scene, grid, arrays))


def surface_samples(scene, inset: float = 0.02, offset: float = 0.01):
    """Probe points at every triangle corner (unshared), nudged inside and off the surface.

    Each corner sample sits ``inset`` of the way from the corner to the triangle's centroid
    and ``offset`` m out along the face normal, so the renderer sees which side it faces.

    Returns
    -------
    points, normals : ndarray (3F, 3) local frame
    """
    tri = np.asarray(scene.vertices, dtype=np.float64)[np.asarray(scene.faces)]      # (F,3,3)
    n = np.asarray(scene.face_normals, dtype=np.float64)
    centroid = tri.mean(axis=1, keepdims=True)
    pts = tri + inset * (centroid - tri) + offset * n[:, None, :]
    return pts.reshape(-1, 3), np.repeat(n, 3, axis=0)


def surface_polydata(scene, corner_illuminance):
    """pyvista PolyData of the model's triangles (unshared corners, world frame) with
    ``illuminance_lx`` per corner (as from :func:`surface_samples`)."""
    import pyvista as pv

    faces = np.asarray(scene.faces)
    e = np.asarray(corner_illuminance, dtype=np.float64).ravel()
    if e.shape != (3 * len(faces),):
        raise InputError(f"{e.size} corner values for {len(faces)} triangles (need {3 * len(faces)})")
    points = np.asarray(scene.vertices, dtype=np.float64)[faces].reshape(-1, 3) + np.asarray(scene.origin)
    cells = np.column_stack([np.full(len(faces), 3), np.arange(3 * len(faces)).reshape(-1, 3)]).ravel()
    mesh = pv.PolyData(points, cells)
    mesh.point_data["illuminance_lx"] = e
    mesh.field_data["origin"] = np.asarray(scene.origin, dtype=np.float64)
    return mesh


def write_surface_vtk(path, scene, corner_illuminance):
    """Per-corner illuminance on the model's surfaces as VTK PolyData; returns the path."""
    return _write_vtk(path, surface_polydata(scene, corner_illuminance))


# ------------------------------------------------------------------ picture
#: Seconds the picture's worker process may take.
PICTURE_TIMEOUT_S = 180.0


def _tile_arrays(grid):
    """One square tile per sensor (side = spacing, in the sensor's plane): corners (4N,3), cells."""
    pts = np.asarray(grid.points, dtype=np.float64)
    n = np.asarray(grid.normals, dtype=np.float64)
    ref = np.where(np.abs(n[:, 2:3]) > 0.9, np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 0.0, 1.0]]))
    u = np.cross(ref, n)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(n, u)
    h = 0.5 * float(grid.spacing)
    corners = np.stack([pts - h * u - h * v, pts + h * u - h * v, pts + h * u + h * v, pts - h * u + h * v], axis=1)
    cells = np.column_stack([np.full(len(pts), 4), np.arange(4 * len(pts)).reshape(-1, 4)]).ravel()
    return corners.reshape(-1, 3), cells


def _picture_command(inputs: str, output: str) -> list[str]:
    """The worker process that renders the picture (a separate process: see :func:`render_picture`)."""
    return [sys.executable, "-m", "render.analysis.results", "--picture-worker", inputs, output]


def nice_bar_range(lo: float, hi: float, intervals: int = 5) -> tuple[float, float, int]:
    """(lo', hi', labels): [lo, hi] widened to whole steps of 1, 2 or 5 × 10^k, about ``intervals``
    of them, so that the scalar bar's evenly spaced labels are round numbers (0, 20000, … lx)."""
    span = hi - lo
    if not span > 0:
        return lo, hi, 2
    if -1e-6 * span <= lo < 0.0:   # a float sum's rounding below an exact 0 (no sky seen) is 0
        lo = 0.0
    raw = span / intervals
    power = 10.0 ** np.floor(np.log10(raw))
    step = next(m * power for m in (1.0, 2.0, 5.0, 10.0) if m * power >= raw * (1 - 1e-9))
    low, high = np.floor(lo / step + 1e-9) * step, np.ceil(hi / step - 1e-9) * step
    return float(low), float(high), int(round((high - low) / step)) + 1


def picture_bounds(grid_points: np.ndarray, model_points: np.ndarray, margin: float = 0.25) -> list[float]:
    """(xmin, xmax, ymin, ymax, zmin, zmax) a picture frames: the grid's box widened by ``margin`` of
    its larger horizontal side, up to the height of the model within it."""
    g = np.asarray(grid_points, dtype=np.float64)
    lo, hi = g.min(axis=0), g.max(axis=0)
    pad = margin * max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2], 1e-3)
    lo, hi = lo - pad, hi + pad
    m = np.asarray(model_points, dtype=np.float64)
    near = m[np.all((m[:, :2] >= lo[:2]) & (m[:, :2] <= hi[:2]), axis=1)]
    if len(near):
        lo[2], hi[2] = min(lo[2], near[:, 2].min()), max(hi[2], near[:, 2].max())
    return [float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]), float(lo[2]), float(hi[2])]


def _bar_format(lo: float, hi: float) -> str:
    """Plain (not scientific) scalar-bar labels: ``%.0f`` for spans of 50 or more, else 1 or 2 decimals."""
    span = abs(hi - lo)
    return "%.0f" if span >= 50.0 else "%.1f" if span >= 5.0 else "%.2f"


#: Scalar bar titles of the pictures (units in brackets, as the render legend writes them).
ILLUMINANCE_TITLE = "Illuminance [lx]"
DF_TITLE = "Daylight factor (sky component) [%]"


def render_picture(path, scene, grid, values, *, title: str = ILLUMINANCE_TITLE, clim=None,
                   cmap: str = "viridis", window_size=(1200, 900), camera=None, fmt: str | None = None,
                   caption=()):
    """A PNG of the model (grey) with the grid's false-colour values and a scalar bar.

    VTK renders in a separate worker process: VTK's EGL render window terminates the shared EGL
    display when it closes (which would destroy the renderer's moderngl context in this
    process), and a GLX failure under an X display ends the process from inside Xlib. In the
    worker, VTK uses an EGL render window where its build has one (no display needed), else its
    default window (OSMesa, or an X display such as ``xvfb-run``).

    Parameters
    ----------
    path : str or Path
        The PNG file.
    scene, grid : Scene, SensorGrid
    values : array_like (N,)
        One value per sensor, in the unit named by ``title``.
    clim : (lo, hi), optional
        Colour range; default the values' range.
    cmap : str
        A matplotlib colour map name.
    fmt : str, optional
        printf format of the scalar bar's labels; default plain numbers by the range
        (``%.0f`` from a span of 50, else ``%.1f`` from 5, else ``%.2f``).
    camera : Camera, optional
        Default: the scene's camera (local frame).
    caption : sequence of str
        Lines of text in a band under the picture (``with_caption``): what it shows.

    Raises
    ------
    PictureError
        No off-screen OpenGL for VTK (the worker failed), or the render came back empty. CSV
        and VTK files are unaffected; nothing is written to ``path``.
    """
    import subprocess
    import tempfile
    from pathlib import Path

    values = _check_arrays(grid, {"values": values})["values"]
    lo, hi = (float(values.min()), float(values.max())) if clim is None else (float(clim[0]), float(clim[1]))
    if not hi > lo:
        lo, hi = lo - 0.5, hi + 0.5
    labels = 5
    if clim is None:   # the values' own range, widened to round labels
        lo, hi, labels = nice_bar_range(lo, hi)
    cam = camera or scene.camera
    corners, cells = _tile_arrays(grid)
    root = str(Path(__file__).resolve().parents[2])   # the folder holding the render package
    env = dict(os.environ)
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    with tempfile.TemporaryDirectory(prefix="skylight-picture-") as tmp:
        inputs, output = os.path.join(tmp, "in.npz"), os.path.join(tmp, "out.npy")
        np.savez(inputs, vertices=np.asarray(scene.vertices, np.float64), faces=np.asarray(scene.faces, np.int64),
                 tile_points=corners, tile_cells=cells, values=values, clim=np.array([lo, hi]),
                 camera=np.array([*cam.position, *cam.target, *cam.up, cam.fov_deg], np.float64),
                 window=np.array([int(window_size[0]), int(window_size[1])]), title=np.array(title),
                 cmap=np.array(cmap), fmt=np.array(fmt or _bar_format(lo, hi)), labels=np.array(labels))
        try:
            proc = subprocess.run(_picture_command(inputs, output), env=env, capture_output=True, text=True,
                                  timeout=PICTURE_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            raise PictureError(f"cannot render {path}: VTK's off-screen render took over {PICTURE_TIMEOUT_S:g} s; "
                               "CSV and VTK files are unaffected") from None
        except OSError as exc:
            raise PictureError(f"cannot render {path}: cannot start the picture worker ({exc})") from None
        if proc.returncode != 0 or not os.path.exists(output):
            lines = [ln for ln in (proc.stderr or "").splitlines() if ln.strip() and "WARN" not in ln]
            reason = lines[-1].strip() if lines else f"worker exit status {proc.returncode}"
            raise PictureError(
                f"cannot render {path}: no off-screen OpenGL for VTK ({reason}); run under xvfb-run or "
                "install an EGL/OSMesa build of VTK. CSV and VTK files are unaffected")
        image = np.load(output)
    image = np.ascontiguousarray(np.asarray(image, dtype=np.uint8))
    if image.ndim != 3 or image.size == 0 or np.all(image == image.reshape(-1, image.shape[-1])[0]):
        raise PictureError(f"cannot render {path}: off-screen rendering returned an empty image")
    caption = [str(line) for line in caption]
    rgb = image[..., :3]
    background = tuple(int(c) for c in rgb[0, 0])               # the picture's own background
    return write_png(path, with_caption(rgb, caption, background, font_size=max(12, rgb.shape[0] // 45)),
                     metadata={"skylight_picture": title, "skylight_caption": "\n".join(caption)})


def _picture_worker(inputs: str, output: str) -> int:
    """Render the picture described by ``inputs`` (.npz) with pyvista; save the RGB array to ``output``."""
    try:
        from vtkmodules import vtkRenderingOpenGL2

        if "VTK_DEFAULT_OPENGL_WINDOW" not in os.environ and hasattr(vtkRenderingOpenGL2, "vtkEGLRenderWindow"):
            os.environ["VTK_DEFAULT_OPENGL_WINDOW"] = "vtkEGLRenderWindow"
    except ImportError:  # pragma: no cover
        pass
    import pyvista as pv
    import vtk

    vtk.vtkObject.GlobalWarningDisplayOff()  # VTK's EGL build warns about a missing X display
    d = np.load(inputs)
    title, cmap = str(d["title"]), str(d["cmap"])
    fmt = str(d["fmt"]) if "fmt" in d.files else "%.0f"
    labels = int(d["labels"]) if "labels" in d.files else 5
    faces = d["faces"]
    model = pv.PolyData(d["vertices"], np.column_stack([np.full(len(faces), 3), faces]).ravel())
    tiles = pv.PolyData(d["tile_points"], d["tile_cells"])
    tiles.cell_data[title] = d["values"]
    cam = d["camera"]
    plotter = pv.Plotter(off_screen=True, window_size=tuple(int(x) for x in d["window"]))
    try:
        plotter.set_background("white")
        plotter.add_mesh(model, color="lightgrey", opacity=0.35, show_edges=False)
        plotter.add_mesh(tiles, scalars=title, cmap=cmap, clim=tuple(float(x) for x in d["clim"]), show_edges=False,
                         scalar_bar_args={"title": title.replace(" (", "\n("), "color": "black", "vertical": True,
                                          "fmt": fmt, "n_labels": labels,
                                          "position_x": 0.86, "position_y": 0.1})
        plotter.camera.position = tuple(cam[0:3])
        plotter.camera.focal_point = tuple(cam[3:6])
        plotter.camera.up = tuple(cam[6:9])
        plotter.camera.view_angle = float(cam[9])
        # the scene camera's direction, moved to frame the grid and the model around it (not the
        # whole ground plane)
        plotter.reset_camera(bounds=picture_bounds(tiles.points, model.points))
        plotter.camera.zoom(1.3)   # VTK fits the box's bounding sphere: room to spare
        plotter.reset_camera_clipping_range()
        image = plotter.screenshot(return_img=True)
    finally:
        plotter.close()
    np.save(output, np.asarray(image, dtype=np.uint8))
    return 0


if __name__ == "__main__":  # the picture worker: python -m render.analysis.results --picture-worker IN.npz OUT.npy
    if len(sys.argv) != 4 or sys.argv[1] != "--picture-worker":
        sys.exit("usage: python -m render.analysis.results --picture-worker IN.npz OUT.npy")
    sys.exit(_picture_worker(sys.argv[2], sys.argv[3]))
