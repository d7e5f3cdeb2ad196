"""The summations: E = Σ_k H_k · max(0, n·V_k) over the elements' visibility bits (docs/design.md §2-3).

``float``: a float32 compute loop (``sum_float.glsl``) with compensated sums and a shortcut for
words of 32 elements that are all seen or all hidden. ``naive8``, ``accum`` and ``bits``: the
paper's per-element passes into 8-bit targets with additive blending (``element_pass.glsl``), the
8-bit targets added into float32 ones (``accumulate.glsl``); ``bits`` sums each slice of the
quantised contributions q_k in groups whose slice sums stay ≤ 255 (Takada et al., bit
decomposition), planned by ``accumulation.plan_accumulation``.
"""
from __future__ import annotations

from contextlib import closing

import moderngl
import numpy as np

from render.gpu.accumulation import SlicePlan
from render.gpu.receivers import Receivers
from render.gpu.resources import MAX_ELEMENTS, SLICE_TABLE_UNIT, TABLE_NORMALS, Gpu, set_uniforms
from render.gpu.results import RenderCancelled, RenderStats
from render.gpu.visibility import Visibility
from render.stages import stage


class Summation:
    """Forms the sum of a set of elements' terms at the receivers, in one accumulation mode."""

    def __init__(self, gpu: Gpu):
        self.gpu = gpu

    @stage("summation")
    def float_sum(self, vis: Visibility, vectors: np.ndarray, receivers: Receivers) -> np.ndarray:
        """E [lx] per receiver texel in float32 (``sum_float.glsl``), as float64 ≥ 0."""
        texels = receivers.texels
        out = self.gpu.ctx.buffer(reserve=4 * texels)
        out.clear()
        compensation = self.gpu.ctx.buffer(reserve=4 * texels)
        compensation.clear()
        dummy = self.gpu.ctx.buffer(reserve=4)
        prog = self.gpu.program("sum_float.glsl")
        table_normals, class_texture = receivers.normal_classes()
        try:
            with closing(vis.segments()) as segments:
                for elements, buffer, slotted, hidden_words in segments:
                    receivers.bind(prog)  # again after a streamed segment's own passes
                    table = self.element_table(vectors, elements, slotted)
                    words = self.word_table(vectors, elements)
                    sums = class_word_sums(vectors, elements, table_normals)
                    packed = np.zeros(MAX_ELEMENTS // 32 * TABLE_NORMALS, dtype="f4")
                    packed[:sums.size] = sums.ravel()
                    class_sums = self.gpu.ctx.buffer(packed.tobytes())
                    totals = np.zeros(TABLE_NORMALS, dtype="f4")
                    totals[:len(sums)] = sums.sum(axis=1)
                    prog["class_total"].write(totals.tobytes())
                    try:
                        (buffer or dummy).bind_to_storage_buffer(1)
                        (hidden_words or dummy).bind_to_storage_buffer(5)   # every slotted segment has flags
                        out.bind_to_storage_buffer(2)
                        compensation.bind_to_storage_buffer(4)
                        class_sums.bind_to_uniform_block(2)
                        class_texture.use(location=3)
                        set_uniforms(prog, element_count=len(elements), slotted=bool(slotted), word_count=sums.shape[1],
                                      receiver_class=3)
                        self.gpu.dispatch(prog, receivers.size)
                    finally:
                        table.release()
                        words.release()
                        class_sums.release()
            # E ≥ 0: a receiver that sees no sky sums to its whole-segment sum less its words' sums,
            # a rounding away from 0 that may fall below it (≈ 1e-7 of the unobstructed value).
            return np.maximum(np.frombuffer(out.read(), dtype="f4").astype(np.float64), 0.0)
        finally:
            # Also on a cancel or an error in a streamed chunk: nothing of this sum stays allocated.
            for buffer in (out, compensation, dummy):
                buffer.release()

    @stage("summation")
    def quantised_sum(self, vis: Visibility, vectors: np.ndarray, receivers: Receivers, plan: SlicePlan,
                      stats: RenderStats, cancel) -> np.ndarray:
        """E [lx] per receiver texel by the 8-bit passes of ``plan.mode`` (``element_pass.glsl``)."""
        ctx = self.gpu.ctx
        w, h = receivers.size
        mode = plan.mode
        targets = 1 if mode != "bits" else -(-plan.slices // 4)
        per_pass = plan.groups_per_pass if mode == "bits" else 1
        output_mode = {"naive8": 1, "accum": 2, "bits": 3}[mode]
        prog = self.gpu.program("element_pass.glsl", OUTPUT_MODE=output_mode, SLICE_BITS=plan.slice_bits,
                             SLICE_TARGETS=targets, GROUPS_PER_PASS=per_pass)
        eight = [ctx.texture((w, h), 4, dtype="f1") for _ in range(per_pass * targets)]
        wide = [ctx.texture((w, h), 4, dtype="f4") for _ in range(targets)]
        for tex in eight + wide:
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        eight_fbo = ctx.framebuffer(color_attachments=eight)
        wide_fbo = ctx.framebuffer(color_attachments=wide)
        wide_fbo.clear(0.0, 0.0, 0.0, 0.0)
        eight_fbo.clear(0.0, 0.0, 0.0, 0.0)
        accumulate = self.gpu.program("accumulate.glsl", SLICE_TARGETS=targets, GROUPS_PER_PASS=per_pass)
        empty_vao = ctx.vertex_array(prog, [])
        acc_vao = ctx.vertex_array(accumulate, [])
        dummy = ctx.buffer(reserve=16)
        receivers.bind(prog)
        prog["inv_scale"].value = plan.inv_scale
        table_normals, classes = receivers.normal_classes() if mode == "bits" else (None, None)
        no_table = ctx.texture((1, 1), 4, bytes(16), dtype="u4")
        units = [3 + i for i in range(len(eight))]
        accumulate["sources"].value = units if len(units) > 1 else units[0]  # a 1-array is a plain uniform
        ctx.blend_func = moderngl.ONE, moderngl.ONE
        ctx.blend_equation = moderngl.FUNC_ADD

        def add_eight_into_wide():
            wide_fbo.use()
            ctx.enable(moderngl.BLEND)
            for j, tex in enumerate(eight):
                tex.use(location=3 + j)
            acc_vao.render(moderngl.TRIANGLES, vertices=3)
            stats.accumulations += 1

        position = 0      # index of the segment's first element in the summation order
        next_group = 0
        segments = vis.segments()
        try:
            for elements, buffer, slotted, hidden_words in segments:
                # A streamed segment was just computed (shadow maps, compute pass): restore our state.
                ctx.blend_func = moderngl.ONE, moderngl.ONE
                ctx.blend_equation = moderngl.FUNC_ADD
                receivers.bind(prog)
                table = self.element_table(vectors, elements, slotted)
                slices = None
                try:
                    (buffer or dummy).bind_to_storage_buffer(1)
                    (hidden_words or dummy).bind_to_storage_buffer(5)   # every slotted segment has flags
                    if mode == "bits":
                        # The planner ended every group at this segment's end: its groups, per_pass at a
                        # time, each summed into its own 8-bit targets (written, not blended), then one
                        # accumulation adds them all into the float32 totals.
                        end = position + len(elements)
                        mine = []
                        while next_group < len(plan.groups) and plan.groups[next_group][0] < end:
                            start, stop = plan.groups[next_group]
                            if stop > end:
                                raise RuntimeError("a bits group crosses a summation segment: plan with the "
                                                   "renderer's segments")
                            mine.append((start - position, stop - start))
                            next_group += 1
                        slices = self.slice_table(table_normals, len(elements), mine, plan)
                        # Units above the accumulation's sources (3 …): both samplers on units of their own.
                        (slices or no_table).use(location=SLICE_TABLE_UNIT)
                        classes.use(location=SLICE_TABLE_UNIT + 1)
                        set_uniforms(prog, slotted=bool(slotted), slice_table=SLICE_TABLE_UNIT,
                                      receiver_class=SLICE_TABLE_UNIT + 1)
                        for i in range(0, len(mine), per_pass):
                            if cancel is not None and cancel():
                                raise RenderCancelled()
                            part = mine[i:i + per_pass] + [(0, 0)] * (per_pass - len(mine[i:i + per_pass]))
                            firsts, counts = [first for first, _ in part], [count for _, count in part]
                            prog["group_first"].value = firsts if per_pass > 1 else firsts[0]
                            prog["group_count"].value = counts if per_pass > 1 else counts[0]
                            eight_fbo.use()
                            ctx.disable(moderngl.BLEND)
                            empty_vao.render(moderngl.TRIANGLES, vertices=3)
                            stats.element_passes += 1
                            add_eight_into_wide()
                        position = end
                        continue
                    for i in range(len(elements)):
                        if cancel is not None and position % 64 == 0 and cancel():
                            raise RenderCancelled()
                        eight_fbo.use()
                        ctx.enable(moderngl.BLEND)
                        if mode == "accum":
                            eight_fbo.clear(0.0, 0.0, 0.0, 0.0)
                        prog["element_index"].value = i
                        empty_vao.render(moderngl.TRIANGLES, vertices=3)
                        stats.element_passes += 1
                        if mode == "accum":
                            add_eight_into_wide()
                        position += 1
                finally:
                    table.release()
                    if slices is not None:
                        slices.release()
            if mode == "naive8":
                units = np.frombuffer(eight[0].read(), dtype=np.uint8).reshape(-1, 4)[:, 0].astype(np.float64)
                return plan.scale * units
            totals = [np.frombuffer(t.read(), dtype="f4").reshape(-1, 4).astype(np.int64) for t in wide]
            totals = np.concatenate(totals, axis=1)[:, : (plan.slices if mode == "bits" else 1)]
            weights = (1 << (plan.slice_bits * np.arange(totals.shape[1]))).astype(np.float64)
            return plan.scale * (totals.astype(np.float64) @ weights)
        finally:
            # Also on a cancel or an error: nothing of this summation stays allocated.
            segments.close()
            ctx.disable(moderngl.BLEND)
            self.gpu.park()
            for obj in [empty_vao, acc_vao, eight_fbo, wide_fbo, dummy, no_table, *eight, *wide]:
                obj.release()

    def slice_table(self, table_normals: np.ndarray, count: int, groups, plan: SlicePlan) -> moderngl.Texture | None:
        """``slice_table`` of element_pass.glsl for a segment of ``count`` elements (its uniform
        block bound): a (count, table normals) RGBA32UI texture, or None without table normals.

        q_k(n_m) is drawn by the pass itself (OUTPUT_MODE 4: the slice loop's own arithmetic), then
        sliced, summed within each of ``groups`` ((first, count), segment-local) and packed a slice
        per byte, with each q_k's own slices beside the sums.
        """
        rows = len(table_normals)
        if rows == 0 or count == 0:
            return None
        ctx = self.gpu.ctx
        prog = self.gpu.program("element_pass.glsl", OUTPUT_MODE=4, TABLE_NORMALS=TABLE_NORMALS)
        padded = np.zeros((TABLE_NORMALS, 4), dtype="f4")
        padded[:rows, :3] = table_normals
        prog["table_normal"].write(padded.tobytes())
        prog["inv_scale"].value = plan.inv_scale
        target = ctx.texture((count, rows), 1, dtype="u4")
        fbo = ctx.framebuffer(color_attachments=[target])
        vao = ctx.vertex_array(prog, [])
        fbo.use()
        ctx.disable(moderngl.BLEND)
        vao.render(moderngl.TRIANGLES, vertices=3)
        q = np.frombuffer(target.read(), dtype=np.uint32).reshape(rows, count).astype(np.int64)
        self.gpu.park()
        for obj in (vao, fbo, target):
            obj.release()
        shifts = plan.slice_bits * np.arange(plan.slices)
        digits = (q[:, :, None] >> shifts) & ((1 << plan.slice_bits) - 1)       # (rows, count, S)
        running = np.cumsum(digits, axis=1)
        first = np.zeros(count, dtype=np.int64)
        for start, length in groups:
            first[start:start + length] = start
        before = np.where(first[None, :, None] > 0, running[:, np.maximum(first - 1, 0), :], 0)
        sums = running - before
        if sums.max(initial=0) > 255:
            raise RuntimeError("a bits group's slice sum exceeds 255: the plan does not bound these elements")
        # (rows, count, 4) uint32: the sums' slices 0-3 and 4-7, the element's own, a byte each.
        bytes_ = np.zeros((rows, count, 2, 8), dtype=np.int64)
        bytes_[:, :, 0, :plan.slices], bytes_[:, :, 1, :plan.slices] = sums, digits
        table = (bytes_.reshape(rows, count, 4, 4) << (8 * np.arange(4))).sum(axis=3).astype(np.uint32)
        texture = ctx.texture((count, rows), 4, table.tobytes(), dtype="u4")
        texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
        return texture

    def element_table(self, vectors: np.ndarray, elements: np.ndarray, with_slots: bool) -> moderngl.Buffer:
        """The uniform block of a segment: (V_k, visibility slot or −1) per element, std140."""
        table = np.zeros((MAX_ELEMENTS, 4), dtype="f4")
        table[:len(elements), :3] = vectors[elements]
        table[:len(elements), 3] = np.arange(len(elements)) if with_slots else -1.0
        buffer = self.gpu.ctx.buffer(table.tobytes())
        buffer.bind_to_uniform_block(0)
        return buffer

    def word_table(self, vectors: np.ndarray, elements: np.ndarray) -> moderngl.Buffer:
        """The word block of a segment for sum_float.glsl (std140: sums, lows, highs), bound at 3."""
        words = MAX_ELEMENTS // 32
        table = np.zeros((3, words, 4), dtype="f4")
        for i, part in enumerate(word_boxes(vectors, elements)):
            table[i, :len(part), :3] = part
        buffer = self.gpu.ctx.buffer(table.tobytes())
        buffer.bind_to_uniform_block(3)
        return buffer

    def element_contributions(self, vis: Visibility, vectors: np.ndarray,
                              receivers: Receivers) -> tuple[np.ndarray, np.ndarray]:
        """Per-element float32 f_k = H_k·max(0, n·V_k) as the GPU computes them: (element ids in
        summation order, (K, texels) float32)."""
        ctx = self.gpu.ctx
        w, h = receivers.size
        prog = self.gpu.program("element_pass.glsl", OUTPUT_MODE=0, SLICE_BITS=8, SLICE_TARGETS=1)
        target = ctx.texture((w, h), 4, dtype="f4")
        fbo = ctx.framebuffer(color_attachments=[target])
        vao = ctx.vertex_array(prog, [])
        dummy = ctx.buffer(reserve=4)
        receivers.bind(prog)
        ids, images = [], []
        for elements, buffer, slotted, _ in vis.segments():
            table = self.element_table(vectors, elements, slotted)
            (buffer or dummy).bind_to_storage_buffer(1)
            for i, k in enumerate(elements):
                fbo.use()
                fbo.clear(0.0, 0.0, 0.0, 0.0)
                prog["element_index"].value = i
                vao.render(moderngl.TRIANGLES, vertices=3)
                images.append(np.frombuffer(target.read(), dtype="f4").reshape(-1, 4)[:, 0].copy())
                ids.append(k)
            table.release()
        self.gpu.park()
        for obj in (vao, fbo, target, dummy):
            obj.release()
        return np.array(ids), np.array(images)


def word_boxes(vectors: np.ndarray, elements: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per word of 32 elements: Σ V_k (W,3), and the box [low, high] (W,3) around its unit directions.

    Σ_i min(n_i·low_i, n_i·high_i) ≤ n·V_k/|V_k| for every non-zero V_k of the word, so a
    receiver for which that bound is ≥ 0 has n·V_k ≥ 0 for all of them (exact for the axis-aligned
    normals of most buildings). A word of zero vectors only gets the box {0}: no receiver passes
    (the bound is 0, below the shader's margin), and its elements add nothing anyway.
    """
    v = np.zeros((-(-len(elements) // 32) * 32, 3))
    v[:len(elements)] = vectors[elements]
    v = v.reshape(-1, 32, 3)
    length = np.linalg.norm(v, axis=2, keepdims=True)
    unit = np.divide(v, length, out=np.zeros_like(v), where=length > 0)
    present = np.broadcast_to(length > 0, v.shape)
    low = np.where(present, unit, np.inf).min(axis=1)
    high = np.where(present, unit, -np.inf).max(axis=1)
    empty = ~np.isfinite(low)
    low[empty], high[empty] = 0.0, 0.0
    return v.sum(axis=1), low, high


def class_word_sums(vectors: np.ndarray, elements: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(M, W) Σ max(0, n_m·V_k) over each word of 32 of ``elements`` for each table normal n_m:
    float64 sums of the float32 vectors and normals the shaders see (sum_float.glsl)."""
    words = -(-len(elements) // 32)
    v = np.zeros((words * 32, 3))
    v[:len(elements)] = np.asarray(vectors, dtype=np.float32)[elements]
    n = np.asarray(normals, dtype=np.float32).astype(np.float64).reshape(-1, 3)
    return np.maximum(0.0, n @ v.T).reshape(len(n), words, 32).sum(axis=2)
