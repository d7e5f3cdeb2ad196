"""Generated large models for the "large models" bench: blocks of buildings with windows, louvres
and curved columns, at a requested triangle count (10k, 100k, 1M, ...).

No GL here. Each building is a box of storeys whose facades carry recessed windows (a reveal of
four quads and a pane), whose south face carries horizontal louvres (thin boxes) and whose front
stands on round columns (cylinders of :data:`COLUMN_SEGMENTS` facets). Buildings stand on a
ground plane in a grid of blocks with streets between them, so the model has the far-field
occlusion (other buildings) and the near-field detail (reveals, louvres) a real district has.
The triangle count is met to within one building (``generated_model`` reports the exact count).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: Facets of a round column.
COLUMN_SEGMENTS = 16
#: Plan size of one building [m] (x, y), storey height [m], street width [m].
BUILDING_SIZE_M = (16.0, 12.0)
STOREY_M = 3.2
STREET_M = 10.0


@dataclass
class GeneratedModel:
    """Triangles of a generated model, in metres, Z up, with one material name per triangle."""

    vertices: np.ndarray   # (V, 3) float64 [m]
    faces: np.ndarray      # (F, 3) int64
    groups: list[str]      # (F,) material name per face
    buildings: int
    probes: np.ndarray     # (11, 6) x, y, z, nx, ny, nz: points in the streets and on facades [m]

    @property
    def triangles(self) -> int:
        return len(self.faces)


class _Mesh:
    """Collects triangles by material."""

    def __init__(self):
        self.vertices: list[np.ndarray] = []
        self.faces: list[np.ndarray] = []
        self.groups: list[np.ndarray] = []
        self.count = 0

    def add(self, vertices: np.ndarray, faces: np.ndarray, group: str) -> None:
        self.vertices.append(np.asarray(vertices, float))
        self.faces.append(np.asarray(faces, np.int64) + self.count)
        self.groups.append(np.full(len(faces), group, dtype=object))
        self.count += len(vertices)

    def quads(self, corners: np.ndarray, group: str) -> None:
        """Quads (N, 4, 3), corners counter-clockwise seen from the side they face."""
        n = len(corners)
        base = 4 * np.arange(n)[:, None]
        faces = np.concatenate([base + [0, 1, 2], base + [0, 2, 3]])
        self.add(corners.reshape(-1, 3), faces, group)

    def merged(self) -> tuple[np.ndarray, np.ndarray, list[str]]:
        return (np.concatenate(self.vertices), np.concatenate(self.faces),
                list(np.concatenate(self.groups)))


def _box_quads(lo: np.ndarray, hi: np.ndarray, bottom: bool = True) -> np.ndarray:
    """The six (or five, without the bottom) outward faces of axis-aligned boxes (N, 3) as quads."""
    lo, hi = np.atleast_2d(lo), np.atleast_2d(hi)
    x0, y0, z0 = lo.T
    x1, y1, z1 = hi.T

    def quad(*points):
        return np.stack([np.stack(p, axis=-1) for p in points], axis=1)

    faces = [
        quad((x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1)),  # top
        quad((x0, y0, z0), (x1, y0, z0), (x1, y0, z1), (x0, y0, z1)),  # south (-y)
        quad((x1, y1, z0), (x0, y1, z0), (x0, y1, z1), (x1, y1, z1)),  # north (+y)
        quad((x1, y0, z0), (x1, y1, z0), (x1, y1, z1), (x1, y0, z1)),  # east (+x)
        quad((x0, y1, z0), (x0, y0, z0), (x0, y0, z1), (x0, y1, z1)),  # west (-x)
    ]
    if bottom:
        faces.append(quad((x0, y1, z0), (x1, y1, z0), (x1, y0, z0), (x0, y0, z0)))
    return np.concatenate(faces)


def _cylinders(centres: np.ndarray, radius: float, height: float, segments: int = COLUMN_SEGMENTS):
    """Closed vertical cylinders standing at ``centres`` (N, 3): vertices and faces."""
    angles = 2.0 * math.pi * np.arange(segments) / segments
    ring = np.stack([radius * np.cos(angles), radius * np.sin(angles), np.zeros(segments)], axis=1)
    one = np.concatenate([ring, ring + [0.0, 0.0, height]])
    s = np.arange(segments)
    t = (s + 1) % segments
    sides = np.concatenate([np.stack([s, t, segments + t], 1), np.stack([s, segments + t, segments + s], 1)])
    fan = np.arange(1, segments - 1)
    caps = np.concatenate([np.stack([np.zeros_like(fan), fan + 1, fan], 1),
                           segments + np.stack([np.zeros_like(fan), fan, fan + 1], 1)])
    faces_one = np.concatenate([sides, caps])
    n = len(centres)
    vertices = (one[None] + centres[:, None, :]).reshape(-1, 3)
    faces = (faces_one[None] + (2 * segments * np.arange(n))[:, None, None]).reshape(-1, 3)
    return vertices, faces


def _building(mesh: _Mesh, origin: np.ndarray, storeys: int, bays: int) -> None:
    """One building at ``origin`` (its south-west corner on the ground)."""
    width, depth = BUILDING_SIZE_M
    height = storeys * STOREY_M
    ox, oy, _ = origin
    mesh.quads(_box_quads(origin, origin + [width, depth, height], bottom=False), "facade")
    # windows: a pane set back 0.2 m in a reveal, on the south and north faces
    bay = width / bays
    col = np.arange(bays)
    row = np.arange(storeys)
    c, r = (a.ravel() for a in np.meshgrid(col, row))
    x0 = ox + c * bay + 0.25 * bay
    x1 = x0 + 0.5 * bay
    z0 = r * STOREY_M + 0.9
    z1 = z0 + 1.5
    for y, inward in ((oy - 0.01, 0.2), (oy + depth + 0.01, -0.2)):
        yy = np.full_like(x0, y)
        yi = yy + inward
        facing_south = inward > 0
        a, b = (x0, x1) if facing_south else (x1, x0)
        pane = np.stack([np.stack(p, -1) for p in ((a, yi, z0), (b, yi, z0), (b, yi, z1), (a, yi, z1))], 1)
        mesh.quads(pane, "glass")
        reveal = np.concatenate([
            np.stack([np.stack(p, -1) for p in ((a, yy, z0), (b, yy, z0), (b, yi, z0), (a, yi, z0))], 1),  # sill
            np.stack([np.stack(p, -1) for p in ((b, yy, z1), (a, yy, z1), (a, yi, z1), (b, yi, z1))], 1),  # head
            np.stack([np.stack(p, -1) for p in ((a, yi, z0), (a, yi, z1), (a, yy, z1), (a, yy, z0))], 1),  # jamb
            np.stack([np.stack(p, -1) for p in ((b, yy, z0), (b, yy, z1), (b, yi, z1), (b, yi, z0))], 1),  # jamb
        ])
        mesh.quads(reveal, "reveal")
    # louvres: three thin fins over each south window
    fins = []
    for k in range(3):
        zf = z1 + 0.05 - k * 0.5
        fins.append((np.stack([x0, np.full_like(x0, oy - 0.6), zf - 0.04], 1),
                     np.stack([x1, np.full_like(x0, oy - 0.02), zf], 1)))
    lo = np.concatenate([f[0] for f in fins])
    hi = np.concatenate([f[1] for f in fins])
    mesh.quads(_box_quads(lo, hi), "louvre")
    # a colonnade of round columns along the south front
    xs = ox + (np.arange(bays) + 0.5) * bay
    centres = np.stack([xs, np.full(bays, oy - 1.5), np.zeros(bays)], 1)
    v, f = _cylinders(centres, 0.25, STOREY_M)
    mesh.add(v, f, "column")


def building_triangles(storeys: int, bays: int) -> int:
    """Triangles of one generated building (closed form of :func:`_building`)."""
    windows = storeys * bays
    return 10 + 2 * windows * 10 + windows * 3 * 12 + bays * (4 * COLUMN_SEGMENTS - 4)


def generated_model(triangles: int, storeys: int = 6, bays: int = 6) -> GeneratedModel:
    """A district of about ``triangles`` triangles (at least one building, plus a 2-triangle ground).

    Buildings of ``bays`` windows a storey and ``storeys`` ± 2 storeys (seeded, so the model is
    the same every run) stand in a square grid; buildings are added while the total stays within
    half a building of the request.
    """
    if triangles < 1:
        raise ValueError(f"a model needs at least one triangle, not {triangles}")
    rng = np.random.default_rng(7)
    heights: list[int] = []
    total = 2
    while not heights or total + building_triangles(storeys, bays) / 2 <= triangles:
        levels = storeys if not heights else int(max(1, storeys + rng.integers(-2, 3)))
        heights.append(levels)
        total += building_triangles(levels, bays)
    count = len(heights)
    columns = math.ceil(math.sqrt(count))
    pitch = np.array([BUILDING_SIZE_M[0] + STREET_M, BUILDING_SIZE_M[1] + STREET_M + 2.0])
    mesh = _Mesh()
    for k, levels in enumerate(heights):
        i, j = divmod(k, columns)
        _building(mesh, np.array([j * pitch[0], i * pitch[1], 0.0]), levels, bays)
    extent = np.array([columns * pitch[0], math.ceil(count / columns) * pitch[1]])
    margin = 20.0
    lo = np.array([-margin, -margin - 2.0, 0.0])
    hi = np.array([extent[0] + margin, extent[1] + margin, 0.0])
    ground = np.array([[[lo[0], lo[1], 0.0], [hi[0], lo[1], 0.0], [hi[0], hi[1], 0.0], [lo[0], hi[1], 0.0]]])
    mesh.quads(ground, "ground")
    vertices, faces, groups = mesh.merged()
    return GeneratedModel(vertices, faces, groups, count, _probes(count, columns, pitch))


def _probes(count: int, columns: int, pitch: np.ndarray, n: int = 11) -> np.ndarray:
    """``n`` probes: workplane points (0.8 m, facing up) in the streets east of buildings and
    points 5 cm in front of south facades (facing south) at the first storey's window sill."""
    width, depth = BUILDING_SIZE_M
    rows = []
    for k in range(n):
        i, j = divmod((k * 7919) % count, columns)
        x0, y0 = j * pitch[0], i * pitch[1]
        if k % 2 == 0:
            rows.append([x0 + width + STREET_M / 2, y0 + depth / 2, 0.8, 0.0, 0.0, 1.0])
        else:
            rows.append([x0 + width * (0.1 + 0.07 * k), y0 - 0.05, 0.5, 0.0, -1.0, 0.0])
    return np.array(rows)


def write_obj(model: GeneratedModel, path: Path) -> Path:
    """Write ``model`` as an OBJ (metres, Z up, ``usemtl`` per material) with a scene.toml beside it
    that names the units and the up axis, and its probes as probes.csv; returns the scene.toml's path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    groups = np.asarray(model.groups, dtype=object)
    order = np.argsort(groups, kind="stable")
    with open(path, "w", encoding="utf-8") as out:
        out.write(f"# generated: {model.buildings} buildings, {model.triangles} triangles\n")
        np.savetxt(out, model.vertices, fmt="v %.4f %.4f %.4f")
        faces = model.faces[order] + 1
        names = groups[order]
        starts = np.flatnonzero(np.r_[True, names[1:] != names[:-1]])
        ends = np.r_[starts[1:], len(names)]
        for start, end in zip(starts, ends):
            out.write(f"usemtl {names[start]}\n")
            np.savetxt(out, faces[start:end], fmt="f %d %d %d")
    np.savetxt(path.with_name("probes.csv"), model.probes, fmt="%.4f", delimiter=",", header="x,y,z,nx,ny,nz",
               comments="")
    toml = path.with_name("scene.toml")
    toml.write_text(f'[mesh]\npath = "{path.name}"\nunits = "m"\nup = "z"\n\n'
                    '[materials]\ndefault = 0.5\nground = 0.2\nglass = 0.1\n', encoding="utf-8")
    return toml
