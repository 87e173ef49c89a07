"""Geometry the light lookup meets besides the field's plane, in Dr.Jit / Mitsuba.

* :func:`proxy_scene` — a proxy mesh of the room the field is mapped onto (the chapter's Fig. 6.27),
  in a Mitsuba scene of its own, so it never occludes the local scene;
* :func:`captured_scene` — the scene objects marked ``captured`` (present at capture: their shadow is
  in the field), as triangles grouped by plane when few (tested inline, :func:`segment_hits`), else a
  Mitsuba scene of their own.
"""
from __future__ import annotations

import os

import numpy as np

from iblkit._mitsuba import bind_modules
from iblkit.errors import IblkitError
from iblkit.ilf.field import IncidentLightField

mi = None   # set on first use (Mitsuba variants are chosen at run time)
dr = None


def _modules():
    return bind_modules(globals())


def segment_hits(planes, o, X, active):
    """Whether the segment o → X crosses any of the captured triangles, grouped by plane:
    [(n, n·v0, [(v0, a_u, a_v)])] with P − v0 = u e1 + v e2 ⇔ u = (P − v0)·a_u, v = (P − v0)·a_v
    (a_u, a_v the dual basis of the edges e1, e2 in the plane): one plane crossing per plane, then
    two dot products per triangle."""
    d = X - o
    hit = mi.Bool(False)
    for n, c, tris in planes:
        dn = dr.dot(d, n)
        t = (c - dr.dot(o, n)) / dr.select(dr.abs(dn) > 1e-12, dn, 1.0)
        P = o + t * d
        crosses = (dr.abs(dn) > 1e-12) & (t > 1e-4) & (t < 0.999)
        for v0, au, av in tris:
            w = P - v0
            u, v = dr.dot(w, au), dr.dot(w, av)
            hit |= crosses & (u >= 0) & (v >= 0) & (u + v <= 1)
    return active & hit


#: captured meshes up to this many triangles are tested inline (Möller–Trumbore); larger ones by Mitsuba
INLINE_TRIANGLES = 32


def captured_scene(objects: list):
    """The scene objects marked ``captured`` (meshes and polygons): a list of triangles (v0, e1, e2) when
    small, else a Mitsuba scene of their own; None without any."""
    from iblkit.fiatlux.proxy import Proxy, read_mesh_triangles
    from iblkit.fiatlux.raycast import proxy_scene as _scene
    Vs, Fs, n = [], [], 0
    for o in objects:
        if not o.get("captured"):
            continue
        g = o.get("mesh")
        if isinstance(g, dict) and "vertices" in g:
            V, F = np.asarray(g["vertices"], np.float64).reshape(-1, 3), np.asarray(g["faces"], np.int64).reshape(-1, 3)
        elif isinstance(g, (str, os.PathLike)):
            V, F = read_mesh_triangles(g)
        elif o.get("polygon") is not None:
            V = np.asarray(o["polygon"], np.float64).reshape(-1, 3)
            F = np.array([(0, k, k + 1) for k in range(1, len(V) - 1)], np.int64)
        else:
            continue
        if o.get("transform") is not None:
            M = np.asarray(o["transform"], np.float64)
            V = V @ M[:3, :3].T + M[:3, 3]
        Vs.append(V)
        Fs.append(F + n)
        n += len(V)
    if not Vs:
        return None
    V, F = np.concatenate(Vs), np.concatenate(Fs)
    if len(F) <= INLINE_TRIANGLES:
        return _triangle_planes(V, F)
    return _scene(Proxy(V, F))


def _triangle_planes(V, F):
    """Triangles grouped by the plane they lie in, for :func:`segment_hits` (degenerate ones dropped)."""
    mi, dr = _modules()
    v3 = lambda a: mi.Vector3f(*(float(x) for x in a))    # noqa: E731
    groups: dict = {}
    for a, b, c in F:
        v0, e1, e2 = V[a], V[b] - V[a], V[c] - V[a]
        n = np.cross(e1, e2)
        ln = np.linalg.norm(n)
        if ln < 1e-12:
            continue
        n /= ln
        if n[np.argmax(np.abs(n))] < 0:
            n = -n
        key = tuple(np.round(np.append(n, n @ v0), 6))
        au = np.cross(e2, n) / (e1 @ np.cross(e2, n))
        av = np.cross(n, e1) / (e2 @ np.cross(n, e1))
        groups.setdefault(key, (n, float(n @ v0), []))[2].append((v3(v0), v3(au), v3(av)))
    return [(v3(n), c, tris) for n, c, tris in groups.values()]


def proxy_scene(path, field: IncidentLightField):
    """The proxy mesh (OBJ or PLY, world frame, metres; open or closed) as a Mitsuba scene of its own, so
    it never occludes the local scene. It must reach above the field's plane."""
    from iblkit.fiatlux.proxy import Proxy, read_mesh_triangles
    from iblkit.fiatlux.raycast import proxy_scene as _scene
    V, F = read_mesh_triangles(path)
    if not np.any((V - field.origin) @ field.normal > 0):
        raise IblkitError("the proxy mesh lies wholly below the light field's plane: no ray leaving the local "
                          "scene upward can meet it", path=path,
                          hint="give the room's model in the world frame (metres, +Y up)")
    return _scene(Proxy(V, F, str(path)))
