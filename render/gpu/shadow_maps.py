"""Shadow maps: the depth of the occluders seen from each sky element, drawn into tiles of an atlas.

Each element is a directional light with an orthographic map fitted to the receivers
(``light_frames``; the paper's per-element shadow maps). A batch of elements is one instanced
draw into a column of tiles; for a few probes only windows around their projections are drawn.
"""
from __future__ import annotations

import moderngl
import numpy as np

from render.gpu.light_frames import LightFrames
from render.gpu.occluders import Occluders
from render.gpu.resources import GL_CLIP_DISTANCE0, MAX_BATCH, MAX_TEXTURE, Gpu

PROBE_WINDOW_TEXELS = 4   # half-size of the rasterised window around a sparse probe [texels]


class ShadowAtlas:
    """The depth atlas of one batch of shadow maps (kept while its size is the same)."""

    def __init__(self, gpu: Gpu, occluders: Occluders):
        self.gpu = gpu
        self.occluders = occluders
        self._atlas: tuple[tuple, moderngl.Texture, moderngl.Framebuffer] | None = None

    def atlas_for(self, tiles: int, resolution: int):
        """(key, depth texture, framebuffer) of an atlas of ``tiles`` maps of ``resolution``²."""
        cols = 1  # tiles stacked vertically: each tile is contiguous in memory (cache- and TLB-friendly)
        rows = -(-tiles // cols)
        key = (cols, rows, resolution)
        if self._atlas is None or self._atlas[0] != key:
            if self._atlas is not None:
                self.gpu.park()  # the old atlas's framebuffer may be the bound one
                self._atlas[2].release()
                self._atlas[1].release()
            tex = self.gpu.ctx.depth_texture((cols * resolution, rows * resolution))
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
            tex.compare_func = ""
            fbo = self.gpu.ctx.framebuffer(depth_attachment=tex)
            self._atlas = (key, tex, fbo)
        return self._atlas

    def draw(self, fbo, vao, matrices: np.ndarray, batch: np.ndarray, origins: np.ndarray, resolution: int,
             windows: list | None = None):
        """Depth of the occluders for each element of the batch into its tile.

        One instanced draw for the batch: the vertex shader places instance i in tile i and clips
        it to that tile (``shadow_depth.glsl``). With ``windows`` (a list per element of
        (x, y, w, h) atlas rectangles), only those rectangles are cleared and rasterised: the
        texels that sparse probes will read.
        """
        ctx = self.gpu.ctx
        width, height = fbo.size
        n = len(batch)
        light = np.zeros((MAX_BATCH, 4, 4), dtype="f4")
        light[:n] = np.transpose(matrices[batch], (0, 2, 1))          # column-major mat4 (std140)
        tiles = np.zeros((MAX_BATCH, 4), dtype="f4")
        tiles[:n, 0] = origins[:, 0] / width * 2.0 - 1.0
        tiles[:n, 1] = origins[:, 1] / height * 2.0 - 1.0
        tiles[:n, 2] = 2.0 * resolution / width
        tiles[:n, 3] = 2.0 * resolution / height
        light_buffer, tile_buffer = ctx.buffer(light.tobytes()), ctx.buffer(tiles.tobytes())
        light_buffer.bind_to_uniform_block(0)
        tile_buffer.bind_to_uniform_block(1)
        prog = self.gpu.program("shadow_depth.glsl")
        fbo.use()
        fbo.viewport = (0, 0, width, height)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
        for plane in range(4):
            ctx.enable_direct(GL_CLIP_DISTANCE0 + plane)
        try:
            if windows is None:
                fbo.clear(depth=1.0)
                prog["first_tile"].value = 0
                self.occluders.render(vao, n)
            elif self.occluders.windowed_vao is not None:
                self.draw_windows(windows, width, height)
            else:
                for i in range(n):
                    prog["first_tile"].value = i
                    for rect in windows[i]:
                        fbo.clear(depth=1.0, viewport=rect)
                        fbo.scissor = rect
                        self.occluders.render(vao, 1)
                fbo.scissor = None
        finally:
            for plane in range(4):
                ctx.disable_direct(GL_CLIP_DISTANCE0 + plane)
            ctx.disable(moderngl.DEPTH_TEST)
            light_buffer.release()
            tile_buffer.release()

    def draw_windows(self, windows: list, width: int, height: int) -> None:
        """Every window of the batch in two instanced draws: its depth cleared (the far-plane
        rectangle, depth test "always"), then the occluders clipped to it. The same depths as a
        scissored clear and draw per window, for two draw calls instead of two per window."""
        ctx = self.gpu.ctx
        rects = np.array([r for per in windows for r in per], dtype=np.float64).reshape(-1, 4)
        if not len(rects):
            return
        tile = np.repeat(np.arange(len(windows), dtype=np.int32), [len(per) for per in windows])
        ndc = np.empty((len(rects), 4), dtype="f4")      # x0, y0, x1, y1 in atlas NDC
        ndc[:, 0] = rects[:, 0] / width * 2.0 - 1.0
        ndc[:, 1] = rects[:, 1] / height * 2.0 - 1.0
        ndc[:, 2] = (rects[:, 0] + rects[:, 2]) / width * 2.0 - 1.0
        ndc[:, 3] = (rects[:, 1] + rects[:, 3]) / height * 2.0 - 1.0
        rect_buffer, tile_buffer = ctx.buffer(ndc.tobytes()), ctx.buffer(tile.tobytes())
        clear_prog, _ = self.occluders.windowed_programs()
        clear_vao = ctx.vertex_array(clear_prog, [])
        try:
            rect_buffer.bind_to_storage_buffer(2)
            tile_buffer.bind_to_storage_buffer(3)
            ctx.depth_func = "1"                          # always: the rectangles' depth is written
            clear_vao.render(moderngl.TRIANGLES, vertices=6, instances=len(rects))
            ctx.depth_func = "<"
            self.occluders.render(self.occluders.windowed_vao, len(rects))
        finally:
            ctx.depth_func = "<"
            clear_vao.release()
            rect_buffer.release()
            tile_buffer.release()


    def release(self) -> None:
        if self._atlas is not None:
            self.gpu.park()  # its framebuffer may be the bound one
            self._atlas[2].release()
            self._atlas[1].release()
        self._atlas = None


def probe_windows(frames: LightFrames, batch: np.ndarray, origins: np.ndarray, points: np.ndarray,
                   resolution: int, wanted: list | None = None, most: float = float("inf"),
                   radius: int | None = None) -> list[list[tuple[int, int, int, int]]]:
    """Per element of the batch, the atlas rectangles around each probe's projection in its map.

    The window (±``radius``, default PROBE_WINDOW_TEXELS) covers the texel a probe reads after its
    normal offset (half a texel) with room to spare, and the blocker search's taps when it runs.
    Windows whose probes fall in the same WINDOW_CELL² block of texels are merged into their
    bounding rectangle: one draw instead of several (a draw costs far more than its few texels on
    llvmpipe), the same depth in every texel. An element with more than ``most`` rectangles gets
    its whole tile (:func:`window_limit`).
    ``wanted``: per element of the batch, the indices of the points that need it (default: all).
    """
    r = PROBE_WINDOW_TEXELS if radius is None else radius
    b = len(batch)
    if wanted is None:
        element = np.repeat(np.arange(b), len(points))
        point = np.tile(np.arange(len(points)), b)
    else:  # every (element of the batch, wanted point) at once
        element = np.repeat(np.arange(b), [len(w) for w in wanted])
        point = np.concatenate(wanted).astype(np.int64) if b else np.zeros(0, np.int64)
    k = np.asarray(batch)[element]
    u = (np.einsum("ij,ij->i", points[point], frames.u[k]) - frames.u_range[k, 0]) / np.ptp(frames.u_range[k], axis=1)
    v = (np.einsum("ij,ij->i", points[point], frames.v[k]) - frames.v_range[k, 0]) / np.ptp(frames.v_range[k], axis=1)
    x, y = np.floor(u * resolution).astype(np.int64), np.floor(v * resolution).astype(np.int64)
    x0, y0 = np.maximum(0, x - r), np.maximum(0, y - r)
    x1, y1 = np.minimum(resolution, x + r + 1), np.minimum(resolution, y + r + 1)
    keep = (x1 > x0) & (y1 > y0)
    element, x, y, x0, y0, x1, y1 = (a[keep] for a in (element, x, y, x0, y0, x1, y1))
    cells = resolution // WINDOW_CELL + 1
    cell = (element * cells + np.clip(x, 0, resolution - 1) // WINDOW_CELL) * cells \
        + np.clip(y, 0, resolution - 1) // WINDOW_CELL
    order = np.argsort(cell, kind="stable")
    starts = np.flatnonzero(np.r_[True, np.diff(cell[order]) != 0]) if len(cell) else np.zeros(0, np.int64)
    owner = element[order][starts]                       # the element of each merged rectangle
    gx0, gy0 = np.minimum.reduceat(x0[order], starts), np.minimum.reduceat(y0[order], starts)
    gx1, gy1 = np.maximum.reduceat(x1[order], starts), np.maximum.reduceat(y1[order], starts)
    per_element = np.bincount(owner, minlength=b)
    windows = [[] for _ in range(b)]
    for i in np.nonzero(per_element > most)[0]:          # more draws than one whole tile is worth
        windows[i] = [(int(origins[i, 0]), int(origins[i, 1]), resolution, resolution)]
    small = per_element[owner] <= most
    for i, a, c, e, f in zip(owner[small], gx0[small], gy0[small], gx1[small], gy1[small]):
        windows[i].append((int(origins[i, 0] + a), int(origins[i, 1] + c), int(e - a), int(f - c)))
    return windows


# llvmpipe's cost of drawing a shadow map, measured on 2 cores (house: 230 faces, 14 720 faces):
DRAW_SECONDS = 37e-6                  # one scissored draw call
DRAW_SECONDS_PER_TRIANGLE = 0.036e-6  # its vertex work, which a scissor does not cut
FILL_SECONDS_PER_TEXEL = 0.22e-9      # depth fill of a whole tile


def window_limit(triangles: int, resolution: int) -> float:
    """Rectangles per map above which one whole-tile draw is cheaper than a draw per rectangle.

    Each draw processes every occluder triangle whatever its scissor; the whole tile costs one
    draw plus its fill. (The result is the same either way, up to depths rounded from clipped
    vertices.) Measured for a draw per window; the instanced windows (``ShadowAtlas.draw_windows``) cost less
    per window, so this limit switches to whole tiles early: not recalibrated yet.
    """
    draw = DRAW_SECONDS + DRAW_SECONDS_PER_TRIANGLE * triangles
    return 1.0 + FILL_SECONDS_PER_TEXEL * resolution ** 2 / draw


#: Side of the texel blocks in which sparse probes' windows are merged [texels].
WINDOW_CELL = 256


def tiles_per_batch(resolution: int, maps: int, atlas_bytes: int) -> int:
    """Shadow maps per atlas: one column of tiles (each contiguous in memory) within the budget."""
    return int(max(1, min(MAX_BATCH, MAX_TEXTURE // resolution, atlas_bytes // (4 * resolution * resolution), maps or 1)))

