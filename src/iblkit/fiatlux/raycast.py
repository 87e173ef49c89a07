"""Rays against the proxy alone: a small Mitsuba scene holding only the proxy mesh.

Used in numpy (baking: visibility from each probe) and inside the renderer's
kernel (the proxy lookup), so the proxy never occludes the local scene.
"""
from __future__ import annotations

import numpy as np

from iblkit._mitsuba import mitsuba
from iblkit.fiatlux.proxy import Proxy


def proxy_scene(proxy: Proxy):
    """A Mitsuba scene with the proxy as its only shape (``prim_uv`` = barycentrics (b1, b2))."""
    mi = mitsuba()
    V, F = proxy.vertices, proxy.faces
    mesh = mi.Mesh("proxy", len(V), len(F), has_vertex_normals=False, has_vertex_texcoords=False)
    par = mi.traverse(mesh)
    par["vertex_positions"] = mi.Float(np.ascontiguousarray(V, np.float32).ravel())
    par["faces"] = mi.UInt32(np.ascontiguousarray(F, np.uint32).ravel())
    par.update()
    return mi.load_dict({"type": "scene", "proxy": mesh})


def intersect(scene, origins, directions, chunk: int = 1 << 20):
    """First hits of rays (N, 3) → (t (N,), triangle (N,) int64, b1 (N,), b2 (N,)); t = inf on a miss."""
    mi = mitsuba()
    import drjit as dr
    o = np.asarray(origins, np.float64)
    d = np.asarray(directions, np.float64)
    n = len(o)
    t = np.full(n, np.inf)
    tri = np.full(n, -1, np.int64)
    b1 = np.zeros(n)
    b2 = np.zeros(n)
    for s in range(0, n, chunk):
        e = min(n, s + chunk)
        ray = mi.Ray3f(mi.Point3f(*(o[s:e, k].astype(np.float32) for k in range(3))),
                       mi.Vector3f(*(d[s:e, k].astype(np.float32) for k in range(3))))
        pi = scene.ray_intersect_preliminary(ray, coherent=False)
        ok = pi.is_valid()
        dr.eval(pi.t, pi.prim_index, pi.prim_uv, ok)
        okn = np.asarray(ok, bool)
        tt = np.asarray(pi.t, np.float64)
        t[s:e] = np.where(okn, tt, np.inf)
        tri[s:e] = np.where(okn, np.asarray(pi.prim_index, np.int64), -1)
        b1[s:e] = np.asarray(pi.prim_uv.x, np.float64)
        b2[s:e] = np.asarray(pi.prim_uv.y, np.float64)
    return t, tri, b1, b2
