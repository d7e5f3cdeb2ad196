"""Scene loaders: meshes and scene files read, validated and put in the local frame
(:class:`render.scene.model.Scene`; no GL here).

Inputs
------
- ``scene.toml``: names the mesh, its units and up axis, an optional site, a default camera and
  per-material reflectance (see :func:`load_scene`).
- A bare mesh path (OBJ, glTF/GLB, STL, PLY, Radiance ``.rad``) with ``up`` and ``units``
  arguments. glTF/GLB defaults to ``up="y"`` (the glTF specification says +Y is up), ``.rad`` to
  ``up="z"`` (Radiance's convention); every other format refuses to load without an explicit
  ``up``: the loader never guesses silently. ``units`` defaults to
  metres for every format (stated in the load report's notes).

Y-up inputs are rotated on load as glTF defines them: file +Y is up, file -Z is north, file +X
is east, i.e. ``(x, y, z)_file -> (x, -z, y)_local``.

OBJ files are read by a small reader in this module (faces, ``usemtl``/``o``/``g`` names,
negative indices), so that errors can name the line and material names survive without an
``.mtl`` file; glTF/GLB, STL and PLY are read through trimesh; Radiance scene files by
``render.scene.rad_reader`` (surfaces grouped by material; glass and light sources are openings).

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
import tomllib
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from render.scene.model import FILE_TO_LOCAL, UNITS, Camera, LoadReport, Scene, SceneError, Site, choose_origin
from render.scene.rad_reader import read_rad

#: Mesh formats the loader accepts.
MESH_SUFFIXES = (".obj", ".gltf", ".glb", ".stl", ".ply", ".rad")
#: Radiance scene files, several of which a scene.toml may list as one mesh (materials first).
RADIANCE_SUFFIXES = (".rad", ".mat")
#: Default reflectance of a material that scene.toml does not name [-].
DEFAULT_ALBEDO = 0.5

# --------------------------------------------------------------------------- mesh readers

def _read_obj(path: Path):
    """Read an OBJ: returns vertices (V,3) float64, faces (F,3) int64, face group names."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise SceneError(f"{path}: cannot read mesh file ({exc.strerror or exc})") from exc
    verts: list[tuple[float, float, float]] = []
    faces: list[tuple[int, int, int]] = []
    face_group: list[str] = []
    face_line: list[int] = []
    obj_name = "default"
    material: str | None = None
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        tag = parts[0]
        if tag == "v":
            if len(parts) < 4:
                raise SceneError(f"{path}:{lineno}: vertex needs 3 coordinates: {raw.strip()!r}")
            try:
                verts.append((float(parts[1]), float(parts[2]), float(parts[3])))
            except ValueError:
                raise SceneError(f"{path}:{lineno}: vertex coordinate is not a number: "
                                 f"{raw.strip()!r}") from None
        elif tag == "f":
            if len(parts) < 4:
                raise SceneError(f"{path}:{lineno}: face needs at least 3 vertices: "
                                 f"{raw.strip()!r}")
            idx = []
            for tok in parts[1:]:
                try:
                    i = int(tok.split("/", 1)[0])
                except ValueError:
                    raise SceneError(f"{path}:{lineno}: face index is not an integer: "
                                     f"{tok!r}") from None
                if i == 0:
                    raise SceneError(f"{path}:{lineno}: face index 0 is out of range "
                                     "(OBJ indices start at 1)")
                # negative indices are relative to the vertices read so far
                idx.append(i - 1 if i > 0 else len(verts) + i)
            for k in range(1, len(idx) - 1):  # fan triangulation of polygons
                faces.append((idx[0], idx[k], idx[k + 1]))
                face_group.append(material or obj_name)
                face_line.append(lineno)
        elif tag in ("o", "g"):
            obj_name = " ".join(parts[1:]) or "default"
        elif tag == "usemtl":
            material = " ".join(parts[1:]) or None
    v = np.array(verts, dtype=np.float64).reshape(-1, 3)
    f = np.array(faces, dtype=np.int64).reshape(-1, 3)
    bad = np.nonzero(((f < 0) | (f >= len(v))).any(axis=1))[0]
    if bad.size:
        k = bad[0]
        raise SceneError(f"{path}:{face_line[k]}: face index out of range (the file has "
                         f"{len(v)} vertices); {bad.size} face(s) affected")
    return v, f, face_group


def _read_trimesh(path: Path):
    """Read glTF/GLB/STL/PLY through trimesh: vertices, faces, per-face group names."""
    import trimesh

    if path.suffix.lower() == ".gltf":
        # trimesh reads a glTF whose JSON does not parse as a file name ("FileNotFoundError: …").
        import json

        try:
            json.loads(path.read_text(encoding="utf-8"))
        except (ValueError, OSError) as exc:
            raise SceneError(f"{path}: cannot read mesh file (not valid glTF JSON: {exc})") from exc
    try:
        loaded = trimesh.load(str(path), force="scene", process=False)
    except Exception as exc:  # trimesh raises many types for a bad file
        raise SceneError(f"{path}: cannot read mesh file ({type(exc).__name__}: {exc})") from exc
    vs, fs, groups = [], [], []
    n = 0
    for node in loaded.graph.nodes_geometry:
        transform, geom_name = loaded.graph[node]
        geom = loaded.geometry[geom_name]
        if not hasattr(geom, "faces") or len(geom.faces) == 0:
            continue
        v = np.asarray(geom.vertices, dtype=np.float64)
        v = v @ np.asarray(transform[:3, :3], dtype=np.float64).T + transform[:3, 3]
        f = np.asarray(geom.faces, dtype=np.int64)
        mat = getattr(getattr(geom, "visual", None), "material", None)
        name = getattr(mat, "name", None) or geom_name
        vs.append(v)
        fs.append(f + n)
        groups.extend([str(name)] * len(f))
        n += len(v)
    if not vs:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), []
    return np.concatenate(vs), np.concatenate(fs), groups


def _read_mesh(paths: list[Path]) -> tuple[np.ndarray, np.ndarray, list[str], dict[str, float], list[str]]:
    """Vertices, faces, per-face group names, reflectance per group read from the file, and the
    reader's notes, of one mesh file or of Radiance files read as one (materials first)."""
    for path in paths:
        if not path.exists():
            raise SceneError(f"{path}: mesh file not found")
        if not path.is_file():
            raise SceneError(f"{path}: not a file")
    suffixes = [path.suffix.lower() for path in paths]
    if len(paths) > 1 and not set(suffixes) <= set(RADIANCE_SUFFIXES):
        raise SceneError(f"{', '.join(map(str, paths))}: only Radiance files ({', '.join(RADIANCE_SUFFIXES)}) "
                         "are read several as one")
    path, suffix = paths[-1], suffixes[-1]
    if suffix not in MESH_SUFFIXES + RADIANCE_SUFFIXES:
        raise SceneError(f"{path}: unsupported mesh format {suffix!r} "
                         f"(supported: {', '.join(MESH_SUFFIXES)})")
    if suffix in RADIANCE_SUFFIXES:
        rad = read_rad(paths)
        return rad.vertices, rad.faces, rad.groups, rad.reflectance, rad.notes
    return (*(_read_obj(path) if suffix == ".obj" else _read_trimesh(path)), {}, [])


# --------------------------------------------------------------------------- validation


def _orient_faces(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, int, np.ndarray]:
    """Make winding consistent per edge-connected component; orient closed components outward.

    Returns the new faces, the number of faces flipped relative to the input, and per face
    whether its component is closed (every edge shared by exactly two of its faces).
    """
    nf = len(faces)
    # directed edges (a->b) of each face, keyed by the undirected edge
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    fid = np.tile(np.arange(nf), 3)
    lo, hi = e.min(axis=1), e.max(axis=1)
    forward = e[:, 0] < e[:, 1]
    key = lo.astype(np.int64) * (int(e.max()) + 1) + hi
    order = np.argsort(key, kind="stable")
    ks = key[order]
    uniq, start, counts = np.unique(ks, return_index=True, return_counts=True)
    # (edges used by more than two faces, e.g. where boxes touch, join no faces)
    # manifold edges: exactly two faces. Pair them up.
    two = counts == 2
    i0 = order[start[two]]
    i1 = order[start[two] + 1]
    f0, f1 = fid[i0], fid[i1]
    same_dir = forward[i0] == forward[i1]  # consistent neighbours traverse the edge oppositely
    ok = f0 != f1
    f0, f1, same_dir = f0[ok], f1[ok], same_dir[ok]
    if len(f0):
        adj = coo_matrix((np.ones(len(f0)), (f0, f1)), shape=(nf, nf)).tocsr()
    else:
        adj = coo_matrix((nf, nf)).tocsr()
    ncomp, labels = connected_components(adj, directed=False)
    # orientation parity without a Python traversal: node f = face f as given, node nf + f =
    # face f flipped; a consistent neighbour pair joins (f0, s) with (f1, s), an inconsistent
    # one (f0, s) with (f1, not s). Face b needs a flip iff its flipped node shares the
    # component of its component's seed face.
    s_ = same_dir.astype(np.int64)
    rows = np.concatenate([f0, f0 + nf])
    cols = np.concatenate([f1 + nf * s_, f1 + nf * (1 - s_)])
    adj2 = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(2 * nf, 2 * nf)).tocsr()
    _, lab2 = connected_components(adj2, directed=False)
    seed = np.full(ncomp, nf, dtype=np.int64)
    np.minimum.at(seed, labels, np.arange(nf))
    flip = lab2[nf + np.arange(nf)] == lab2[seed[labels]]
    flip &= lab2[:nf] != lab2[nf:]  # non-orientable pieces are left as they are
    new = faces.copy()
    new[flip] = new[flip][:, ::-1]
    # keep the majority's orientation of each component before the outward test
    nflip = np.bincount(labels, weights=flip, minlength=ncomp)
    size = np.bincount(labels, minlength=ncomp)
    invert = (2 * nflip > size)[labels]
    new[invert] = new[invert][:, ::-1]
    flip ^= invert
    # a component is closed when each of its edges is used by exactly two of its faces
    edge_id = np.empty(len(e), dtype=np.int64)
    edge_id[order] = np.repeat(np.arange(len(uniq)), counts)
    ck, ccount = np.unique(labels[fid].astype(np.int64) * len(uniq) + edge_id,
                           return_counts=True)
    closed = np.ones(ncomp, dtype=bool)
    closed[np.unique(ck[ccount != 2] // len(uniq))] = False
    closed[np.unique(labels[lab2[:nf] == lab2[nf:]])] = False   # non-orientable: no outside to keep
    # closed components: signed volume must be positive (outward normals)
    if closed.any():
        tri = vertices[new]
        centre = np.zeros((ncomp, 3))
        np.add.at(centre, labels, tri.mean(axis=1))
        centre /= size[:, None]
        t = tri - centre[labels][:, None, :]
        vol6 = np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2]))
        comp_vol = np.bincount(labels, weights=vol6, minlength=ncomp)
        inward = closed & (comp_vol < 0)
        sel = inward[labels]
        new[sel] = new[sel][:, ::-1]
        flip[sel] = ~flip[sel]
    return new, int(flip.sum()), closed[labels]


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


def _build(name: str, source: Path, world_file: np.ndarray, faces: np.ndarray,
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

    used = np.unique(faces)   # vertices used by faces only
    notes.extend(_file_notes(world_file[used], unit_scale, mesh_format.lower(), units_defaulted))
    # units and axes, in float64, then the local origin (before any float32 use)
    world = (world_file * unit_scale) @ FILE_TO_LOCAL[up_axis].T
    origin = choose_origin(world[used])
    local = world - origin

    # merge exact duplicates (in the local frame, float64)
    uniq, inverse = np.unique(local[used], axis=0, return_inverse=True)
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
    used = np.unique(faces)
    remap = np.full(len(local), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    local = local[used]
    faces = remap[faces]

    faces, n_fixed, face_closed = _orient_faces(local, faces)
    if n_fixed:
        notes.append(f"flipped {n_fixed} face(s) to make normals consistent / outward")
    if np.any(origin != 0):
        notes.append(f"large coordinates: local origin {origin.tolist()} m "
                     "(world = local + origin)")

    tri = local[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)

    names = tuple(dict.fromkeys(str(g) for g in groups_arr))
    index = {m: i for i, m in enumerate(names)}
    face_material = np.array([index[str(g)] for g in groups_arr], dtype=np.int32)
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
    camera = _camera_from_spec(proto, camera_spec, where) if camera_spec is not None \
        else _default_camera(proto.bounds)
    return replace(proto, camera=camera)


def _default_camera(bounds: np.ndarray) -> Camera:
    """A view of the bounds from the south-east, above, 50° vertical field of view."""
    centre = bounds.mean(axis=0)
    radius = max(0.5 * float(np.linalg.norm(bounds[1] - bounds[0])), 1.0)
    direction = np.array([1.0, -1.0, 0.8])
    direction /= np.linalg.norm(direction)
    dist = radius / math.sin(math.radians(25.0))
    return Camera(centre + dist * direction, centre, np.array([0.0, 0.0, 1.0]), 50.0)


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
    fov = _number(spec.get("fov_deg", 50.0), where, "camera.fov_deg")
    if not 1.0 <= fov <= 170.0:
        raise SceneError(f"{where}: camera.fov_deg must be in [1, 170] °, got {fov}")
    return Camera(pos, tgt, up, fov)


def _number(value, where: str, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SceneError(f"{where}: {key} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise SceneError(f"{where}: {key} must be finite, got {value!r}")
    return float(value)


def _check_units(units: str | None, where: str, key: str = "units") -> float:
    if units not in UNITS:
        raise SceneError(f"{where}: unknown {key} {units!r} (expected one of: {', '.join(UNITS)})")
    return UNITS[units]


def _check_up(up: str | None, where: str, key: str = "up") -> str:
    if not isinstance(up, str) or up.lower() not in FILE_TO_LOCAL:
        raise SceneError(f"{where}: unknown {key} {up!r} (expected 'z' or 'y')")
    return up.lower()


# --------------------------------------------------------------------------- public loaders

def load_scene(path, up: str | None = None, units: str | None = None) -> Scene:
    """Load a scene file (``scene.toml``), a folder holding one, or a bare mesh.

    Parameters
    ----------
    path : str or Path
        ``scene.toml``, a folder with a ``scene.toml``, or a mesh (.obj, .gltf, .glb, .stl, .ply).
    up : {'z', 'y'}, optional
        Up axis of a bare mesh (the CLI's ``--up``). Required except for glTF/GLB (default 'y').
        For a scene file it overrides ``mesh.up``.
    units : {'m', 'cm', 'mm', 'ft', 'in'}, optional
        Units of a bare mesh (the CLI's ``--units``); default metres. For a scene file it
        overrides ``mesh.units``.

    Returns
    -------
    Scene

    Raises
    ------
    SceneError
        Missing or unreadable file, bad TOML, missing or bad keys, bad mesh; the message names
        the file and the key or problem.

    Notes
    -----
    scene.toml layout (coordinates in the mesh's own units and axes, like probe files)::

        name = "courtyard"                 # optional, default: folder name
        [mesh]
        path = "courtyard.obj"             # relative to the scene file; Radiance files may be
                                           # listed, materials first: ["m.mat", "model.rad"]
        units = "m"                        # m, cm, mm, ft, in
        up = "z"                           # z or y
        [site]                             # optional
        latitude = 51.5                    # [°] north positive
        longitude = -0.13                  # [°] east positive
        elevation = 11.0                   # [m], optional (default 0)
        timezone = "Europe/London"
        [camera]                           # optional (default: from the south-east, above)
        position = [40.0, -40.0, 30.0]
        target = [0.0, 0.0, 5.0]
        up = [0.0, 0.0, 1.0]               # optional
        fov_deg = 50.0                     # optional
        [materials]                        # optional; reflectance 0..1 per material name
        default = 0.5
        ground = 0.2
        walls = { reflectance = 0.5 }
    """
    p = Path(path)
    if p.is_dir():
        p = p / "scene.toml"
    if p.suffix.lower() == ".toml":
        return _load_scene_toml(p, up, units)
    where = str(p)
    suffix = p.suffix.lower()
    notes: list[str] = []
    if not p.exists():  # a missing file is reported as such, before any complaint about --up
        if not suffix:
            raise SceneError(f"{where}: no such scene folder or file")
        raise SceneError(f"{where}: mesh file not found")
    if up is None:
        if suffix in (".gltf", ".glb"):
            up = "y"
            notes.append("up axis y (glTF default)")
        elif suffix == ".rad":
            up = "z"
            notes.append("up axis z (Radiance's convention)")
        else:
            raise SceneError(f"{where}: the up axis of a bare {suffix or 'mesh'} file is not "
                             "known; give --up z or --up y (in Python: up='z' or 'y'), or use a "
                             "scene.toml with mesh.up; the loader never guesses")
    up_axis = _check_up(up, where, "up axis")
    units_defaulted = units is None
    if units_defaulted:
        units = "m"
        notes.append("units m (default for a bare mesh)")
    scale = _check_units(units, where)
    v, f, g, reflectance, file_notes = _read_mesh([p])
    return _build(p.stem, p, v, f, g, unit_scale=scale, up_axis=up_axis,
                  albedo_by_material=reflectance, default_albedo=DEFAULT_ALBEDO, site=None,
                  camera_spec=None, notes=notes + file_notes, where=where, mesh_format=suffix, units_defaulted=units_defaulted)


def _load_scene_toml(p: Path, up: str | None, units: str | None) -> Scene:
    where = str(p)
    if not p.exists():
        raise SceneError(f"{where}: scene file not found")
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise SceneError(f"{where}: cannot read scene file ({exc})") from exc
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SceneError(f"{where}: invalid TOML ({exc})") from exc
    mesh = data.get("mesh")
    if not isinstance(mesh, dict):
        raise SceneError(f"{where}: missing table [mesh]")
    for key in ("path", "units", "up"):
        if key not in mesh and not (key == "units" and units) and not (key == "up" and up):
            raise SceneError(f"{where}: missing key mesh.{key}")
    listed = mesh["path"] if isinstance(mesh["path"], list) else [mesh["path"]]
    if not listed or not all(isinstance(item, str) for item in listed):
        raise SceneError(f"{where}: mesh.path must be a string (or a list of Radiance files, materials first)")
    up_axis = _check_up(up if up is not None else mesh["up"], where, "mesh.up")
    scale = _check_units(units if units is not None else mesh["units"], where, "mesh.units")
    name = data.get("name", p.parent.name)
    if not isinstance(name, str):
        raise SceneError(f"{where}: name must be a string")

    site = None
    if "site" in data:
        s = data["site"]
        if not isinstance(s, dict):
            raise SceneError(f"{where}: [site] must be a table")
        for key in ("latitude", "longitude", "timezone"):
            if key not in s:
                raise SceneError(f"{where}: missing key site.{key}")
        lat = _number(s["latitude"], where, "site.latitude")
        lon = _number(s["longitude"], where, "site.longitude")
        elev = _number(s.get("elevation", 0.0), where, "site.elevation")
        if not -90.0 <= lat <= 90.0:
            raise SceneError(f"{where}: site.latitude must be in [-90, 90] °, got {lat}")
        if not -180.0 <= lon <= 180.0:
            raise SceneError(f"{where}: site.longitude must be in [-180, 180] °, got {lon}")
        tz = s["timezone"]
        if not isinstance(tz, str) or not tz:
            raise SceneError(f"{where}: site.timezone must be a time zone name, got {tz!r}")
        try:
            from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

            ZoneInfo(tz)
        except ZoneInfoNotFoundError:
            raise SceneError(f"{where}: site.timezone {tz!r} is not a known time zone") from None
        except (ImportError, ValueError):
            pass
        site = Site(lat, lon, elev, tz)

    mats = data.get("materials", {})
    if not isinstance(mats, dict):
        raise SceneError(f"{where}: [materials] must be a table")
    albedo: dict[str, float] = {}
    for mname, val in mats.items():
        key = f"materials.{mname}"
        if isinstance(val, dict):
            if "reflectance" not in val:
                raise SceneError(f"{where}: missing key {key}.reflectance")
            val = val["reflectance"]
            key += ".reflectance"
        r = _number(val, where, key)
        if not 0.0 <= r <= 1.0:
            raise SceneError(f"{where}: {key} must be in [0, 1], got {r}")
        albedo[mname] = r
    default = albedo.get("default", DEFAULT_ALBEDO)

    cam = data.get("camera")
    if cam is not None and not isinstance(cam, dict):
        raise SceneError(f"{where}: [camera] must be a table")

    mesh_paths = [Path(item) if Path(item).is_absolute() else (p.parent / item).resolve() for item in listed]
    mesh_path = mesh_paths[-1]
    try:
        v, f, g, reflectance, file_notes = _read_mesh(mesh_paths)
    except SceneError as exc:
        raise SceneError(f"{where}: mesh.path: {exc}") from exc
    return _build(name, p, v, f, g, unit_scale=scale, up_axis=up_axis,
                  albedo_by_material={**reflectance, **albedo}, default_albedo=default, site=site,
                  camera_spec=cam, notes=file_notes, where=f"{where} (mesh {mesh_path.name})", mesh_format=mesh_path.suffix)


def scene_from_arrays(vertices, faces, name: str = "arrays", albedo=0.5, *,
                      materials=None, material_names=None, units: str = "m", up: str = "z",
                      site: Site | None = None, camera: Camera | None = None) -> Scene:
    """Build a Scene from arrays, validated like a loaded mesh.

    Parameters
    ----------
    vertices : array_like (V, 3)
        Vertex positions in file coordinates [units], axes per ``up``.
    faces : array_like (F, 3)
        Triangle vertex indices (0-based).
    name : str
        Scene name.
    albedo : float or dict
        One reflectance [-] for every face, or a mapping material name -> reflectance.
    materials : array_like (F,) of int, optional
        Material index of each face into ``material_names``.
    material_names : sequence of str, optional
        Names for ``materials`` (default ``material0``, ``material1``, ...).
    units : str
        File units (m, cm, mm, ft, in).
    up : {'z', 'y'}
        Up axis of ``vertices``.
    site : Site, optional
    camera : Camera, optional
        Default camera in the local frame; default: from the south-east, above.

    Returns
    -------
    Scene
    """
    where = f"<{name}>"
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise SceneError(f"{where}: vertices must have shape (V, 3), got {v.shape}")
    f = np.asarray(faces)
    if f.size and not np.issubdtype(f.dtype, np.integer):
        raise SceneError(f"{where}: face indices must be integers, got {f.dtype}")
    f = f.astype(np.int64).reshape(-1, 3) if f.size else np.zeros((0, 3), dtype=np.int64)
    if materials is None:
        groups = ["default"] * len(f)
    else:
        m = np.asarray(materials, dtype=np.int64).reshape(-1)
        if len(m) != len(f):
            raise SceneError(f"{where}: materials must have one entry per face")
        nm = list(material_names) if material_names is not None else \
            [f"material{i}" for i in range(int(m.max()) + 1 if len(m) else 0)]
        if len(m) and (m.min() < 0 or m.max() >= len(nm)):
            raise SceneError(f"{where}: material index out of range")
        groups = [nm[i] for i in m]
    if isinstance(albedo, dict):
        amap, default = dict(albedo), float(albedo.get("default", DEFAULT_ALBEDO))
    else:
        amap, default = {}, float(albedo)
    for k, r in list(amap.items()) + [("default", default)]:
        if not 0.0 <= r <= 1.0:
            raise SceneError(f"{where}: albedo {k} must be in [0, 1], got {r}")
    scene = _build(name, Path(where), v, f, groups, unit_scale=_check_units(units, where),
                   up_axis=_check_up(up, where), albedo_by_material=amap,
                   default_albedo=default, site=site, camera_spec=None, notes=[], where=where)
    return replace(scene, camera=camera) if camera is not None else scene
