"""Receivers: the points whose illuminance a render computes (docs/design.md §2, stage 1).

A camera view's receivers are the texels of a G-buffer (world position, normal facing the camera,
albedo); probe receivers are points uploaded into the same kind of buffer. Either way the passes
read them from two float32 RGBA textures, and the last receivers are kept while the view or the
probes are unchanged.
"""
from __future__ import annotations

from dataclasses import dataclass

import moderngl
import numpy as np
import trimesh

from render.gpu.camera import gl_matrix_bytes, nearest_distance, view_projection
from render.gpu.resources import MAX_TEXTURE, TABLE_NORMALS, Gpu, digest, set_uniforms
from render.scene.geometry import clearance_within
from render.stages import stage
from sky_models.errors import InputError


@dataclass
class Receivers:
    """The receivers of one request on the GPU, and their host copies."""

    position: moderngl.Texture
    normal: moderngl.Texture
    size: tuple[int, int]
    key: str
    points: np.ndarray        # (M,3) receiver positions used to fit the maps
    normals: np.ndarray       # (M,3) their normals
    count: int                # valid receivers
    host_position: np.ndarray  # (H,W,4)
    host_normal: np.ndarray    # (H,W,4)
    sparse: bool = False       # a few probes: maps are rasterised only around them
    clearance: bool = False    # probes: normal.w is each one's distance to the nearest face [m], up to clearance_cap
    clearance_cap: float = 0.0  # [m] (0: not known yet; all 0: the full normal offset)
    _classes: tuple | None = None

    def normal_classes(self) -> tuple[np.ndarray, moderngl.Texture]:
        """The ``TABLE_NORMALS`` commonest receiver normals (float32, bit for bit) and, per texel,
        the index of its normal among them (−1: another normal, or no receiver) in an int32
        texture (on llvmpipe a texel fetch costs less than a storage-buffer read at a per-pixel
        index)."""
        if self._classes is None:
            normals, classes = normal_classes(self.host_position, self.host_normal)
            texture = self.position.ctx.texture(self.size, 1, classes.tobytes(), dtype="i4")
            texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self._classes = normals, texture
        return self._classes

    @property
    def texels(self) -> int:
        return self.size[0] * self.size[1]

    def valid_texels(self) -> np.ndarray:
        """uint32 indices of the texels that hold a receiver."""
        return np.nonzero(self.host_position[..., 3].reshape(-1) > 0.5)[0].astype(np.uint32)

    def bind(self, program) -> None:
        """Bind the receiver textures to units 1 and 2 and set the program's receiver uniforms."""
        self.position.use(location=1)
        self.normal.use(location=2)
        set_uniforms(program, receiver_position=1, receiver_normal=2, receiver_size=self.size)

    def release(self) -> None:
        self.position.release()
        self.normal.release()
        if self._classes is not None:
            self._classes[1].release()


class SceneMesh:
    """The scene's triangles on the GPU (for the G-buffer) and on the host (for distances)."""

    @stage("scene mesh upload")
    def __init__(self, gpu: Gpu, scene):
        self.scene = scene
        self.triangles = scene.vertices[scene.faces]                           # (F,3,3) local metres
        normals = np.repeat(scene.face_normals, 3, axis=0)
        albedo = np.repeat(np.asarray(scene.face_albedo, dtype=np.float64), 3)[:, None]
        data = np.hstack([self.triangles.reshape(-1, 3), normals, albedo]).astype("f4")
        self.buffer = gpu.ctx.buffer(data.tobytes())
        self.vao = gpu.ctx.vertex_array(gpu.program("gbuffer.glsl"),
                                        [(self.buffer, "3f 3f 1f", "in_position", "in_normal", "in_albedo")])
        self._nearest: tuple | None = None
        self._proximity: trimesh.Trimesh | None = None

    def nearest_distance(self, position) -> float:
        """Distance [m] from ``position`` to the closest face (kept for the last position: O(faces)
        to compute, and every render of an unchanged view asks again)."""
        key = tuple(float(x) for x in np.asarray(position, dtype=np.float64))
        if self._nearest is None or self._nearest[0] != key:
            self._nearest = (key, nearest_distance(self.triangles, key))
        return self._nearest[1]

    def proximity(self) -> trimesh.Trimesh:
        """The scene as a trimesh, for the probes' clearance."""
        if self._proximity is None:
            self._proximity = trimesh.Trimesh(vertices=np.asarray(self.scene.vertices, dtype=np.float64),
                                              faces=np.asarray(self.scene.faces), process=False)
        return self._proximity

    def release(self) -> None:
        self.vao.release()
        self.buffer.release()


class ReceiverBuffers:
    """Builds a request's receivers and keeps the last ones (the same view or probes reuse them)."""

    def __init__(self, gpu: Gpu, mesh: SceneMesh):
        self.gpu = gpu
        self.mesh = mesh
        self.current: Receivers | None = None

    def _keep(self, receivers: Receivers) -> Receivers:
        if self.current is not None:
            self.current.release()
        self.current = receivers
        return receivers

    @stage("receivers: camera view (G-buffer)")
    def image(self, camera, width: int, height: int) -> Receivers:
        """The G-buffer of the camera view (``gbuffer.glsl``)."""
        if width < 1 or height < 1 or width > MAX_TEXTURE or height > MAX_TEXTURE:
            raise InputError(f"image size must be 1..{MAX_TEXTURE} pixels a side, got {width}×{height}")
        scene = self.mesh.scene
        bounds = np.array([scene.vertices.min(0), scene.vertices.max(0)])
        vp = view_projection(camera, width, height, bounds, self.mesh.nearest_distance(camera.position))
        key = digest("image", vp, width, height, scene.vertices, scene.faces)
        if self.current is not None and self.current.key == key:
            return self.current
        ctx = self.gpu.ctx
        position = ctx.texture((width, height), 4, dtype="f4")
        normal = ctx.texture((width, height), 4, dtype="f4")
        for tex in (position, normal):
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        depth = ctx.depth_renderbuffer((width, height))
        fbo = ctx.framebuffer(color_attachments=[position, normal], depth_attachment=depth)
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
        prog = self.gpu.program("gbuffer.glsl")
        prog["view_projection"].write(gl_matrix_bytes(vp))
        prog["camera_position"].value = tuple(float(x) for x in camera.position)
        self.mesh.vao.render(moderngl.TRIANGLES)
        host_pos = np.frombuffer(position.read(), dtype="f4").reshape(height, width, 4).copy()
        host_nrm = np.frombuffer(normal.read(), dtype="f4").reshape(height, width, 4).copy()
        self.gpu.park()
        fbo.release()
        depth.release()
        ctx.disable(moderngl.DEPTH_TEST)
        hit = host_pos[..., 3] > 0.5
        points = host_pos[hit][:, :3].astype(np.float64)
        normals = host_nrm[hit][:, :3].astype(np.float64)
        return self._keep(Receivers(position, normal, (width, height), key, fit_points(points),
                                    distinct_normals(normals), int(hit.sum()), host_pos, host_nrm))

    @stage("receivers: probes")
    def probes(self, points, normals, sparse_limit: int) -> Receivers:
        """Probe points (local metres) with their normals (normalised here); ``sparse_limit``: up to
        this many probes, maps are rasterised only around them."""
        points = np.asarray(points, dtype=np.float64)
        normals = np.asarray(normals, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 3 or normals.shape != points.shape:
            raise InputError("probe points and normals must both be (N, 3) arrays")
        if len(points) == 0:
            raise InputError("no probe points given")
        if not (np.isfinite(points).all() and np.isfinite(normals).all()):
            raise InputError("probe points and normals must be finite (NaN or inf found)")
        lengths = np.linalg.norm(normals, axis=1)
        if np.any(lengths < 1e-12):
            raise InputError(f"probe {int(np.argmin(lengths))} has a zero normal")
        normals = normals / lengths[:, None]
        key = digest("probes", points, normals, sparse_limit)
        if self.current is not None and self.current.key == key:
            return self.current
        n = len(points)
        width = min(n, 1024)
        height = -(-n // width)
        pos = np.zeros((height * width, 4), dtype="f4")
        nrm = np.zeros((height * width, 4), dtype="f4")
        pos[:n, :3], pos[:n, 3] = points, 1.0
        nrm[:n, :3] = normals
        position = self.gpu.ctx.texture((width, height), 4, data=pos.tobytes(), dtype="f4")
        normal = self.gpu.ctx.texture((width, height), 4, data=nrm.tobytes(), dtype="f4")
        for tex in (position, normal):
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        return self._keep(Receivers(position, normal, (width, height), key, points, normals, n,
                                    pos.reshape(height, width, 4), nrm.reshape(height, width, 4),
                                    sparse=n <= sparse_limit, clearance=True))

    def set_clearance(self, receivers: Receivers, cap: float) -> None:
        """Write each probe's clearance, up to ``cap`` [m], into its normal's w (visibility.glsl):
        a map whose texels are at least cap / OFFSET_NONE_TEXELS cannot tell a larger one apart."""
        if not receivers.clearance or cap <= receivers.clearance_cap:
            return
        host = receivers.host_normal.reshape(-1, 4)
        host[:receivers.count, 3] = clearance_within(self.mesh.proximity(), receivers.points, cap)
        receivers.normal.write(receivers.host_normal.tobytes())   # float32 already
        receivers.clearance_cap = cap

    def release(self) -> None:
        if self.current is not None:
            self.current.release()
        self.current = None


def normal_classes(host_position: np.ndarray, host_normal: np.ndarray,
                   limit: int = TABLE_NORMALS) -> tuple[np.ndarray, np.ndarray]:
    """(M,3) float32 table normals and (texels,) int32 class of each texel (−1: none).

    The table holds the ``limit`` commonest normals among the receivers, compared bit for bit
    (a texel in class m has exactly that normal, so a table of q_k(n_m) is its own q_k).
    """
    normals = np.ascontiguousarray(host_normal.reshape(-1, 4)[:, :3], dtype=np.float32)
    hit = host_position.reshape(-1, 4)[:, 3] > 0.5
    classes = np.full(len(normals), -1, dtype=np.int32)
    if not hit.any():
        return np.zeros((0, 3), np.float32), classes
    bits = normals[hit].view(np.uint32)
    # Neighbouring texels mostly share a face: find the distinct normals among the runs' heads.
    starts = np.flatnonzero(np.r_[True, np.any(bits[1:] != bits[:-1], axis=1)])
    runs = np.diff(np.r_[starts, len(bits)])
    distinct, first, inverse = np.unique(bits[starts], axis=0, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    counts = np.bincount(inverse, weights=runs, minlength=len(distinct))
    kept = np.argsort(-counts, kind="stable")[:limit]
    rank = np.full(len(distinct), -1, dtype=np.int32)
    rank[kept] = np.arange(len(kept), dtype=np.int32)
    classes[hit] = np.repeat(rank[inverse], runs)
    return normals[hit][starts[first[kept]]], classes


def distinct_normals(normals: np.ndarray) -> np.ndarray:
    """The distinct receiver normals (to 1e-3), for deciding which elements can contribute."""
    if len(normals) == 0:
        return normals
    return np.unique(np.round(normals, 3), axis=0)


def fit_points(points: np.ndarray) -> np.ndarray:
    """Receiver points for fitting maps: the bounding-box corners of the visible points."""
    if len(points) == 0:
        return points
    lo, hi = points.min(0), points.max(0)
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


def contributing(normals: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """Elements with some luminance that lie (within rounding) in front of some receiver."""
    magnitude = np.linalg.norm(vectors, axis=1)
    if not len(normals):
        return np.zeros(len(vectors), dtype=bool)
    return (magnitude > 0.0) & (normals @ vectors.T > -2e-3 * magnitude).any(axis=0)
