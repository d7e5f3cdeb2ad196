"""Meshes built in the tests: boxes, merged parts, a minimal glTF writer (independent of the loaders)."""
from __future__ import annotations

import base64
import json

import numpy as np


def box(lo, hi):
    """A closed axis-aligned box [lo, hi] [m]: (8, 3) vertices and (12, 3) outward-wound faces."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    v = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                  [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]], float)
    f = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                  [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]])
    return v, f


def merge(parts):
    """One mesh of several (vertices, faces) parts."""
    vs, fs, off = [], [], 0
    for v, f in parts:
        vs.append(v)
        fs.append(f + off)
        off += len(v)
    return np.vstack(vs), np.vstack(fs)


def write_gltf(path, parts):
    """Minimal glTF 2.0 writer : parts = [(material, vertices, faces)]."""
    blob, acc, views, prims, mats = b"", [], [], [], []
    for mi, (name, v, f) in enumerate(parts):
        for arr, kind in ((np.asarray(v, np.float32), "VEC3"), (np.asarray(f, np.uint32), "SCALAR")):
            data = arr.tobytes()
            views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(data)})
            a = {"bufferView": len(views) - 1, "count": int(arr.size // (3 if kind == "VEC3" else 1)),
                 "componentType": 5126 if kind == "VEC3" else 5125, "type": kind}
            if kind == "VEC3":
                a["min"], a["max"] = arr.min(0).tolist(), arr.max(0).tolist()
            acc.append(a)
            blob += data
        prims.append({"attributes": {"POSITION": len(acc) - 2}, "indices": len(acc) - 1,
                      "material": mi})
        mats.append({"name": name})
    doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
           "nodes": [{"mesh": 0}], "meshes": [{"primitives": prims}], "materials": mats,
           "accessors": acc, "bufferViews": views,
           "buffers": [{"byteLength": len(blob),
                        "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()}]}
    path.write_text(json.dumps(doc))
    return path
