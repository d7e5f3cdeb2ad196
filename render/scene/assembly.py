"""A Scene assembled from raw mesh arrays (no GL): validated, put in the local frame, its materials
and reflectance indexed, its camera placed; and the notes on what the file may have got wrong.

Validation, in order: finite vertices; face indices in range; exact duplicate vertices merged
(counted); zero-area faces dropped (counted; a mesh left with no face is refused); winding made
consistent across each edge-connected component and closed components oriented outward
(counted as ``normals_fixed``). Open surfaces keep their orientation (the majority's, within a
component): the renderer treats them as two-sided receivers. Faces are joined only across edges
used by exactly two faces; where solids touch (an edge used by four faces) the pieces count as
open surfaces and keep their orientation, which does not change shadows.
"""
from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from render.scene.face_winding import orient_faces
from render.scene.model import FILE_TO_LOCAL, Camera, LoadReport, Scene, SceneError, Site, choose_origin
from render.scene.views import framed_bounds, framing_camera
from render.stages import stage

#: A bare mesh wider than this [m] in the default units gets a note: a model in millimetres read
#: as metres is 1000× too big (a 160 m block becomes 160 km).
UNITS_NOTE_EXTENT_M = 20_000.0

#: Coarsest float32 coordinate step [m] a model's vertices may have without a note.
FLOAT32_NOTE_M = 1e-3
#: Formats whose vertex positions are always float32 (glTF 2.0 accessors of POSITION).
FLOAT32_FORMATS = (".gltf", ".glb")


def float32_precision(vertices: np.ndarray) -> float:
    """The float32 step at the largest coordinate [file units] where every coordinate is a float32
    value (what the file held), else 0: the resolution the file's own format left the model."""
    v = np.asarray(vertices, dtype=np.float64)
    if not v.size or not np.array_equal(v.astype(np.float32).astype(np.float64), v):
        return 0.0
    return float(np.spacing(np.float32(np.abs(v).max())))


def _file_notes(used_file: np.ndarray, unit_scale: float, mesh_format: str, units_defaulted: bool) -> list[str]:
    """What the file itself may have got wrong, from the vertices faces use [file units]: a model
    kilometres wide in default metres (one in mm or cm), float32 positions far from the origin."""
    notes = []
    extent = float((used_file.max(axis=0) - used_file.min(axis=0)).max())
    if units_defaulted and extent > UNITS_NOTE_EXTENT_M:
        notes.append(f"the model spans {extent / 1000.0:.4g} km in metres (the default units): if its file is "
                     "in mm or cm, give its units (--units, or mesh.units in a scene.toml)")
    precision = float32_precision(used_file) * unit_scale if mesh_format in FLOAT32_FORMATS else 0.0
    if precision > FLOAT32_NOTE_M:
        notes.append(f"every vertex, up to {np.abs(used_file).max() * unit_scale:.6g} m from the file's origin, is a "
                     f"float32 value, which steps by {precision:.3g} m there: if the {mesh_format} file stores them so "
                     "(not placed by a node translation), detail finer than that was lost in it; store the model "
                     "near the origin and georeference it with a node translation (double precision), or write "
                     "it as OBJ")
    return notes


@stage("load: check and assemble")
def unique_rows(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.unique(rows, axis=0, return_inverse=True)`` (the same rows, order and inverse) by one
    lexicographic sort of the columns: several times faster for a million vertices."""
    rows = np.asarray(rows)
    if len(rows) == 0:
        return rows.copy(), np.zeros(0, dtype=np.int64)
    order = np.lexsort(rows.T[::-1])
    ordered = rows[order]
    new = np.ones(len(rows), dtype=bool)
    new[1:] = (ordered[1:] != ordered[:-1]).any(axis=1)
    inverse = np.empty(len(rows), dtype=np.int64)
    inverse[order] = np.cumsum(new) - 1
    return ordered[new], inverse


def used_vertices(faces: np.ndarray, vertex_count: int) -> np.ndarray:
    """The sorted indices of the vertices some face uses (``np.unique(faces)`` by counting)."""
    return np.flatnonzero(np.bincount(np.asarray(faces).reshape(-1), minlength=vertex_count))


def first_seen_codes(values) -> tuple[tuple[str, ...], np.ndarray]:
    """The distinct names of ``values`` in the order they first appear, and each value's index
    among them (int32), in one pass (a dict: no fixed-width copy of long names)."""
    index: dict[str, int] = {}
    codes = np.fromiter((index.setdefault(str(v), len(index)) for v in values), dtype=np.int32, count=len(values))
    return tuple(index), codes


def build_scene(name: str, source: Path, world_file: np.ndarray, faces: np.ndarray,
           groups: list[str], *, unit_scale: float, up_axis: str,
           albedo_by_material: dict[str, float], default_albedo: float,
           site: Site | None, camera_spec: dict | None, notes: list[str],
           where: str, mesh_format: str = "", units_defaulted: bool = False) -> Scene:
    """Validate raw mesh arrays (file units, file frame) and assemble a Scene; ``mesh_format``: the
    mesh file's suffix; ``units_defaulted``: the units were not given (metres taken)."""
    if len(world_file) == 0 or len(faces) == 0:
        raise SceneError(f"{where}: mesh is empty (no vertices or no faces)")
    bad_v = ~np.isfinite(world_file).all(axis=1)
    if bad_v.any():
        k = int(np.nonzero(bad_v)[0][0])
        raise SceneError(f"{where}: {int(bad_v.sum())} vertex/vertices with NaN or infinite "
                         f"coordinates (first: vertex {k + 1})")
    faces = np.asarray(faces, dtype=np.int64)
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise SceneError(f"{where}: faces must be triangles, shape (F, 3), got {faces.shape}")
    bad_f = ((faces < 0) | (faces >= len(world_file))).any(axis=1)
    if bad_f.any():
        raise SceneError(f"{where}: {int(bad_f.sum())} face(s) with vertex indices out of range "
                         f"(the mesh has {len(world_file)} vertices; first bad face "
                         f"{int(np.nonzero(bad_f)[0][0]) + 1})")

    used = used_vertices(faces, len(world_file))   # vertices used by faces only
    notes.extend(_file_notes(world_file[used], unit_scale, mesh_format.lower(), units_defaulted))
    # units and axes, in float64, then the local origin (before any float32 use)
    world = (world_file * unit_scale) @ FILE_TO_LOCAL[up_axis].T
    origin = choose_origin(world[used])
    local = world - origin

    # merge exact duplicates (in the local frame, float64)
    uniq, inverse = unique_rows(local[used])
    remap = np.full(len(local), -1, dtype=np.int64)
    remap[used] = inverse.reshape(-1)
    dup_merged = int(len(used) - len(uniq))
    faces = remap[faces]
    local = uniq

    # zero-area faces
    tri = local[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area2 = np.linalg.norm(cross, axis=1)
    extent = float(np.max(local.max(axis=0) - local.min(axis=0)))
    tol = 1e-12 * max(extent, 1e-9) ** 2
    degenerate = (area2 <= tol) | (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) \
        | (faces[:, 0] == faces[:, 2])
    n_zero = int(degenerate.sum())
    if n_zero == len(faces):
        raise SceneError(f"{where}: no valid face left: all {n_zero} faces have zero area")
    keep = ~degenerate
    faces = faces[keep]
    groups_arr = np.asarray(groups, dtype=object)[keep] if len(groups) else \
        np.array(["default"] * len(faces), dtype=object)
    if n_zero:
        notes.append(f"dropped {n_zero} zero-area face(s)")
    # drop vertices no longer referenced
    used = used_vertices(faces, len(local))
    remap = np.full(len(local), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    local = local[used]
    faces = remap[faces]

    faces, n_fixed, face_closed = orient_faces(local, faces)
    if n_fixed:
        notes.append(f"flipped {n_fixed} face(s) to make normals consistent / outward")
    if np.any(origin != 0):
        notes.append(f"large coordinates: local origin {origin.tolist()} m "
                     "(world = local + origin)")

    tri = local[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)

    names, face_material = first_seen_codes(groups_arr)
    mat_albedo = np.array([albedo_by_material.get(m, default_albedo) for m in names],
                          dtype=np.float32)
    unknown = sorted(set(albedo_by_material) - set(names) - {"default"})
    if unknown:
        notes.append(f"materials named in the scene file but not in the mesh: {', '.join(unknown)}")
    face_albedo = mat_albedo[face_material]

    proto = Scene(name=name, source=source, vertices=local, faces=faces.astype(np.int32),
                  face_normals=n, face_albedo=face_albedo, face_material=face_material,
                  material_names=names, origin=origin, unit_scale=float(unit_scale),
                  up_axis=up_axis, site=site,
                  camera=Camera(np.zeros(3), np.zeros(3), np.array([0.0, 0.0, 1.0]), 50.0),
                  report=LoadReport(n_zero, n_fixed, dup_merged, tuple(notes)), face_closed=face_closed)
    # The default view frames the buildings (their walls), not a terrain round them.
    camera = _camera_from_spec(proto, camera_spec, where) if camera_spec is not None \
        else framing_camera(framed_bounds(local, faces, n))
    return replace(proto, camera=camera)


def _vec3(value, where: str, key: str) -> np.ndarray:
    try:
        v = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise SceneError(f"{where}: [{key}] must be 3 numbers, got {value!r}") from None
    if v.shape != (3,) or not np.isfinite(v).all():
        raise SceneError(f"{where}: [{key}] must be 3 finite numbers, got {value!r}")
    return v


def _camera_from_spec(scene: Scene, spec: dict, where: str) -> Camera:
    """Camera from scene.toml ([camera] position/target/up in scene coordinates, fov_deg)."""
    for key in ("position", "target"):
        if key not in spec:
            raise SceneError(f"{where}: missing key camera.{key}")
    pos = scene.points_to_local(_vec3(spec["position"], where, "camera.position"))
    tgt = scene.points_to_local(_vec3(spec["target"], where, "camera.target"))
    if np.allclose(pos, tgt):
        raise SceneError(f"{where}: camera.position and camera.target coincide")
    up_file = spec.get("up")
    if up_file is None:
        up = np.array([0.0, 0.0, 1.0])
    else:
        u = _vec3(up_file, where, "camera.up")
        if np.linalg.norm(u) == 0:
            raise SceneError(f"{where}: camera.up must not be zero")
        up = scene.directions_to_local(u)
    fov = config_number(spec.get("fov_deg", 50.0), where, "camera.fov_deg")
    if not 1.0 <= fov <= 170.0:
        raise SceneError(f"{where}: camera.fov_deg must be in [1, 170] °, got {fov}")
    return Camera(pos, tgt, up, fov)


def config_number(value, where: str, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SceneError(f"{where}: {key} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise SceneError(f"{where}: {key} must be finite, got {value!r}")
    return float(value)
