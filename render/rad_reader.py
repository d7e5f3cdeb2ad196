"""Radiance scene descriptions (``.rad``) read as triangle meshes.

A Radiance scene file is a list of primitives, each ``modifier type identifier`` followed by its
string, integer and real arguments, every list led by its count (Radiance reference manual,
"Scene Description": ``ray/doc/ray.html``; Ward Larson & Shakespeare, *Rendering with Radiance*,
1998, ch. 1). ``#`` starts a comment; a line starting with ``!`` runs a command, which this reader
does not do.

Surfaces become triangles grouped by their modifier's name (the material), so that a scene.toml's
``[materials]`` and ``grid --facade MATERIAL`` address them as in an OBJ:

- ``polygon``: triangulated by ear clipping in its own plane (``mapbox_earcut``), so concave
  outlines and Radiance's seamed holes keep their shape; the vertex order gives the front.
- ``ring``, ``cylinder``/``tube``, ``cone``/``cup``: tessellated with ``SEGMENTS`` sides (a
  32-gon's area is 0.6 % under the circle's); ``sphere``/``bubble``: an icosphere of 1280
  triangles (0.5 % under the sphere's area).

Surfaces whose material lets light through (glass, trans, BSDF, …) or emits it (glow, light,
illum: a sky, a window's secondary source) are openings here: nothing is drawn for them, and a
note says how many. The renderer computes direct skylight only (no transmission loss, no
reflections). ``source`` (a sky or sun) is left out as well: the sky and sun come from the sky
options. ``instance`` and ``mesh`` (octree and mesh files) are left out with a note too.
A material's grey reflectance, for the shaded view, is Radiance's ``bright`` of its RGB
(0.265 R + 0.670 G + 0.065 B, ``src/common/color.h``).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from render.scene import SceneError

SEGMENTS = 32
#: Material types that let light through or emit it: their surfaces are openings.
OPENING_MATERIALS = frozenset({
    "glass", "dielectric", "interface", "trans", "trans2", "transfunc", "transdata", "transpict",
    "BSDF", "aBSDF", "BRTDfunc", "prism1", "prism2", "mist", "antimatter",
    "glow", "light", "illum", "spotlight",
})
#: Material types whose first three reals are an RGB reflectance.
REFLECTANCE_MATERIALS = frozenset({"plastic", "metal", "plastic2", "metal2", "plasfunc", "metfunc",
                                   "plasdata", "metdata", "mirror"})
SURFACES = frozenset({"polygon", "ring", "cylinder", "tube", "cone", "cup", "sphere", "bubble"})
NOT_READ = frozenset({"instance", "mesh"})
BRIGHT_RGB = (0.265, 0.670, 0.065)


@dataclass
class RadMesh:
    vertices: np.ndarray                   # (V,3) float64, file coordinates
    faces: np.ndarray                      # (F,3) int64
    groups: list[str]                      # per face: its modifier's name
    reflectance: dict[str, float] = field(default_factory=dict)   # material → grey reflectance
    notes: list[str] = field(default_factory=list)


def _tokens(path: Path, text: str):
    """(line, token) pairs; refuses inline commands."""
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0]
        if line.lstrip().startswith("!"):
            raise SceneError(f"{path}:{lineno}: inline command {line.strip()!r} is not run by this reader; "
                           "run it and load its output (e.g. `xform ... > out.rad`)")
        for token in line.split():
            yield lineno, token


def _primitives(path: Path, text: str):
    """(line, modifier, type, identifier, strings, reals) of each primitive, in file order."""
    stream = _tokens(path, text)

    def take(what: str, lineno: int):
        try:
            return next(stream)
        except StopIteration:
            raise SceneError(f"{path}:{lineno}: file ends inside a primitive (expected {what})") from None

    def count(what: str, lineno: int) -> int:
        at, token = take(f"the number of {what}", lineno)
        try:
            n = int(token)
        except ValueError:
            raise SceneError(f"{path}:{at}: expected the number of {what}, got {token!r}") from None
        if n < 0:
            raise SceneError(f"{path}:{at}: negative number of {what}: {n}")
        return n

    for lineno, modifier in stream:
        _, kind = take("a primitive type", lineno)
        _, ident = take("an identifier", lineno)
        if kind == "alias":
            _, original = take("the aliased identifier", lineno)
            yield lineno, modifier, kind, ident, [original], []
            continue
        strings = [take("a string argument", lineno)[1] for _ in range(count("string arguments", lineno))]
        for _ in range(count("integer arguments", lineno)):
            take("an integer argument", lineno)
        reals = []
        for _ in range(count("real arguments", lineno)):
            at, token = take("a real argument", lineno)
            try:
                value = float(token)
            except ValueError:
                raise SceneError(f"{path}:{at}: real argument of {kind} {ident!r} is not a number: {token!r}") from None
            if not np.isfinite(value):
                raise SceneError(f"{path}:{at}: real argument of {kind} {ident!r} is not finite: {token!r}")
            reals.append(value)
        yield lineno, modifier, kind, ident, strings, reals


def read_rad(path) -> RadMesh:
    """Read a Radiance scene file's surfaces as triangles (see the module doc)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise SceneError(f"{p}: cannot read scene file ({exc.strerror or exc})") from exc
    materials: dict[str, str] = {}         # identifier → material type
    reflectance: dict[str, float] = {}
    vertices: list[np.ndarray] = []
    faces: list[np.ndarray] = []
    groups: list[str] = []
    openings: dict[str, int] = {}
    left_out: dict[str, int] = {}
    undefined: set[str] = set()
    count = 0
    for lineno, modifier, kind, ident, strings, reals in _primitives(p, text):
        if kind == "alias":
            if strings[0] in materials:
                materials[ident] = materials[strings[0]]
                if strings[0] in reflectance:
                    reflectance[ident] = reflectance[strings[0]]
            continue
        if kind not in SURFACES:
            if kind in NOT_READ or kind == "source":
                left_out[kind] = left_out.get(kind, 0) + 1
                continue
            materials[ident] = kind   # a material, pattern, texture or mixture
            if kind in REFLECTANCE_MATERIALS and len(reals) >= 3:
                reflectance[ident] = float(np.clip(np.dot(BRIGHT_RGB, reals[:3]), 0.0, 1.0))
            continue
        material = materials.get(modifier)
        if material in OPENING_MATERIALS:
            openings[material] = openings.get(material, 0) + 1
            continue
        if material is None and modifier != "void":
            undefined.add(modifier)
        tri_v, tri_f = _surface(p, lineno, kind, ident, reals)
        vertices.append(tri_v)
        faces.append(tri_f + count)
        groups.extend([modifier] * len(tri_f))
        count += len(tri_v)
    notes = []
    if openings:
        listed = ", ".join(f"{n} {m}" for m, n in sorted(openings.items()))
        notes.append(f"surfaces that let light through or emit it are openings ({listed}): "
                     "no transmission loss is applied")
    if undefined:
        names = sorted(undefined)
        notes.append(f"modifier(s) not defined in this file, read as opaque: {', '.join(names[:8])}"
                     + (", …" if len(names) > 8 else ""))
    if left_out:
        listed = ", ".join(f"{n} {k}" for k, n in sorted(left_out.items()))
        notes.append(f"left out: {listed} (sky and sun come from the sky options; octree instances and "
                     "meshes are not read)")
    used = {name: value for name, value in reflectance.items() if name in set(groups)}   # of drawn surfaces only
    if not vertices:
        return RadMesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), [], used, notes)
    return RadMesh(np.concatenate(vertices), np.concatenate(faces), groups, used, notes)


def _surface(path: Path, lineno: int, kind: str, ident: str, reals: list[float]) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and triangles of one surface primitive."""
    need = {"polygon": None, "ring": 8, "cylinder": 7, "tube": 7, "cone": 8, "cup": 8, "sphere": 4, "bubble": 4}[kind]
    r = np.asarray(reals, dtype=np.float64)
    if need is None:
        if len(r) < 9 or len(r) % 3:
            raise SceneError(f"{path}:{lineno}: polygon {ident!r} needs 3 reals per vertex and at least 3 vertices, "
                           f"got {len(r)} reals")
        return _polygon(r.reshape(-1, 3))
    if len(r) != need:
        raise SceneError(f"{path}:{lineno}: {kind} {ident!r} needs {need} real arguments, got {len(r)}")
    inward = kind in ("tube", "cup", "bubble")
    if kind in ("sphere", "bubble"):
        v, f = _sphere(r[:3], abs(r[3]))
    elif kind == "ring":
        v, f = _frustum(r[:3], r[:3] + r[3:6], abs(r[6]), abs(r[7]), ring=True)
    elif kind in ("cylinder", "tube"):
        v, f = _frustum(r[:3], r[3:6], abs(r[6]), abs(r[6]))
    else:
        v, f = _frustum(r[:3], r[3:6], abs(r[6]), abs(r[7]))
    return v, (f[:, ::-1] if inward else f)


def _polygon(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ear-clipped triangles of a planar polygon, each facing along its Newell normal."""
    import mapbox_earcut

    normal = np.cross(points, np.roll(points, -1, axis=0)).sum(axis=0)   # Newell: twice the vector area
    length = float(np.linalg.norm(normal))
    if length == 0.0:   # degenerate: the scene's validation drops zero-area faces and says so
        return points, np.array([[0, i, i + 1] for i in range(1, len(points) - 1)], dtype=np.int64)
    normal /= length
    u = np.cross([0.0, 0.0, 1.0] if abs(normal[2]) < 0.9 else [1.0, 0.0, 0.0], normal)
    u /= np.linalg.norm(u)
    w = np.cross(normal, u)
    flat = np.stack([(points - points[0]) @ u, (points - points[0]) @ w], axis=1)
    tri = np.asarray(mapbox_earcut.triangulate_float64(flat, np.array([len(points)], dtype=np.uint32)),
                     dtype=np.int64).reshape(-1, 3)
    if not len(tri):
        return points, np.array([[0, i, i + 1] for i in range(1, len(points) - 1)], dtype=np.int64)
    a, b, c = points[tri[:, 0]], points[tri[:, 1]], points[tri[:, 2]]
    backwards = np.cross(b - a, c - a) @ normal < 0
    tri[backwards] = tri[backwards][:, ::-1]
    return points, tri


def _circle_frame(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    axis = axis / np.linalg.norm(axis)
    u = np.cross([0.0, 0.0, 1.0] if abs(axis[2]) < 0.9 else [1.0, 0.0, 0.0], axis)
    u /= np.linalg.norm(u)
    return u, np.cross(axis, u)


def _frustum(p0: np.ndarray, p1: np.ndarray, r0: float, r1: float, ring: bool = False):
    """Side of a truncated cone from p0 (radius r0) to p1 (radius r1), facing outwards; with
    ``ring``, the annulus at p0 between radii r0 and r1, facing along p1 − p0."""
    axis = p1 - p0
    u, w = _circle_frame(axis)
    angle = 2.0 * np.pi * np.arange(SEGMENTS) / SEGMENTS
    rim = np.cos(angle)[:, None] * u + np.sin(angle)[:, None] * w          # (SEGMENTS, 3)
    v = np.vstack([p0 + r0 * rim, (p0 if ring else p1) + r1 * rim])
    i = np.arange(SEGMENTS)
    j = (i + 1) % SEGMENTS
    f = np.vstack([np.stack([i, j, j + SEGMENTS], axis=1), np.stack([i, j + SEGMENTS, i + SEGMENTS], axis=1)])
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    doubled = np.cross(b - a, c - a)
    f = f[np.linalg.norm(doubled, axis=1) > 1e-12 * max(r0, r1) ** 2]   # a cone's apex: no slivers
    # Every triangle winds the same way: turn them all if the first faces away from where it should.
    a, b, c = v[f[0]]
    facing = axis if ring else rim[0] + rim[1]
    return v, (f if np.cross(b - a, c - a) @ facing > 0 else f[:, ::-1])


def _sphere(centre: np.ndarray, radius: float):
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=3)
    return np.asarray(sphere.vertices) * radius + centre, np.asarray(sphere.faces, dtype=np.int64)
