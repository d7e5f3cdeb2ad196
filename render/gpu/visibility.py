"""The visibility pass: H_k(P), whether receiver P sees sky element k, as one bit per pair.

For each batch of elements the occluders are drawn into shadow maps (``shadow_maps``), then a
compute pass (``visibility.glsl``) tests every receiver against each map and stores its bit
(docs/design.md §2, the paper's shadow test per element). The bits are kept while geometry,
receivers and discretisation are unchanged: a change of sky or sun brightness redraws no map
(docs/design.md §6). A :class:`Visibility` is the store of those bits: the per-element
visibility of the receivers, read by the summations and, at probes, by the edge refinement.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import moderngl
import numpy as np

from render.gpu.light_frames import (
    FRAME_BYTES,
    SEARCH_TEXEL_MOST,
    LightFrames,
    azimuth_arc,
    element_lowest,
    fit_light_frames,
    pack_frames,
)
from render.gpu.occluders import Occluders
from render.gpu.receiver_queue import ReceiverQueue
from render.gpu.receivers import ReceiverBuffers, Receivers
from render.gpu.resources import (
    MAX_BATCH,
    MAX_ELEMENTS,
    OFFSET_FULL_TEXELS,
    OFFSET_NONE_TEXELS,
    SEARCH_STEPS,
    SEARCH_TEXELS,
    SSBO_LIMIT_BYTES,
    Gpu,
    digest,
    set_uniforms,
)
from render.gpu.results import RenderCancelled
from render.gpu.settings import RenderSettings
from render.gpu.shadow_maps import PROBE_WINDOW_TEXELS, ShadowAtlas, probe_windows, tiles_per_batch, window_limit
from render.scene.geometry import extreme_points
from render.stages import stage


@dataclass
class VisibilityChunk:
    """Visibility bits of some elements: ``elements[i]`` has bit slot i in ``buffer``."""

    elements: np.ndarray
    buffer: moderngl.Buffer | None
    partial: moderngl.Buffer | None = None   # bits of the elements a receiver may see partly (a search)
    # Per receiver, a bit per word of ``buffer`` that is not all seen (visibility.glsl's
    # hidden_words): the float summation of a table normal reads only those words.
    hidden_words: moderngl.Buffer | None = None

    def release(self) -> None:
        for buffer in (self.buffer, self.partial, self.hidden_words):
            if buffer is not None:
                buffer.release()


@dataclass
class Visibility:
    """The visibility bits of one set of elements at one set of receivers (kept, or streamed)."""

    key: str
    chunks: list[VisibilityChunk]   # computed and kept (empty when streamed)
    always_visible: np.ndarray   # elements no occluder can block (H = 1, no map)
    maps_drawn: int
    mapped: np.ndarray           # elements with a shadow map, in summation order
    stream: object = None        # generator of chunks, computed as the summation reaches them
    lookups: list = field(default_factory=lambda: [0, 0, 0, 0])   # pairs read, all; maps, batches not drawn

    @property
    def cacheable(self) -> bool:
        return self.stream is None

    def release(self) -> None:
        for chunk in self.chunks:
            chunk.release()
        self.chunks = []
        if self.stream is not None:
            self.stream.close()
        self.key = None     # released bits match no request (a cancelled rebuild leaves it referenced)

    def segments(self):
        """Yield (elements, visibility buffer or None, slotted, hidden-word flags or None) in the
        summation order.

        A streamed chunk is released once its segment is summed, or when the summation stops
        while holding it (a cancel or an error: the caller closes this generator)."""
        for chunk in (self.stream if self.stream is not None else self.chunks):
            try:
                yield chunk.elements, chunk.buffer, True, chunk.hidden_words
            finally:
                if self.stream is not None:  # streamed: one chunk in memory at a time
                    chunk.release()
        for start in range(0, len(self.always_visible), MAX_ELEMENTS):
            yield self.always_visible[start:start + MAX_ELEMENTS], None, False, None

    def summation_order(self) -> np.ndarray:
        """Element indices in the order the summation passes visit them (``segments``)."""
        return np.concatenate([self.mapped, self.always_visible]).astype(np.int64)

    def at_probes(self, count: int, probes: int, texels: int, partial: bool = False) -> np.ndarray:
        """(probes, count) H of every element of these bits at the probes (always-visible ones: True);
        ``partial``: whether the blocker search found the element seen partly (always-visible: no)."""
        visible = np.zeros((probes, count), dtype=bool)
        visible[:, self.always_visible] = not partial
        shifts = np.arange(32, dtype=np.uint32)
        for chunk in self.chunks:
            buffer = chunk.partial if partial else chunk.buffer
            words = np.frombuffer(buffer.read(), dtype=np.uint32).reshape(-1, texels)[:, :probes]
            bits = ((words[:, None, :] >> shifts[None, :, None]) & 1).reshape(-1, probes)[:len(chunk.elements)]
            visible[:, chunk.elements] = bits.T.astype(bool)
        return visible

    def at_pairs(self, probe: np.ndarray, element: np.ndarray, texels: int, partial: bool = False) -> np.ndarray:
        """H at (probe, element) pairs of these bits (elements as indexed in its directions): (pairs,) bool;
        ``partial``: whether the blocker search found the element seen partly instead."""
        out = np.zeros(len(probe), dtype=bool)
        out[np.isin(element, self.always_visible)] = not partial
        for chunk in self.chunks:
            position = np.full(int(max(element.max(), chunk.elements.max())) + 1, -1, dtype=np.int64)
            position[chunk.elements] = np.arange(len(chunk.elements))
            at = position[element]
            hit = at >= 0
            if hit.any():
                buffer = chunk.partial if partial else chunk.buffer
                words = np.frombuffer(buffer.read(), dtype=np.uint32).reshape(-1, texels)
                bits = words[at[hit] >> 5, probe[hit]] >> (at[hit] & 31).astype(np.uint32)
                out[hit] = (bits & 1).astype(bool)
        return out


class VisibilityPass:
    """Draws the shadow maps of a set of elements and computes their visibility bits."""

    def __init__(self, gpu: Gpu, occluders: Occluders, atlas: ShadowAtlas, receivers: ReceiverBuffers):
        self.gpu = gpu
        self.occluders = occluders
        self.atlas = atlas
        self.receivers = receivers
        self._last_fit: tuple | None = None
        self.last_max_texel_size = 0.0   # [m] largest shadow-map texel of the last visibility pass

    @stage("light frames: fit")
    def fit(self, directions: np.ndarray, receivers: Receivers, resolution: int,
            spread: np.ndarray | None = None) -> tuple[LightFrames, np.ndarray]:
        """The light frames of ``directions`` fitted to these receivers (the last fit is kept: the
        plan and the render of one request fit the same maps); ``spread``: with room for the
        blocker search (``fit_light_frames``)."""
        key = digest(directions, receivers.key, resolution, spread)
        if self._last_fit is not None and self._last_fit[0] == key:
            return self._last_fit[1], self._last_fit[1].needs_map
        occluder_points = self.occluders.prepare(receivers.points).points
        receiver_points = extreme_points(receivers.points)   # the same extremes (fit_light_frames)
        frames = []
        for start in range(0, len(directions), 256):
            frames.append(fit_light_frames(directions[start:start + 256], occluder_points, receiver_points, resolution,
                                           None if spread is None else spread[start:start + 256], SEARCH_TEXELS))
        merged = LightFrames(*(np.concatenate([getattr(f, name) for f in frames]) for name in LightFrames.__dataclass_fields__))
        self._last_fit = (key, merged)
        return merged, merged.needs_map

    def compute(self, directions: np.ndarray, contributes: np.ndarray, receivers: Receivers, resolution: int,
                settings: RenderSettings, cached: Visibility | None, progress, cancel, progress_span=(0.0, 0.8),
                wanted: list | None = None, spread: np.ndarray | None = None,
                key: str | None = None) -> tuple[Visibility, bool]:
        """Visibility bits for the contributing elements; reuses ``cached`` when nothing changed.

        Bits that fit ``visibility_cache_bytes`` are computed now and kept; larger ones are
        streamed: each chunk is computed when the summation reaches it and released after, so
        memory stays at one chunk (≤ 128 MiB) whatever the image size and Δ.

        ``wanted``: per element, the indices of the receiver points whose bits are needed; each map
        is then rasterised only in windows around those points, and every other bit is undefined.
        ``spread``: per element, tan of its angular radius about its direction: each chunk then also
        holds the bits of the elements a receiver may see partly (``visibility.glsl``'s blocker
        search), for the edge refinement; an element whose cone can reach an occluder gets a map
        (``fit_light_frames``). ``key``: their ``visibility_key`` where the request plan made it.
        """
        if key is None:
            key = visibility_key(directions, contributes, receivers, resolution, settings, wanted, spread)
        if cached is not None and cached.key == key:
            return cached, True
        if cached is not None:
            cached.release()
        frames, needs_map = self.fit(directions, receivers, resolution, spread)
        mapped = compact_order(directions, np.nonzero(needs_map & contributes)[0])
        if len(mapped):
            self.last_max_texel_size = float(frames.texel_size(resolution)[mapped].max())
        always = compact_order(directions, np.nonzero(~needs_map & contributes)[0])
        lookups = [0, 0, 0, 0]
        chunks = self.chunks(frames, mapped, receivers, resolution, settings, progress, cancel, progress_span, wanted,
                             spread, lookups)
        total_bytes = visibility_bytes(receivers.texels, len(mapped), spread is not None)
        if total_bytes <= settings.visibility_cache_bytes:
            built: list[VisibilityChunk] = []
            try:
                built.extend(chunks)
            except BaseException:  # cancelled part-way: release what was built
                Visibility(None, built, always, 0, mapped).release()
                raise
            return Visibility(key, built, always, len(mapped), mapped, lookups=lookups), False
        return Visibility(key, [], always, len(mapped), mapped, stream=chunks, lookups=lookups), False

    def chunks(self, frames: LightFrames, mapped: np.ndarray, receivers: Receivers, resolution: int,
               settings: RenderSettings, progress, cancel, progress_span, wanted: list | None = None,
               spread: np.ndarray | None = None, lookups: list | None = None):
        """Yield the visibility chunks of ``mapped``, one SSBO of ≤ MAX_ELEMENTS elements each (and
        one of the elements seen partly, with ``spread``).

        Each run of a word's elements is computed only for the receivers that may see an occluder
        at the height of one of its elements within its azimuths (their occluder ceiling,
        ``Occluders.ceilings``): a prefix of its segment of the ``ReceiverQueue``. The other
        receivers keep the buffer's fill: all seen, none seen partly.
        ``lookups`` ([read, all] receiver × element pairs, maps and batches not drawn) is counted up as the chunks
        are made. A batch of maps that no receiver looks up (each one's elements above every
        receiver's occluder ceiling) is not drawn: its bits keep the fill, all seen, which is exact.
        """
        if not len(mapped):
            return
        lookups = [0, 0, 0, 0] if lookups is None else lookups
        texels = receivers.texels
        ctx = self.gpu.ctx
        per_chunk = chunk_size(texels)
        tiles = tiles_per_batch(resolution, len(mapped), settings.atlas_bytes)
        occluders = self.occluders.prepare(receivers.points)
        vao = occluders.vao
        most = window_limit(occluders.triangle_count, resolution)
        search = spread is not None
        vis_prog = self.gpu.program("visibility.glsl", **({"PARTIAL_SEARCH": 1} if search else {}))
        window = PROBE_WINDOW_TEXELS + (int(np.ceil(SEARCH_TEXELS)) + 2 if search else 0)
        matrices = frames.matrices()
        lowest = element_lowest(frames, spread)
        # The lookups offset a receiver by half a texel of each map along its normal: the ceiling is
        # taken from the smallest offset, the boxes grown by the spread up to the largest.
        texel_size = frames.texel_size(resolution, mapped)
        offset = settings.normal_offset_texels * float(texel_size.min())
        grow = settings.normal_offset_texels * float(texel_size.max() - texel_size.min())
        clear_beyond = None
        if receivers.clearance:
            # A probe farther than a texel of the finest map from every surface may have less than
            # its full offset, down to none (visibility.glsl): its ceiling is taken from the probe
            # itself with the boxes grown to the largest offset; the others keep offset and grow.
            self.receivers.set_clearance(receivers, OFFSET_NONE_TEXELS * float(texel_size.max()))
            clear_beyond = OFFSET_FULL_TEXELS * float(texel_size.min()) * (1.0 - 1e-6)   # rounding: clear
        runs = [mapped[c0 + s0:c0 + s1]
                for c0 in range(0, len(mapped), per_chunk)
                for b0 in range(0, min(per_chunk, len(mapped) - c0), tiles)
                for s0, s1 in word_runs(b0, min(b0 + tiles, len(mapped) - c0, per_chunk))]
        # The blocker search's cones reach beyond their centres' azimuths (and behind the
        # receiver's plane): no arcs with it, and boxes behind the plane count.
        valid = receivers.valid_texels()
        arcs, wedge = ReceiverQueue.wedges([None if search else azimuth_arc(frames.d[run]) for run in runs],
                                            len(valid))
        ceilings = occluders.ceilings(receivers, valid, offset, grow, arcs, keep_behind=search,
                                           clear_beyond=clear_beyond)
        queue = ReceiverQueue(ctx, valid, ceilings, wedge, np.array([lowest[run].min() for run in runs]))
        next_run = 0
        t_lo, t_hi = progress_span
        try:
            for c0 in range(0, len(mapped), per_chunk):
                elements = mapped[c0:c0 + per_chunk]
                words = -(-len(elements) // 32)
                # Filled with "seen" (an upload: 3× faster than glClearBufferData's pattern on llvmpipe).
                buffer = ctx.buffer(np.full(words * texels, 0xFFFFFFFF, dtype=np.uint32))
                partial = ctx.buffer(reserve=4 * words * texels) if search else None
                if partial is not None:
                    partial.clear()
                hidden_words = ctx.buffer(reserve=4 * flag_words(words) * texels)
                hidden_words.clear()
                try:
                    for b0 in range(0, len(elements), tiles):
                        if cancel is not None and cancel():
                            raise RenderCancelled()
                        batch = elements[b0:b0 + tiles]
                        batch_runs = list(word_runs(b0, b0 + len(batch)))
                        if not any(queue.runs[next_run + i][1] for i in range(len(batch_runs))):
                            # No receiver's ceiling reaches these elements: every bit stays "seen".
                            for s0, s1 in batch_runs:
                                lookups[1] += queue.receivers * (s1 - s0)
                            lookups[2] += len(batch)
                            lookups[3] += 1
                            next_run += len(batch_runs)
                            if progress is not None:
                                done = (c0 + b0 + len(batch)) / len(mapped)
                                progress(t_lo + (t_hi - t_lo) * done, f"shadow maps {c0 + b0 + len(batch)}/{len(mapped)}")
                            continue
                        _, atlas, fbo = self.atlas.atlas_for(tiles, resolution)
                        cols = atlas.size[0] // resolution
                        origins = np.array([[(i % cols) * resolution, (i // cols) * resolution] for i in range(len(batch))],
                                           dtype=np.float64)
                        windows = None
                        if wanted is not None or receivers.sparse:
                            windows = probe_windows(frames, batch, origins, receivers.points, resolution,
                                                     None if wanted is None else [wanted[k] for k in batch], most,
                                                     window)
                        with stage("shadow maps: draw", finish=ctx.finish):
                            self.atlas.draw(fbo, vao, matrices, batch, origins, resolution, windows)
                        packed = pack_frames(frames, batch, resolution, origins, None if spread is None else spread[batch],
                                             lowest[batch])
                        frame_buffer = ctx.buffer(packed + bytes(FRAME_BYTES * MAX_BATCH - len(packed)))
                        try:
                            frame_buffer.bind_to_uniform_block(0)
                            buffer.bind_to_storage_buffer(1)
                            hidden_words.bind_to_storage_buffer(4)
                            if search:
                                partial.bind_to_storage_buffer(2)
                                set_uniforms(vis_prog, search_steps=SEARCH_STEPS, search_texels=SEARCH_TEXELS)
                            atlas.use(location=0)
                            receivers.bind(vis_prog)
                            set_uniforms(vis_prog, shadow_atlas=0,
                                          normal_offset_texels=settings.normal_offset_texels,
                                          depth_bias_texels=settings.depth_bias_texels,
                                          probe_clearance=receivers.clearance)
                            for s0, s1 in word_runs(b0, b0 + len(batch)):
                                lookups[0] += queue.runs[next_run][1] * (s1 - s0)
                                lookups[1] += queue.receivers * (s1 - s0)
                                for at, count in queue.windows(next_run):
                                    queue.buffer.bind_to_storage_buffer(3, offset=at, size=8 * count)
                                    set_uniforms(vis_prog, queue_length=count, slot_count=s1 - s0, first_slot=s0,
                                                  first_frame=s0 - b0)
                                    with stage("visibility bits", finish=ctx.finish):
                                        self.gpu.dispatch_linear(vis_prog, count)
                                next_run += 1
                        finally:
                            frame_buffer.release()
                        if progress is not None:
                            done = (c0 + b0 + len(batch)) / len(mapped)
                            progress(t_lo + (t_hi - t_lo) * done, f"shadow maps {c0 + b0 + len(batch)}/{len(mapped)}")
                except BaseException:
                    VisibilityChunk(elements, buffer, partial, hidden_words).release()
                    raise
                yield VisibilityChunk(elements, buffer, partial, hidden_words)
            assert next_run == len(runs), "every run of elements was dispatched"
        finally:
            queue.release()   # also when the stream is closed part-way (GeneratorExit at the yield)


def visibility_key(directions, contributes, receivers: Receivers, resolution: int, settings: RenderSettings,
                    wanted: list | None = None, spread: np.ndarray | None = None) -> str:
    """What the visibility bits depend on: elements, receivers, map resolution and bias (and the
    points each map is drawn around, and the blocker search's cones)."""
    key = digest(directions, contributes, receivers.key, resolution, settings.normal_offset_texels,
                  settings.depth_bias_texels)
    if wanted is not None:
        key = digest(key, "wanted", np.array([len(w) for w in wanted]), *wanted)
    if spread is not None:
        key = digest(key, "search", spread, SEARCH_STEPS, SEARCH_TEXELS, SEARCH_TEXEL_MOST)
    return key


def visibility_bytes(texels: int, elements: int, search: bool) -> int:
    """Bytes of the visibility bits of ``elements`` at ``texels`` receivers (twice with the search's
    bits), with each chunk's hidden-word flags."""
    chunk = chunk_size(texels)
    words = [-(-min(chunk, elements - i) // 32) for i in range(0, elements, chunk)]
    return 4 * texels * sum(w * (2 if search else 1) + flag_words(w) for w in words)


def flag_words(words: int) -> int:
    """32-bit words of hidden-word flags per receiver for ``words`` words of visibility bits."""
    return -(-words // 32)


def word_runs(start: int, stop: int):
    """(first, end) slot runs of [start, stop) that lie within one 32-bit word each."""
    while start < stop:
        end = min(stop, (start // 32 + 1) * 32)
        yield start, end
        start = end


def chunk_size(texels: int) -> int:
    """Elements per visibility chunk: one SSBO of ≤ SSBO_LIMIT_BYTES (a 4-byte word per texel for
    each 32 elements), a multiple of 32, ≤ MAX_ELEMENTS."""
    return min(MAX_ELEMENTS, 32 * max(1, SSBO_LIMIT_BYTES // (4 * texels)))


def segment_lengths(mapped: int, always_visible: int, texels: int) -> list[int]:
    """Lengths of the summation segments (``Visibility.segments``): the mapped elements' visibility
    chunks, then the always-visible elements MAX_ELEMENTS at a time."""
    chunk = chunk_size(texels)
    return ([min(chunk, mapped - i) for i in range(0, mapped, chunk)]
            + [min(MAX_ELEMENTS, always_visible - i) for i in range(0, always_visible, MAX_ELEMENTS)])


def compact_order(directions: np.ndarray, elements: np.ndarray) -> np.ndarray:
    """``elements`` reordered so that each run of 32 covers a compact patch of the dome.

    Bands of R zenith-angle rings, each band cut into patches of S azimuth steps (R·S = 32, S
    the largest of 8, 4, 16, 2, 32 that divides the usual ring size, so patches align with words).
    A word of visibility bits is then more often all visible or all hidden, and all in front of a
    receiver, which the float summation's word shortcut uses (sum_float.glsl). Ring and step
    indices are ranks of the elements' θ, and of φ within their ring.
    """
    elements = np.asarray(elements)
    if len(elements) <= 1:
        return elements
    d = np.asarray(directions, dtype=np.float64)[elements]
    theta = np.round(np.arccos(np.clip(d[:, 2], -1.0, 1.0)), 9)
    phi = np.round(np.arctan2(d[:, 0], d[:, 1]) % (2.0 * np.pi), 9)
    ring = np.searchsorted(np.unique(theta), theta)
    by_ring = np.lexsort((phi, ring))
    step = np.empty(len(elements), dtype=np.int64)
    step[by_ring] = np.arange(len(elements)) - np.searchsorted(ring[by_ring], ring[by_ring], side="left")
    ring_size = int(np.bincount(np.bincount(ring)).argmax())
    steps = next((s for s in (8, 4, 16, 2, 32) if ring_size % s == 0), 8)
    rings = 32 // steps
    return elements[np.lexsort((step, ring, step // steps, ring // rings))]
