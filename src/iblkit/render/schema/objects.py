"""Scene schema: materials, transforms, objects, the ground plane and area lights."""
from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from iblkit.probe.rotation import as_rotation
from iblkit.render.schema.keys import (AREA_KEYS, GROUND_KEYS, LOCAL_KEYS, LOCAL_MODES, LOCAL_TYPES, MATERIAL_KEYS,
                                       METALS, OBJECT_KEYS, TRANSFORM_KEYS)
from iblkit.validate import boolean, check_keys, choice, err as _err, num, resolve, text, unit_vec, vec


def material(m, base, src, where) -> dict:
    if isinstance(m, str):
        m = {"type": m}
    if not isinstance(m, dict) or "type" not in m:
        raise _err("must be a table with a 'type'", where, src)
    t = choice(m["type"], tuple(MATERIAL_KEYS), f"{where}.type", src)
    check_keys(m, MATERIAL_KEYS[t] | {"type", "name"}, where, src)
    out = {"type": t}
    if "texture" in m:
        out["texture"] = resolve(m["texture"], base, f"{where}.texture", src)
        out["texture_encoding"] = choice(m.get("texture_encoding", "auto"), ("auto", "linear", "srgb"),
                                         f"{where}.texture_encoding", src)
        out["texture_filter"] = choice(m.get("texture_filter", "bilinear"), ("nearest", "bilinear"),
                                       f"{where}.texture_filter", src)
        out["texture_wrap"] = choice(m.get("texture_wrap", "clamp"), ("clamp", "repeat", "mirror"),
                                     f"{where}.texture_wrap", src)
        if "reflectance" in m or "radiance" in m:
            raise _err("give a constant or a texture, not both", where, src)
    if t in ("diffuse", "plastic"):
        out["reflectance"] = vec(m.get("reflectance", 0.5), 3, f"{where}.reflectance", src, positive=True)
        if max(out["reflectance"]) > 1:
            raise _err("must be ≤ 1 (energy conservation)", f"{where}.reflectance", src)
    if t == "mirror":
        out["reflectivity"] = vec(m.get("reflectivity", 1.0), 3, f"{where}.reflectivity", src, positive=True)
    if t == "conductor":
        if "metal" in m and "reflectivity" in m:
            raise _err("give 'metal' or 'reflectivity', not both", where, src)
        if "metal" in m:
            out["metal"] = METALS[choice(m["metal"], tuple(METALS), f"{where}.metal", src)]
        else:
            out["reflectivity"] = vec(m.get("reflectivity", 1.0), 3, f"{where}.reflectivity", src, positive=True)
    if t in ("glass", "dielectric", "plastic", "stone"):
        out["ior"] = num(m.get("ior", {"plastic": 1.49, "stone": 1.55}.get(t, 1.5)), f"{where}.ior", src,
                         lo=1.0)
        out["ext_ior"] = num(m.get("ext_ior", 1.0), f"{where}.ext_ior", src, lo=1.0)
    if t in ("plastic", "conductor", "dielectric", "stone"):
        out["roughness"] = num(m.get("roughness", 0.3 if t == "stone" else 0.0), f"{where}.roughness", src,
                               lo=0, hi=1)
    if t == "plastic":
        out["specular"] = num(m.get("specular", 1.0), f"{where}.specular", src, lo=0, hi=1)
    if t == "stone":
        if "absorption" in m:
            out["absorption"] = vec(m["absorption"], 3, f"{where}.absorption", src, positive=True)
        else:
            # colour after `distance` metres inside (onyx default: honey, 2 cm)
            col = vec(m.get("color", [0.9, 0.75, 0.5]), 3, f"{where}.color", src, positive=True)
            dist = num(m.get("distance", 0.02), f"{where}.distance", src, lo=0, lo_open=True)
            if min(col) <= 0 or max(col) > 1:
                raise _err("must be in (0, 1]", f"{where}.color", src)
            out["absorption"] = [-math.log(c) / dist for c in col]
    if t == "emissive":
        out["radiance"] = vec(m.get("radiance", 1.0), 3, f"{where}.radiance", src, positive=True)
        out["strength"] = num(m.get("strength", 1.0), f"{where}.strength", src, lo=0)
        out["sample_as_light"] = boolean(m.get("sample_as_light", True), f"{where}.sample_as_light", src)
    return out


def legacy_xyz_rotation(rotate_deg) -> np.ndarray:
    """Scene files of version 1 read ``transform.rotate_deg = [rx, ry, rz]`` as R = R_Z · R_Y · R_X
    (x first); version 2 reads it as every other rotation, [yaw, pitch, roll] (``as_rotation``)."""
    rx, ry, rz = np.radians(rotate_deg)

    def about(axis, a):
        c, s = math.cos(a), math.sin(a)
        R = np.eye(3)
        i, j = [(1, 2), (2, 0), (0, 1)][axis]
        R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
        return R
    return about(2, rz) @ about(1, ry) @ about(0, rx)


def rotation(v, where: str, src) -> list:
    """Any rotation a scene file may give (yaw, [yaw, pitch, roll], 3×3) → 3×3 list, errors naming *where*."""
    from iblkit.errors import IblkitError
    try:
        return as_rotation(v).tolist()
    except IblkitError as e:
        raise _err(e.message, where, src, e.hint) from None


def transform(t, src, where, version: int = 2):
    """``transform``: a 4×4 (3×4) matrix, or {matrix, translate, rotate_deg, scale} → T · R · S · M."""
    if t is None:
        return None
    if isinstance(t, (list, np.ndarray)):
        t = {"matrix": t}
    check_keys(t, TRANSFORM_KEYS, where, src)
    M = np.eye(4)
    if "matrix" in t:
        A = np.asarray(t["matrix"], dtype=np.float64)
        if A.shape == (3, 4):
            A = np.vstack([A, [0, 0, 0, 1]])
        if A.shape != (4, 4) or not np.all(np.isfinite(A)) or abs(np.linalg.det(A[:3, :3])) < 1e-12:
            raise _err("must be an invertible 4×4 (or 3×4) matrix", f"{where}.matrix", src)
        M = A
    S = np.diag(vec(t.get("scale", 1.0), 3, f"{where}.scale", src) + [1.0])
    if abs(np.linalg.det(S)) < 1e-12:
        raise _err("must not be zero", f"{where}.scale", src)
    if version < 2:
        R = legacy_xyz_rotation(vec(t.get("rotate_deg", 0.0), 3, f"{where}.rotate_deg", src))
    else:
        R = np.asarray(rotation(t.get("rotate_deg", 0.0), f"{where}.rotate_deg", src))
    T = np.eye(4)
    T[:3, 3] = vec(t.get("translate", 0.0), 3, f"{where}.translate", src)
    Rm = np.eye(4)
    Rm[:3, :3] = R
    return (T @ Rm @ S @ M).tolist()


def scene_object(o, base, src, where, version: int = 2) -> dict:
    check_keys(o, OBJECT_KEYS, where, src)
    kinds = [k for k in ("mesh", "sphere", "rectangle", "polygon") if k in o]
    if len(kinds) != 1:
        raise _err("needs exactly one of 'mesh', 'sphere', 'rectangle', 'polygon'", where, src)
    kind = kinds[0]
    name = o.get("name")
    if name is None:
        if kind == "mesh" and isinstance(o["mesh"], (str, os.PathLike)):
            name = Path(o["mesh"]).stem
        else:
            name = f"{kind}_{where.split('[')[-1].rstrip(']')}"
    if not isinstance(name, str) or not name:
        raise _err("must be a non-empty string", f"{where}.name", src)
    out = {"name": name, "kind": kind, "transform": transform(o.get("transform"), src, f"{where}.transform", version),
           "material": material(o.get("material", {"type": "diffuse"}), base, src, f"{where}.material"),
           "visible_to_camera": boolean(o.get("visible_to_camera", True), f"{where}.visible_to_camera", src),
           "casts_shadows": boolean(o.get("casts_shadows", True), f"{where}.casts_shadows", src),
           "flip_normals": boolean(o.get("flip_normals", False), f"{where}.flip_normals", src),
           # present when the environment was captured (a card above an ILF plane): its shadow and its
           # look are in the recorded light, so only camera rays see it; other rays pass through
           "captured": boolean(o.get("captured", False), f"{where}.captured", src)}
    g = o[kind]
    if kind == "mesh":
        if isinstance(g, dict):
            out["mesh"] = _mesh_arrays(g, src, f"{where}.mesh")
        else:
            p = resolve(g, base, f"{where}.mesh", src)
            if Path(p).suffix.lower() not in (".obj", ".ply"):
                raise _err("meshes must be .obj or .ply files", f"{where}.mesh", src)
            out["mesh"] = p
    elif kind == "sphere":
        check_keys(g, {"center", "radius"}, f"{where}.sphere", src)
        out["sphere"] = {"center": vec(g.get("center", [0, 0, 0]), 3, f"{where}.sphere.center", src),
                         "radius": num(g.get("radius", 1.0), f"{where}.sphere.radius", src, lo=0, lo_open=True)}
    elif kind == "rectangle":
        check_keys(g, {"center", "normal", "size", "up"}, f"{where}.rectangle", src)
        out["rectangle"] = _rect(g, src, f"{where}.rectangle")
    else:
        P = np.asarray(g, dtype=np.float64) if not isinstance(g, dict) else None
        if P is None or P.ndim != 2 or P.shape[1] != 3 or P.shape[0] < 3 or not np.all(np.isfinite(P)):
            raise _err("must be a list of ≥ 3 points [x, y, z]", f"{where}.polygon", src)
        out["polygon"] = P.tolist()
    return out


def _rect(g, src, where):
    n = np.array(vec(g.get("normal", [0, 0, 1]), 3, f"{where}.normal", src))
    if np.linalg.norm(n) < 1e-12:
        raise _err("must not be zero", f"{where}.normal", src)
    size = g.get("size", [2.0, 2.0])
    sz = vec(size, 2, f"{where}.size", src, positive=True) if not np.isscalar(size) else [float(size)] * 2
    if min(sz) <= 0:
        raise _err("must be > 0", f"{where}.size", src)
    up = g.get("up")
    return {"center": vec(g.get("center", [0, 0, 0]), 3, f"{where}.center", src),
            "normal": (n / np.linalg.norm(n)).tolist(), "size": sz,
            "up": vec(up, 3, f"{where}.up", src) if up is not None else None}


def _mesh_arrays(g, src, where) -> dict:
    check_keys(g, {"vertices", "faces", "uv", "normals"}, where, src)
    if "vertices" not in g or "faces" not in g:
        raise _err("a mesh given as arrays needs 'vertices' (N×3) and 'faces' (M×3)", where, src)
    V = np.asarray(g["vertices"], dtype=np.float64)
    F = np.asarray(g["faces"])
    if V.ndim != 2 or V.shape[1] != 3 or len(V) < 3:
        raise _err("must be an N×3 array", f"{where}.vertices", src)
    if not np.all(np.isfinite(V)):
        raise _err("contains NaN or infinite vertices", f"{where}.vertices", src)
    if F.ndim != 2 or F.shape[1] != 3 or len(F) == 0:
        raise _err("must be a non-empty M×3 array of vertex indices", f"{where}.faces", src)
    if not np.issubdtype(F.dtype, np.integer) or F.min() < 0 or F.max() >= len(V):
        raise _err(f"indices must be integers in [0, {len(V) - 1}]", f"{where}.faces", src)
    out = {"vertices": V.astype(np.float32), "faces": F.astype(np.uint32)}
    for k, w in (("uv", 2), ("normals", 3)):
        if g.get(k) is not None:
            A = np.asarray(g[k], dtype=np.float32)
            if A.shape != (len(V), w) or not np.all(np.isfinite(A)):
                raise _err(f"must be an N×{w} array (one per vertex)", f"{where}.{k}", src)
            out[k] = A
    return out


def ground_plane(g, base, src) -> tuple[dict, dict]:
    """``ground_plane`` → (the renderer's rectangle object, the composite's local plane surface).

    ``size`` is the rendered rectangle's extent; ``radius``/``center`` the composite's patch
    around the objects (default from the objects and the sun), ``mode`` its local-scene mode.
    """
    check_keys(g, GROUND_KEYS, "ground_plane", src)
    p = vec(g.get("point", [0, 0, 0]), 3, "ground_plane.point", src)
    n = unit_vec(g.get("normal", [0, 1, 0]), "ground_plane.normal", src)
    size = g.get("size", 200.0)
    sz = [num(size, "ground_plane.size", src, lo=0, lo_open=True)] * 2 if np.isscalar(size) \
        else vec(size, 2, "ground_plane.size", src)
    if min(sz) <= 0:
        raise _err("must be > 0", "ground_plane.size", src)
    name = g.get("name", "ground_plane")
    obj = {"name": name, "kind": "rectangle", "transform": None,
           "rectangle": {"center": p, "normal": n, "size": sz, "up": None},
           "material": material(g.get("material", {"type": "diffuse"}), base, src, "ground_plane.material"),
           "visible_to_camera": boolean(g.get("visible_to_camera", True), "ground_plane.visible_to_camera", src),
           "casts_shadows": boolean(g.get("casts_shadows", True), "ground_plane.casts_shadows", src),
           "flip_normals": False}
    surface = {"type": "plane", "mode": choice(g.get("mode", "albedo"), LOCAL_MODES, "ground_plane.mode", src),
               "name": "ground" if "name" not in g else name, "point": p, "normal": n,
               "radius": None if "radius" not in g else num(g["radius"], "ground_plane.radius", src, lo=0,
                                                             lo_open=True),
               "center": None if "center" not in g else vec(g["center"], 3, "ground_plane.center", src)}
    return obj, surface


def local_surface(d, base, src, where) -> dict:
    """One ``local_scene`` entry: a plane, a planar polygon or a mesh, with its compositing mode."""
    check_keys(d, LOCAL_KEYS, where, src)
    kind = choice(d.get("type", "plane"), LOCAL_TYPES, f"{where}.type", src)
    out = {"type": kind, "mode": choice(d.get("mode", "albedo"), LOCAL_MODES, f"{where}.mode", src),
           "name": text(d.get("name", kind), f"{where}.name", src)}
    if kind == "plane":
        out["point"] = vec(d.get("point", [0, 0, 0]), 3, f"{where}.point", src)
        out["normal"] = unit_vec(d.get("normal", [0, 1, 0]), f"{where}.normal", src)
        out["radius"] = None if "radius" not in d else num(d["radius"], f"{where}.radius", src, lo=0, lo_open=True)
        out["center"] = None if "center" not in d else vec(d["center"], 3, f"{where}.center", src)
    elif kind == "polygon":
        V = _points(d.get("vertices"), f"{where}.vertices", src)
        c = V.mean(0)
        _, sv, vt = np.linalg.svd(V - c)
        if sv[1] < 1e-9 * max(sv[0], 1e-12):
            raise _err("the polygon's vertices are collinear", f"{where}.vertices", src)
        if sv[2] > 1e-4 * sv[0]:
            raise _err("the polygon is not planar", f"{where}.vertices", src,
                       "split it into planar polygons, or give it as a mesh")
        out.update(vertices=V.tolist(), point=c.tolist(), normal=vt[2].tolist())
    elif "mesh" in d:
        p = resolve(d["mesh"], base, f"{where}.mesh", src)
        if isinstance(p, str) and Path(p).suffix.lower() != ".obj":
            raise _err("local-scene meshes must be .obj files", f"{where}.mesh", src)
        out["mesh"] = p
    else:
        m = _mesh_arrays({"vertices": d.get("vertices"), "faces": d.get("faces")}, src, where)
        out.update(vertices=m["vertices"].astype(np.float64).tolist(), faces=m["faces"].astype(int).tolist())
    return out


def _points(P, where, src) -> np.ndarray:
    try:
        A = np.asarray(P, dtype=np.float64)
    except (TypeError, ValueError):
        A = np.zeros((0,))
    if A.ndim != 2 or A.shape[1] != 3 or len(A) < 3 or not np.all(np.isfinite(A)):
        raise _err("must be a list of ≥ 3 points [x, y, z]", where, src)
    return A


def area_light(a, base, src, where, version: int = 2) -> dict:
    check_keys(a, AREA_KEYS, where, src)
    shape = choice(a.get("shape", "rectangle"), ("rectangle", "sphere", "disk", "mesh", "polygon"),
                   f"{where}.shape", src)
    out = {"name": a.get("name", where.replace("[", "_").rstrip("]")), "shape": shape,
           "radiance": [x * num(a.get("strength", 1.0), f"{where}.strength", src, lo=0)
                        for x in vec(a.get("radiance", 1.0), 3, f"{where}.radiance", src, positive=True)],
           "illum": boolean(a.get("illum", False), f"{where}.illum", src),
           "transform": transform(a.get("transform"), src, f"{where}.transform", version)}
    if shape in ("rectangle", "disk"):
        out["rectangle"] = _rect({k: a[k] for k in ("center", "normal", "size", "up") if k in a}, src, where)
        if shape == "disk":
            out["radius"] = num(a.get("radius", 0.5), f"{where}.radius", src, lo=0, lo_open=True)
    elif shape == "sphere":
        out["center"] = vec(a.get("center", [0, 0, 0]), 3, f"{where}.center", src)
        out["radius"] = num(a.get("radius", 0.5), f"{where}.radius", src, lo=0, lo_open=True)
    elif shape == "mesh":
        if "mesh" not in a:
            raise _err("missing", f"{where}.mesh", src)
        out["mesh"] = (_mesh_arrays(a["mesh"], src, f"{where}.mesh") if isinstance(a["mesh"], dict)
                       else resolve(a["mesh"], base, f"{where}.mesh", src))
    else:
        P = np.asarray(a.get("vertices", []), dtype=np.float64)
        if P.ndim != 2 or P.shape[1:] != (3,) or len(P) < 3:
            raise _err("must be a list of ≥ 3 points", f"{where}.vertices", src)
        out["polygon"] = P.tolist()
    return out


