"""Result files of a sensor grid (no GL): CSV and VTK of the sensors and their values, and VTK of
the model's surfaces with illuminance at each triangle corner.

Files
-----
- CSV: one row per sensor, ``x,y,z,nx,ny,nz`` in the scene's file coordinates (as ``skylight
  probe`` reads and writes them, so a grid CSV can be fed back as probe points), then the values.
- VTK (``.vtp`` XML or ``.vtk`` legacy, chosen by the suffix): a pyvista ``PolyData`` of the
  sensors (one vertex cell per sensor) with the values as point data, in the **world frame**
  (metres, +X east, +Y north, +Z up; local + origin, float64). Field data ``origin`` holds the
  scene's local origin [m].
- Surface VTK (optional): the model's triangles, unshared, with illuminance at each corner.

Every file is written through :func:`render.output.atomic_files.atomic_path`: a failure leaves nothing
half-written.
"""
from __future__ import annotations

import numpy as np

from render.output.atomic_files import ExportError, atomic_path
from render.output.csv_files import write_csv
from sky_models.errors import InputError

__all__ = [
    "grid_polydata",
    "write_grid_csv",
    "write_grid_vtk",
    "surface_samples",
    "surface_polydata",
    "write_surface_vtk",
]


def check_grid_arrays(grid, arrays: dict) -> dict[str, np.ndarray]:
    out = {}
    for name, values in arrays.items():
        v = np.asarray(values, dtype=np.float64).ravel()
        if v.shape != (len(grid.points),):
            raise InputError(f"array {name!r} has {v.size} values for {len(grid.points)} sensors")
        out[str(name)] = v
    return out


def write_grid_csv(path, scene, grid, arrays: dict):
    """CSV: ``x,y,z,nx,ny,nz`` (scene file coordinates) then one column per array."""
    arrays = check_grid_arrays(grid, arrays)
    pts = scene.points_from_local(grid.points)
    # directions: rotate back to the file frame (no translation or scaling)
    nrm = scene.points_from_local(grid.normals + 0.0) - scene.points_from_local(np.zeros((1, 3)))
    nrm = nrm / np.linalg.norm(nrm, axis=1, keepdims=True)
    rows = np.column_stack([pts, nrm, *arrays.values()]) if arrays else np.column_stack([pts, nrm])
    return write_csv(path, ["x", "y", "z", "nx", "ny", "nz", *arrays.keys()], rows, float_format="%.6f")


def grid_polydata(scene, grid, arrays: dict):
    """pyvista PolyData of the sensors in the world frame with the arrays as point data."""
    import pyvista as pv

    arrays = check_grid_arrays(grid, arrays)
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
