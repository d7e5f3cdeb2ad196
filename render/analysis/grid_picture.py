"""The off-screen 3D picture of a sensor grid's values, and its worker process.

A PNG of the model in grey and the grid as false-colour tiles with a scalar bar, from the
scene's camera, rendered off screen by pyvista/VTK in a worker process (VTK's EGL window
terminates the shared EGL display on close, which would kill the renderer's context here),
through an EGL render window where VTK's build has one (no X display needed), else VTK's
default window (OSMesa, or an X display such as ``xvfb-run``). Without a usable off-screen
OpenGL it raises :class:`PictureError`; the CSV and VTK writers (:mod:`render.analysis.grid_files`)
need no GL.
It is written through :func:`render.output.image_files.write_png` (atomically: a failure leaves
nothing half-written).
"""
from __future__ import annotations

import os
import sys

import numpy as np

from render.analysis.grid_files import check_grid_arrays
from render.output.atomic_files import ExportError
from render.output.caption import with_caption
from render.output.image_files import write_png

__all__ = [
    "PictureError",
    "render_picture",
    "ILLUMINANCE_TITLE",
    "DF_TITLE",
]


class PictureError(ExportError):
    """The 3D picture could not be rendered (no off-screen OpenGL for VTK)."""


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
    return [sys.executable, "-m", "render.analysis.grid_picture", "--picture-worker", inputs, output]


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


def scalar_bar_format(lo: float, hi: float) -> str:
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

    values = check_grid_arrays(grid, {"values": values})["values"]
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
                 cmap=np.array(cmap), fmt=np.array(fmt or scalar_bar_format(lo, hi)), labels=np.array(labels))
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


# The picture worker: python -m render.analysis.grid_picture --picture-worker IN.npz OUT.npy
if __name__ == "__main__":
    if len(sys.argv) != 4 or sys.argv[1] != "--picture-worker":
        sys.exit("usage: python -m render.analysis.grid_picture --picture-worker IN.npz OUT.npy")
    sys.exit(_picture_worker(sys.argv[2], sys.argv[3]))
