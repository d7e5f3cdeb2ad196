"""The occluder ceiling: receivers skip the shadow-map lookups of elements above every occluder.

Expected values come from closed forms (a wall's elevation from a point) and from an independent
CPU ray cast (``render.validation.cpu_reference.visible``), never from the renderer. The ceilings are the
GPU's (``occluder_ceiling.glsl``, through ``Renderer.occluder_ceilings``).
"""
from __future__ import annotations

import numpy as np
import pytest

from render.gpu.light_frames import azimuth_arc, occluder_boxes, triangle_pieces
from render.gpu.renderer import Renderer, RenderSettings
from render.scene import scene_from_arrays
from render.validation.cpu_reference import visible
from tests.support.meshes import box, merge
from tests.support.skies import uniform_sky


def _town():
    """Ground, three blocks of different heights, and a 1 m deep canopy 3 m up over a terrace."""
    ground = (np.array([[-60, -60, 0], [60, -60, 0], [60, 60, 0], [-60, 60, 0]], float), np.array([[0, 1, 2], [0, 2, 3]]))
    parts = [ground, box((-20, -5, 0), (-10, 5, 12)), box((0, 8, 0), (6, 20, 25)), box((10, -15, 0), (30, -5, 6)),
             box((10, -5, 3), (30, -4, 3.2))]
    return merge(parts)


def _surface_samples(vertices, faces, count, rng):
    """Random points on the faces (area-weighted) with their outward face normals."""
    tri = vertices[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = np.linalg.norm(cross, axis=1)
    pick = rng.choice(len(faces), size=count, p=area / area.sum())
    a, b = rng.random((2, count, 1))
    flip = (a + b) > 1
    a, b = np.where(flip, 1 - a, a), np.where(flip, 1 - b, b)
    t = tri[pick]
    points = t[:, 0] + a * (t[:, 1] - t[:, 0]) + b * (t[:, 2] - t[:, 0])
    return points, cross[pick] / area[pick, None]


def _inside_some_box(points, boxes):
    return np.any(np.all((points[:, None, :] >= boxes[None, :, 0] - 1e-9)
                         & (points[:, None, :] <= boxes[None, :, 1] + 1e-9), axis=2), axis=1)


def _points_on(tri, rng, count):
    """The vertices, edge midpoints and ``count`` random points of every triangle."""
    a, b = rng.random((2, len(tri), count, 1))
    flip = (a + b) > 1
    a, b = np.where(flip, 1 - a, a), np.where(flip, 1 - b, b)
    inner = tri[:, None, 0] + a * (tri[:, None, 1] - tri[:, None, 0]) + b * (tri[:, None, 2] - tri[:, None, 0])
    middles = (tri + np.roll(tri, -1, axis=1)) / 2
    return np.concatenate([tri, middles, inner], axis=1)          # (triangles, points, 3)


def test_boxes_hold_every_triangle_and_part_the_ground_from_the_buildings():
    rng = np.random.default_rng(2)
    vertices, faces = _town()
    tri = vertices[faces]
    boxes = occluder_boxes(tri, count=8)
    assert 1 < len(boxes) <= 8
    points = _points_on(tri, rng, 400)
    assert _inside_some_box(points.reshape(-1, 3), boxes).all()
    # The 120 m ground is not lumped with a block: flat boxes (top at 0 m) hold all of it.
    flat = boxes[boxes[:, 1, 2] <= 1e-9]
    assert _inside_some_box(points[:2].reshape(-1, 3), flat).all()
    assert occluder_boxes(np.zeros((0, 3, 3))).shape == (0, 2, 3)


def test_triangle_pieces_tile_their_triangles():
    """Pieces of a 40 m and a 3 m triangle cut down to 2.5 m edges: the areas add up to the
    triangles' (to rounding), every edge is at most 2.5 m, every piece lies in its triangle's
    plane; the small one is left whole where it is short enough, and a cap on the count stops
    the cutting with the last round's pieces."""
    tri = np.array([[[0, 0, 0], [40, 0, 0], [0, 0, 10]], [[0, 5, 0], [3, 5, 0], [0, 5, 1]]], float)

    def area(t):
        return 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)

    pieces = triangle_pieces(tri, 2.5)
    assert area(pieces).sum() == pytest.approx(area(tri).sum(), rel=1e-12)
    assert np.linalg.norm(np.roll(pieces, -1, axis=1) - pieces, axis=2).max() <= 2.5
    on_first = np.isclose(pieces[..., 1], 0.0).all(axis=1)
    assert np.isclose(pieces[~on_first][..., 1], 5.0).all()
    assert area(pieces[on_first]).sum() == pytest.approx(200.0, rel=1e-12)
    assert np.array_equal(triangle_pieces(tri[1:], 5.0), tri[1:])
    capped = triangle_pieces(tri, 2.5, most=50)
    assert len(capped) <= 50 and area(capped).sum() == pytest.approx(area(tri).sum(), rel=1e-12)


def test_boxes_part_a_ring_of_blocks_round_a_court():
    """Four 10 m blocks round a 20 m court, each face two triangles spanning a whole side (as the
    courtyard sample is built): every box that holds whole triangles spans the court, but the
    boxes of the triangles' pieces leave it empty, so a point in the court sees no box above
    it, and they hold every point of every triangle."""
    rng = np.random.default_rng(4)
    vertices, faces = merge([box((-20, 10, 0), (20, 20, 10)), box((-20, -20, 0), (20, -10, 10)),
                              box((-20, -10, 0), (-10, 10, 10)), box((10, -10, 0), (20, 10, 10))])
    tri = vertices[faces]
    boxes = occluder_boxes(tri)
    assert len(boxes) == 16
    assert _inside_some_box(_points_on(tri, rng, 200).reshape(-1, 3), boxes).all()
    court = np.stack(np.meshgrid(np.linspace(-9.5, 9.5, 39), np.linspace(-9.5, 9.5, 39), [0.0, 5.0]), -1).reshape(-1, 3)
    assert not _inside_some_box(court, boxes).any()


def _ceilings(gl_context, vertices, faces, points, normals, arcs=None, offset=0.0, clear_beyond=None):
    renderer = Renderer(gl_context, scene_from_arrays(vertices, faces, name="ceiling"))
    try:
        return renderer.occluder_ceilings(np.asarray(points, float), np.asarray(normals, float), arcs, offset,
                                          clear_beyond)
    finally:
        renderer.release()


@pytest.mark.parametrize("distance, height", [(5.0, 10.0), (20.0, 3.0), (0.5, 40.0)])
def test_the_ceiling_of_a_point_before_a_wall_is_its_top_edge(gl_context, distance, height):
    """A long wall (x from d to d + 0.3 m, 10 km wide) seen from the origin: the ceiling is the
    sine of the top edge's elevation, h / √(h² + d²); nothing is seen from above its top, from
    behind a surface facing away from it, and everything from under a canopy."""
    wall = box((distance, -5000.0, 0.0), (distance + 0.3, 5000.0, height))
    points = [[0.0, 0.0, 0.0], [0.0, 0.0, height + 0.01], [0.0, 0.0, 1.0], [distance + 0.1, 0.0, -1.0]]
    normals = [[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    got = _ceilings(gl_context, *wall, points, normals)
    assert got[0] == pytest.approx(height / np.hypot(height, distance), rel=1e-6)
    assert got[0] >= height / np.hypot(height, distance) * (1 - 1e-6)   # never below the closed form
    assert got[1] == 0.0     # above its top
    assert got[2] == 0.0     # facing away
    assert got[3] == 1.0     # under it


def test_a_wall_counts_only_in_the_wedges_that_reach_it(gl_context):
    """A wall 5 m east of the origin (x from 5 to 5.3 m, y from −2 to 2 m, 10 m high), seen at
    azimuths atan2(5, ±2) = 68.2–111.8°: looking east (60–120°) its top edge at the nearest point
    is the ceiling; looking west (240–300°), north (−30–30°) or up to 68° nothing is seen; up to
    69° the wall's corner is in the wedge."""
    arcs = np.radians([[60.0, 120.0], [240.0, 300.0], [-30.0, 30.0], [30.0, 68.0], [30.0, 69.0]])
    got = _ceilings(gl_context, *box((5.0, -2.0, 0.0), (5.3, 2.0, 10.0)), [[0.0, 0.0, 0.0]], [[0.0, 0.0, 1.0]],
                    arcs)[:, 0]
    assert got[0] == pytest.approx(10.0 / np.hypot(10.0, 5.0), rel=1e-6)
    assert got[1] == 0.0 and got[2] == 0.0 and got[3] == 0.0
    assert got[4] == pytest.approx(got[0], rel=1e-6)


def test_azimuth_arcs_wrap_around_north_and_refuse_half_turns():
    def directions(degrees):
        phi = np.radians(degrees)
        return np.stack([np.sin(phi), np.cos(phi), np.full(len(phi), 0.3)], axis=1)

    start, end = azimuth_arc(directions([350.0, 355.0, 5.0, 10.0]))
    assert np.degrees(start) == pytest.approx(350.0) and np.degrees(end) == pytest.approx(370.0)
    start, end = azimuth_arc(directions([40.0, 75.0]))
    assert (np.degrees(start), np.degrees(end)) == (pytest.approx(40.0), pytest.approx(75.0))
    assert azimuth_arc(directions([0.0, 90.0, 180.0])) is None


def test_no_direction_above_the_ceiling_meets_an_occluder(gl_context):
    """Receivers on every face of a small town (walls, roofs, the ground, under a canopy), and for
    each 64 random directions in front of it above its ceiling: an independent ray cast finds
    that all of them escape. The ceiling is also tight enough to matter: most roof and ground
    receivers have directions above it."""
    rng = np.random.default_rng(7)
    vertices, faces = _town()
    scene = scene_from_arrays(vertices, faces, name="town")
    points, normals = _surface_samples(scene.vertices, scene.faces, 400, rng)
    offset = 1e-3
    ceiling = _ceilings(gl_context, vertices, faces, points, normals, offset=offset)
    assert np.mean(ceiling < 0.9) > 0.5
    some_sky = ceiling < 1.0          # under a block or the canopy nothing lies above the ceiling
    points, normals, ceiling = points[some_sky], normals[some_sky], ceiling[some_sky]
    rays = 64
    origin = np.repeat(points + offset * normals, rays, axis=0)
    n = np.repeat(normals, rays, axis=0)
    low = np.repeat(ceiling, rays).astype(np.float64)
    z = low + (1.0 - low) * (1.0 - rng.random(len(origin)))   # sine of an elevation above the ceiling
    phi = 2 * np.pi * rng.random(len(origin))
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    d = np.stack([r * np.sin(phi), r * np.cos(phi), z], axis=1)
    front = np.einsum("ij,ij->i", d, n) > 1e-6
    assert front.sum() > 5000
    escaped = visible(scene, origin[front], d[front])
    assert escaped.all(), f"{np.count_nonzero(~escaped)} rays above the ceiling hit an occluder"


def test_no_direction_within_a_wedge_above_its_ceiling_meets_an_occluder(gl_context):
    """The same town, eight 40° wedges (one across north) and 32 directions per receiver and
    wedge above that wedge's ceiling, within its azimuths: all escape (CPU ray cast). And the
    wedges cut deeper than the whole circle: their ceilings are lower on average."""
    rng = np.random.default_rng(11)
    vertices, faces = _town()
    scene = scene_from_arrays(vertices, faces, name="town")
    points, normals = _surface_samples(scene.vertices, scene.faces, 300, rng)
    q = points + 1e-3 * normals
    arcs = np.radians([[a - 20.0, a + 20.0] for a in range(0, 360, 45)])
    wedge = _ceilings(gl_context, vertices, faces, points, normals, arcs, offset=1e-3)   # (8, receivers)
    assert wedge.shape == (8, len(q))
    assert wedge.mean() < 0.8 * _ceilings(gl_context, vertices, faces, points, normals, offset=1e-3).mean()
    rays = 32
    w, i = np.meshgrid(np.arange(len(arcs)), np.arange(len(q)), indexing="ij")
    w, i = np.repeat(w.ravel(), rays), np.repeat(i.ravel(), rays)
    keep = wedge[w, i] < 1.0
    w, i = w[keep], i[keep]
    low = wedge[w, i].astype(np.float64)
    z = low + (1.0 - low) * (1.0 - rng.random(len(w)))
    phi = arcs[w, 0] + (arcs[w, 1] - arcs[w, 0]) * rng.random(len(w))
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    d = np.stack([r * np.sin(phi), r * np.cos(phi), z], axis=1)
    front = np.einsum("ij,ij->i", d, normals[i]) > 1e-6
    assert front.sum() > 20000
    escaped = visible(scene, q[i][front], d[front])
    assert escaped.all(), f"{np.count_nonzero(~escaped)} rays above their wedge's ceiling hit an occluder"


def test_roofs_above_every_occluder_read_no_map_and_get_the_open_sky(courtyard):
    """The courtyard's roofs (10 m, nothing higher) skip every lookup: their illuminance is the
    unobstructed sum Σ max(0, n·V_k) = Σ V_k,z exactly, and the view as a whole reads well under
    half of its receiver × element pairs."""
    scene, renderer = courtyard
    sky = uniform_sky(1000.0 / np.pi, 5.0)
    res = renderer.render_image(scene.camera, 96, 96, sky, None, RenderSettings(mode="float", shadow_resolution=256))
    roof = res.mask & (res.positions[..., 2] > 10.0 - 1e-3) & (res.normals[..., 2] > 0.999)
    assert roof.sum() > 100
    open_sky = float(np.sum(sky.irradiance_vectors[:, 2]))
    np.testing.assert_allclose(res.illuminance[roof], open_sky, rtol=1e-5)
    stats = res.stats
    assert stats.visibility_pairs == int(res.mask.sum()) * res.stats.shadow_maps_drawn
    assert 0 < stats.visibility_lookups < 0.5 * stats.visibility_pairs


def test_probes_clear_of_surfaces_are_seen_from_themselves_and_stay_below_their_ceiling(gl_context):
    """Probes in the air near the town's faces and on them, their ceilings taken as the visibility
    pass takes those of probes whose normal offset may shrink to none (clear of every face by more
    than 2 cm): from the probe itself, or from its offset where it lies on a face. Every direction
    above a probe's ceiling escapes from both points (CPU ray cast)."""
    rng = np.random.default_rng(5)
    vertices, faces = _town()
    scene = scene_from_arrays(vertices, faces, name="town")
    on_faces, on_normals = _surface_samples(scene.vertices, scene.faces, 300, rng)
    # in the air, 3 cm to 1 m off the faces, facing anywhere
    air = on_faces[150:] + on_normals[150:] * rng.uniform(0.03, 1.0, (150, 1))
    air_normals = rng.normal(size=(150, 3))
    air_normals /= np.linalg.norm(air_normals, axis=1, keepdims=True)
    points, normals = np.vstack([on_faces[:150], air]), np.vstack([on_normals[:150], air_normals])
    offset = 0.3   # a coarse map's half texel
    ceiling = _ceilings(gl_context, vertices, faces, points, normals, offset=offset, clear_beyond=0.02)
    assert np.mean(ceiling < 0.9) > 0.3
    rays = 48
    index = np.repeat(np.nonzero(ceiling < 1.0)[0], rays)
    low = ceiling[index].astype(np.float64)
    z = low + (1.0 - low) * (1.0 - rng.random(len(index)))
    phi = 2 * np.pi * rng.random(len(index))
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    d = np.stack([r * np.sin(phi), r * np.cos(phi), z], axis=1)
    front = np.einsum("ij,ij->i", d, normals[index]) > 1e-6
    assert front.sum() > 5000
    # the clear probes (trimesh's distance to the faces) may look up from any offset, none included
    import trimesh

    _, clearance, _ = trimesh.proximity.closest_point(trimesh.Trimesh(vertices, faces, process=False), points)
    clear = clearance[index] > 0.02 * (1 + 1e-6)
    assert clear[front].sum() > 2000 and (~clear[front]).sum() > 2000
    for lift, rays_from in ((offset, front), (0.0, front & clear)):
        origin = points[index] + lift * normals[index]
        escaped = visible(scene, origin[rays_from], d[rays_from])
        assert escaped.all(), f"{np.count_nonzero(~escaped)} rays above the ceiling hit an occluder (lift {lift} m)"


def test_probes_on_roofs_above_every_occluder_look_nothing_up(courtyard):
    """Probes on the courtyard's roofs (10 m, nothing higher) lie on the top of their own occluder
    box: they keep their normal offset there, so no element needs their lookup, and each gets
    the open sky."""
    scene, renderer = courtyard
    sky = uniform_sky(1000.0 / np.pi, 5.0)
    image = renderer.render_image(scene.camera, 64, 64, sky, None, RenderSettings(mode="float", shadow_resolution=256))
    roof = image.mask & (image.positions[..., 2] > 10.0 - 1e-3) & (image.normals[..., 2] > 0.999)
    points = image.positions[roof][:8]
    assert len(points) == 8
    normals = np.tile([0.0, 0.0, 1.0], (8, 1))
    result = renderer.render_probes(points, normals, sky, None, RenderSettings(mode="float"))
    assert result.stats.visibility_lookups == 0
    np.testing.assert_allclose(result.illuminance, float(np.sum(sky.irradiance_vectors[:, 2])), rtol=1e-5)


@pytest.mark.parametrize("mode", ["float", "bits"])
def test_words_split_across_map_batches_give_the_same_bits(gl_context, mode):
    """With 8 maps per atlas, each word of 32 elements is computed in four dispatches (each
    writes only its own bits, for its own receivers): the image is the one of 64 maps per atlas.
    Not bit for bit: an atlas of another height rounds the tiles' edges to other sub-pixels, which
    moves a texel of a few maps (3 of these 4096 pixels, by < 0.5 %, before the queue existed as
    after); one word's bits overwritten by another dispatch would change most of the image."""
    from render.scene import load_scene

    scene = load_scene("sample_scenes/courtyard/scene.toml")
    sky = uniform_sky(1000.0 / np.pi, 10.0)
    images = []
    for atlas_bytes in (256 << 20, 8 * 4 * 256 * 256):
        renderer = Renderer(gl_context, scene, RenderSettings(atlas_bytes=atlas_bytes))
        try:
            res = renderer.render_image(scene.camera, 64, 64, sky, None,
                                        RenderSettings(mode=mode, shadow_resolution=256, atlas_bytes=atlas_bytes))
            images.append(res.illuminance)
        finally:
            renderer.release()
    differ = images[0] != images[1]
    assert differ.sum() <= 8
    np.testing.assert_allclose(images[1][differ], images[0][differ], rtol=0.01)


def test_each_run_takes_the_receivers_that_reach_its_threshold(gl_context):
    """The queue's bookkeeping against a brute force: random float32 ceilings in three rows (two
    arcs and the full circle), thresholds that tie with some ceilings (plus the 1e-6 margin)
    exactly; each run's prefix of its segment is exactly the receivers whose ceiling + margin
    reaches its threshold, segments start on 256-byte boundaries, and the records carry the
    ceilings the shader compares."""
    from render.gpu.receiver_queue import ReceiverQueue

    rng = np.random.default_rng(5)
    receivers = 1000
    texel = np.sort(rng.choice(5000, size=receivers, replace=False)).astype(np.uint32)
    ceilings = rng.random((3, receivers)).astype(np.float32)
    wedge = [0, 0, 1, 2, 2, 2, 1]
    thresholds = rng.random(len(wedge)).astype(np.float32)
    thresholds[1] = ceilings[0, 17] + np.float32(1e-6)     # ties: the receiver is needed
    thresholds[3] = ceilings[2, 99] + np.float32(1e-6)
    queue = ReceiverQueue(gl_context, texel, ceilings, wedge, thresholds)
    try:
        records = np.frombuffer(queue.buffer.read(), dtype=np.uint32).reshape(-1, 2)
        for run, row in enumerate(wedge):
            first, count = queue.runs[run]
            assert first % ReceiverQueue.ALIGN == 0
            with_margin = ceilings[row] + np.float32(1e-6)
            expected = set(texel[with_margin >= thresholds[run]].tolist())
            assert set(records[first:first + count, 0].tolist()) == expected, f"run {run}"
            where = np.searchsorted(texel, records[first:first + count, 0])
            np.testing.assert_array_equal(records[first:first + count, 1].view(np.float32), with_margin[where])
        assert 17 in np.nonzero(np.isin(texel, records[queue.runs[1][0]:sum(queue.runs[1]), 0]))[0]
    finally:
        queue.release()


def test_arcs_share_segments_within_the_memory_cap():
    from render.gpu.receiver_queue import ReceiverQueue

    arcs = [(0.0, 0.5), None, (0.0, 0.5), (1.0, 1.4), None]
    distinct, wedge = ReceiverQueue.wedges(arcs, receivers=1000)
    # widened to the coarsest grid that leaves them at most 15 % wider in all: 5° (1.571 rad of
    # 1.4, 12 % more; 10° would be 25 % more), the full-circle runs left as they are
    assert np.degrees(distinct).tolist() == [pytest.approx([0.0, 30.0]), pytest.approx([55.0, 85.0])]
    assert wedge == [0, 2, 0, 1, 2]
    # room for the full circle and one arc only: the other arc's runs share the full circle
    distinct, wedge = ReceiverQueue.wedges(arcs, receivers=ReceiverQueue.SEGMENT_BYTES // 16)
    assert distinct == [(0.0, 0.5)] and wedge == [0, 1, 0, 1, 1]


def test_receivers_beyond_one_storage_block_are_sliced_with_the_same_bits(gl_context, monkeypatch):
    """With storage blocks of 64 KiB for the queue, the ceilings are computed in slices of
    receivers and each run's receivers are bound in windows of 8192 records: the image is the one
    of 128 MiB blocks, bit for bit."""
    from render.gpu.receiver_queue import ReceiverQueue
    from render.scene import load_scene

    scene = load_scene("sample_scenes/courtyard/scene.toml")
    sky = uniform_sky(1000.0 / np.pi, 10.0)
    settings = RenderSettings(mode="bits", shadow_resolution=256)
    images = []
    for limit in (128 << 20, 64 << 10):
        monkeypatch.setattr(ReceiverQueue, "BLOCK_BYTES", limit)
        renderer = Renderer(gl_context, scene)
        try:
            res = renderer.render_image(scene.camera, 128, 128, sky, None, settings)
            images.append(res.illuminance)
        finally:
            renderer.release()
    assert int(res.mask.sum()) > 8192 * 1.2          # more receivers than one window holds
    np.testing.assert_array_equal(images[0], images[1])


def test_arcs_sampled_inside_their_columns_are_widened_to_shared_ones():
    """Runs of the same columns sampled at different azimuths (stratified samples) have arcs that
    all differ; where they outnumber the segments, each is widened out to a grid, where they
    coincide again, and still holds every azimuth it held."""
    from render.gpu.receiver_queue import ReceiverQueue

    rng = np.random.default_rng(3)
    step = np.radians(5.0)
    arcs = []
    for ring in range(18):                          # 16-element runs of 5° columns, jittered inside
        for first in (0, 16, 32, 48):
            jitter = rng.uniform(0.05, 0.95, 16)
            phi = (first + np.arange(16) + jitter) * step
            arcs.append((float(phi.min()), float(phi.max())))
    assert len(set(arcs)) == len(arcs) > ReceiverQueue.MAX_WEDGES
    for receivers, most in ((1000, ReceiverQueue.MAX_WEDGES), (ReceiverQueue.SEGMENT_BYTES // 88, 10)):
        distinct, wedge = ReceiverQueue.wedges(arcs, receivers=receivers)
        assert len(distinct) <= most
        for arc, w in zip(arcs, wedge):
            assert w < len(distinct)                # none falls back to the full circle
            assert distinct[w][0] <= arc[0] and arc[1] <= distinct[w][1]
    assert len(distinct) == 4                       # at 5°: each run's columns exactly
