"""Scene loading: formats, frames, units, large coordinates, and every bad-input case."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from render.scene import SceneError, load_probe_points, load_scene, read_probe_table, scene_from_arrays
from sky_models.errors import InputError
from tests.support import REPO_ROOT
from tests.support.meshes import write_gltf

BOX = trimesh.creation.box(bounds=[[0.0, 0.0, 0.0], [2.0, 3.0, 4.0]])


def obj_text(vertices, faces, header=""):
    lines = [header] if header else []
    lines += [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in np.asarray(vertices, float)]
    lines += ["f " + " ".join(str(i + 1) for i in f) for f in faces]
    return "\n".join(lines) + "\n"


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def outward(scene):
    """True per face where the normal points away from the scene's vertex centroid."""
    c = scene.vertices.mean(axis=0)
    fc = scene.vertices[scene.faces].mean(axis=1)
    return np.einsum("ij,ij->i", fc - c, scene.face_normals) > 0


# --------------------------------------------------------------------------- good inputs

def test_obj_box_loads_with_outward_unit_normals(tmp_path):
    p = write(tmp_path, "box.obj", obj_text(BOX.vertices, BOX.faces))
    s = load_scene(p, up="z")
    assert s.faces.shape == (12, 3) and s.faces.dtype == np.int32
    assert s.vertices.dtype == np.float64
    np.testing.assert_allclose(np.linalg.norm(s.face_normals, axis=1), 1.0)
    assert outward(s).all()
    assert s.report.normals_fixed == 0 and s.report.zero_area_faces_dropped == 0
    np.testing.assert_array_equal(s.bounds, [[0, 0, 0], [2, 3, 4]])
    assert s.face_albedo.dtype == np.float32 and np.all(s.face_albedo == 0.5)
    # the default camera looks from the south-east, above
    d = s.camera.position - s.camera.target
    assert d[0] > 0 and d[1] < 0 and d[2] > 0


def test_obj_polygons_negative_indices_and_materials(tmp_path):
    text = ("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nusemtl floor\nf -4 -3 -2 -1\n"
            "v 0 0 1\nv 1 0 1\nv 1 1 1\no wall\nusemtl glass\nf 5/1/1 6/2/1 7/3/1\n")
    s = load_scene(write(tmp_path, "q.obj", text), up="z")
    assert s.faces.shape == (3, 3)
    assert s.material_names == ("floor", "glass")
    np.testing.assert_array_equal(s.face_material, [0, 0, 1])


def test_gltf_y_up_rotated_to_z_up(tmp_path):
    # a glTF box 2 (x) × 4 (y, up) × 6 (z); its faces on the -Z side are material "front"
    box = trimesh.creation.box(bounds=[[0, 0, -6], [2, 4, 0]])
    n = box.face_normals
    front = n[:, 2] < -0.5
    top = n[:, 1] > 0.5
    parts = [("front", box.vertices, box.faces[front]), ("body", box.vertices, box.faces[~front])]
    p = write_gltf(tmp_path / "b.gltf", parts)
    for s in (load_scene(p), load_scene(p, up="y")):  # glTF defaults to y-up
        assert s.up_axis == "y"
        np.testing.assert_allclose(s.bounds, [[0, 0, 0], [2, 6, 4]], atol=1e-6)
        fi = s.material_names.index("front")
        np.testing.assert_allclose(s.face_normals[s.face_material == fi], [[0, 1, 0]] * 2,
                                   atol=1e-6)  # -Z forward faces north (+Y)
        up_faces = s.face_normals[:, 2] > 0.5
        assert up_faces.sum() == top.sum() == 2
        np.testing.assert_allclose(s.vertices[s.faces[up_faces]][..., 2], 4.0, atol=1e-6)
        # file coordinates map through the same rotation
        np.testing.assert_allclose(s.points_to_local([1, 4, -6]), [1, 6, 4], atol=1e-12)
        np.testing.assert_allclose(s.directions_to_local([0, 0, -2]), [0, 1, 0])
        np.testing.assert_allclose(s.points_from_local([1, 6, 4]), [1, 4, -6], atol=1e-12)


def test_stl_and_ply_through_trimesh(tmp_path):
    for ext in ("stl", "ply"):
        p = tmp_path / f"box.{ext}"
        BOX.export(p)
        s = load_scene(p, up="z")
        assert len(s.faces) == 12 and outward(s).all()
        assert s.report.duplicate_vertices_merged >= 0
        np.testing.assert_allclose(s.bounds, [[0, 0, 0], [2, 3, 4]])


def test_cm_units_scaled(tmp_path):
    p = write(tmp_path, "cm.obj", obj_text(BOX.vertices * 100.0, BOX.faces))
    s = load_scene(p, up="z", units="cm")
    assert s.unit_scale == 0.01
    np.testing.assert_allclose(s.bounds, [[0, 0, 0], [2, 3, 4]], rtol=1e-12)
    np.testing.assert_allclose(s.points_to_local([100, 150, 400]), [1, 1.5, 4])
    np.testing.assert_allclose(s.points_from_local([1, 1.5, 4]), [100, 150, 400])
    s_ft = load_scene(p, up="z", units="ft")
    np.testing.assert_allclose(s_ft.bounds[1], np.array([2, 3, 4]) * 100 * 0.3048)


def test_large_coordinates_shifted_to_local_and_back_exactly(tmp_path):
    offset = np.array([512_345.678, 6_123_456.789, 37.25])
    v = BOX.vertices + offset
    p = write(tmp_path, "geo.obj", obj_text(v, BOX.faces))
    s = load_scene(p, up="z")
    assert np.all(np.abs(s.vertices[:, :2]) < 10.0)  # small local coordinates
    assert s.origin[2] == 0.0  # z kept (not large)
    assert np.all(s.origin[:2] == np.floor(s.origin[:2]))
    # world = local + origin reproduces every input vertex exactly in float64
    world = s.vertices + s.origin
    rows = {tuple(r) for r in world}
    assert rows == {tuple(r) for r in v}
    probe = np.array([[512_346.1, 6_123_457.2, 38.0], [512_344.9, 6_123_455.5, 37.3]])
    back = s.points_from_local(s.points_to_local(probe))
    np.testing.assert_array_equal(back, probe)
    # translated(): 10^6 m move, still small local coordinates; moved file coordinates map
    # onto the moved geometry at the same local place relative to it
    move = np.array([1e6, -1e6, 0.0])
    s2 = s.translated(move)
    assert np.all(np.abs(s2.vertices[:, :2]) < 10.0)
    np.testing.assert_array_equal(s2.vertices + s2.origin, s.vertices + s.origin + move)
    np.testing.assert_allclose(s2.points_to_local(probe + move) + s2.origin,
                               s.points_to_local(probe) + s.origin + move, rtol=0, atol=1e-9)
    np.testing.assert_allclose(s2.points_to_local(probe + move) - s2.vertices.min(axis=0),
                               s.points_to_local(probe) - s.vertices.min(axis=0), atol=1e-9)
    np.testing.assert_allclose(s2.camera.target - s2.vertices.min(axis=0),
                               s.camera.target - s.vertices.min(axis=0), atol=1e-9)


def test_scene_from_arrays_materials_and_albedo():
    s = scene_from_arrays(BOX.vertices, BOX.faces, albedo={"a": 0.2, "b": 0.7},
                          materials=[0] * 6 + [1] * 6, material_names=["a", "b"])
    assert s.material_names == ("a", "b")
    np.testing.assert_allclose(s.face_albedo, [0.2] * 6 + [0.7] * 6, rtol=1e-6)
    with pytest.raises(SceneError, match="albedo"):
        scene_from_arrays(BOX.vertices, BOX.faces, albedo=1.5)


# --------------------------------------------------------------------------- repairs

def test_zero_area_faces_dropped_with_count(tmp_path):
    v = np.vstack([BOX.vertices, [[5, 5, 5], [6, 6, 6], [7, 7, 7]]])  # collinear
    f = np.vstack([BOX.faces, [[8, 9, 10], [0, 0, 1]]])
    s = load_scene(write(tmp_path, "z.obj", obj_text(v, f)), up="z")
    assert s.report.zero_area_faces_dropped == 2
    assert len(s.faces) == 12 and len(s.vertices) == 8
    assert any("zero-area" in n for n in s.report.notes)


def test_all_faces_zero_area_refused(tmp_path):
    p = write(tmp_path, "flat.obj", obj_text([[0, 0, 0], [1, 1, 1], [2, 2, 2]], [[0, 1, 2]]))
    with pytest.raises(SceneError, match=r"flat\.obj.*no valid face"):
        load_scene(p, up="z")


def test_flipped_normals_fixed_with_count(tmp_path):
    f = BOX.faces.copy()
    f[[0, 4, 7]] = f[[0, 4, 7]][:, ::-1]
    s = load_scene(write(tmp_path, "flip.obj", obj_text(BOX.vertices, f)), up="z")
    assert s.report.normals_fixed == 3 and outward(s).all()
    # a fully inverted closed box is turned outward
    s = scene_from_arrays(BOX.vertices, BOX.faces[:, ::-1])
    assert s.report.normals_fixed == 12 and outward(s).all()
    # two separate boxes, one inverted, each fixed on its own
    v = np.vstack([BOX.vertices, BOX.vertices + [10, 0, 0]])
    s = scene_from_arrays(v, np.vstack([BOX.faces, BOX.faces[:, ::-1] + 8]))
    assert s.report.normals_fixed == 12
    c = np.where(s.vertices[s.faces].mean(axis=1)[:, :1] < 5, [1, 1.5, 2], [11, 1.5, 2])
    fc = s.vertices[s.faces].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", fc - c, s.face_normals) > 0)


def test_open_surface_orientation_kept_but_made_consistent():
    quad = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0], [2, 1, 0]]
    down = [[0, 2, 1], [0, 3, 2], [1, 2, 5]]  # all facing -Z, consistent
    s = scene_from_arrays(quad, down)
    assert s.report.normals_fixed == 0
    np.testing.assert_allclose(s.face_normals, [[0, 0, -1]] * 3)
    s = scene_from_arrays(quad, [[0, 2, 1], [0, 3, 2], [1, 5, 2]])  # one inconsistent
    assert s.report.normals_fixed == 1
    np.testing.assert_allclose(s.face_normals, [[0, 0, -1]] * 3)


def test_duplicate_vertices_merged(tmp_path):
    v = BOX.vertices[BOX.faces].reshape(-1, 3)  # triangle soup, as STL stores it
    s = scene_from_arrays(v, np.arange(36).reshape(12, 3))
    assert s.report.duplicate_vertices_merged == 36 - 8
    assert len(s.vertices) == 8 and outward(s).all()


# --------------------------------------------------------------------------- errors

@pytest.mark.parametrize("text, match", [
    ("v 0 0 0\nv 1 0 0\nv 0 1 abc\nf 1 2 3\n", r"bad\.obj:3: vertex coordinate is not a number"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", r"bad\.obj:4: face index out of range"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 0\n", r"bad\.obj:4: face index 0"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n", r"bad\.obj:4: face index is not an integer"),
    ("v 0 0\n", r"bad\.obj:1: vertex needs 3 coordinates"),
    ("# nothing\n", r"bad\.obj: mesh is empty"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\n", r"bad\.obj: mesh is empty"),
    ("v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", r"bad\.obj: 1 vertex.*NaN or infinite.*vertex 2"),
    ("v 0 0 0\nv 1 0 0\nv 0 inf 0\nf 1 2 3\n", r"bad\.obj: .*NaN or infinite"),
])
def test_bad_obj_errors_name_file_and_problem(tmp_path, text, match):
    p = write(tmp_path, "bad.obj", text)
    with pytest.raises(SceneError, match=match):
        load_scene(p, up="z")


def test_scene_error_is_input_error():
    assert issubclass(SceneError, InputError) and issubclass(SceneError, ValueError)


def test_missing_unreadable_and_unsupported_files(tmp_path):
    with pytest.raises(SceneError, match=r"nope\.obj: mesh file not found"):
        load_scene(tmp_path / "nope.obj", up="z")
    with pytest.raises(SceneError, match=r"no_such_scene: no such scene folder or file"):
        load_scene(tmp_path / "no_such_scene")
    p = tmp_path / "junk.glb"
    p.write_bytes(b"\x00\x01garbage" * 10)
    with pytest.raises(SceneError, match=r"junk\.glb: cannot read mesh file"):
        load_scene(p)
    # a glTF cut short (a failed download): its JSON is named, not a missing file
    whole = write_gltf(tmp_path / "whole.gltf", [("body", BOX.vertices, BOX.faces)])
    cut = tmp_path / "cut.gltf"
    cut.write_text(whole.read_text()[:60])
    with pytest.raises(SceneError, match=r"cut\.gltf: cannot read mesh file \(not valid glTF JSON: .*line 1"):
        load_scene(cut)
    with pytest.raises(SceneError, match=r"x\.fbx: unsupported mesh format"):
        load_scene(write(tmp_path, "x.fbx", "x"), up="z")
    with pytest.raises(SceneError, match="scene file not found"):
        load_scene(tmp_path / "scene.toml")


def test_bare_mesh_needs_up_and_valid_units(tmp_path):
    p = write(tmp_path, "box.obj", obj_text(BOX.vertices, BOX.faces))
    with pytest.raises(SceneError, match=r"box\.obj: the up axis.*--up"):
        load_scene(p)
    with pytest.raises(SceneError, match=r"box\.obj: unknown up axis 'x'"):
        load_scene(p, up="x")
    with pytest.raises(SceneError, match=r"box\.obj: unknown units 'furlong'"):
        load_scene(p, up="z", units="furlong")
    s = load_scene(p, up="z")
    assert any("units m" in n for n in s.report.notes)


def test_scene_toml_full(tmp_path):
    write(tmp_path, "m.obj", obj_text(BOX.vertices * 1000, BOX.faces,
                                      header="usemtl concrete"))
    p = write(tmp_path, "scene.toml", """
name = "t"
[mesh]
path = "m.obj"
units = "mm"
up = "z"
[site]
latitude = 43.06
longitude = 141.35
elevation = 20
timezone = "Asia/Tokyo"
[camera]
position = [10000, -10000, 5000]
target = [1000, 1500, 0]
fov_deg = 40
[materials]
concrete = { reflectance = 0.35 }
""")
    s = load_scene(tmp_path)  # a folder works too
    assert s.name == "t" and s.source == p
    assert s.site.latitude_deg == 43.06 and s.site.timezone == "Asia/Tokyo"
    np.testing.assert_allclose(s.camera.position, [10, -10, 5])
    np.testing.assert_allclose(s.camera.target, [1, 1.5, 0])
    assert s.camera.fov_deg == 40
    np.testing.assert_allclose(s.face_albedo, 0.35, rtol=1e-6)
    np.testing.assert_allclose(s.bounds, [[0, 0, 0], [2, 3, 4]])


@pytest.mark.parametrize("body, match", [
    ("[mesh\npath=1", r"scene\.toml: invalid TOML"),
    ("name = 'x'\n", r"scene\.toml: missing table \[mesh\]"),
    ("[mesh]\nunits='m'\nup='z'\n", r"scene\.toml: missing key mesh\.path"),
    ("[mesh]\npath='m.obj'\nup='z'\n", r"scene\.toml: missing key mesh\.units"),
    ("[mesh]\npath='m.obj'\nunits='m'\n", r"scene\.toml: missing key mesh\.up"),
    ("[mesh]\npath='m.obj'\nunits='yd'\nup='z'\n", r"scene\.toml: unknown mesh\.units 'yd'"),
    ("[mesh]\npath='m.obj'\nunits='m'\nup='x'\n", r"scene\.toml: unknown mesh\.up 'x'"),
    ("[mesh]\npath='gone.obj'\nunits='m'\nup='z'\n", r"scene\.toml: mesh\.path: .*gone\.obj: mesh file not found"),
    ("[mesh]\npath='m.obj'\nunits='m'\nup='z'\n[site]\nlatitude=1\ntimezone='UTC'\n",
     r"scene\.toml: missing key site\.longitude"),
    ("[mesh]\npath='m.obj'\nunits='m'\nup='z'\n[site]\nlatitude=95\nlongitude=0\ntimezone='UTC'\n",
     r"site\.latitude must be in"),
    ("[mesh]\npath='m.obj'\nunits='m'\nup='z'\n[site]\nlatitude=0\nlongitude=0\ntimezone='Mars/Base'\n",
     r"site\.timezone 'Mars/Base'"),
    ("[mesh]\npath='m.obj'\nunits='m'\nup='z'\n[materials]\nwall=1.5\n",
     r"materials\.wall must be in \[0, 1\]"),
    ("[mesh]\npath='m.obj'\nunits='m'\nup='z'\n[materials]\nwall='grey'\n",
     r"materials\.wall must be a number"),
    ("[mesh]\npath='m.obj'\nunits='m'\nup='z'\n[materials]\nwall={colour=1}\n",
     r"missing key materials\.wall\.reflectance"),
    ("[mesh]\npath='m.obj'\nunits='m'\nup='z'\n[camera]\ntarget=[0,0,0]\n",
     r"missing key camera\.position"),
    ("[mesh]\npath='m.obj'\nunits='m'\nup='z'\n[camera]\nposition=[0,0]\ntarget=[0,0,0]\n",
     r"camera\.position\] must be 3"),
])
def test_bad_scene_toml_names_file_and_key(tmp_path, body, match):
    write(tmp_path, "m.obj", obj_text(BOX.vertices, BOX.faces))
    p = write(tmp_path, "scene.toml", body)
    with pytest.raises(SceneError, match=match):
        load_scene(p)


# --------------------------------------------------------------------------- probes

def test_probe_csv_in_scene_coordinates(tmp_path):
    s = load_scene(write(tmp_path, "cm.obj", obj_text(BOX.vertices * 100, BOX.faces)),
                   up="z", units="cm")
    p = write(tmp_path, "p.csv", "# probes\nlabel,x,y,z,nx,ny,nz\na,100,150,401,0,0,2\n\n"
                                 "b,-2,150,200,-1,0,0\n")
    pts, nrm = load_probe_points(s, p)
    np.testing.assert_allclose(pts, [[1, 1.5, 4.01], [-0.02, 1.5, 2]])
    np.testing.assert_allclose(nrm, [[0, 0, 1], [-1, 0, 0]])
    assert pts.dtype == np.float64


def test_probe_csv_saved_by_excel_with_a_byte_order_mark(tmp_path):
    """Excel's "CSV UTF-8" starts with a BOM: it is not part of the first column's name."""
    s = scene_from_arrays(BOX.vertices, BOX.faces)
    p = tmp_path / "p.csv"
    p.write_bytes("x,y,z,nx,ny,nz\r\n0.5,0.5,2,0,0,1\r\n".encode("utf-8-sig"))
    pts, nrm = load_probe_points(s, p)
    np.testing.assert_allclose(pts, [[0.5, 0.5, 2]])
    np.testing.assert_allclose(nrm, [[0, 0, 1]])


@pytest.mark.parametrize("text", [
    "x;y;z;nx;ny;nz;label\n0.5;0.5;2;0;0;1;a\n-0.25;0.5;1;-1;0;0;b\n",        # Excel in a decimal-comma locale
    "x\ty\tz\tnx\tny\tnz\tlabel\n0.5\t0.5\t2\t0\t0\t1\ta\n-0.25\t0.5\t1\t-1\t0\t0\tb\n",
    "  x   y z nx ny nz label\n0.5 0.5 2 0 0 1 a\n-0.25  0.5\t1 -1 0 0 b\n",
])
def test_probe_table_separated_by_semicolons_tabs_or_spaces(tmp_path, text):
    s = scene_from_arrays(BOX.vertices, BOX.faces)
    pts, nrm, header, rows = read_probe_table(s, write(tmp_path, "p.csv", text))
    np.testing.assert_allclose(pts, [[0.5, 0.5, 2], [-0.25, 0.5, 1]])
    np.testing.assert_allclose(nrm, [[0, 0, 1], [-1, 0, 0]])
    assert header == ["x", "y", "z", "nx", "ny", "nz", "label"]
    assert [r[-1] for r in rows] == ["a", "b"]


def test_points_files_as_radiance_tools_write_them(tmp_path):
    """rtrace splits on any white space; a header may name the normal dx,dy,dz; a trailing
    separator and a typographic minus (U+2212) are read."""
    s = scene_from_arrays(BOX.vertices, BOX.faces)
    cases = {"tabs then spaces": "0.5\t0.5\t2\t0\t0\t1\n-0.25 0.5 1 -1 0 0\n",
             "dx header": "X Y Z DX DY DZ\n0.5 0.5 2 0 0 1\n-0.25 0.5 1 -1 0 0\n",
             "trailing comma": "0.5,0.5,2,0,0,1,\n-0.25,0.5,1,-1,0,0,\n",
             "minus sign": "0.5;0.5;2;0;0;1\n\u22120.25;0.5;1;\u22121;0;0\n"}
    for name, text in cases.items():
        pts, nrm, header, _ = read_probe_table(s, write(tmp_path, "p.pts", text))
        np.testing.assert_allclose(pts, [[0.5, 0.5, 2], [-0.25, 0.5, 1]], err_msg=name)
        np.testing.assert_allclose(nrm, [[0, 0, 1], [-1, 0, 0]], err_msg=name)
    assert header == ["x", "y", "z", "nx", "ny", "nz"]


def test_radiance_points_file_without_a_header(tmp_path):
    """rtrace's input (Honeybee's and ClimateStudio's .pts grids): x y z dx dy dz per line."""
    s = load_scene(write(tmp_path, "cm.obj", obj_text(BOX.vertices * 100, BOX.faces)), up="z", units="cm")
    p = write(tmp_path, "grid.pts", "# a grid\n100 150 401 0 0 2\n\n-2\t150\t200\t-1\t0\t0\n")
    pts, nrm, header, rows = read_probe_table(s, p)
    np.testing.assert_allclose(pts, [[1, 1.5, 4.01], [-0.02, 1.5, 2]])
    np.testing.assert_allclose(nrm, [[0, 0, 1], [-1, 0, 0]])
    assert header == ["x", "y", "z", "nx", "ny", "nz"]
    assert rows == [["100", "150", "401", "0", "0", "2"], ["-2", "150", "200", "-1", "0", "0"]]
    comma = write(tmp_path, "grid.csv", "0.5,0.5,2,0,0,1,7\n")
    assert read_probe_table(s, comma)[2] == ["x", "y", "z", "nx", "ny", "nz", "column7"]


@pytest.mark.parametrize("text, match", [
    ("x,y,z,nx,ny\n0,0,0,0,0\n", r"p\.csv:1: header lacks column\(s\) nz"),
    ("x,y,z,nx,ny,nz\n0,0,0,0,0,1\n0,abc,0,0,0,1\n", r"p\.csv:3: column y is not a number"),
    ("x,y,z,nx,ny,nz\n0,0,0,0,0,1\n\n0,0,0,0,0,0\n", r"p\.csv:4: normal .* is zero"),
    ("x,y,z,nx,ny,nz\n0,0,nan,0,0,1\n", r"p\.csv:2: column z is not finite"),
    ("x,y,z,nx,ny,nz\n0,0,0,0,inf,1\n", r"p\.csv:2: column ny is not finite"),
    ("x,y,z,nx,ny,nz\n0,0,0,0,0\n", r"p\.csv:2: expected 6 values, got 5"),
    ("x,y,z,nx,ny,nz\n", r"p\.csv: probe file has a header but no rows"),
    ("", r"p\.csv: probe file is empty"),
    ("x;y;z;nx;ny;nz\n0,5;0;0;0;0;1\n", r"p\.csv:2: column x is not a number: '0,5' \(decimals are written with a point"),
    ("0,5 0 0,8 0 0 1\n", r"p\.csv:1: header lacks .*\(decimals are written with a point"),
    ("x,y,z;nx;ny;nz\n", r"p\.csv:1: header lacks column\(s\) x, y, z \("),   # split as it finds the most
    ("0 0 0 0 0 1\n0 0 0 0 1\n", r"p\.csv:2: expected 6 values, got 5 \(as on its first line\)"),
    ("0 0 0 0 0\n", r"p\.csv:1: header lacks column\(s\) x, y, z, nx, ny, nz .*Radiance"),
])
def test_probe_csv_errors_name_the_line(tmp_path, text, match):
    s = scene_from_arrays(BOX.vertices, BOX.faces)
    with pytest.raises(SceneError, match=match):
        load_probe_points(s, write(tmp_path, "p.csv", text))


def test_probe_csv_missing_file(tmp_path):
    s = scene_from_arrays(BOX.vertices, BOX.faces)
    with pytest.raises(SceneError, match=r"none\.csv: probe file not found"):
        load_probe_points(s, tmp_path / "none.csv")


def test_touching_boxes_keep_a_correct_orientation():
    # two outward boxes sharing a face: the shared edges are used by four faces, so the pieces
    # count as open surfaces (documented); nothing correct is flipped
    v = np.vstack([BOX.vertices, BOX.vertices + [2.0, 0.0, 0.0]])
    s = scene_from_arrays(v, np.vstack([BOX.faces, BOX.faces + 8]))
    assert s.report.duplicate_vertices_merged == 4 and s.report.normals_fixed == 0
    assert len(s.faces) == 24


def test_orientation_repair_is_vectorised_for_large_meshes():
    sphere = trimesh.creation.icosphere(subdivisions=6)  # 81,920 faces
    f = sphere.faces.copy()
    rng = np.random.default_rng(1)
    flip = rng.random(len(f)) < 0.3
    f[flip] = f[flip][:, ::-1]
    s = scene_from_arrays(sphere.vertices, f)
    assert s.report.normals_fixed == flip.sum()
    assert np.all(np.einsum("ij,ij->i", s.vertices[s.faces].mean(axis=1), s.face_normals) > 0)


def test_translated_y_up_scene_file_coordinates_follow():

    s = load_scene(REPO_ROOT / "sample_scenes" / "pavilion")
    move = np.array([500_000.0, 5_000_000.0, 0.0])  # world metres: east, north
    s2 = s.translated(move)
    p_file = np.array([[0.0, 3.81, 0.0]])  # on the roof, glTF frame
    file_move = np.array([500_000.0, 0.0, -5_000_000.0])  # the same move in glTF axes
    np.testing.assert_allclose(s2.points_to_local(p_file + file_move) + s2.origin,
                               s.points_to_local(p_file) + s.origin + move, atol=1e-6)
    assert np.all(np.abs(s2.vertices) < 200.0)


def test_missing_bare_mesh_reported_before_up_axis(tmp_path):
    """A missing file is 'not found', not a complaint about the missing --up."""
    with pytest.raises(SceneError, match=r"nothere\.obj: mesh file not found"):
        load_scene(tmp_path / "nothere.obj")
    with pytest.raises(SceneError, match=r"up axis"):
        p = tmp_path / "there.obj"
        p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
        load_scene(p)


def test_a_gltf_with_georeferenced_float32_vertices_says_what_precision_is_left(tmp_path):
    """glTF stores positions as float32: at a northing of 6.2·10⁶ m they step by 0.5 m, and the
    loader says so (the same box near the origin needs no such note)."""
    box = trimesh.creation.box(bounds=[[0, 0, 0], [3.3, 2.7, 1.9]])
    far = write_gltf(tmp_path / "far.gltf", [("body", box.vertices + [500123.4, 35.0, -6200456.7], box.faces)])
    notes = " ".join(load_scene(far).report.notes)
    assert "is a float32 value, which steps by 0.5 m there" in notes
    # The same mesh through a scene file (the usual layout).
    (tmp_path / "scene.toml").write_text('[mesh]\npath = "far.gltf"\nunits = "m"\nup = "y"\n')
    assert any("steps by 0.5 m" in n for n in load_scene(tmp_path).report.notes)
    near = load_scene(write_gltf(tmp_path / "near.gltf", [("body", box.vertices, box.faces)]))
    assert not any("float32" in n for n in near.report.notes)
    # An OBJ (text, any precision) with whole-metre coordinates that happen to be float32 values.
    text = "".join(f"v {x + 500000:.0f} {y + 6200000:.0f} {z:.0f}\n" for x, y, z in box.vertices) + \
        "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in box.faces)
    obj = tmp_path / "whole.obj"
    obj.write_text(text)
    assert not any("float32" in n for n in load_scene(obj, up="z").report.notes)


def test_a_bare_mesh_that_is_kilometres_wide_in_default_metres_gets_a_units_note(tmp_path):
    """A 160 m block written in millimetres, read without units, is 160 km wide: the loader says
    so and names --units; with --units mm, or at a plausible size, no such note."""
    box = trimesh.creation.box(bounds=[[0, 0, 0], [160_000, 90_000, 30_000]])
    path = tmp_path / "mm.obj"
    path.write_text("".join(f"v {x:g} {y:g} {z:g}\n" for x, y, z in box.vertices)
                    + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in box.faces))
    assert any("spans 160 km in metres" in n and "--units" in n for n in load_scene(path, up="z").report.notes)
    assert not any("spans" in n for n in load_scene(path, up="z", units="mm").report.notes)
    small = tmp_path / "m.obj"
    small.write_text(path.read_text().replace("000 ", " ").replace("000\n", "\n"))
    assert not any("spans" in n for n in load_scene(small, up="z").report.notes)
    stray = tmp_path / "stray.obj"     # a vertex no face uses, far away, does not count
    stray.write_text("v 90000 0 0\n" + "".join(f"v {x:g} {y:g} {z:g}\n" for x, y, z in box.vertices / 1000.0)
                     + "".join(f"f {a + 2} {b + 2} {c + 2}\n" for a, b, c in box.faces))
    assert not any("spans" in n for n in load_scene(stray, up="z").report.notes)
