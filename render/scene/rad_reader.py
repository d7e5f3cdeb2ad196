"""Radiance scene descriptions (``.rad``, ``.mat``) read as triangle meshes.

A Radiance scene file is a list of primitives, each ``modifier type identifier`` followed by its
string, integer and real arguments, every list led by its count (Radiance reference manual,
"Scene Description", ``ray/doc/ray.html``; Ward Larson & Shakespeare, *Rendering with Radiance*,
1998, ch. 1). Where a primitive may start, ``#`` starts a comment to the end of the line and ``!``
a command line; a quoted word is one argument. Several files are read as one, in order, as
``oconv materials.mat model.rad`` reads them; a later definition of a name replaces the earlier
for the primitives after it.

Surfaces become triangles grouped by their material's name: the first material along the chain of
modifiers (a texture or pattern passes to its own modifier, as obj2rad's ``T-nor`` does), so that a
scene.toml's ``[materials]`` and ``grid --facade MATERIAL`` address them as in an OBJ:

- ``polygon``: triangles and quads directly (a quad split along the diagonal inside it), larger
  polygons by ear clipping in their own plane (``mapbox_earcut``). A polygon that returns to one of
  its vertices is a seamed outline: it is cut there into rings, and a ring inside an odd number of
  others is a hole, as Radiance's crossing count makes it whichever way it is drawn.
- ``ring``, ``cylinder``/``tube``, ``cone``/``cup``, ``sphere``/``bubble``: tessellated to a
  chordal error (``rad_tessellation``: 5 mm by default, scene.toml's mesh.chordal_error), so that
  a small surface costs few triangles (a 2 cm sphere 20, a 0.5 m one 1280); a note gives the
  triangles made. A negative radius turns the surface inside out.

What is not drawn, each counted in a note: surfaces whose material lets light through or emits
it (glass, trans with a transmission, BSDF, glow, light, an ``illum`` without an opaque alternate
material) are openings; the renderer computes direct skylight only (no transmission loss, no
reflections). Surfaces modified by ``void`` are invisible in Radiance and left out, as are
``antimatter`` surfaces (the volumes they cut are not cut), ``source`` primitives and
``!gensky``/``!gendaylit`` lines (the sky and sun come from the sky options), and degenerate
curved surfaces (zero radius or axis), which Radiance skips with a warning. Mixtures are read as
opaque. Other commands, octree ``instance`` and ``mesh`` primitives and unknown types are refused:
leaving their geometry out would overstate the daylight.

A material's grey reflectance, for the shaded view, is Radiance's ``bright`` of its RGB
(0.265 R + 0.670 G + 0.065 B, ``src/common/color.h``).

The triangulation of polygons and the tessellation of rings, cylinders, cones and spheres are in
:mod:`render.scene.rad_tessellation`; this module parses the files and interprets their
primitives.
"""
from __future__ import annotations

import math
import re
import shlex
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from render.scene.model import SceneError, Simplification
from render.scene.rad_tessellation import (
    CHORDAL_ERROR_M,
    circle_segments,
    sphere_subdivisions,
    tessellate_frustum,
    tessellate_sphere,
    triangulate_surfaces,
)

SURFACES = frozenset({"polygon", "ring", "cylinder", "tube", "cone", "cup", "sphere", "bubble"})
REFUSED_SURFACES = frozenset({"instance", "mesh"})
#: Radiance's material types (``src/common/otypes.h``).
MATERIALS = frozenset({
    "light", "illum", "glow", "spotlight", "mirror", "trans", "trans2", "metal", "plastic", "metal2",
    "plastic2", "dielectric", "interface", "glass", "plasfunc", "metfunc", "transfunc", "plasdata",
    "metdata", "transdata", "BRTDfunc", "BSDF", "aBSDF", "antimatter", "mist", "prism1", "prism2",
    "ashik2", "WGMDfunc",
})
#: Textures and patterns: a surface they modify takes its material from their own modifier.
PATTERNS = frozenset({
    "texfunc", "texdata", "colorfunc", "brightfunc", "colordata", "brightdata", "colorpict",
    "colortext", "brighttext", "spectrum", "specfile", "specfunc", "specdata", "specpict",
})
MIXTURES = frozenset({"mixfunc", "mixdata", "mixpict", "mixtext"})
#: The primitive types a Radiance scene may start with (after comments and commands).
PRIMITIVE_TYPES = SURFACES | REFUSED_SURFACES | MATERIALS | PATTERNS | MIXTURES | {"source", "alias"}


def is_radiance_text(path, sample_bytes: int = 65536) -> bool:
    """Whether a file reads as a Radiance scene: text whose first line that is neither a comment
    (``#``) nor a command (``!``, itself Radiance's) is ``modifier type identifier`` of a known
    type. For files named without an extension (``cabin``, ``furniture``: the usual naming)."""
    try:
        with open(path, "rb") as handle:
            head = handle.read(sample_bytes)
    except OSError:
        return False
    if b"\0" in head:
        return False
    for line in head.decode("utf-8", errors="replace").splitlines():
        words = line.split("#", 1)[0].split()
        if not words:
            continue
        if words[0].startswith("!"):
            return True
        return len(words) >= 3 and words[1] in PRIMITIVE_TYPES
    return False


#: Materials that let light through or emit it: their surfaces are openings.
OPENING_MATERIALS = frozenset({
    "glass", "dielectric", "interface", "trans", "trans2", "transfunc", "transdata", "BSDF", "aBSDF",
    "BRTDfunc", "prism1", "prism2", "mist", "glow", "light", "illum", "spotlight",
})
#: Materials whose first three reals are an RGB (diffuse) reflectance.
REFLECTANCE_MATERIALS = frozenset({"plastic", "metal", "plastic2", "metal2", "plasfunc", "metfunc",
                                   "plasdata", "metdata", "mirror", "trans", "ashik2"})
#: Commands whose output is a sky or a sun, which come from the sky options here.
SKY_COMMANDS = frozenset({"gensky", "gendaylit", "genskyvec", "gensdaymtx"})
BRIGHT_RGB = (0.265, 0.670, 0.065)
REAL_COUNTS = {"ring": 8, "cylinder": 7, "tube": 7, "cone": 8, "cup": 8, "sphere": 4, "bubble": 4}
WORD = re.compile(r'"[^"]*"|\S+')
KNOWN_TYPES = SURFACES | REFUSED_SURFACES | MATERIALS | PATTERNS | MIXTURES | {"source"}


@dataclass
class RadMesh:
    vertices: np.ndarray                   # (V,3) float64, file coordinates
    faces: np.ndarray                      # (F,3) int64
    groups: list[str]                      # per face: its material's name
    reflectance: dict[str, float] = field(default_factory=dict)   # material → grey reflectance
    notes: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class Primitive:
    where: str                             # "file:line"
    modifier: str
    kind: str
    ident: str
    strings: tuple[str, ...] = ()
    reals: tuple[float, ...] = ()
    original: str | None = None            # what an alias names


class _Words:
    """The words of Radiance files with their lines; comments and command lines are taken only
    where a primitive may start (``at_start``), as Radiance's ``readobj`` takes them."""

    def __init__(self, paths: list[Path], texts: list[str]):
        self._lines: list[tuple[Path, int, str]] = []
        self._words: list[str] = []
        self._line_of: list[int] = []
        for p, text in zip(paths, texts):
            for lineno, line in enumerate(text.splitlines(), start=1):
                if '"' in line:
                    words = [w[1:-1] if w.startswith('"') else w for w in WORD.findall(line)]
                else:
                    words = line.split()
                self._words.extend(words)
                self._line_of.extend([len(self._lines)] * len(words))
                self._lines.append((p, lineno, line))
        self._next = 0

    @property
    def index(self) -> int:
        """The next word's index."""
        return self._next

    def where(self, index: int | None = None) -> str:
        """"file:line" of a word (the next one by default, or the last line at the end)."""
        i = self._next if index is None else index
        p, lineno, _ = self._lines[self._line_of[min(i, len(self._words) - 1)]]
        return f"{p}:{lineno}"

    def take(self, n: int, what: str, where: str) -> list[str]:
        """The next ``n`` words."""
        if self._next + n > len(self._words):
            raise SceneError(f"{where}: file ends inside a primitive (expected {what})")
        words = self._words[self._next:self._next + n]
        self._next += n
        return words

    def at_start(self) -> tuple[str, str, str] | None:
        """(place, first word, command) of the next primitive, comments skipped; None at the end.
        A command line comes back as the word "!" and the rest of its line."""
        while self._next < len(self._words):
            word, line = self._words[self._next], self._line_of[self._next]
            where = self.where()
            if word[0] in "#!":
                text = self._lines[line][2]
                while self._next < len(self._words) and self._line_of[self._next] == line:
                    self._next += 1     # the rest of the line is the comment or the command
                if word[0] == "!":
                    return where, "!", text[text.index("!") + 1:].strip()
                continue
            self._next += 1
            return where, word, ""
        return None


def _primitives(words: _Words, notes: dict):
    """Each primitive in file order; sky commands counted in ``notes``, the others listed there
    (``read_rad`` refuses them all at once)."""
    while (start := words.at_start()) is not None:
        where, modifier, command = start
        if modifier == "!":
            program = Path(command.split()[0]).name if command.split() else ""
            if program in SKY_COMMANDS:
                notes.setdefault("sky", []).append(program)
                continue
            notes.setdefault("commands", []).append(f"{where}: !{command}")
            continue
        kind, ident = words.take(2, "a primitive type and an identifier", where)
        if kind == "alias":
            yield Primitive(where, modifier, kind, ident, original=words.take(1, "the aliased identifier", where)[0])
            continue
        if kind not in KNOWN_TYPES:
            raise SceneError(f"{where}: unknown primitive type {kind!r} (of {ident!r})")
        strings = tuple(words.take(_count(words, "string", where), "string arguments", where))
        words.take(_count(words, "integer", where), "integer arguments", where)
        n = _count(words, "real", where)
        first = words.index
        tokens = words.take(n, "real arguments", where)
        try:
            reals = tuple(map(float, tokens))
        except ValueError:
            at, bad = next((i, t) for i, t in enumerate(tokens) if not _is_float(t))
            raise SceneError(f"{words.where(first + at)}: real argument of {kind} {ident!r} is not a number: "
                             f"{bad!r}") from None
        if not all(map(math.isfinite, reals)):
            at, bad = next((i, t) for i, (t, r) in enumerate(zip(tokens, reals)) if not math.isfinite(r))
            raise SceneError(f"{words.where(first + at)}: real argument of {kind} {ident!r} is not finite: {bad!r}")
        yield Primitive(where, modifier, kind, ident, strings, reals)


def _is_float(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _count(words: _Words, what: str, where: str) -> int:
    at = words.index
    token = words.take(1, f"the number of {what} arguments", where)[0]
    try:
        n = int(token)
    except ValueError:
        raise SceneError(f"{words.where(at)}: expected the number of {what} arguments, got {token!r}") from None
    if n < 0:
        raise SceneError(f"{words.where(at)}: negative number of {what} arguments: {n}")
    return n


def _material(defined: dict[str, Primitive], modifier: str) -> tuple[str, Primitive | None]:
    """The material a surface with this modifier is drawn with, along the chain through textures,
    patterns and aliases: (its name, its primitive), the name an alias's where one is on the way
    (the name the file gives it); (name, None) for ``void`` or a name these files do not define."""
    name, seen, label = modifier, set(), None
    while name != "void" and name in defined and name not in seen:
        seen.add(name)
        prim = defined[name]
        if prim.kind == "alias":
            label = label or name
            name = prim.original
        elif prim.kind in PATTERNS:
            name = prim.modifier
        else:
            return label or name, prim
    return label or name, None


def _patterns(defined: dict[str, Primitive], modifier: str) -> list[str]:
    """The types of the textures and patterns that modify a surface: on the way from its modifier
    to its material (obj2rad's ``T-nor``) and on that material's own modifiers (``void brightfunc
    dirt`` / ``dirt plastic wall``)."""
    name, seen, found, material_seen = modifier, set(), [], False
    while name != "void" and name in defined and name not in seen:
        seen.add(name)
        prim = defined[name]
        if prim.kind == "alias":
            name = prim.original
            continue
        if prim.kind in PATTERNS:
            found.append(prim.kind)
        elif material_seen:
            break              # a modifier of the material's modifiers that is not a pattern
        else:
            material_seen = True
        name = prim.modifier
    return found


def _classify(defined: dict[str, Primitive], modifier: str) -> tuple[str, str, Primitive | None]:
    """(what the surface is, its group's name, its material): what is "opaque", "void",
    "undefined", "antimatter", "mixture" (drawn, opaque) or an opening material's type."""
    name, material = _material(defined, modifier)
    if material is None:
        return ("void" if name == "void" else "undefined"), name, None
    kind = material.kind
    if kind == "illum" and material.strings and material.strings[0] != "void":
        # An illum is its alternate material to everything but the light it sends.
        what, alternate, alternate_material = _classify(defined, material.strings[0])
        if what in ("opaque", "undefined", "mixture"):
            return what, alternate, alternate_material
        return what, name, material
    if kind == "trans" and len(material.reals) >= 6 and material.reals[5] == 0.0:
        return "opaque", name, material       # trans with no transmission: a diffuse reflector
    if kind in OPENING_MATERIALS or kind == "antimatter":
        return kind, name, material
    return ("mixture" if kind in MIXTURES else "opaque"), name, material


def _grey(material: Primitive | None) -> float | None:
    """Radiance's ``bright`` of a material's RGB reflectance, where its type has one."""
    if material is None or material.kind not in REFLECTANCE_MATERIALS or len(material.reals) < 3:
        return None
    return float(np.clip(np.dot(BRIGHT_RGB, material.reals[:3]), 0.0, 1.0))


def read_rad(paths, chordal_error_m: float = CHORDAL_ERROR_M, metres_per_unit: float = 1.0,
             skip_instances: bool = False) -> RadMesh:
    """Read Radiance scene files' surfaces as triangles, the files in order as one (see the module
    doc); curved surfaces within ``chordal_error_m`` [m] of their triangles, the files' lengths
    being ``metres_per_unit`` metres; ``skip_instances``: leave octree instances and Radiance
    meshes out (with a note that the daylight is overstated) instead of refusing them."""
    tolerance = float(chordal_error_m) / float(metres_per_unit)   # in the files' units
    files = [Path(p) for p in (paths if isinstance(paths, (list, tuple)) else [paths])]
    texts = []
    for p in files:
        try:
            texts.append(p.read_text(encoding="utf-8", errors="replace"))
        except OSError as exc:
            raise SceneError(f"{p}: cannot read scene file ({exc.strerror or exc})") from exc
    defined: dict[str, Primitive] = {}
    polygons: list[tuple[np.ndarray, str]] = []
    curved: list[tuple[np.ndarray, np.ndarray, str]] = []
    counts: dict = {}
    undefined: set[str] = set()
    reflectance: dict[str, float] = {}
    greys: dict[int, tuple] = {}   # each definition's grey, once (kept with it: ids are not reused)

    def count(key):
        counts[key] = counts.get(key, 0) + 1

    for prim in _primitives(_Words(files, texts), counts):
        if prim.kind not in SURFACES:
            if prim.kind in REFUSED_SURFACES:
                if skip_instances:
                    count(f"skipped {prim.kind}")
                    continue
                raise SceneError(_refused_instance(prim))
            if prim.kind == "source":
                count("source")
            else:
                defined[prim.ident] = prim
            continue
        what, material, definition = _classify(defined, prim.modifier)
        if what not in ("opaque", "undefined", "mixture"):
            count(what)
            continue
        if definition is not None:
            if id(definition) not in greys:
                greys[id(definition)] = (definition, _grey(definition))
            if (grey := greys[id(definition)][1]) is not None:
                reflectance[material] = grey
        if what == "undefined":
            undefined.add(material)
        elif what == "mixture":
            count("mixture")
        for kind in _patterns(defined, prim.modifier):
            counts.setdefault("patterns", {})[kind] = counts.get("patterns", {}).get(kind, 0) + 1
        if definition is not None and definition.kind in ("mirror", "metal", "metal2") and what == "opaque":
            count(definition.kind)
        if prim.kind == "polygon":
            polygons.append((_polygon_points(prim), material))
            continue
        surface = _curved(prim, tolerance)
        if surface is None:
            count("degenerate")
        else:
            curved.append((*surface, material))
    if counts.get("commands"):
        listed = counts["commands"]
        names = " ".join(shlex.quote(p.name) for p in files)
        raise SceneError(f"{len(listed)} inline command{'s' if len(listed) != 1 else ''} that this reader does not "
                         "run:\n  " + "\n  ".join(listed) + "\nexpand them with Radiance's xform, which runs them: "
                         f"`cd {shlex.quote(str(files[-1].parent))} && xform {names} > flat.rad`, and load flat.rad")
    notes = _notes(counts, undefined)
    if curved:
        triangles = sum(len(f) for _, f, _ in curved)
        notes.append(f"{len(curved)} curved surface{'s' if len(curved) != 1 else ''} tessellated to within "
                     f"{chordal_error_m * 1000:g} mm "
                     f"(mesh.chordal_error): {triangles} triangles")
    vertices, faces, groups = triangulate_surfaces(polygons, curved)
    if not len(faces):
        raise SceneError(f"{', '.join(map(str, files))}: no opaque surface to draw"
                         + (f" ({'; '.join(notes)})" if notes else ""))
    drawn = set(groups)
    return RadMesh(vertices, faces, groups, {k: v for k, v in reflectance.items() if k in drawn}, notes)


def _refused_instance(prim: Primitive) -> str:
    """The refusal of an ``instance`` or ``mesh``, with the commands that flatten its source."""
    source = prim.strings[0] if prim.strings else "?"
    transform = " ".join(shlex.quote(w) for w in prim.strings[1:])
    stem = Path(source).with_suffix("")
    if prim.kind == "instance":
        how = (f"`getinfo {shlex.quote(source)}` shows the oconv command that built it; run Radiance's xform on "
               f"those source files with this instance's transform, e.g. `xform {transform + ' ' if transform else ''}"
               f"{shlex.quote(str(stem))}.rad > {shlex.quote(stem.name)}_flat.rad`, and list that file in the scene "
               "instead of the instance")
    else:
        how = (f"convert its source (the .obj that obj2mesh read) with obj2rad and xform it with this mesh's "
               f"transform: `obj2rad {shlex.quote(str(stem))}.obj | xform {transform + ' ' if transform else ''}- > "
               f"{shlex.quote(stem.name)}_flat.rad`")
    return (f"{prim.where}: {prim.kind} {prim.ident!r} places the compiled file {source!r}, which this reader "
            f"cannot read; leaving it out would overstate the daylight. Flatten it: {how}. Or leave every instance "
            "out with --skip-instances (scene.toml: mesh.skip_instances = true); the loader then notes that the "
            "daylight is overstated")


def _notes(counts: dict, undefined: set[str]) -> list[str]:
    notes = []
    skipped = {k.split(" ", 1)[1]: n for k, n in counts.items() if k.startswith("skipped ")}
    if skipped:
        listed = ", ".join(f"{n} {kind}{'s' if n != 1 else ''}" for kind, n in sorted(skipped.items()))
        notes.append(Simplification(f"left out {listed} (--skip-instances): what they would block is not blocked, "
                                    "so the daylight computed here is OVERSTATED near them"))
    openings = {k: n for k, n in counts.items() if k in OPENING_MATERIALS}
    if openings:
        listed = ", ".join(f"{n} {m}" for m, n in sorted(openings.items()))
        notes.append(Simplification(f"surfaces that let light through or emit it are openings ({listed}): "
                                    "no transmission loss is applied"))
    if undefined:
        names = sorted(undefined)
        notes.append(Simplification(f"modifier(s) not defined in these files, read as opaque: {', '.join(names[:8])}"
                                    + (", …" if len(names) > 8 else "") + " (a separate materials file is read with "
                                    "the model when scene.toml's mesh.path lists both, materials first)"))
    left_out = [(counts.get("void", 0), "surfaces modified by void (invisible in Radiance)"),
                (counts.get("antimatter", 0), "antimatter surfaces (the volumes they cut are not cut)"),
                (counts.get("degenerate", 0), "degenerate curved surfaces (zero radius or axis)"),
                (counts.get("source", 0), "source primitives (the sky and sun come from the sky options)"),
                (len(counts.get("sky", [])), "sky commands (" + ", ".join(sorted(set(counts.get("sky", []))))
                 + "; the sky and sun come from the sky options)")]
    listed = [f"{n} {what}" for n, what in left_out if n]
    if listed:
        notes.append("left out: " + "; ".join(listed))
    if counts.get("mixture"):
        notes.append(Simplification(f"{counts['mixture']} surfaces with a mixture of materials are read as opaque"))
    if counts.get("patterns"):
        kinds = ", ".join(f"{kind} ×{n}" for kind, n in sorted(counts["patterns"].items()))
        notes.append(Simplification(f"textures and patterns ignored ({kinds}): their surfaces take their "
                                    "material's plain reflectance"))
    specular = [(counts.get(kind, 0), kind) for kind in ("mirror", "metal", "metal2")]
    if any(n for n, _ in specular):
        listed = ", ".join(f"{n} {kind}" for n, kind in specular if n)
        notes.append(Simplification(f"specular surfaces read as diffuse and opaque ({listed}): no mirror "
                                    "reflection (direct skylight only)"))
    return notes


def _polygon_points(prim: Primitive) -> np.ndarray:
    r = prim.reals
    if len(r) < 9 or len(r) % 3:
        raise SceneError(f"{prim.where}: polygon {prim.ident!r} needs 3 reals per vertex and at least 3 vertices, "
                         f"got {len(r)} reals")
    return np.asarray(r, dtype=np.float64).reshape(-1, 3)


def _curved(prim: Primitive, tolerance: float) -> tuple[np.ndarray, np.ndarray] | None:
    """Vertices and triangles of a ring, cylinder, cone or sphere (and their inward twins), within
    ``tolerance`` (the file's units) of the surface; None for a degenerate one (zero radius or
    axis), which Radiance skips with a warning."""
    need = REAL_COUNTS[prim.kind]
    r = np.asarray(prim.reals, dtype=np.float64)
    if len(r) != need:
        raise SceneError(f"{prim.where}: {prim.kind} {prim.ident!r} needs {need} real arguments, got {len(r)}")
    inward = prim.kind in ("tube", "cup", "bubble")
    if prim.kind in ("sphere", "bubble"):
        if r[3] == 0.0:
            return None
        v, f = tessellate_sphere(r[:3], abs(r[3]), sphere_subdivisions(abs(r[3]), tolerance))
        return v, (f[:, ::-1] if inward != (r[3] < 0) else f)
    axis = r[3:6] if prim.kind == "ring" else r[3:6] - r[:3]
    r0, r1 = r[6], (r[6] if prim.kind in ("cylinder", "tube") else r[7])
    if not np.linalg.norm(axis) > 0.0 or (r0 == 0.0 and r1 == 0.0) or (prim.kind == "ring" and r0 == r1):
        return None
    if prim.kind != "ring" and r0 * r1 < 0.0:
        raise SceneError(f"{prim.where}: {prim.kind} {prim.ident!r} has radii of both signs ({r0:g}, {r1:g})")
    v, f = tessellate_frustum(r[:3], axis, abs(r0), abs(r1), ring=prim.kind == "ring",
                              segments=circle_segments(max(abs(r0), abs(r1)), tolerance))
    return v, (f[:, ::-1] if inward != (min(r0, r1) < 0) else f)
