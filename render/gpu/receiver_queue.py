"""The receivers of a visibility pass in the order its runs of elements need them.

Each run of elements (≤ 32, one word of visibility bits) is computed only for the receivers whose
occluder ceiling (``Occluders.ceilings``) reaches its lowest element: a prefix of the queue's
segment for the run's azimuth arc.
"""
from __future__ import annotations

import math

import moderngl
import numpy as np

from render.gpu.occluders import BLOCK_BYTES
from render.gpu.resources import MAX_WEDGES, MIB


class ReceiverQueue:
    """The valid receivers of a request as the visibility shader's ``Queue`` (texel index,
    occluder ceiling), ordered so that the receivers a run of elements needs come first.

    A run of elements (≤ 32, within one word) whose lowest direction has sine L needs the
    receivers whose ceiling over the run's azimuths (``occluder_ceiling.glsl``) is at least L.
    Runs with the same arc share a segment of the queue: its receivers sorted by how many of those
    runs' thresholds their ceiling reaches, most first, and within that in texel order (neighbours
    stay together for the texture caches); receivers that reach none are left out. Each run takes
    a prefix of its segment: ``runs[i]`` = (first record, receivers). Segments start on 256-byte
    boundaries, so that a run's records can be bound as a window of the buffer
    (GL_SHADER_STORAGE_BUFFER_OFFSET_ALIGNMENT ≤ 256).
    """

    SEGMENT_BYTES = 64 * MIB   # all arcs' segments together; runs beyond share the full circle's
    MAX_WEDGES = MAX_WEDGES    # distinct arcs at most (occluder_ceiling.glsl's uniform array)
    ALIGN = 32                 # records (8 bytes each) per 256 bytes
    BLOCK_BYTES = BLOCK_BYTES  # what one dispatch binds: a run's window, a slice of ceilings

    #: Grids [°] the arcs are widened to: runs of elements sampled at different azimuths within
    #: their elements (stratified samples) then share the arc of their elements' columns.
    ARC_STEPS_DEG = (1.0, 2.5, 5.0, 10.0, 22.5, 45.0)
    #: Arcs are widened to the coarsest grid that makes them at most this much wider in all.
    ARC_GROWTH_MOST = 1.15

    @classmethod
    def wedges(cls, arcs: list, receivers: int) -> tuple[list, list]:
        """The distinct arcs that get a segment of their own (as many as memory allows) and, per
        run, its segment: an index into them, or len(them) for the full circle.

        Each distinct arc costs every receiver a pass over the occluder boxes
        (``occluder_ceiling.glsl``), so the arcs are widened to the coarsest grid of
        ARC_STEPS_DEG that leaves them at most ARC_GROWTH_MOST times as wide in all (the arcs of
        runs of the same columns then coincide: at Δφ = 5°, 13 arcs instead of 41), and further
        where still more are distinct than get a segment. A wider arc only raises its receivers'
        ceilings: more lookups, never a wrong bit."""
        most = min(cls.MAX_WEDGES, max(0, cls.SEGMENT_BYTES // max(1, 8 * receivers) - 1))

        def width(of):   # of the arcs given (not the full circle), a full circle where widened to one
            return sum(2.0 * math.pi if a is None else a[1] - a[0] for a, given in zip(of, arcs) if given is not None)

        grids = [[widened_arc(a, math.radians(step)) for a in arcs] for step in cls.ARC_STEPS_DEG]
        coarsest = max((i for i, g in enumerate(grids) if width(g) <= cls.ARC_GROWTH_MOST * width(arcs)), default=None)
        options = [arcs, *grids] if coarsest is None else grids[coarsest:]
        for tried in options:
            distinct = list(dict.fromkeys(a for a in tried if a is not None))
            if len(distinct) <= most:
                arcs = tried
                break
        else:   # none fits: the first arcs as given get segments, the others the full circle
            distinct = list(dict.fromkeys(a for a in arcs if a is not None))[:most]
        return distinct, [distinct.index(a) if a in distinct else len(distinct) for a in arcs]

    def __init__(self, ctx: moderngl.Context, texel: np.ndarray, ceilings: np.ndarray, wedge: list,
                 thresholds: np.ndarray):
        """``texel``: the valid receivers' texel indices; ``ceilings``: (arcs + 1, receivers) their
        ceilings (``Occluders.ceilings``, the last row the full circle); ``wedge``: per
        run, its row (``wedges``); ``thresholds``: per run, the float32 sine of its lowest element
        direction."""
        thresholds = np.asarray(thresholds, dtype=np.float32)
        wedge = np.asarray(wedge, dtype=np.int64)
        self.runs, records, start = [None] * len(wedge), [], 0
        for w in np.unique(wedge):
            mine = np.nonzero(wedge == w)[0]
            levels = np.unique(thresholds[mine])
            # Levels ≤ ceiling + a margin for float32 rounding; a receiver that reaches none is
            # needed by no run of the segment and is left out of it.
            ceiling = ceilings[w] + np.float32(1e-6)
            reached = np.searchsorted(levels, ceiling, side="right").astype(np.uint16)
            needed = np.flatnonzero(reached)
            order = needed[np.argsort(len(levels) - reached[needed], kind="stable")]   # a radix sort
            # receivers reaching more than r levels, for r = 0 .. len(levels)
            beyond = len(needed) - np.cumsum(np.bincount(reached[needed], minlength=len(levels) + 1))
            ranks = np.searchsorted(levels, thresholds[mine], side="left")
            for i, rank in zip(mine.tolist(), ranks.tolist()):
                self.runs[i] = (start, int(beyond[rank]))
            padded = -(-len(order) // self.ALIGN) * self.ALIGN
            record = np.zeros((padded, 2), dtype=np.uint32)
            record[:len(order), 0] = texel[order]
            record[:len(order), 1] = ceiling[order].view(np.uint32)
            records.append(record)
            start += padded
        self.receivers = len(texel)
        data = np.concatenate(records) if records and start else np.zeros((self.ALIGN, 2), np.uint32)
        self.buffer = ctx.buffer(data)

    def windows(self, run: int):
        """(byte offset, records) windows of run ``run``'s receivers, each within one storage block."""
        first, count = self.runs[run]
        most = self.BLOCK_BYTES // 8 // self.ALIGN * self.ALIGN
        for start in range(0, count, most):
            yield 8 * (first + start), min(most, count - start)

    def release(self) -> None:
        self.buffer.release()


def widened_arc(arc: tuple[float, float] | None, step: float) -> tuple[float, float] | None:
    """``arc`` [rad] (``azimuth_arc``) with its ends moved out to multiples of ``step`` [rad]; None
    (the full circle) for None or where it then spans half a turn or more."""
    if arc is None:
        return None
    start, end = math.floor(arc[0] / step) * step, math.ceil(arc[1] / step) * step
    return None if end - start >= math.pi - 1e-3 else (start, end)

