"""Radiance scene files (.rad) as scenes: surfaces, materials, openings, errors, and a probe
through a roof light against the closed-form view factor."""
import csv

import numpy as np
import pytest

from app.cli import main
from render.scene import SceneError, load_scene
from render.scene.rad_reader import read_rad
from render.scene.rad_tessellation import CHORDAL_ERROR_M

MATERIALS = """\
# materials
void plastic wall_mat
0
0
5 0.5 0.5 0.5 0 0
void glass clear_glass
0
0
3 0.96 0.96 0.96
void alias grey wall_mat
"""


def write(tmp_path, text, name="scene.rad"):
    path = tmp_path / name
    path.write_text(text)
    return path


def areas(mesh):
    v, f = mesh.vertices, mesh.faces
    return np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1) / 2


def group_area(mesh, name):
    return float(areas(mesh)[np.array(mesh.groups) == name].sum())


def test_polygons_concave_and_seamed_keep_their_area_and_front(tmp_path):
    # An L (4×4 less a 2×2 corner: 12 m²) and a 4×4 square with a 2×2 hole joined by a seam
    # (Radiance's way of writing a hole: 12 m²), both facing +z by their vertex order.
    text = MATERIALS + """
wall_mat polygon ell
0
0
18  0 0 0  4 0 0  4 2 0  2 2 0  2 4 0  0 4 0
grey polygon holed
0
0
30  10 0 0  14 0 0  14 4 0  10 4 0  10 0 0
    11 1 0  11 3 0  13 3 0  13 1 0  11 1 0
"""
    mesh = read_rad(write(tmp_path, text))
    assert group_area(mesh, "wall_mat") == pytest.approx(12.0)
    assert group_area(mesh, "grey") == pytest.approx(12.0)
    v, f = mesh.vertices, mesh.faces
    normals = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    assert (normals[areas(mesh) > 0, 2] > 0).all()
    # the hole stays open: no triangle covers its centre (12, 2)
    a, b, c = (v[f[:, i], :2] for i in range(3))
    def side(p, q):
        return (q[:, 0] - p[:, 0]) * (2 - p[:, 1]) - (q[:, 1] - p[:, 1]) * (12 - p[:, 0])
    inside = (side(a, b) >= 0) & (side(b, c) >= 0) & (side(c, a) >= 0) & (areas(mesh) > 1e-12)
    assert not inside.any()
    assert mesh.reflectance == {"wall_mat": pytest.approx(0.5), "grey": pytest.approx(0.5)}


def test_curved_surfaces_are_tessellated_to_their_closed_form_areas(tmp_path):
    text = MATERIALS + """
wall_mat ring disc   0 0 8  0 0 0  0 0 1  0.5 1.0
wall_mat cylinder column   0 0 7  5 0 0  5 0 3  0.25
wall_mat cone spire   0 0 8  9 0 0  9 0 2  1 0
wall_mat sphere ball   0 0 4  0 9 1  0.5
"""
    mesh = read_rad(write(tmp_path, text))

    def sides(radius):   # the fewest sides whose chord stays within 5 mm of the circle
        return max(8, int(np.ceil(np.pi / np.arccos(1.0 - 0.005 / radius))))

    assert (sides(1.0), sides(0.25)) == (32, 16) and CHORDAL_ERROR_M == 0.005
    polygon = np.sin(2 * np.pi / sides(1.0)) * sides(1.0) / (2 * np.pi)   # inscribed 32-gon / circle
    a = areas(mesh)
    v = mesh.vertices[mesh.faces].mean(axis=1)
    disc, column = np.abs(v[:, 2]) < 1e-9, (np.abs(v[:, 0] - 5) < 0.3) & (np.abs(v[:, 1]) < 0.3)
    spire, ball = np.abs(v[:, 0] - 9) < 1.1, np.abs(v[:, 1] - 9) < 0.6
    assert a[disc].sum() == pytest.approx(np.pi * (1.0 - 0.25) * polygon, rel=1e-9)
    assert a[column].sum() == pytest.approx(2 * 0.25 * 3 * np.sin(np.pi / sides(0.25)) * sides(0.25), rel=1e-9)
    assert a[spire].sum() == pytest.approx(np.pi * 1 * np.hypot(1, 2), rel=0.01)
    assert a[ball].sum() == pytest.approx(4 * np.pi * 0.25, rel=0.012)
    assert (a > 0).all()   # no slivers at the cone's apex


def test_holes_open_whichever_way_they_are_drawn_and_wherever_the_seam_starts(tmp_path):
    """Radiance counts edge crossings (face.c): a seamed hole drawn the same way round as its
    outline is still a hole, and a seam may leave the outline at any of its vertices."""
    text = MATERIALS + """
wall_mat polygon same_way 0 0 30  0 0 0 4 0 0 4 4 0 0 4 0 0 0 0  1 1 0 3 1 0 3 3 0 1 3 0 1 1 0
wall_mat polygon from_a_middle_vertex 0 0 30  14 0 0 14 4 0  13 3 0 11 3 0 11 1 0 13 1 0 13 3 0  14 4 0 10 4 0 10 0 0
"""
    mesh = read_rad(write(tmp_path, text))
    v, f = mesh.vertices, mesh.faces
    centre = v[f].mean(axis=1)
    first = centre[:, 0] < 5
    assert areas(mesh)[first].sum() == pytest.approx(12.0)
    assert areas(mesh)[~first].sum() == pytest.approx(12.0)
    for cx in (2.0, 12.0):   # no triangle covers a hole's centre
        a, b, c = (v[f[:, i], :2] - [cx, 2.0] for i in range(3))
        def cross(p, q):
            return p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0]
        inside = (cross(a, b) > 0) & (cross(b, c) > 0) & (cross(c, a) > 0)
        assert not inside.any()


def test_quads_concave_and_tiny_ones_far_off_keep_area_and_front(tmp_path):
    # a dart ABCD whose reflex corner is B (its inside diagonal is BD), and a 1 cm square
    # 5·10⁶ m from the origin: both facing +z
    text = MATERIALS + """
wall_mat polygon dart 0 0 12  0 0 0  2 1 0  4 0 0  2 4 0
wall_mat polygon far 0 0 12  5000000 5000000 0  5000000.01 5000000 0  5000000.01 5000000.01 0  5000000 5000000.01 0
"""
    mesh = read_rad(write(tmp_path, text))
    v, f = mesh.vertices, mesh.faces
    normals = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    assert (normals[:, 2] > 0).all()
    far = v[f[:, 0], 0] > 1e6
    assert areas(mesh)[~far].sum() == pytest.approx(4.0 * 4 / 2 - 4.0 * 1 / 2)   # the dart: 8 − 2 = 6 m²
    assert areas(mesh)[far].sum() == pytest.approx(1e-4, rel=1e-3)


def test_materials_follow_the_modifier_chain(tmp_path):
    """A texture passes its surfaces to its own modifier (obj2rad's smoothed faces, T-nor, a
    later definition replacing an earlier); an illum is its alternate material; void surfaces are
    invisible; trans without transmission is opaque; a quoted word and a # inside a name are words."""
    text = MATERIALS + """
wall_mat texfunc T-nor 4 dx dy dz tmesh.cal 0 9 0 0 1 0 0 1 0 0 1
T-nor polygon smooth_wall 0 0 9  0 0 0 1 0 0 0 1 0
clear_glass texfunc T-nor 4 dx dy dz tmesh.cal 0 9 0 0 1 0 0 1 0 0 1
T-nor polygon smooth_pane 0 0 9  0 0 1 1 0 1 0 1 1
void illum window_light 1 clear_glass 0 3 100 100 100
window_light polygon lit_pane 0 0 9  0 0 2 1 0 2 0 1 2
void illum panel_light 1 wall_mat 0 3 100 100 100
panel_light polygon lit_panel 0 0 9  0 0 3 1 0 3 0 1 3
void polygon invisible 0 0 9  0 0 4 1 0 4 0 1 4
void trans "frosted#2" 0 0 7 0.2 0.2 0.2 0 0 0 0
frosted#2 polygon matt 0 0 9  0 0 5 1 0 5 0 1 5
void BSDF blind 6 0 "my blind.xml" 0 1 0 . 0 0
blind polygon shade 0 0 9  0 0 6 1 0 6 0 1 6
"""
    mesh = read_rad(write(tmp_path, text))
    heights = mesh.vertices[mesh.faces[:, 0], 2]
    assert dict(zip(heights.tolist(), mesh.groups)) == {0.0: "wall_mat", 3.0: "wall_mat", 5.0: "frosted#2"}
    assert mesh.reflectance == {"wall_mat": pytest.approx(0.5), "frosted#2": pytest.approx(0.2)}
    notes = " ".join(mesh.notes)
    assert "openings (1 BSDF, 2 glass)" in notes   # the illum over a pane is its glass
    assert "1 surfaces modified by void" in notes


def test_commands_sky_generators_degenerate_and_inside_out_surfaces(tmp_path):
    text = "!gensky 3 21 12 +s\nskyfunc glow sky_glow 0 0 4 1 1 1 0\nsky_glow source sky 0 0 4 0 0 1 180\n" + MATERIALS + """
wall_mat cylinder pole 0 0 7  0 0 0  0 0 3  0
wall_mat ring flat 0 0 8  0 0 0  0 0 1  1 1
wall_mat cylinder column 0 0 7  5 0 0  5 0 3  -0.25
wall_mat tube shaft 0 0 7  8 0 0  8 0 3  0.25
"""
    mesh = read_rad(write(tmp_path, text))
    notes = " ".join(mesh.notes)
    assert "2 degenerate curved surfaces" in notes and "1 source primitives" in notes
    assert "1 sky commands (gensky" in notes
    v, f = mesh.vertices, mesh.faces
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    centre = v[f].mean(axis=1)
    radial = np.einsum("ij,ij->i", n[:, :2], centre[:, :2] - np.where(centre[:, :1] < 6.5, [[5.0, 0.0]], [[8.0, 0.0]]))
    assert (radial < 0).all()   # a negative radius and a tube both face inwards


@pytest.mark.parametrize("text, match", [
    ("void plastic m 0 0 5 .5 .5 .5 0 0\nm polgon p 0 0 9 0 0 0 1 0 0 0 1 0\n", r"scene\.rad:2: unknown primitive type 'polgon'"),
    ("void instance room 1 room.oct 0 0\n", r"scene\.rad:1: instance 'room' places the compiled file 'room.oct'"),
    ("void glass g 0 0 3 .9 .9 .9\ng polygon p 0 0 9 0 0 0 1 0 0 0 1 0\n",
     r"no opaque surface to draw \(surfaces that let light through .*1 glass"),
])
def test_refused_files_say_why(tmp_path, text, match):
    with pytest.raises(SceneError, match=match):
        load_scene(write(tmp_path, text))


def test_scene_toml_lists_a_materials_file_before_the_model(tmp_path):
    write(tmp_path, MATERIALS, name="materials.mat")
    write(tmp_path, "wall_mat polygon floor 0 0 12  0 0 0 1 0 0 1 1 0 0 1 0\n"
                    "clear_glass polygon pane 0 0 12  0 0 1 1 0 1 1 1 1 0 1 1\n", name="model.rad")
    toml = write(tmp_path, '[mesh]\npath = ["materials.mat", "model.rad"]\nunits = "m"\nup = "z"\n'
                           '[materials]\nwall_mat = 0.3\n', name="scene.toml")
    scene = load_scene(toml)
    assert len(scene.faces) == 2 and "openings (1 glass)" in " ".join(scene.report.notes)
    assert np.allclose(scene.face_albedo, 0.3)   # scene.toml's reflectance over the file's 0.5
    alone = load_scene(tmp_path / "model.rad")
    assert len(alone.faces) == 4 and "not defined in these files" in " ".join(alone.report.notes)
    write(tmp_path, '[mesh]\npath = ["materials.mat", "model.obj"]\nunits = "m"\nup = "z"\n', name="bad.toml")
    (tmp_path / "model.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(SceneError, match=r"only Radiance files \(\.rad, \.mat\) are read several as one"):
        load_scene(tmp_path / "bad.toml")


def test_glass_and_sources_are_openings_with_notes(tmp_path):
    text = MATERIALS + """
clear_glass polygon pane
0
0
12  0 0 3  1 0 3  1 1 3  0 1 3
wall_mat polygon roof
0
0
12  0 0 3  0 -1 3  1 -1 3  1 0 3
void light sun_mat 0 0 3 1e6 1e6 1e6
sun_mat source sun 0 0 4 0 0 1 0.5
undefined_mat polygon far
0
0
9  0 0 9  1 0 9  1 1 9
"""
    scene = load_scene(write(tmp_path, text))
    assert scene.faces.shape[0] == 3   # the roof's two triangles and the undefined material's one
    notes = " ".join(scene.report.notes)
    assert "materials named" not in notes   # the file's unused materials are not the scene file's
    assert "up axis z (Radiance's convention)" in notes
    assert "openings (1 glass)" in notes and "no transmission loss" in notes
    assert "left out: 1 source" in notes
    assert "not defined in these files, read as opaque: undefined_mat" in notes


@pytest.mark.parametrize("text, match", [
    ("!xform -t 1 0 0 room.rad\n", r"1 inline command that this reader does not run:\n  .*scene\.rad:1: !xform -t 1 0 0 room\.rad"),
    ("void plastic m\n0\n0\n5 .5 .5 .5 0 0\nm polygon p\n0\n0\n8 0 0 0 1 0 0 1 1\n",
     r"scene\.rad:5: polygon 'p' needs 3 reals per vertex and at least 3 vertices, got 8"),
    ("void plastic m\n0\n0\n5 .5 .5 .5 0\n", r"scene\.rad:1: file ends inside a primitive \(expected real arguments\)"),
    ("void plastic m\n0\n0\nfive .5 .5 .5 0 0\n", r"scene\.rad:4: expected the number of real arguments, got 'five'"),
    ("void plastic m 0 0 5 .5 .5 nan 0 0\n", r"scene\.rad:1: real argument of plastic 'm' is not finite"),
    ("void plastic m 0 0 5 .5 .5 .5 0 0\nm sphere s 0 0 3 0 0 1\n", r"scene\.rad:2: sphere 's' needs 4 real arguments, got 3"),
])
def test_malformed_files_name_the_line(tmp_path, text, match):
    with pytest.raises(SceneError, match=match):
        load_scene(write(tmp_path, text))


def room_with_roof_light(half: float, height: float, hole: float) -> str:
    """A closed 2·half square room of the given height whose roof has a square glazed hole."""
    h, t, s = half, height, hole / 2
    def poly(mat, name, pts):
        flat = " ".join(f"{x:g} {y:g} {z:g}" for x, y, z in pts)
        return f"{mat} polygon {name}\n0\n0\n{3 * len(pts)} {flat}\n"
    walls = [poly("wall_mat", "floor", [(-h, -h, 0), (-h, h, 0), (h, h, 0), (h, -h, 0)])]
    corners = [(-h, -h), (h, -h), (h, h), (-h, h)]
    for i in range(4):
        (x0, y0), (x1, y1) = corners[i], corners[(i + 1) % 4]
        walls.append(poly("wall_mat", f"wall{i}", [(x0, y0, 0), (x1, y1, 0), (x1, y1, t), (x0, y0, t)]))
    # the roof: the outer square, then the hole the other way round, joined by a seam
    roof = [(-h, -h, t), (h, -h, t), (h, h, t), (-h, h, t), (-h, -h, t),
            (-s, -s, t), (-s, s, t), (s, s, t), (s, -s, t), (-s, -s, t)]
    walls.append(poly("wall_mat", "roof", roof))
    walls.append(poly("clear_glass", "roof_light", [(-s, -s, t), (s, -s, t), (s, s, t), (-s, s, t)]))
    return MATERIALS + "".join(walls)


def corner_view_factor(a: float, b: float, c: float) -> float:
    """Point to a parallel a × b rectangle at height c above one of its corners (Howell's
    catalogue of configuration factors, C-11): F = (1/2π)[A/√(1+A²) atan(B/√(1+A²)) + B/√(1+B²) atan(A/√(1+B²))]."""
    A, B = a / c, b / c
    return (A / np.sqrt(1 + A * A) * np.arctan(B / np.sqrt(1 + A * A))
            + B / np.sqrt(1 + B * B) * np.arctan(A / np.sqrt(1 + B * B))) / (2 * np.pi)


def test_probe_under_a_roof_light_matches_the_view_factor(tmp_path, gl_context):
    """Uniform sky L through a 1.5 m glazed hole 3 m above the floor of a closed room: at the
    centre of the floor E = π L · 4 F(0.75, 0.75, 3), the glass an opening (no loss)."""
    scene = write(tmp_path, room_with_roof_light(half=4.0, height=3.0, hole=1.5))
    points = write(tmp_path, "0 0 0.0 0 0 1\n1 0.5 0 0 0 1\n", name="grid.pts")
    out = tmp_path / "out.csv"
    assert main(["probe", str(scene), "--points", str(points), "--out", str(out), "--sky", "uniform",
                 "--luminance", "1000", "--no-sun"]) == 0
    lux = [float(r["illuminance_lx"]) for r in csv.DictReader(out.open())]
    centre = np.pi * 1000 * 4 * corner_view_factor(0.75, 0.75, 3.0)
    # seen from (1, 0.5) the hole spans x ∈ [−1.75, −0.25], y ∈ [−1.25, 0.25]: the rectangles with a
    # corner above the point, x to 1.75 less x to 0.25, on both sides of y = 0
    off = np.pi * 1000 * (corner_view_factor(1.75, 1.25, 3) + corner_view_factor(1.75, 0.25, 3)
                          - corner_view_factor(0.25, 1.25, 3) - corner_view_factor(0.25, 0.25, 3))
    np.testing.assert_allclose(lux, [centre, off], rtol=0.005)   # measured: 0.03 %, 0.06 %


def test_curved_surfaces_cost_triangles_by_their_size_within_the_chordal_error(tmp_path):
    """A curved surface is cut into as few triangles as keep it within the chordal error (5 mm
    by default): every rim chord's midpoint and every sphere face lies within it of the true
    surface, a small sphere costs tens of triangles, a large one more, and the note says how many."""
    text = MATERIALS + """
wall_mat sphere knob   0 0 4  0 0 1  0.02
wall_mat sphere ball   0 0 4  5 0 1  0.5
wall_mat cylinder rail   0 0 7  0 5 0  4 5 0  0.05
wall_mat cylinder column   0 0 7  9 0 0  9 0 3  1.0
"""
    mesh = read_rad(write(tmp_path, text))
    v, f = mesh.vertices, mesh.faces
    centre = v[f].mean(axis=1)
    knob, ball = np.linalg.norm(centre - [0, 0, 1], axis=1) < 0.1, np.linalg.norm(centre - [5, 0, 1], axis=1) < 0.6
    rail, column = np.abs(centre[:, 1] - 5) < 0.1, np.abs(centre[:, 0] - 9) < 1.1
    assert knob.sum() == 20 and ball.sum() == 1280        # icosphere levels 0 and 3
    for mask, c, r in ((knob, [0, 0, 1], 0.02), (ball, [5, 0, 1], 0.5)):
        a, b, d = (v[f[mask, i]] for i in range(3))
        n = np.cross(b - a, d - a)
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        depth = r - np.abs(np.einsum("ij,ij->i", n, a - np.asarray(c, float)))   # face plane below the sphere
        assert depth.max() <= 0.005 + 1e-12
    for mask, axis_xy, r, expected_sides in ((rail, None, 0.05, 8), (column, (9.0, 0.0), 1.0, 32)):
        edges = np.concatenate([f[mask][:, [0, 1]], f[mask][:, [1, 2]], f[mask][:, [2, 0]]])
        a, b = v[edges[:, 0]], v[edges[:, 1]]
        if axis_xy is None:       # the rail runs along x at y = 5, z = 0
            off = np.stack([(a + b)[:, 1] / 2 - 5, (a + b)[:, 2] / 2], axis=1)
            along = np.abs(a[:, 0] - b[:, 0]) < 1e-9
        else:                     # the column stands along z
            off = (a + b)[:, :2] / 2 - np.asarray(axis_xy)
            along = np.abs(a[:, 2] - b[:, 2]) < 1e-9
        rim = along & (np.linalg.norm(a - b, axis=1) < 2 * r)
        assert (r - np.linalg.norm(off[rim], axis=1)).max() <= 0.005 + 1e-12
        assert mask.sum() == 2 * expected_sides
    assert "4 curved surfaces tessellated to within 5 mm (mesh.chordal_error): " f"{len(f)} triangles" in mesh.notes
    finer = read_rad(write(tmp_path, text), chordal_error_m=0.001)
    assert len(finer.faces) > len(f)


def test_scene_toml_sets_the_chordal_error_in_metres_whatever_the_files_units(tmp_path):
    """mesh.chordal_error is in metres: a 2 ft (0.61 m) sphere in a file in feet is cut as a
    0.61 m sphere is; a coarser error costs fewer triangles, and a bad one is refused."""
    write(tmp_path, MATERIALS + "wall_mat sphere ball  0 0 4  0 0 3  2\n", name="ball.rad")

    def faces(extra, units="ft"):
        toml = write(tmp_path, f'[mesh]\npath = "ball.rad"\nunits = "{units}"\nup = "z"\n{extra}', name="scene.toml")
        return len(load_scene(toml).faces)

    radius_m = 2 * 0.3048
    level = next(s for s in range(5) if radius_m * [0.20535, 0.06583, 0.01775, 0.00453, 0.00114][s] <= 0.005)
    assert faces("") == 20 * 4 ** level == 1280
    assert faces("chordal_error = 0.05\n") == 80 < faces("")
    assert faces("", units="m") == 5120            # a 2 m sphere
    for bad in ("0", "-1", '"fine"'):
        with pytest.raises(SceneError, match="chordal_error"):
            faces(f"chordal_error = {bad}\n")


def test_a_radiance_file_without_an_extension_is_read_by_its_content(tmp_path):
    """Radiance models are usually named without an extension (``cabin``, ``furniture``): such a
    file is read as Radiance when its first line that is not a comment or a command is
    ``modifier type identifier``, alone or in scene.toml's list; another file without an extension
    is refused with the reason, not with a question about its up axis."""
    write(tmp_path, MATERIALS, name="materials")
    write(tmp_path, "# a cabin\n\nwall_mat polygon floor 0 0 12  0 0 0 1 0 0 1 1 0 0 1 0\n", name="cabin")
    scene = load_scene(tmp_path / "cabin")
    assert len(scene.faces) == 2 and "read as a Radiance scene by its content" in " ".join(scene.report.notes)
    toml = write(tmp_path, '[mesh]\npath = ["materials", "cabin"]\nunits = "m"\nup = "z"\n', name="scene.toml")
    assert np.allclose(load_scene(toml).face_albedo, 0.5)       # the materials file's grey
    write(tmp_path, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", name="mystery")
    with pytest.raises(SceneError, match="no file extension, and the file does not read as a Radiance scene"):
        load_scene(tmp_path / "mystery")
    (tmp_path / "blob").write_bytes(b"\x00\x01polygon floor\n")
    with pytest.raises(SceneError, match="no file extension"):
        load_scene(tmp_path / "blob")


def test_every_inline_command_is_listed_in_one_refusal_with_the_xform_line(tmp_path):
    """A model whose inline commands were not expanded is refused once, with every command (file
    and line) and the xform command line that expands them, not one command per attempt; sky
    commands are still left out with a note."""
    write(tmp_path, MATERIALS, name="materials")
    write(tmp_path, "!genbox wall_mat box 1 1 1\nwall_mat polygon floor 0 0 12  0 0 0 1 0 0 1 1 0 0 1 0\n"
                    "!gensky 6 21 12 +s\n!xform -t 2 0 0 chair.rad\n", name="cabin")
    with pytest.raises(SceneError) as info:
        read_rad([tmp_path / "materials", tmp_path / "cabin"])
    message = str(info.value)
    assert message.startswith("2 inline commands that this reader does not run:")
    assert "cabin:1: !genbox wall_mat box 1 1 1" in message and "cabin:4: !xform -t 2 0 0 chair.rad" in message
    assert "gensky" not in message
    assert f"`cd {tmp_path} && xform materials cabin > flat.rad`" in message


def test_ignored_material_features_are_named_in_the_notes(tmp_path):
    """Patterns and textures (ignored: the plain material's reflectance is used) and mirrors and
    metals (read as diffuse, opaque) are named in the loader's notes, counted by type."""
    text = MATERIALS + """
void brightfunc dirt
2 dirt dirt.cal
0
0
dirt plastic dirty_wall
0
0
5 .5 .5 .5 0 0
void colorpict photo
7 red green blue photo.hdr . frac(Lu) frac(Lv)
0
0
photo plastic poster
0
0
5 .4 .4 .4 0 0
void mirror silver
0
0
3 .9 .9 .9
dirty_wall polygon a 0 0 12  0 0 0 1 0 0 1 1 0 0 1 0
dirty_wall polygon b 0 0 12  2 0 0 3 0 0 3 1 0 2 1 0
poster polygon c 0 0 12  4 0 0 5 0 0 5 1 0 4 1 0
silver polygon d 0 0 12  6 0 0 7 0 0 7 1 0 6 1 0
wall_mat texfunc bumps
4 dx dy dz bump.cal
0
0
bumps polygon e 0 0 12  8 0 0 9 0 0 9 1 0 8 1 0
"""
    notes = " ".join(read_rad(write(tmp_path, text)).notes)
    assert "textures and patterns ignored (brightfunc ×2, colorpict ×1, texfunc ×1)" in notes
    assert "specular surfaces read as diffuse and opaque (1 mirror)" in notes
    plain = " ".join(read_rad(write(tmp_path, MATERIALS + "wall_mat polygon a 0 0 12  0 0 0 1 0 0 1 1 0 0 1 0\n",
                                    name="plain.rad")).notes)
    assert "textures" not in plain and "specular" not in plain


def test_an_octree_instance_is_refused_with_commands_that_flatten_it_or_left_out_on_request(tmp_path):
    text = ("void plastic m 0 0 5 .5 .5 .5 0 0\n"
            "m polygon floor 0 0 12  0 0 0 4 0 0 4 4 0 0 4 0\n"
            "void instance chairs 7 furniture/chairs.oct -t 1 2 0 -rz 90 0 0\n")
    path = write(tmp_path, text)
    with pytest.raises(SceneError) as refused:
        load_scene(path)
    message = str(refused.value)
    assert "getinfo furniture/chairs.oct" in message                      # shows the oconv line that made it
    assert "xform -t 1 2 0 -rz 90 furniture/chairs.rad > chairs_flat.rad" in message
    assert "--skip-instances" in message and "overstate" in message
    scene = load_scene(path, skip_instances=True)
    assert len(scene.faces) == 2
    assert any("left out 1 instance" in n and "OVERSTATED" in n for n in scene.report.notes)
    toml = write(tmp_path, '[mesh]\npath = "scene.rad"\nunits = "m"\nup = "z"\nskip_instances = true\n',
                 name="scene.toml")
    assert len(load_scene(toml).faces) == 2
