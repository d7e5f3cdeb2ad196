"""Edge refinement of probes: elements a probe sees partly are replaced by their four children.

Binary visibility per element is the discretisation's main error indoors (docs/method.md): where
a probe's view of an element may be partial (its state differs from a neighbour's, or the blocker
search in the element's map finds part of its cone open or blocked), the element's term
H_k·max(0, n·V_k) is replaced by the sum of its Δ/2 children's, each with its own shadow map
rasterised only around the probes that refine its parent, level after level; the correction is
added in float64.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from render.gpu.kept_sums import KeptState, level_factor
from render.gpu.receivers import Receivers, contributing, distinct_normals
from render.gpu.request import sky_arrays
from render.gpu.resources import digest
from render.gpu.settings import RenderSettings
from render.gpu.visibility import VisibilityPass, visibility_bytes
from render.stages import stage
from sky_models.errors import InputError

#: Levels of edge refinement of probes and grids by default (``Renderer.render_probes(refined=...)``):
#: at 2°, against a 0.25° ray cast, the house's DF grid is 2.9 % off on average unrefined, 1.9 % with
#: one level (Δ/2), 1.0 % with two (Δ/2 then Δ/4), for about 1.5× then 2.5× the time.
REFINE_LEVELS = 2
MAX_REFINE_LEVELS = 3


@dataclass
class Refinement:
    """An edge refinement's outcome (``EdgeRefinement.correct``)."""

    key: str
    correction: np.ndarray          # (probes,) [lx], added in float64
    pairs: int                      # probe × element pairs seen partly
    maps: int = 0                   # children's maps drawn now
    reused: bool = False            # the correction of the same sky and probes, kept
    limited: str | None = None      # which pairs were refined, when not all
    skipped: str | None = None      # why nothing was refined
    levels: int = 0                 # levels of children drawn (1: Δ/2; 2: Δ/2 then Δ/4)
    vectors: np.ndarray | None = field(default=None, repr=False)  # every level's V_k, stacked [lx]
    level: float = 1.0              # reused: the correction scaled by this (the sky at another level)


class EdgeRefinement:
    """Refines the probes' edge elements with the visibility pass of the children's maps."""

    def __init__(self, visibility: VisibilityPass):
        self.visibility = visibility

    @staticmethod
    def search_spread(sky_elements) -> np.ndarray | None:
        """The blocker search's cones of a sky to be refined (``element_spread``)."""
        return element_spread(sky_elements)

    @stage("edge refinement")
    def correct(self, kept: KeptState, receivers: Receivers, probes: int, coarse, finer: list,
                settings: RenderSettings, progress, cancel, visibility_key: str | None = None) -> Refinement:
        """Σ over each probe's edge elements of (its children's terms − its own term) [lx], level by level.

        ``finer``: the sky at Δ/2, Δ/4, …: level 1 replaces each edge element of the coarse sky by
        its four children; each further level replaces the children that still lie on an edge
        (their state differs from a neighbour's at their own size) by theirs. Each child's map is
        rasterised only around the probes that refine its parent, so the cost grows with the
        probe × element pairs refined (at most REFINE_PAIR_LIMIT per level, the likeliest to
        change), not with probes × the union of their edges. The correction is kept for the same
        sky and probes (a sun change redraws no map). ``visibility_key``: the coarse sky's, as the
        request plan made it (the render just kept those bits, with the blocker search).
        """
        levels = [coarse, *finer]
        resolution = settings.map_resolution(settings.shadow_resolution, receivers.sparse)
        child_resolution = max(resolution, settings.refine_shadow_resolution)
        arrays = [sky_arrays(sky) for sky in levels]  # (directions, vectors) per level
        vectors = [v for _, v in arrays]
        stacked = np.vstack(vectors)
        # The V_k are not in the key: the correction is linear in them, and the pairs refined are
        # chosen by their relative weights, so a sky at another level scales the kept correction.
        key = digest("refine", *(d for d, _ in arrays), receivers.key, resolution, child_resolution,
                      settings.normal_offset_texels, settings.depth_bias_texels, REFINE_PAIR_LIMIT,
                      REFINE_LEVEL_DILATION)
        last = kept.refinement
        level = level_factor(stacked, last.vectors) if last is not None and last.key == key and \
            last.vectors is not None else None
        if level is not None:
            kept.refinement = replace(last, correction=last.correction * level, vectors=stacked.copy())
            return replace(kept.refinement, correction=kept.refinement.correction.copy(), maps=0, reused=True,
                           level=level)
        grids = [element_grid(sky) for sky in levels]        # (Nθ, Nφ) element indices per level
        normals = receivers.normals[:probes]
        coarse_d, coarse_v = arrays[0]
        contributes = contributing(receivers.normals, coarse_v)
        too_big = (f"the probes' visibility exceeds visibility_cache_bytes ({settings.visibility_cache_bytes >> 20} MiB) "
                   "and is not kept: render at a finer Δ instead")
        if visibility_bytes(receivers.texels, int(contributes.sum()), True) > settings.visibility_cache_bytes:
            return Refinement(key, np.zeros(probes), 0, skipped=too_big)
        # The render just kept these bits (or drew nothing because its sum was kept: drawn now).
        vis, _ = self.visibility.compute(coarse_d, contributes, receivers, resolution, settings, kept.sky_visibility, None,
                                         cancel, spread=element_spread(coarse), key=visibility_key)
        kept.keep_sky_visibility(vis)
        if not vis.cacheable:
            vis.release()
            return Refinement(key, np.zeros(probes), 0, skipped=too_big)
        visible = vis.at_probes(len(coarse_v), probes, receivers.texels)
        searched = vis.at_probes(len(coarse_v), probes, receivers.texels, partial=True)
        refined_levels: list[tuple] = []    # per level: (pair probe, child, child visible, child found partly seen)

        def state_at(level: int, rows: slice) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            """(state, refined, found) on level ``level``'s grid for probes ``rows``: visible and in
            front, the parents' state where a cell was not refined; refined: cells drawn at this
            level; found: cells in front that the blocker search found seen partly."""
            in_front = normals[rows] @ coarse_v.T > 0.0
            state = (visible[rows] & in_front)[:, grids[0]]
            found = (searched[rows] & in_front)[:, grids[0]]
            drawn = np.zeros_like(state)
            for done, (probe, child, child_visible, child_found) in enumerate(refined_levels[:level], start=1):
                state = state.repeat(2, axis=1).repeat(2, axis=2)
                drawn, found = np.zeros_like(state), np.zeros_like(state)
                inside = (probe >= rows.start) & (probe < rows.stop)
                ring, step = np.divmod(cell_of[done][child[inside]], grids[done].shape[1])
                facing = np.einsum("pj,pj->p", normals[probe[inside]], vectors[done][child[inside]]) > 0.0
                state[probe[inside] - rows.start, ring, step] = child_visible[inside] & facing
                found[probe[inside] - rows.start, ring, step] = child_found[inside] & facing
                drawn[probe[inside] - rows.start, ring, step] = True
            return state, drawn, found

        cell_of = [np.argsort(grid.ravel()) for grid in grids]   # element index → flat cell index
        correction, seen, maps, limited = np.zeros(probes), 0, 0, []
        for level in range(len(finer)):
            parent_v = vectors[level]
            pair_probe, pair_element, pair_core = [], [], []
            rows_per_slice = max(8, 256 >> (2 * level))     # (probes, cells) temporaries: ≤ 256 × 8100 × 4^level
            for p0 in range(0, probes, rows_per_slice):
                rows = slice(p0, min(probes, p0 + rows_per_slice))
                state, drawn, found = state_at(level, rows)
                # state changes between neighbours, and what the blocker search found
                if level == 0:
                    # A strip of sky (a window seen at a grazing angle) crosses several elements,
                    # and the search finds it in some: their neighbours are refined too.
                    edge = partial_view_elements(state) | grown(found, FOUND_DILATION)
                    core = partial_view_elements(state, dilation=0) | found
                else:
                    edge = core = (partial_view_elements(state, dilation=REFINE_LEVEL_DILATION) | found) & drawn
                p, ring, step = np.nonzero(edge)
                pair_probe.append(p + p0)
                pair_element.append(grids[level][ring, step])
                pair_core.append(core[edge])
            pair_probe, pair_element = np.concatenate(pair_probe), np.concatenate(pair_element)
            pair_core = np.concatenate(pair_core)
            seen += len(pair_probe)
            if not len(pair_probe):
                break
            if len(pair_probe) > REFINE_PAIR_LIMIT:
                # Keep the pairs whose element could be most wrong: where the state changes first (the
                # grown ring after), each by its bound |children − element| ≤ n·V_k.
                weight = np.einsum("pj,pj->p", normals[pair_probe], parent_v[pair_element])
                keep = likeliest_pairs(weight, pair_core, REFINE_PAIR_LIMIT)
                limited.append(f"level {level + 1}: the {REFINE_PAIR_LIMIT} of {len(pair_probe)} pairs likeliest to "
                               "change (" + ("where the state changes, then the grown ring; " if level == 0 else "")
                               + "larger terms first)")
                pair_probe, pair_element = pair_probe[keep], pair_element[keep]
            if level == 0:
                parent_visible = visible[pair_probe, pair_element]
            else:  # the parents are the previous level's children: their visibility was drawn
                probe, child, child_visible, _ = refined_levels[-1]
                known = probe * len(parent_v) + child
                order = np.argsort(known)
                query = pair_probe * len(parent_v) + pair_element
                at = np.searchsorted(known[order], query)
                assert np.array_equal(known[order][np.minimum(at, len(known) - 1)], query), "a marked cell was not drawn"
                parent_visible = child_visible[order][at]
            span = (level / len(finer), (level + 1) / len(finer))
            report = None if progress is None else (
                lambda f, message, span=span, level=level: progress(span[0] + (span[1] - span[0]) * f,
                                                                   f"level {level + 1}: {message}"))
            outcome = self.children_visibility(receivers, probes, levels[level], levels[level + 1], pair_probe,
                                                pair_element, child_resolution, settings, report, cancel,
                                                search=level + 1 < len(finer))
            if isinstance(outcome, str):
                if level == 0:
                    return Refinement(key, np.zeros(probes), seen, skipped=outcome)
                limited.append(f"level {level + 1} and deeper left out: {outcome}")   # keep the levels above
                break
            child, child_visible, child_found, drawn_maps = outcome      # (pairs, 4) each
            maps += drawn_maps
            n = normals[pair_probe]
            child_v = vectors[level + 1]
            child_terms = (child_visible * np.maximum(0.0, np.einsum("pj,pcj->pc", n, child_v[child]))).sum(axis=1)
            parent_terms = parent_visible * np.maximum(0.0, np.einsum("pj,pj->p", n, parent_v[pair_element]))
            correction += np.bincount(pair_probe, weights=child_terms - parent_terms, minlength=probes)
            refined_levels.append((np.repeat(pair_probe, 4), child.ravel(), child_visible.ravel(), child_found.ravel()))
        note = "; ".join(limited) + " (render at a finer Δ for the rest)" if limited else None
        kept.refinement = Refinement(key, correction.copy(), seen, limited=note, levels=len(refined_levels),
                                       vectors=stacked.copy())
        return Refinement(key, correction, seen, int(maps), limited=note, levels=len(refined_levels))

    def children_visibility(self, receivers: Receivers, probes: int, parent, child_sky, pair_probe: np.ndarray,
                             pair_element: np.ndarray, resolution: int, settings: RenderSettings, progress, cancel,
                             search: bool = True):
        """H of the four children of each (probe, element) pair: (children (pairs, 4), visible
        (pairs, 4), found partly seen by the blocker search (pairs, 4; all False without
        ``search``), maps drawn), each child's map drawn only around its pairs' probes; or why not."""
        children = nested_children(parent, child_sky)         # (K, 4) child indices of each parent element
        order = np.lexsort((pair_probe, pair_element))        # pairs grouped by element
        needed, first = np.unique(pair_element[order], return_index=True)
        wanted = [w for w in np.split(pair_probe[order], first[1:]) for _ in range(4)]
        sub = children[needed].ravel()                        # child elements to draw: 4 per needed
        child_d, child_v = sky_arrays(child_sky)
        contributes = contributing(distinct_normals(receivers.normals[:probes]), child_v[sub])
        if visibility_bytes(receivers.texels, int(contributes.sum()), search) > settings.visibility_cache_bytes:
            return (f"the children's visibility would exceed visibility_cache_bytes "
                    f"({settings.visibility_cache_bytes >> 20} MiB): render at a finer Δ instead")
        fine_vis, _ = self.visibility.compute(child_d[sub], contributes, receivers, resolution, settings, None, progress,
                                              cancel, (0.0, 1.0), wanted=wanted,
                                              spread=element_spread(child_sky)[sub] if search else None)
        try:
            slot = np.searchsorted(needed, pair_element)      # the pair's element among ``needed``
            at = (4 * slot)[:, None] + np.arange(4)[None, :]  # (pairs, 4) positions in ``sub``
            visible = fine_vis.at_pairs(np.repeat(pair_probe, 4), at.ravel(), receivers.texels).reshape(-1, 4)
            found = np.zeros_like(visible) if not search else fine_vis.at_pairs(
                np.repeat(pair_probe, 4), at.ravel(), receivers.texels, partial=True).reshape(-1, 4)
            return sub[at], visible, found, fine_vis.maps_drawn
        finally:
            fine_vis.release()


def element_spread(sky_elements) -> np.ndarray | None:
    """tan of each element's angular radius (its blocker search's cone), at most tan 45°; None for
    a set of elements without bounds (directions and vectors only: no search)."""
    if sky_elements is None or not hasattr(sky_elements, "angular_radius"):
        return None
    return np.tan(np.minimum(sky_elements.angular_radius(), np.pi / 4))


#: Rings of neighbours added around the elements whose state differs from a neighbour's: a thin
#: aperture can cover parts of elements whose centres, and their neighbours', all read hidden.
EDGE_DILATION = 1
#: Rings of neighbours added around the elements the blocker search finds seen partly.
FOUND_DILATION = 1

#: Rings grown around the marks of the second and later levels (inside the refined cells only):
#: the first level's ring already widened the edge.
REFINE_LEVEL_DILATION = 0

#: At most this many probe × element pairs refined per level of one request (the house's 165-sensor DF grid
#: at 2° has 81 000: ≈ 7 s on llvmpipe). Beyond it (large outdoor grids, whose every sensor sees
#: a long skyline) the pairs likeliest to change are refined and the plan says so.
REFINE_PAIR_LIMIT = 150_000


def likeliest_pairs(weight: np.ndarray, core: np.ndarray, limit: int) -> np.ndarray:
    """Indices (sorted) of the ``limit`` pairs an edge refinement keeps past its pair limit: those
    where the state changes (``core``) first, then the grown ring, each by its bound
    |children − element| ≤ ``weight`` = n·V_k, larger first."""
    return np.sort(np.lexsort((-weight, ~core))[:limit])


def partial_view_elements(state: np.ndarray, dilation: int = EDGE_DILATION) -> np.ndarray:
    """(P, Nθ, Nφ) True where a probe may see an element partly.

    ``state``: (P, Nθ, Nφ) whether each element is visible and in front of each probe. An element
    is marked where its state differs from one of its four neighbours' (azimuth wraps around),
    then the marks grow by ``dilation`` rings.
    """
    edge = (state != np.roll(state, 1, axis=2)) | (state != np.roll(state, -1, axis=2))
    edge[:, 1:] |= state[:, 1:] != state[:, :-1]
    edge[:, :-1] |= state[:, :-1] != state[:, 1:]
    return grown(edge, dilation)


def grown(marks: np.ndarray, rings: int = 1) -> np.ndarray:
    """(P, Nθ, Nφ) marks grown by ``rings`` rings of four neighbours (azimuth wraps around)."""
    for _ in range(rings):
        out = marks | np.roll(marks, 1, axis=2) | np.roll(marks, -1, axis=2)
        out[:, 1:] |= marks[:, :-1]
        out[:, :-1] |= marks[:, 1:]
        marks = out
    return marks


def element_grid(elements) -> np.ndarray:
    """(Nθ, Nφ) element indices of a discretised sky by ring and azimuth step (its bounds)."""
    dt, dp = np.radians(elements.dtheta_deg), np.radians(elements.dphi_deg)
    ring = np.rint(np.asarray(elements.theta_bounds)[:, 0] / dt).astype(np.int64)
    step = np.rint(np.asarray(elements.phi_bounds)[:, 0] / dp).astype(np.int64)
    grid = np.full((ring.max() + 1, step.max() + 1), -1, dtype=np.int64)
    grid[ring, step] = np.arange(len(ring))
    if (grid < 0).any():
        raise InputError("the sky elements do not form a full Δθ × Δφ grid")
    return grid


def nested_children(coarse, fine) -> np.ndarray:
    """(K, 4) indices into ``fine`` (Δ/2) of the four children of each ``coarse`` element."""
    if not (np.isclose(fine.dtheta_deg * 2, coarse.dtheta_deg) and np.isclose(fine.dphi_deg * 2, coarse.dphi_deg)):
        raise InputError(f"refinement needs Δθ/2 × Δφ/2 elements ({coarse.dtheta_deg / 2:g}° × "
                         f"{coarse.dphi_deg / 2:g}°), got {fine.dtheta_deg:g}° × {fine.dphi_deg:g}°")
    coarse_grid, fine_grid = element_grid(coarse), element_grid(fine)
    rings, steps = np.nonzero(coarse_grid >= 0)
    children = np.empty((len(rings), 4), dtype=np.int64)
    for i, (a, b) in enumerate([(0, 0), (0, 1), (1, 0), (1, 1)]):
        children[coarse_grid[rings, steps], i] = fine_grid[2 * rings + a, 2 * steps + b]
    return children

