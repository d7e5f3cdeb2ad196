"""Consistent winding of a mesh's faces (no GL): per edge-connected component, every face turned to
its neighbours' orientation (the majority's kept), and closed components turned outward (positive
signed volume). Faces are joined only across edges used by exactly two faces.
"""
from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from render.stages import stage


@stage("load: orient faces")
def orient_faces(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, int, np.ndarray]:
    """Make winding consistent per edge-connected component; orient closed components outward.

    Returns the new faces, the number of faces flipped relative to the input, and per face
    whether its component is closed (every edge shared by exactly two of its faces).
    """
    nf = len(faces)
    # directed edges (a->b) of each face, keyed by the undirected edge
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    fid = np.tile(np.arange(nf), 3)
    lo, hi = e.min(axis=1), e.max(axis=1)
    forward = e[:, 0] < e[:, 1]
    key = lo.astype(np.int64) * (int(e.max()) + 1) + hi
    order = np.argsort(key, kind="stable")
    ks = key[order]
    start = np.flatnonzero(np.r_[True, ks[1:] != ks[:-1]])    # the sorted keys' runs: one per edge
    counts = np.diff(np.r_[start, len(ks)])
    uniq = ks[start]
    # (edges used by more than two faces, e.g. where boxes touch, join no faces)
    # manifold edges: exactly two faces. Pair them up.
    two = counts == 2
    i0 = order[start[two]]
    i1 = order[start[two] + 1]
    f0, f1 = fid[i0], fid[i1]
    same_dir = forward[i0] == forward[i1]  # consistent neighbours traverse the edge oppositely
    ok = f0 != f1
    f0, f1, same_dir = f0[ok], f1[ok], same_dir[ok]
    if len(f0):
        adj = coo_matrix((np.ones(len(f0)), (f0, f1)), shape=(nf, nf)).tocsr()
    else:
        adj = coo_matrix((nf, nf)).tocsr()
    ncomp, labels = connected_components(adj, directed=False)
    # orientation parity without a Python traversal: node f = face f as given, node nf + f =
    # face f flipped; a consistent neighbour pair joins (f0, s) with (f1, s), an inconsistent
    # one (f0, s) with (f1, not s). Face b needs a flip iff its flipped node shares the
    # component of its component's seed face.
    s_ = same_dir.astype(np.int64)
    rows = np.concatenate([f0, f0 + nf])
    cols = np.concatenate([f1 + nf * s_, f1 + nf * (1 - s_)])
    adj2 = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(2 * nf, 2 * nf)).tocsr()
    _, lab2 = connected_components(adj2, directed=False)
    seed = np.full(ncomp, nf, dtype=np.int64)
    np.minimum.at(seed, labels, np.arange(nf))
    flip = lab2[nf + np.arange(nf)] == lab2[seed[labels]]
    flip &= lab2[:nf] != lab2[nf:]  # non-orientable pieces are left as they are
    new = faces.copy()
    new[flip] = new[flip][:, ::-1]
    # keep the majority's orientation of each component before the outward test
    nflip = np.bincount(labels, weights=flip, minlength=ncomp)
    size = np.bincount(labels, minlength=ncomp)
    invert = (2 * nflip > size)[labels]
    new[invert] = new[invert][:, ::-1]
    flip ^= invert
    # a component is closed when each of its edges is used by exactly two of its faces
    edge_id = np.empty(len(e), dtype=np.int64)
    edge_id[order] = np.repeat(np.arange(len(uniq)), counts)
    # (the faces of an edge are adjacent in ``order``: count each edge's faces per component)
    ck = np.sort(labels[fid].astype(np.int64) * len(uniq) + edge_id, kind="stable")
    runs = np.flatnonzero(np.r_[True, ck[1:] != ck[:-1]])
    ccount = np.diff(np.r_[runs, len(ck)])
    closed = np.ones(ncomp, dtype=bool)
    closed[ck[runs][ccount != 2] // len(uniq)] = False
    closed[labels[lab2[:nf] == lab2[nf:]]] = False   # non-orientable: no outside to keep
    # closed components: signed volume must be positive (outward normals)
    if closed.any():
        tri = vertices[new]
        centre = np.zeros((ncomp, 3))
        np.add.at(centre, labels, tri.mean(axis=1))
        centre /= size[:, None]
        t = tri - centre[labels][:, None, :]
        vol6 = np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2]))
        comp_vol = np.bincount(labels, weights=vol6, minlength=ncomp)
        inward = closed & (comp_vol < 0)
        sel = inward[labels]
        new[sel] = new[sel][:, ::-1]
        flip[sel] = ~flip[sel]
    return new, int(flip.sum()), closed[labels]
