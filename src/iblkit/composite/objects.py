"""The synthetic objects: loading their geometry and checking where they stand.

Checks before any render (each would make the composite wrong):

* an object below the local ground plane (any vertex more than a tolerance
  under it: it would be cut by the ground, and the plate shows no hole);
* an object that contains or touches the camera (the render would see its
  inside);
* an object outside the camera's view (allowed, but reported).
"""
from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from iblkit.composite.camera import Camera
from iblkit.errors import IblkitError
from iblkit.io.mesh import read_obj  # noqa: F401  (re-exported: the one OBJ reader)


@dataclass
class ObjectGeometry:
    """name, vertices (V, 3), faces (F, 3), the scene-file entry it came from."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    entry: dict

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self.vertices.min(0), self.vertices.max(0)


def _read_mesh_file(path: str) -> tuple[np.ndarray, np.ndarray]:
    if str(path).lower().endswith(".obj"):
        return read_obj(path)
    # other formats (PLY): let Mitsuba read them
    from iblkit._mitsuba import mitsuba
    mi = mitsuba()
    if not os.path.isfile(path):
        raise IblkitError("mesh file not found", path=path)
    try:
        m = mi.load_dict({"type": os.path.splitext(path)[1][1:].lower(), "filename": str(path)})
    except Exception as e:  # noqa: BLE001 - Mitsuba's parser rejected the file
        raise IblkitError(f"cannot read mesh: {str(e).strip().splitlines()[-1] if str(e).strip() else e}",
                          path=path) from None
    prm = mi.traverse(m)
    V = np.asarray(prm["vertex_positions"], float).reshape(-1, 3)
    F = np.asarray(prm["faces"], np.int64).reshape(-1, 3)
    if len(F) == 0:
        raise IblkitError("the mesh has no faces", path=path)
    return V, F


def _sphere_mesh(center, radius, n=24):
    th = np.linspace(0, np.pi, n + 1)
    ph = np.linspace(0, 2 * np.pi, 2 * n, endpoint=False)
    T, P = np.meshgrid(th, ph, indexing="ij")
    V = np.stack([np.sin(T) * np.cos(P), np.cos(T), np.sin(T) * np.sin(P)], -1).reshape(-1, 3)
    V = np.asarray(center, float) + float(radius) * V
    idx = np.arange(V.shape[0]).reshape(n + 1, 2 * n)
    a, b = idx[:-1], np.roll(idx[:-1], -1, axis=1)
    c, d = idx[1:], np.roll(idx[1:], -1, axis=1)
    F = np.concatenate([np.stack([a, c, b], -1).reshape(-1, 3), np.stack([b, c, d], -1).reshape(-1, 3)])
    return V, F


def load_object_geometry(entry: dict, base: str | os.PathLike | None, where: str) -> ObjectGeometry:
    """World-space geometry of one scene-file object, for the placement checks.

    Any object the renderer accepts (the scene schema: ``mesh`` file or arrays,
    ``sphere``, ``rectangle``, ``polygon``, each with an optional
    ``transform``) is normalised by :func:`iblkit.render.load_scene` and
    turned into vertices and triangles here.
    """
    e = dict(entry)
    if base is not None and isinstance(e.get("mesh"), (str, os.PathLike)) and not os.path.isabs(e["mesh"]):
        e["mesh"] = os.path.join(base, e["mesh"])
    if isinstance(e.get("mesh"), (str, os.PathLike)) and not os.path.isfile(e["mesh"]):
        raise IblkitError("mesh file not found", path=e["mesh"])
    if "mesh" not in e and "vertices" in e and "faces" in e:   # bare arrays
        e["mesh"] = {"vertices": e.pop("vertices"), "faces": e.pop("faces")}
    try:
        from iblkit.render import load_scene
        spec = load_scene({"camera": {"position": [0, 0, 1], "look_at": [0, 0, 0], "up": [0, 1, 0],
                                      "vfov_deg": 40, "width": 8, "height": 8},
                           "objects": [e]}).spec["objects"][0]
    except IblkitError as err:
        raise IblkitError(err.message.replace("objects[0]", where), path=err.path, hint=err.hint) from None
    name = spec["name"]
    kind = spec["kind"]
    if kind == "mesh":
        g = spec["mesh"]
        if isinstance(g, dict):
            V, F = np.asarray(g["vertices"], float), np.asarray(g["faces"], np.int64)
        else:
            V, F = _read_mesh_file(g)
    elif kind == "sphere":
        V, F = _sphere_mesh(spec["sphere"]["center"], spec["sphere"]["radius"])
    elif kind == "rectangle":
        r = spec["rectangle"]
        n = np.asarray(r["normal"], float)
        ref = np.asarray(r["up"], float) if r.get("up") is not None else (
            np.array([0, 0, -1.0]) if abs(n[1]) > 0.9 else np.array([0, 1.0, 0]))
        x = np.cross(ref, n)
        x /= np.linalg.norm(x)
        y = np.cross(n, x)
        c = np.asarray(r["center"], float)
        hx, hy = 0.5 * r["size"][0] * x, 0.5 * r["size"][1] * y
        V = np.stack([c - hx - hy, c + hx - hy, c + hx + hy, c - hx + hy])
        F = np.array([[0, 1, 2], [0, 2, 3]])
    else:
        V = np.asarray(spec["polygon"], float)
        F = np.stack([np.zeros(len(V) - 2, int), np.arange(1, len(V) - 1), np.arange(2, len(V))], 1)
    if spec.get("transform") is not None:
        M = np.asarray(spec["transform"], float)
        V = (np.c_[V, np.ones(len(V))] @ M.T)[:, :3]
    if not np.isfinite(V).all():
        raise IblkitError("non-finite vertices", path=where)
    return ObjectGeometry(name, V, F, entry)


def check_objects(objects: list[ObjectGeometry], camera: Camera, ground_point=None, ground_normal=None,
                  *, below_tolerance: float | None = None) -> list[str]:
    """Raise for objects below the ground or intersecting the camera; return warnings.

    below_tolerance : how far (m) a vertex may sink below the plane (default
        0.2 % of the object's size, enough for tessellation and export rounding).
    """
    warns = []
    C = np.asarray(camera.position, float)
    for ob in objects:
        lo, hi = ob.bounds
        size = float(np.linalg.norm(hi - lo))
        if ground_point is not None:
            n = np.asarray(ground_normal, float)
            n = n / np.linalg.norm(n)
            h = (ob.vertices - np.asarray(ground_point, float)) @ n
            tol = below_tolerance if below_tolerance is not None else 2e-3 * size
            if h.min() < -tol:
                raise IblkitError(
                    f"object {ob.name!r} reaches {-h.min():.4g} m below the ground plane "
                    f"({int((h < -tol).sum())} vertices under it)", path=ob.name,
                    hint="lift the object so that its lowest point rests on the ground (y = ground height)")
        pad = 1e-3 * max(size, 1e-6)
        if np.all(C >= lo - pad) and np.all(C <= hi + pad):
            # inside the bounding box: test properly with a ray-parity count
            if _inside_mesh(C, ob.vertices, ob.faces) or _near_mesh(C, ob.vertices, ob.faces, pad):
                raise IblkitError(f"object {ob.name!r} contains or touches the camera position {C.tolist()}",
                                  path=ob.name, hint="move the object or the camera")
        xy, z = camera.project(ob.vertices)
        vis = (z > 0) & (xy[:, 0] >= 0) & (xy[:, 0] <= camera.width) & (xy[:, 1] >= 0) & (xy[:, 1] <= camera.height)
        if (z <= 0).any() and (z > 0).any():
            near = np.min(np.abs(z))
            if near < 1e-3 * max(size, 1e-6):
                raise IblkitError(f"object {ob.name!r} passes through the camera's image plane",
                                  path=ob.name, hint="move the object in front of the camera")
        if not vis.any():
            warns.append(f"object {ob.name!r} is outside the camera's view (it can still cast shadows "
                         f"and be reflected)")
    return warns


def _inside_mesh(p, V, F) -> bool:
    """Parity of crossings of a ray from p along a fixed odd direction (Möller–Trumbore, vectorised)."""
    d = np.array([0.5773, 0.5774, 0.5775])
    v0, v1, v2 = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    e1, e2 = v1 - v0, v2 - v0
    pv = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, pv)
    ok = np.abs(det) > 1e-15
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    tv = p - v0
    u = np.einsum("ij,ij->i", tv, pv) * inv
    qv = np.cross(tv, e1)
    v = (qv @ d) * inv
    t = np.einsum("ij,ij->i", e2, qv) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
    return bool(hit.sum() % 2 == 1)


def _near_mesh(p, V, F, eps) -> bool:
    return bool(np.min(np.linalg.norm(V - p, axis=1)) < eps)
