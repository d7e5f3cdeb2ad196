"""Mesh files read as raw arrays (no GL): vertices and faces in the file's units and frame, a group
name per face, and what the file itself says of its materials' reflectance.

OBJ files are read by a small reader here (faces, ``usemtl``/``o``/``g`` names,
negative indices), so that errors can name the line and material names survive without an
``.mtl`` file; glTF/GLB, STL and PLY are read through trimesh; Radiance scene files by
``render.scene.rad_reader`` (surfaces grouped by material; glass and light sources are openings).
Validation and the local frame come after, in :mod:`render.scene.assembly`.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from render.scene.model import SceneError
from render.scene.rad_reader import is_radiance_text, read_rad
from render.scene.rad_tessellation import CHORDAL_ERROR_M
from render.stages import stage

#: Mesh formats the loader accepts.
MESH_SUFFIXES = (".obj", ".gltf", ".glb", ".stl", ".ply", ".rad")
#: Radiance scene files, several of which a scene.toml may list as one mesh (materials first).
RADIANCE_SUFFIXES = (".rad", ".mat")


def _read_obj(path: Path):
    """Read an OBJ: returns vertices (V,3) float64, faces (F,3) int64, face group names."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise SceneError(f"{path}: cannot read mesh file ({exc.strerror or exc})") from exc
    fast = _read_plain_obj(text)
    return fast if fast is not None else _read_obj_lines(path, text.splitlines())


#: Lines the fast reader reads or passes over (normals, texture coordinates, smoothing, libraries).
_PLAIN_OBJ_LINE = re.compile(r"^(?!(?:v|f|vn|vt|vp|s|mtllib|usemtl|o|g|l)(?:[ \t]|$)|#|[ \t]*$)", re.M)
_OBJ_NAME = re.compile(r"^(usemtl|o|g)(?:[ \t]+(.*?))?[ \t]*$", re.M)
# Exactly three words (a vertex's coordinates, a triangle's indices); any other v or f line is
# left to the line reader, which reads polygons and names a malformed line.
_OBJ_VERTEX = re.compile(r"^v[ \t]+(\S+[ \t]+\S+[ \t]+\S+)[ \t\r]*$", re.M)
_OBJ_FACE = re.compile(r"^f[ \t]+(\S+[ \t]+\S+[ \t]+\S+)[ \t\r]*$", re.M)
#: Line breaks that ``str.splitlines`` (the line reader) knows and the fast reader does not.
_OTHER_BREAKS = re.compile("\r(?!\n)|[\x0b\x0c\x1c-\x1e\x85\u2028\u2029]")


def _read_plain_obj(text: str):
    """The common OBJ (``v x y z``, triangles ``f i j k`` of positive indices, names) read with
    regular expressions and numpy's parser in O(n), or None for anything else (then the
    line-by-line reader reads it and names any problem)."""
    import warnings

    if _OTHER_BREAKS.search(text):
        return None
    # Every line is one the fast reader knows (counted quickly; searched only when the count differs).
    lines = text.count("\n") + (not text.endswith("\n"))
    padded = "\n" + text
    known = sum(padded.count("\n" + start) for start in
                ("v ", "f ", "vn ", "vt ", "vp ", "s ", "mtllib ", "usemtl ", "o ", "g ", "l ", "#", "\n"))
    # every v and f line, to be matched by the three-word patterns
    v_lines = sum(padded.count("\n" + start) for start in ("v ", "v\t", "v\n", "v\r")) + padded.endswith("\nv")
    f_lines = sum(padded.count("\n" + start) for start in ("f ", "f\t", "f\n", "f\r")) + padded.endswith("\nf")
    del padded
    if known != lines and _PLAIN_OBJ_LINE.search(text):
        return None
    pieces = _OBJ_NAME.split(text)          # text, tag, name, text, tag, name, ..., text
    vertices, faces, counts, names = [], [], [], []
    material, obj_name = None, "default"
    for k in range(0, len(pieces), 3):
        if k:
            tag, name = pieces[k - 2], " ".join((pieces[k - 1] or "").split("#", 1)[0].split())
            if tag == "usemtl":
                material = name or None
            else:
                obj_name = name or "default"
        segment = pieces[k]
        v, f = _OBJ_VERTEX.findall(segment), _OBJ_FACE.findall(segment)
        vertices.extend(v)
        faces.extend(f)
        counts.append(len(f))
        names.append(material or obj_name)
    if len(vertices) != v_lines or len(faces) != f_lines:
        return None
    v_text, f_text = " ".join(vertices), " ".join(faces)
    if any(c in v_text for c in "#/") or any(c in f_text for c in "#/-"):
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)   # a word that is not a number
        try:
            v = np.fromstring(v_text, sep=" ") if vertices else np.zeros(0)
            f = np.fromstring(f_text, sep=" ", dtype=np.int64) if faces else np.zeros(0, np.int64)
        except (DeprecationWarning, ValueError):
            return None
    if len(v) != 3 * len(vertices) or len(f) != 3 * len(faces) \
            or (f.size and (f.min() < 1 or f.max() > len(vertices))):
        return None
    groups = list(np.repeat(np.array(names, dtype=object), counts))
    return v.reshape(-1, 3), f.reshape(-1, 3) - 1, groups


def _read_obj_lines(path: Path, lines: list[str]):
    """The line-by-line OBJ reader: polygons, ``v/vt/vn`` indices, negative indices, and errors
    that name the line."""
    verts: list[tuple[float, float, float]] = []
    faces: list[tuple[int, int, int]] = []
    face_group: list[str] = []
    face_line: list[int] = []
    obj_name = "default"
    material: str | None = None
    for lineno, raw in enumerate(lines, start=1):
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


def mesh_format(path: Path) -> str:
    """The format of a mesh file by its suffix (lower case), or ".rad" for a file without one that
    reads as a Radiance scene (``is_radiance_text``)."""
    suffix = Path(path).suffix.lower()
    if not suffix and Path(path).is_file() and is_radiance_text(path):
        return ".rad"
    return suffix


@stage("load: read mesh file")
def read_mesh_files(paths: list[Path], chordal_error_m: float = CHORDAL_ERROR_M, metres_per_unit: float = 1.0,
                    skip_instances: bool = False) -> tuple[np.ndarray, np.ndarray, list[str], dict[str, float], list[str]]:
    """Vertices, faces, per-face group names, reflectance per group read from the file, and the
    reader's notes, of one mesh file or of Radiance files read as one (materials first; their
    curved surfaces within ``chordal_error_m`` [m], the files' lengths ``metres_per_unit`` m)."""
    for path in paths:
        if not path.exists():
            raise SceneError(f"{path}: mesh file not found")
        if not path.is_file():
            raise SceneError(f"{path}: not a file")
    suffixes = [mesh_format(path) for path in paths]
    if len(paths) > 1 and not set(suffixes) <= set(RADIANCE_SUFFIXES):
        raise SceneError(f"{', '.join(map(str, paths))}: only Radiance files ({', '.join(RADIANCE_SUFFIXES)}) "
                         "are read several as one")
    path, suffix = paths[-1], suffixes[-1]
    if suffix not in MESH_SUFFIXES + RADIANCE_SUFFIXES:
        raise SceneError(f"{path}: unsupported mesh format {suffix!r} "
                         f"(supported: {', '.join(MESH_SUFFIXES)})")
    if suffix in RADIANCE_SUFFIXES:
        rad = read_rad(paths, chordal_error_m, metres_per_unit, skip_instances)
        return rad.vertices, rad.faces, rad.groups, rad.reflectance, rad.notes
    return (*(_read_obj(path) if suffix == ".obj" else _read_trimesh(path)), {}, [])
