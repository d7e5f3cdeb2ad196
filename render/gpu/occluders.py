"""Occluders: the faces that can block the sky from a request's receivers, and their ceilings.

The faces are kept on the GPU (solids first, drawn from the side facing the light only) for the
shadow maps; their bounding boxes give each receiver an occluder ceiling, the sine of the
highest elevation at which it may see an occluder (``occluder_ceiling.glsl``): the visibility
pass skips the elements above it.
"""
from __future__ import annotations

import moderngl
import numpy as np

from render.gpu.light_frames import OCCLUDER_BOXES, occluder_boxes, occluder_face_mask
from render.gpu.receivers import Receivers
from render.gpu.resources import MAX_WEDGES, SSBO_LIMIT_BYTES, Gpu, digest, set_uniforms
from render.scene.geometry import extreme_points, morton_order
from render.stages import stage

#: What one dispatch binds: a run's window of the receiver queue, a slice of ceilings.
BLOCK_BYTES = SSBO_LIMIT_BYTES
#: Faces per cluster of the draw order (a box each, for views that draw only what they see).
CLUSTER_FACES = 256


class Occluders:
    """The occluding faces of the current receivers, on the GPU (kept while they are the same)."""

    def __init__(self, gpu: Gpu, scene, triangles: np.ndarray):
        self.gpu = gpu
        self.scene = scene
        self.triangles = triangles          # (F,3,3) every face of the scene
        self.key: str | None = None
        self.buffer: moderngl.Buffer | None = None        # the scene's vertices (float32)
        self.index_buffer: moderngl.Buffer | None = None  # the occluding faces' vertex indices, solids first
        self.index_count = 0
        self.vao: moderngl.VertexArray | None = None
        self.windowed_vao: moderngl.VertexArray | None = None
        self.points = np.zeros((0, 3))      # (P,3) the occluders' extreme points (their hull's vertices)
        self.face_count = 0                 # occluding faces
        self.boxes = np.zeros((0, 2, 3))    # occluder_boxes of them
        self.solid_vertices = 0             # vertices of faces of closed solids, drawn first
        self.order = np.zeros(0, dtype=np.int64)  # the scene's face index of each face drawn, in draw order
        self._use_windowed = True
        self._windowed = None

    @stage("occluders: select and upload")
    def prepare(self, receiver_points: np.ndarray) -> Occluders:
        """Upload the faces that can occlude these receivers (kept when they are the same ones)."""
        scene = self.scene
        mask = occluder_face_mask(scene.vertices, scene.faces, scene.face_normals, receiver_points)
        key = digest(mask)
        if self.key == key:
            return self
        self._release_buffers()
        solid = scene.face_closed if scene.face_closed is not None else np.zeros(len(scene.faces), bool)
        # Solids first; each group along a Morton curve of the faces' centroids, in clusters of
        # CLUSTER_FACES with their boxes: a narrow view draws only the clusters it can see.
        groups = [np.nonzero(mask & solid)[0], np.nonzero(mask & ~solid)[0]]
        groups = [g[morton_order(self.triangles[g].mean(axis=1))] for g in groups]
        order = np.concatenate(groups)
        self.solid_vertices = 3 * int((mask & solid).sum())
        self.order = order
        self._clusters(groups)
        # Shared vertices and an index buffer: the driver transforms each vertex once per map, not
        # once per face corner (llvmpipe's vertex cache), and the buffer is a third of the size.
        ctx = self.gpu.ctx
        indices = scene.faces[order].astype("u4").reshape(-1)
        self.buffer = ctx.buffer(scene.vertices.astype("f4").tobytes())
        self.index_buffer = ctx.buffer(indices.tobytes() if len(indices) else np.zeros(3, "u4").tobytes())
        self.index_count = len(indices)
        self.vao = ctx.vertex_array(self.gpu.program("shadow_depth.glsl"), [(self.buffer, "3f", "in_position")],
                                    index_buffer=self.index_buffer, index_element_size=4)
        windowed = self.windowed_programs()
        self.windowed_vao = None if windowed is None else \
            ctx.vertex_array(windowed[1], [(self.buffer, "3f", "in_position")], index_buffer=self.index_buffer,
                             index_element_size=4)
        occluding = self.triangles[mask]
        # The light frames need only each axis's extremes: the hull's vertices give the same.
        self.points = extreme_points(scene.vertices[np.unique(scene.faces[mask])]) if mask.any() else np.zeros((0, 3))
        self.face_count = int(mask.sum())
        self.boxes = occluder_boxes(occluding)
        self.key = key
        return self

    def _clusters(self, groups) -> None:
        """The draw order's clusters: first vertex, vertex count, box (lo, hi), solid or not."""
        first, count, lo, hi, solid = [], [], [], [], []
        start = 0
        for closed, group in zip((True, False), groups):
            for k in range(0, len(group), CLUSTER_FACES):
                part = self.triangles[group[k:k + CLUSTER_FACES]].reshape(-1, 3)
                first.append(3 * (start + k))
                count.append(len(part))
                lo.append(part.min(axis=0))
                hi.append(part.max(axis=0))
                solid.append(closed)
            start += len(group)
        self.cluster_first = np.array(first, dtype=np.int64)
        self.cluster_count = np.array(count, dtype=np.int64)
        self.cluster_lo = np.array(lo).reshape(-1, 3)
        self.cluster_hi = np.array(hi).reshape(-1, 3)
        self.cluster_solid = np.array(solid, dtype=bool)

    def clusters_in_view(self, eye: np.ndarray, planes: np.ndarray) -> np.ndarray:
        """(C,) bool: the clusters whose box is on the inner side of every plane (P,4) of a view,
        n·(x − eye) ≥ d (a box wholly outside one plane is out of view)."""
        centre = (self.cluster_lo + self.cluster_hi) / 2.0 - eye
        half = (self.cluster_hi - self.cluster_lo) / 2.0
        reach = centre @ planes[:, :3].T + half @ np.abs(planes[:, :3]).T      # (C, P) the box's largest n·(x − eye)
        return np.all(reach >= planes[:, 3], axis=1)

    def render_clusters(self, vao, selected: np.ndarray, first_face_uniform=None) -> None:
        """Draw the ``selected`` clusters (runs of consecutive ones in one draw each), of solids only
        the faces towards the viewer, as ``render``; ``first_face_uniform(first)`` is called before
        each draw with its first face's place in the draw order."""
        ctx = self.gpu.ctx
        index = np.flatnonzero(selected)
        if not len(index):
            return
        breaks = np.flatnonzero((np.diff(index) != 1) | (np.diff(self.cluster_solid[index]) != 0)) + 1
        for run in np.split(index, breaks):
            first = int(self.cluster_first[run[0]])
            count = int(self.cluster_first[run[-1]] + self.cluster_count[run[-1]]) - first
            if self.cluster_solid[run[0]]:
                ctx.enable(moderngl.CULL_FACE)
                ctx.cull_face = "back"
            if first_face_uniform is not None:
                first_face_uniform(first // 3)
            vao.render(moderngl.TRIANGLES, vertices=count, first=first)
            if self.cluster_solid[run[0]]:
                ctx.disable(moderngl.CULL_FACE)

    @property
    def use_windowed(self) -> bool:
        """Whether sparse probes' windows are drawn with shadow_depth.glsl's instanced variant
        (needs storage blocks in vertex shaders, which GL 4.3 does not promise)."""
        return self._use_windowed

    @use_windowed.setter
    def use_windowed(self, value: bool) -> None:
        if bool(value) != self._use_windowed:
            self._use_windowed = bool(value)
            self._release_buffers()     # the next prepare builds the vertex arrays for it

    @property
    def triangle_count(self) -> int:
        return self.face_count

    def windowed_programs(self):
        """(clear, draw) programs of shadow_depth.glsl's windowed variant, or None where the GL
        has no storage blocks in vertex shaders (GL 4.3 allows none): then a draw per window."""
        if not self.use_windowed:
            return None
        if self._windowed is None:
            try:
                self._windowed = (self.gpu.program("shadow_depth.glsl", WINDOWED=1, CLEAR_WINDOWS=1),
                                  self.gpu.program("shadow_depth.glsl", WINDOWED=1))
            except Exception:  # noqa: BLE001 - moderngl raises a plain Error for a failed compile or link
                self._windowed = False
        return self._windowed or None

    def render(self, vao, instances: int) -> None:
        """Draw the occluders into the bound atlas: of a solid only the faces looking towards the
        light, every other face from both sides. Along any ray from the sky the first surface of
        a closed solid is a face looking at the sky, so the depth stored is the same as drawing
        both sides (a map of the faces looking away would sit nearer the receiver and leak light
        at the foot of a wall), for half the fill.
        """
        ctx = self.gpu.ctx
        total = self.index_count
        solid = self.solid_vertices
        if solid:
            ctx.enable(moderngl.CULL_FACE)
            ctx.cull_face = "back"
            vao.render(moderngl.TRIANGLES, vertices=solid, first=0, instances=instances)
            ctx.disable(moderngl.CULL_FACE)
        if total > solid:
            vao.render(moderngl.TRIANGLES, vertices=total - solid, first=solid, instances=instances)

    @stage("occluder ceilings")
    def ceilings(self, receivers: Receivers, texel: np.ndarray, offset: float, grow: float, arcs: list,
                 keep_behind: bool = False, clear_beyond: float | None = None) -> np.ndarray:
        """(len(arcs) + 1, len(texel)) float32 occluder ceilings (``occluder_ceiling.glsl``) of
        the receivers at ``texel`` within each azimuth arc [start, end] [rad], the last row over the
        whole circle: for any normal offset from ``offset`` to ``offset + grow`` [m] (each box is
        grown towards −n by ``grow``: seen from the smallest offset, it then holds what the larger
        ones can see); ``keep_behind``: boxes behind a receiver's plane count too.
        ``clear_beyond`` [m]: probes whose clearance (``ReceiverBuffers.set_clearance``) exceeds
        it, for any offset from none to ``offset + grow``."""
        if len(arcs) > MAX_WEDGES:
            raise ValueError(f"at most {MAX_WEDGES} arcs, got {len(arcs)}")
        # The shader grows each box towards −n by the receiver's spread of offsets; the wedges'
        # footprint reach is taken from the boxes grown by the largest spread every way.
        most = grow + (offset if clear_beyond is not None else 0.0)
        boxes = self.boxes + np.array([-most, most])[None, :, None]
        prog = self.gpu.program("occluder_ceiling.glsl")
        packed = np.zeros((2 * OCCLUDER_BOXES, 4), dtype="f4")
        packed[:2 * len(boxes), :3] = self.boxes.reshape(-1, 3)
        prog["box"].write(packed.tobytes())
        edges = np.zeros((MAX_WEDGES, 4))
        reach = np.zeros((MAX_WEDGES, OCCLUDER_BOXES, 4), dtype="f4")
        if arcs:
            a = np.asarray(arcs, dtype=np.float64)
            # widened by a microradian each side
            edges[:len(a)] = np.stack([np.sin(a[:, 0] - 1e-6), np.cos(a[:, 0] - 1e-6),
                                       np.sin(a[:, 1] + 1e-6), np.cos(a[:, 1] + 1e-6)], axis=1)
            reach[:len(a), :len(boxes), :2] = footprint_reach(edges[:len(a)], boxes)
        if "wedge" in prog:
            prog["wedge"].write(edges.astype("f4").tobytes())
        scale = float(max(np.abs(boxes).max(initial=0.0), np.abs(receivers.points).max(initial=0.0)))
        receivers.bind(prog)
        set_uniforms(prog, box_count=len(boxes), wedge_count=len(arcs), offset=offset, keep_behind=keep_behind,
                     slack=1e-4 + 4e-7 * scale,   # [m] the float32 rounding of the edge tests
                     probe_clearance=clear_beyond is not None, clear_beyond=clear_beyond or 0.0, grow=grow)
        rows = len(arcs) + 1
        out = np.empty((rows, len(texel)), dtype=np.float32)
        step = max(1, BLOCK_BYTES // (4 * rows))   # receivers per dispatch: one storage block
        ctx = self.gpu.ctx
        wedge_boxes = ctx.buffer(reach.tobytes())
        try:
            wedge_boxes.bind_to_uniform_block(1)
            for start in range(0, len(texel), step):
                part = np.ascontiguousarray(texel[start:start + step], dtype=np.uint32)
                texels, ceilings = ctx.buffer(part), ctx.buffer(reserve=4 * rows * len(part))
                try:
                    texels.bind_to_storage_buffer(2)
                    ceilings.bind_to_storage_buffer(0)
                    set_uniforms(prog, count=len(part))
                    self.gpu.dispatch_linear(prog, len(part))
                    out[:, start:start + len(part)] = np.frombuffer(ceilings.read(), dtype=np.float32).reshape(rows, -1)
                finally:
                    texels.release()
                    ceilings.release()
        finally:
            wedge_boxes.release()
        return out

    def _release_buffers(self) -> None:
        for obj in (self.windowed_vao, self.vao, self.index_buffer, self.buffer):
            if obj is not None:
                obj.release()
        self.windowed_vao = self.vao = self.index_buffer = self.buffer = None
        self.key = None

    def release(self) -> None:
        self._release_buffers()
        self._windowed = None


def footprint_reach(edges: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """(W, B, 2): per wedge (edge directions (sin φ, cos φ) of its start and end) and box, the least
    cross2(start, c) and the largest cross2(end, c) over the box's footprint corners c, where
    cross2(e, c) = e.x·c.y − e.y·c.x (``occluder_ceiling.glsl``)."""
    lo, hi = boxes[None, :, 0, :2], boxes[None, :, 1, :2]
    corners = np.stack([np.stack([lo[..., 0], lo[..., 1]], -1), np.stack([lo[..., 0], hi[..., 1]], -1),
                        np.stack([hi[..., 0], lo[..., 1]], -1), np.stack([hi[..., 0], hi[..., 1]], -1)], axis=2)
    start, end = edges[:, None, None, 0:2], edges[:, None, None, 2:4]
    cross_start = start[..., 0] * corners[..., 1] - start[..., 1] * corners[..., 0]
    cross_end = end[..., 0] * corners[..., 1] - end[..., 1] * corners[..., 0]
    return np.stack([cross_start.min(axis=2), cross_end.max(axis=2)], axis=-1)
