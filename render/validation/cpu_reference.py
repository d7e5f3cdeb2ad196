"""An independent CPU reference of sky and sun illuminance by ray casting (no GL).

For a receiver at P with unit normal n and sky elements k with unit direction ω_k and
irradiance vector V_k = L_k · ∫_element ω dΩ [lx]:

.. math::

    E(P, n) = \\sum_k H_k(P) \\, \\max(0, n \\cdot V_k)

where H_k(P) = 1 if a ray from P + offset·n along ω_k leaves the scene without hitting a face,
else 0. Visibility comes from trimesh's ray casting: Embree (``embreex``) when installed, else
trimesh's rtree-based triangle intersector. Nothing here is shared with the GPU renderer: it is
the yardstick the GPU paths are checked against.
"""
from __future__ import annotations

import numpy as np

__all__ = ["cpu_sky_illuminance", "cpu_sun_illuminance", "ray_backend", "visible"]


def _intersector(scene, backend: str | None = None):
    """A trimesh ray intersector over all scene faces (cached on the scene object).

    ``backend``: ``'embree'``, ``'rtree'`` or None (embree when importable, else rtree).
    """
    if backend not in (None, "embree", "rtree"):
        raise ValueError(f"backend must be 'embree', 'rtree' or None, got {backend!r}")
    cache = getattr(scene, "_cpu_ray_cache", None)
    if cache is None:
        cache = {}
        try:  # Scene is frozen; the cache is an implementation detail
            object.__setattr__(scene, "_cpu_ray_cache", cache)
        except (AttributeError, TypeError):
            pass
    if backend in cache:
        return cache[backend]
    import trimesh

    mesh = trimesh.Trimesh(vertices=np.asarray(scene.vertices, dtype=np.float64),
                           faces=np.asarray(scene.faces), process=False, validate=False)
    inter = None
    if backend in (None, "embree"):
        try:
            from trimesh.ray.ray_pyembree import RayMeshIntersector

            inter = RayMeshIntersector(mesh)
        except Exception:  # embreex missing or failing: the rtree path
            if backend == "embree":
                raise
    if inter is None:
        from trimesh.ray.ray_triangle import RayMeshIntersector

        inter = RayMeshIntersector(mesh)
    cache[backend] = inter
    return inter


def ray_backend(scene, backend: str | None = None) -> str:
    """Name of the ray-casting backend used for ``scene`` (``'embree'`` or ``'rtree'``)."""
    return "embree" if "pyembree" in type(_intersector(scene, backend)).__module__ else "rtree"


def visible(scene, origins, directions, batch: int = 1_000_000,
            backend: str | None = None) -> np.ndarray:
    """Whether rays escape the scene without hitting any face.

    Parameters
    ----------
    scene : Scene
        The scene (local frame).
    origins : array_like (M, 3)
        Ray origins, local frame [m].
    directions : array_like (M, 3)
        Unit ray directions [-].
    batch : int
        Rays per call to the intersector.
    backend : {'embree', 'rtree'}, optional
        Force a ray-casting backend (default: embree when available).

    Returns
    -------
    ndarray (M,) bool
        True where the ray hits nothing.
    """
    o = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
    d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    inter = _intersector(scene, backend)
    out = np.ones(len(o), dtype=bool)
    for s in range(0, len(o), batch):
        out[s:s + batch] = ~np.asarray(inter.intersects_any(o[s:s + batch], d[s:s + batch]),
                                       dtype=bool)
    return out


def cpu_sky_illuminance(scene, points, normals, element_directions, element_irradiance_vectors,
                        offset: float = 1e-4, batch: int = 1_000_000, *,
                        backend: str | None = None) -> np.ndarray:
    """Sky illuminance at receivers by casting one ray per receiver and sky element.

    Parameters
    ----------
    scene : Scene
        The scene (local frame, metres).
    points : array_like (N, 3)
        Receiver positions, local frame [m].
    normals : array_like (N, 3)
        Receiver unit normals [-].
    element_directions : array_like (K, 3)
        Unit direction of each sky element's visibility [-] (upper hemisphere).
    element_irradiance_vectors : array_like (K, 3)
        V_k = L_k · ∫_element ω dΩ of each element [lx].
    offset : float
        Ray origins are moved this far along the normal, off the receiving surface [m].
    batch : int
        Rays per intersector call (memory bound).
    backend : {'embree', 'rtree'}, optional
        Force a ray-casting backend (default: embree when available, else rtree).

    Returns
    -------
    ndarray (N,) float64
        E = Σ_k H_k · max(0, n·V_k) [lx].
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    w = np.asarray(element_directions, dtype=np.float64).reshape(-1, 3)
    vk = np.asarray(element_irradiance_vectors, dtype=np.float64).reshape(-1, 3)
    if len(p) != len(n) or len(w) != len(vk):
        raise ValueError("points/normals and element_directions/irradiance_vectors must pair up")
    contrib = np.maximum(n @ vk.T, 0.0)  # (N, K) [lx]
    # only rays that carry light need casting
    ii, kk = np.nonzero(contrib > 0.0)
    E = np.zeros(len(p))
    if len(ii) == 0:
        return E
    origins = p + offset * n
    chunk = max(1, int(batch))
    for s in range(0, len(ii), chunk):
        i, k = ii[s:s + chunk], kk[s:s + chunk]
        h = visible(scene, origins[i], w[k], batch=chunk, backend=backend)
        np.add.at(E, i[h], contrib[i[h], k[h]])
    return E


def cpu_sun_illuminance(scene, points, normals, sun_direction, direct_normal_illuminance,
                        offset: float = 1e-4, *, backend: str | None = None) -> np.ndarray:
    """Direct sun illuminance at receivers (point sun, one shadow ray each).

    Parameters
    ----------
    scene : Scene
        The scene (local frame, metres).
    points : array_like (N, 3)
        Receiver positions, local frame [m].
    normals : array_like (N, 3)
        Receiver unit normals [-].
    sun_direction : array_like (3,)
        Unit direction towards the sun, local frame [-].
    direct_normal_illuminance : float
        Illuminance on a plane normal to the sun's rays [lx].
    offset : float
        Ray origins are moved this far along the normal [m].
    backend : {'embree', 'rtree'}, optional
        Force a ray-casting backend.

    Returns
    -------
    ndarray (N,) float64
        E = H_sun · E_dn · max(0, n·s) [lx]; zero when the sun is below the horizon.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    s = np.asarray(sun_direction, dtype=np.float64).reshape(3)
    s = s / np.linalg.norm(s)
    E = np.zeros(len(p))
    if s[2] <= 0.0 or direct_normal_illuminance <= 0.0:
        return E
    cos = np.maximum(n @ s, 0.0)
    lit = np.nonzero(cos > 0.0)[0]
    if len(lit):
        h = visible(scene, p[lit] + offset * n[lit], np.broadcast_to(s, (len(lit), 3)),
                    backend=backend)
        E[lit[h]] = float(direct_normal_illuminance) * cos[lit[h]]
    return E
