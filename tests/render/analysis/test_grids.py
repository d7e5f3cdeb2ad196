"""Sensor grid generation (no GL): positions, boundaries, inside-solid exclusion and clear errors."""
from __future__ import annotations

import numpy as np
import pytest

from render.analysis.faces import face_groups
from render.analysis.grids import GridError
from render.analysis.placement import facade_grid, work_plane_grid
from render.analysis.solids import inside_solids
from render.scene import load_scene, scene_from_arrays

SAMPLES = "sample_scenes"


def _box(x0, y0, z0, x1, y1, z1):
    v = np.array([[x, y, z] for z in (z0, z1) for y in (y0, y1) for x in (x0, x1)], float)
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    f = [t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))]
    return v, np.array(f)


def _scene_box_on_ground(open_roof_sheet: bool = False):
    """A 40 m ground square, a closed 4×4×3 m box at x,y in [0,4], optionally a loose roof sheet."""
    g = np.array([[-20, -20, 0], [20, -20, 0], [20, 20, 0], [-20, 20, 0]], float)
    parts_v, parts_f, n = [g], [np.array([[0, 1, 2], [0, 2, 3]])], 4
    bv, bf = _box(0, 0, 0, 4, 4, 3)
    parts_v.append(bv), parts_f.append(bf + n)
    n += len(bv)
    if open_roof_sheet:
        parts_v.append(np.array([[-10, -10, 5], [-6, -10, 5], [-6, -6, 5], [-10, -6, 5]], float))
        parts_f.append(np.array([[0, 1, 2], [0, 2, 3]]) + n)
    return scene_from_arrays(np.vstack(parts_v), np.vstack(parts_f), name="box")


@pytest.fixture(scope="module")
def courtyard():
    return load_scene(f"{SAMPLES}/courtyard/scene.toml")


def test_courtyard_footprint_grid_keeps_only_the_courtyard(courtyard):
    # blocks span ±20 m around a 20 m × 20 m courtyard: the footprint is 40 m × 40 m; at 2 m that is
    # 20 × 20 cell-centred points, of which the 10 × 10 in the courtyard lie outside the blocks.
    grid = work_plane_grid(courtyard, 0.8, 2.0)
    assert len(grid) == 100 and grid.excluded_inside == 300
    assert np.all(np.abs(grid.points[:, :2]) < 10.0)
    np.testing.assert_allclose(grid.points[:, 2], 0.8)
    np.testing.assert_array_equal(grid.normals, np.tile([0.0, 0.0, 1.0], (100, 1)))
    assert sorted(set(grid.points[:, 0].round(6))) == [-9, -7, -5, -3, -1, 1, 3, 5, 7, 9]


def test_rectangle_grid_is_cell_centred(courtyard):
    grid = work_plane_grid(courtyard, 1.0, 2.0, rect=(0.0, 0.0, 10.0, 4.0))
    xs, ys = np.meshgrid([1.0, 3.0, 5.0, 7.0, 9.0], [1.0, 3.0])
    np.testing.assert_allclose(np.sort(grid.points[:, 0]), np.sort(xs.ravel()))
    np.testing.assert_allclose(np.sort(grid.points[:, 1]), np.sort(ys.ravel()))
    # a side not a multiple of the spacing: floor(5/2) = 2 points, centred (1.5, 3.5)
    grid = work_plane_grid(courtyard, 1.0, 2.0, rect=(0.0, 0.0, 5.0, 2.0))
    np.testing.assert_allclose(np.sort(grid.points[:, 0]), [1.5, 3.5])


def test_points_inside_a_closed_box_are_dropped_open_sheets_drop_nothing():
    scene = _scene_box_on_ground(open_roof_sheet=True)
    pts = np.array([[2, 2, 1], [5, 2, 1], [2, 2, 3.5], [-8, -8, 1], [3.9, 0.1, 2.9]], float)
    np.testing.assert_array_equal(inside_solids(scene, pts), [True, False, False, False, True])
    # footprint: XY bounds of box and sheet = x,y in [-10, 4]; 1 m spacing → 14 × 14 points,
    # 4 × 4 of them inside the box
    grid = work_plane_grid(scene, 1.0, 1.0)
    assert len(grid) == 14 * 14 - 16 and grid.excluded_inside == 16
    assert not np.any(np.all((grid.points[:, :2] > 0) & (grid.points[:, :2] < 4), axis=1))


def test_face_boundary_by_index_and_material(courtyard):
    ground = courtyard.material_names.index("ground")
    index = int(np.flatnonzero((courtyard.face_material == ground) & (courtyard.face_normals[:, 2] > 0.99))[0])
    by_index = work_plane_grid(courtyard, 0.8, 10.0, face=index)
    by_name = work_plane_grid(courtyard, 0.8, 10.0, face="ground")
    np.testing.assert_allclose(by_index.points, by_name.points)
    # the ground is 160 m square: 16 × 16 points, those inside the four blocks dropped
    assert len(by_name) + by_name.excluded_inside == 256
    assert "ground" in by_name.boundary


def test_facade_grid_lies_on_the_face_offset_along_its_normal(courtyard):
    wall = int(np.flatnonzero(np.abs(courtyard.face_normals[:, 2]) < 1e-6)[0])
    n = courtyard.face_normals[wall]
    grid = facade_grid(courtyard, wall, 1.0, offset=0.05)
    assert len(grid) > 0 and grid.kind == "facade"
    np.testing.assert_allclose(grid.normals, np.tile(n, (len(grid), 1)))
    plane = float(courtyard.vertices[courtyard.faces[wall, 0]] @ n)
    np.testing.assert_allclose(grid.points @ n - plane, 0.05, atol=1e-9)
    # inside the wall's polygon: within its z range (0..10 m)
    assert grid.points[:, 2].min() >= 0.0 and grid.points[:, 2].max() <= 10.0


@pytest.mark.parametrize("spacing, message", [(0.0, "spacing must be > 0"), (-1.0, "spacing must be > 0"),
                                              (float("nan"), "spacing must be finite"),
                                              ("abc", "spacing must be a number"),
                                              (1e-4, "at most 1,000,000")])
def test_bad_spacing_is_refused(courtyard, spacing, message):
    with pytest.raises(GridError, match=message):
        work_plane_grid(courtyard, 0.8, spacing)


def test_plane_above_the_model_is_refused(courtyard):
    with pytest.raises(GridError, match="plane at 50 m is above the model's top at 10 m"):
        work_plane_grid(courtyard, 50.0, 2.0)
    with pytest.raises(GridError, match="must be >= 0"):
        work_plane_grid(courtyard, -1.0, 2.0)


def test_open_ground_has_no_top():
    scene = load_scene(f"{SAMPLES}/open_ground/scene.toml")
    grid = work_plane_grid(scene, 5.0, 50.0)
    assert len(grid) == 16 and "ground only" in grid.boundary


@pytest.mark.parametrize("face, message", [(9999, "no face 9999"), ("glass", "no face 'glass'.*ground, walls"),
                                           # the walls' upward faces are the block roofs, 10 m up
                                           ("walls", "plane at 10.8 m is above the model's top")])
def test_face_not_found_is_refused(courtyard, face, message):
    with pytest.raises(GridError, match=message):
        work_plane_grid(courtyard, 0.8, 2.0, face=face)


def test_other_bad_boundaries(courtyard):
    wall = int(np.flatnonzero(np.abs(courtyard.face_normals[:, 2]) < 1e-6)[0])
    with pytest.raises(GridError, match="not a horizontal"):
        work_plane_grid(courtyard, 0.8, 2.0, face=wall)
    with pytest.raises(GridError, match="is horizontal"):
        facade_grid(courtyard, "0" if courtyard.face_normals[0, 2] > 0.99 else
                    int(np.flatnonzero(courtyard.face_normals[:, 2] > 0.99)[0]), 1.0)
    with pytest.raises(GridError, match="xmin < xmax"):
        work_plane_grid(courtyard, 0.8, 2.0, rect=(5, 0, 1, 4))
    with pytest.raises(GridError, match="not both"):
        work_plane_grid(courtyard, 0.8, 2.0, rect=(0, 0, 1, 1), face="ground")
    with pytest.raises(GridError, match="inside solid geometry"):
        work_plane_grid(courtyard, 0.8, 2.0, rect=(12, 12, 18, 18))  # inside a block


def test_facade_on_walls_in_several_planes_drops_only_sensors_inside_solids():
    """The courtyard's ring (blocks 10 m ≤ |x|, |y| ≤ 20 m, 10 m tall): its south-facing walls are
    the outer facade (y = −20 m, 40 × 10 sensors at 1 m) and the court's north wall (y = 10 m,
    |x| < 10 m: 20 × 10); the rest of the north block's face at y = 10 m lies against the east and
    west blocks, and two faces lie between blocks: inside solids, dropped. The house's south-facing
    walls: the outer facade (y = −3 m) and the north wall's face into the room (y = 2.75 m), each
    sensor with its plane's normal."""
    court = facade_grid(load_scene(f"{SAMPLES}/courtyard/scene.toml"), "walls:S", 1.0)
    np.testing.assert_allclose(court.normals, np.tile([0.0, -1.0, 0.0], (len(court), 1)), atol=1e-9)
    outer = np.isclose(court.points[:, 1], -20.01)
    inner = np.isclose(court.points[:, 1], 9.99)
    assert outer.sum() == 400 and inner.sum() == 200 and len(court) == 600
    assert np.all(np.abs(court.points[inner, 0]) < 10.0)
    assert court.excluded_inside == 400 and "400 inside solids dropped" in court.describe()
    assert "2 planar polygons (faces 3, 15)" in court.describe()
    house = facade_grid(load_scene(f"{SAMPLES}/house/scene.toml"), "walls:S", 1.0)
    assert np.isclose(house.points[:, 1], -3.01).sum() == 17 and np.isclose(house.points[:, 1], 2.74).sum() == 20


def _boxes_scene(boxes, materials):
    """Closed boxes (bounds) on a ground plane; ``materials(centroid, normal)`` names each face."""
    import trimesh

    parts = [trimesh.creation.box(bounds=b) for b in boxes]
    vertices = np.vstack([m.vertices for m in parts] + [[[-60, -60, 0], [60, -60, 0], [60, 60, 0], [-60, 60, 0]]])
    offsets = np.cumsum([0] + [len(m.vertices) for m in parts])
    faces = np.vstack([m.faces + o for m, o in zip(parts, offsets)] + [[[offsets[-1] + i for i in (0, 1, 2)],
                                                                        [offsets[-1] + i for i in (0, 2, 3)]]])
    tri = vertices[faces]
    centroid, normal = tri.mean(axis=1), np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    names = ["walls", "other"]
    return scene_from_arrays(vertices, faces, materials=[names.index(materials(c, n)) for c, n in zip(centroid, normal)],
                             material_names=names)


def test_facade_sensors_under_a_balcony_are_kept_as_by_face_index():
    """A street 10 m wide between two 12 m rows, a closed 1.5 m balcony over the north row's
    street facade: 'walls:S' (three planes: that facade, the south row's outer one, the
    balcony's front) keeps every sensor of the north row's facade that its face index gives."""
    boxes = [[[-15, 5, 0], [15, 15, 12]], [[-15, -15, 0], [15, -5, 12]], [[-5, 3.5, 3], [5, 5, 3.3]]]
    scene = _boxes_scene(boxes, lambda c, n: "walls" if abs(n[2]) < 1e-9 * np.linalg.norm(n) else "other")
    several = facade_grid(scene, "walls:S", 1.0)
    street = np.isclose(several.points[:, 1], 4.99)
    groups = [g for g in face_groups(scene) if g.material == "walls" and np.isclose(g.centroid[1], 5.0)
              and g.normal[1] < -0.99]
    alone = facade_grid(scene, groups[0].index, 1.0)
    assert street.sum() == len(alone) == 30 * 12
    under = street & (several.points[:, 2] < 3.0) & (np.abs(several.points[:, 0]) < 5.0)
    assert under.sum() == 30      # the 10 m × 3 m under the balcony


def test_facade_on_walls_in_several_planes_all_inside_solids_lists_the_groups():
    """Two blocks sharing a face (x = 0): each block's face there lies against the other, so
    every sensor of 'joint' lies inside a solid: refused with the planes to pick from."""
    scene = _boxes_scene([[[-10, -5, 0], [0, 5, 8]], [[0, -5, 0], [10, 5, 8]]],
                         lambda c, n: "walls" if abs(c[0]) < 1e-9 else "other")
    with pytest.raises(GridError, match=r"every sensor on the 2 planar polygons of material 'walls'.* lies inside a "
                                        r"solid.*\n  face \d+: walls, facing [EW] \(azimuth \d+°\), [\d.]+ m², centroid") as info:
        facade_grid(scene, "walls", 1.0)
    assert "nan" not in str(info.value).lower()


def test_facade_by_material_and_direction():
    from render.analysis.faces import face_groups, format_face_groups

    scene = load_scene(f"{SAMPLES}/street_canyon/scene.toml")
    grid = facade_grid(scene, "walls:S", 2.0)  # both rows' south ends lie in the plane y = -60 m
    np.testing.assert_allclose(grid.normals, np.tile([0.0, -1.0, 0.0], (len(grid), 1)), atol=1e-9)
    np.testing.assert_allclose(grid.points[:, 1], -60.01, atol=1e-9)
    assert len(facade_grid(scene, "walls:180", 2.0)) == len(grid)
    # Two planes face east (the street's west-side facade and the back of the east row): both
    # are outdoors, so both get sensors.
    east = facade_grid(scene, "walls:E", 2.0)
    np.testing.assert_allclose(east.normals, np.tile([1.0, 0.0, 0.0], (len(east), 1)), atol=1e-9)
    assert len(np.unique(np.round(east.points[:, 0], 6))) == 2 and "2 planar polygons" in east.describe()
    with pytest.raises(GridError, match="facing direction 'up'"):
        facade_grid(scene, "walls:up", 2.0)
    groups = face_groups(scene)
    assert sum(len(g.faces) for g in groups) == len(scene.faces)
    text = format_face_groups(scene)
    # by material, then plane: the two rows' south ends share the plane y = -60 m, one line
    assert "  walls: 8 planes, 13680.0 m²" in text
    assert "    facing E (azimuth 90°), 1800 m² in 1 polygon (face 12), centroid of the first (-6.00, 0.00, 7.50) m" in text
    assert "    facing S (azimuth 180°), 360 m² in 2 polygons (faces 3, 15)" in text
    assert "  ground: 1 plane, 40000.0 m²" in text and "facing up" in text


def test_house_interior_grid_drops_outdoor_and_in_wall_sensors():
    from render.analysis.outdoor import classify_sensors, drop_outdoor

    scene = load_scene(f"{SAMPLES}/house/scene.toml")
    grid = work_plane_grid(scene, 0.8, 0.5)
    # The roof's footprint, overhang included, is 17 × 14 sensors; the 2 × 12 at x = ±4 exactly
    # lie on the walls' outer faces (y from −2.6 to 2.9 m, within the walls' ±3 m) and are dropped.
    assert grid.excluded_on_wall == 24 and len(grid) == 238 - 24
    assert "24 on a wall (within 1 mm) dropped" in grid.describe()
    kept, n, note = drop_outdoor(scene, grid)
    # by the geometry: 34 sensors outside the walls' outer faces (x = ±4, y = ±3), 15 in the walls
    # (y = ±3 exactly, and between the faces), 165 in the room
    assert n == 34 and "dropped 34 sensors with open sky above or outside the walls" in note
    assert "--include-outdoor" in note and "15 sensors inside walls" in note
    assert len(kept) == 214 - 34 - 15 == 165 and kept.excluded_outdoor == 34
    # every kept sensor is in the room: inner faces of the 0.25 m walls at x = ±3.75, y = ±2.75
    assert np.all(np.abs(kept.points[:, 0]) < 3.75) and np.all(np.abs(kept.points[:, 1]) < 2.75)
    outdoor, solid = classify_sensors(scene, [[0, -3.5, 0.8], [0, 0, 0.8], [0, 2.9, 0.8], [0, -12, 0.8]])
    np.testing.assert_array_equal(outdoor, [True, False, False, True])  # under the overhang, room, wall, garden
    np.testing.assert_array_equal(solid, [False, False, True, False])


@pytest.mark.parametrize("name", ["courtyard", "open_ground"])
def test_grid_without_a_roof_is_kept_whole(name):
    from render.analysis.outdoor import drop_outdoor

    scene = load_scene(f"{SAMPLES}/{name}/scene.toml")
    grid = work_plane_grid(scene, 0.8, 5.0 if name == "courtyard" else 50.0)
    kept, n, note = drop_outdoor(scene, grid)
    assert kept is grid and n == 0 and "no sensor is indoors" in note


def test_wall_margin_drops_the_perimeter_band_of_the_court():
    """In the courtyard's 20 m court (inner walls at |x|, |y| = 10 m, 10 m tall) a point's distance
    to the nearest wall is 10 − max(|x|, |y|): a 1.2 m margin keeps exactly the points at ≥ 1.2 m."""
    scene = load_scene(f"{SAMPLES}/courtyard/scene.toml")
    ox, oy = float(scene.origin[0]), float(scene.origin[1])
    rect = (ox - 9.6, oy - 9.6, ox + 9.6, oy + 9.6)
    whole = work_plane_grid(scene, 0.8, 0.8, rect=rect)
    kept = work_plane_grid(scene, 0.8, 0.8, rect=rect, wall_margin=1.2)
    distance = 10.0 - np.abs(whole.points[:, :2]).max(axis=1)
    expected = whole.points[distance >= 1.2]
    np.testing.assert_allclose(kept.points, expected)
    assert kept.excluded_margin == len(whole) - len(expected) > 0
    assert f"{kept.excluded_margin} within 1.2 m of a wall dropped" in kept.describe()
    with pytest.raises(GridError, match="within 20 m of a wall"):
        work_plane_grid(scene, 0.8, 0.8, rect=rect, wall_margin=20.0)
    with pytest.raises(GridError, match="wall margin"):
        work_plane_grid(scene, 0.8, 0.8, rect=rect, wall_margin=-1.0)


def test_sensors_on_a_thin_wall_are_dropped_with_a_rectangle_boundary():
    """A single-sided 3 m wall in the plane x = 1.5 m (an open mesh, no solid): of the 4 × 4
    sensors at x, y ∈ {0.5, 1.5, 2.5, 3.5} m, the 3 of the column x = 1.5 with y within the wall's
    0..3 m lie in its plane and are dropped; the 4th of that column (y = 3.5) and the rest stay."""
    ground = [[-10, -10, 0], [10, -10, 0], [10, 10, 0], [-10, 10, 0]]
    wall = [[1.5, 0, 0], [1.5, 3, 0], [1.5, 3, 3], [1.5, 0, 3]]
    scene = scene_from_arrays(np.array(ground + wall, float), np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]]))
    grid = work_plane_grid(scene, 0.85, 1.0, rect=(0, 0, 4, 4))
    assert grid.excluded_on_wall == 3 and len(grid) == 13
    on_column = grid.points[np.isclose(grid.points[:, 0], 1.5)]
    np.testing.assert_allclose(on_column[:, 1], [3.5])
    assert "3 on a wall (within 1 mm) dropped" in grid.describe()


def test_facade_frames_in_two_planes_with_no_grid_point_say_so():
    """Two 2 m wall frames around 1.6 m holes (each one polygon), facing south and east: at 3 m
    spacing each plane's one grid point is its centre, in the hole, so the grid has no point."""
    ring = [(0, 0), (2, 0), (2, 2), (0, 2), (0.2, 0.2), (1.8, 0.2), (1.8, 1.8), (0.2, 1.8)]
    tris = [(0, 1, 5), (0, 5, 4), (1, 2, 6), (1, 6, 5), (2, 3, 7), (2, 7, 6), (3, 0, 4), (3, 4, 7)]
    south = [(u, 0.0, v) for u, v in ring]           # the plane y = 0
    east = [(5.0, u, v) for u, v in ring]            # the plane x = 5
    faces = np.array(tris + [(a + 8, b + 8, c + 8) for a, b, c in tris])
    scene = scene_from_arrays(np.array(south + east, float), faces, materials=[0] * len(faces),
                              material_names=["walls"])
    assert len(face_groups(scene)) == 2
    with pytest.raises(GridError, match=r"no grid point falls inside material 'walls' .*2 planar polygons\) at spacing 3 m"):
        facade_grid(scene, "walls", 3.0)
    assert len(facade_grid(scene, "walls", 0.1)) > 0


def test_the_work_plane_stands_on_the_floor_under_the_grid_not_the_lowest_terrain():
    """A 10 × 8 m room (floor slab at z = 1.2 m, walls, flat roof) on a sloping terrain that falls
    to z = −3 m: --plane is measured from the floor, and the footprint is the room's, not the terrain's."""
    import numpy as np

    from render.analysis.solids import floor_level, footprint
    from render.scene import scene_from_arrays

    def quad(a, b, c, d):
        return [a, b, c, d]

    floor_z, top = 1.2, 4.2
    corners = [(0, 0), (10, 0), (10, 8), (0, 8)]
    quads = [quad(*[(x, y, floor_z) for x, y in corners])[::-1], quad(*[(x, y, top) for x, y in corners])]
    for (x0, y0), (x1, y1) in zip(corners, corners[1:] + corners[:1]):
        quads.append([(x0, y0, floor_z), (x1, y1, floor_z), (x1, y1, top), (x0, y0, top)])
    # terrain: a 60 m square sloping 5 % down to the west, in 4 × 4 tiles
    xs = np.linspace(-25, 35, 5)
    for i in range(4):
        for j in range(4):
            pts = [(xs[i], xs[j]), (xs[i + 1], xs[j]), (xs[i + 1], xs[j + 1]), (xs[i], xs[j + 1])]
            quads.append([(x, y, 0.05 * x - 1.25) for x, y in pts])
    vertices = np.array([p for q in quads for p in q], float)
    faces = np.array([[4 * k, 4 * k + 1, 4 * k + 2] for k in range(len(quads))] +
                     [[4 * k, 4 * k + 2, 4 * k + 3] for k in range(len(quads))])
    scene = scene_from_arrays(vertices, faces)
    assert scene.bounds[0, 2] == pytest.approx(-2.5 - scene.origin[2])          # the terrain's low corner
    lo_x, lo_y, hi_x, hi_y = footprint(scene)
    assert (lo_x, lo_y, hi_x, hi_y) == pytest.approx((0.0, 0.0, 10.0, 8.0))
    grid = work_plane_grid(scene, 0.85, 1.0, exclude_inside=False)   # (the room is one closed box)
    assert len(grid) == 80
    assert grid.points[:, 2] == pytest.approx(np.full(len(grid), floor_z + 0.85 - scene.origin[2]))
    assert "floor under the grid" in grid.boundary
    level, found = floor_level(scene, np.array([[50.0, 50.0]]))   # nothing under this point
    assert level == scene.bounds[0, 2] and "ground level" in found


def test_list_faces_sums_a_curved_surfaces_facets_and_gathers_a_facades_windows():
    from render.analysis.faces import PLANES_LISTED, format_face_groups, plane_groups
    from render.scene import scene_from_arrays
    from render.validation.large_models import COLUMN_SEGMENTS, generated_model

    model = generated_model(1, storeys=2, bays=3)
    names = sorted(set(model.groups))
    scene = scene_from_arrays(model.vertices, model.faces, materials=[names.index(g) for g in model.groups],
                              material_names=names)
    planes = plane_groups(scene)
    glass = [p for p in planes if p.material == "glass"]
    # the panes of each facade lie in one plane: two planes (south and north), 3 bays × 2 storeys each
    assert len(glass) == 2 and all(len(p.polygons) == 6 for p in glass)
    columns = [p for p in planes if p.material == "column"]
    assert len(columns) == 3 * COLUMN_SEGMENTS + 2        # each of the 3 columns' facets its own plane; caps shared
    text = format_face_groups(scene)
    assert f"… and {3 * COLUMN_SEGMENTS + 2 - PLANES_LISTED} smaller planes" in text
    assert len(text.splitlines()) < 60
