"""The generated large models, and the loader's O(n log n) stages on them (no timing asserts)."""
import numpy as np
import pytest

from render.gpu.light_frames import SPLIT_SAMPLE, occluder_boxes
from render.scene import load_scene
from render.scene.assembly import first_seen_codes, unique_rows, used_vertices
from render.scene.mesh_readers import _read_obj_lines, _read_plain_obj
from render.validation.large_models import building_triangles, generated_model, write_obj


@pytest.mark.parametrize("storeys, bays", [(1, 1), (3, 4), (6, 6)])
def test_one_building_has_its_counted_triangles(storeys, bays):
    model = generated_model(1, storeys=storeys, bays=bays)
    assert model.buildings == 1
    assert model.triangles == building_triangles(storeys, bays) + 2     # and the ground


@pytest.mark.parametrize("target", [10_000, 100_000])
def test_a_district_is_within_half_a_building_of_the_request(target):
    model = generated_model(target)
    assert abs(model.triangles - target) <= building_triangles(8, 6) / 2
    assert model.faces.max() < len(model.vertices)
    assert set(model.groups) == {"facade", "glass", "reveal", "louvre", "column", "ground"}


def test_a_written_model_loads_with_every_triangle_and_material(tmp_path):
    model = generated_model(10_000)
    scene = load_scene(write_obj(model, tmp_path / "district.obj"))
    assert len(scene.faces) == model.triangles
    assert set(scene.material_names) == set(model.groups)
    # the probes are outside every building: in the streets or in front of south facades
    assert (tmp_path / "probes.csv").read_text().startswith("x,y,z,nx,ny,nz")


def test_the_fast_obj_reader_reads_what_the_line_reader_reads(tmp_path):
    model = generated_model(3_000)
    write_obj(model, tmp_path / "m.obj")
    text = (tmp_path / "m.obj").read_text()
    fast = _read_plain_obj(text)
    slow = _read_obj_lines(tmp_path / "m.obj", text.splitlines())
    assert fast is not None
    np.testing.assert_array_equal(fast[0], slow[0])
    np.testing.assert_array_equal(fast[1], slow[1])
    assert fast[2] == slow[2]


@pytest.mark.parametrize("text", [
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/1 2/2 3/3\n",        # v/vt indices
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\n",           # negative indices
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 4 3\n",    # a quad
    "v 0 0 0 # origin\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",     # a comment after a statement
    "v 0 0 0\nv 1 0 0\nv 0 1 0\ncurv 0 1 1 2\nf 1 2 3\n",  # a statement it does not know
    "v 0 0 zero\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",           # not a number
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n",              # an index out of range
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2\nf 3 2 1 3\n",  # uneven faces whose words add up
    "v 0 0 0 1\nv 1 0\nv 0 1 0\nf 1 2 3\n",           # uneven vertices whose words add up
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nf\nf 1 2 3\n",         # a bare f line
    "g a\rv 0 0 0\rv 1 0 0\rv 0 1 0\rf 1 2 3\r",       # classic Mac line ends
    "v 0 0 0\nv 1 0 0\nv 0 1 0\ng caf\u2028e\nf 1 2 3\n",  # a break splitlines knows
])
def test_the_fast_obj_reader_leaves_everything_else_to_the_line_reader(text):
    assert _read_plain_obj(text) is None


@pytest.mark.parametrize("names", ["usemtl brick # red", "g # none", "g wall#2", "o my thing\ng", "usemtl a\ng"])
def test_the_fast_obj_reader_names_groups_as_the_line_reader(names):
    text = f"v 0 0 0\nv 1 0 0\nv 0 1 0\n{names}\nf 1 2 3\n"
    fast = _read_plain_obj(text)
    assert fast is not None
    assert fast[2] == _read_obj_lines(None, text.splitlines())[2]


def test_unique_rows_and_codes_match_numpys_unique():
    rng = np.random.default_rng(2)
    rows = np.round(rng.random((5000, 3)) * 4, 0)
    rows[0], rows[1] = [-0.0, 1.0, 2.0], [0.0, 1.0, 2.0]     # signed zeros are one vertex
    uniq, inverse = unique_rows(rows)
    expected, expected_inverse = np.unique(rows, axis=0, return_inverse=True)
    np.testing.assert_array_equal(uniq, expected)
    np.testing.assert_array_equal(inverse, expected_inverse.reshape(-1))
    names, codes = first_seen_codes(np.array(["wall", "floor", "wall", "glass", "floor"], dtype=object))
    assert names == ("wall", "floor", "glass")
    np.testing.assert_array_equal(codes, [0, 1, 0, 2, 1])
    faces = np.array([[0, 2, 5], [5, 2, 7]])
    np.testing.assert_array_equal(used_vertices(faces, 9), np.unique(faces))


def test_boxes_chosen_on_a_sample_still_hold_every_triangle():
    model = generated_model(2 * SPLIT_SAMPLE)
    triangles = model.vertices[model.faces]
    boxes = occluder_boxes(triangles)
    assert len(boxes) == 16
    lo, hi = triangles.min(axis=1), triangles.max(axis=1)
    held = np.zeros(len(triangles), dtype=bool)
    for box_lo, box_hi in boxes:
        held |= ((lo >= box_lo - 1e-9) & (hi <= box_hi + 1e-9)).all(axis=1)
    assert held.all()
    # and they part the district: together far smaller than its bounding box
    volume = lambda a, b: float(np.prod(np.maximum(b - a, 0.1)))   # noqa: E731
    assert sum(volume(a, b) for a, b in boxes) < 0.5 * volume(lo.min(0), hi.max(0))
