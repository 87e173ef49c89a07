"""Light with a position as USD: Fiat Lux lights, the baked proxy, an ILF's nearest probe.

* lights.json version 2 (world frame): an ``area`` light that is a rectangle
  → ``UsdLux.RectLight``; any other planar polygon → a ``UsdGeom.Mesh`` with
  ``UsdLux.MeshLightAPI``, ear-clipped in its plane (so its area is the
  polygon's); a ``sphere`` → ``UsdLux.SphereLight``. Emitted radiance =
  intensity × colour (normalize off, exposure 0); power Φ = π L A (one-sided
  Lambertian; sphere A = 4πr²). The polygon emits toward its Newell normal
  Σ p_k × p_{k+1} (counter-clockwise seen from the lit side), the side
  iblkit's renderer lights.
* A ``probes`` environment (Fiat Lux proxy) has no UsdLux equivalent: it is
  exported as its baked proxy, an emissive ``UsdGeom.Mesh`` (UsdPreviewSurface,
  ``emissiveColor`` = the baked radiance from a texture, black diffuse).
  Texture layout: triangle k's n_k × n_k atlas cells (iblkit.fiatlux.bake)
  are the texels of an (n_k + 1)² block (the extra row, column and the texels
  past the hypotenuse repeat the nearest cell, so bilinear filtering does not
  bleed); its corners get st (b1, b2) = (0, 0), (1, 0), (0, 1) of the block.
* An ``ilf`` environment has no UsdLux equivalent either: it is exported as
  the dome of its probe nearest the local scene, with a warning (the spatial
  variation of the field is lost).
"""
from __future__ import annotations

import math

import numpy as np

from iblkit.io.mesh import polygon_vector_area, triangulate_polygon
from iblkit.export.usd_lights import _bool, _emission, gf_matrix


def rectangle_of(P: np.ndarray, tol: float = 1e-6):
    """(centre, x axis, width, height) when the polygon (K, 3) is a rectangle (to *tol* relative), else None."""
    P = np.asarray(P, np.float64)
    if len(P) != 4:
        return None
    e = np.roll(P, -1, axis=0) - P
    size = max(np.linalg.norm(e, axis=1).max(), 1e-300)
    if np.linalg.norm(e[0] + e[2]) > tol * size or np.linalg.norm(e[1] + e[3]) > tol * size:
        return None
    if abs(e[0] @ e[1]) > tol * size * size:
        return None
    w, h = float(np.linalg.norm(e[0])), float(np.linalg.norm(e[1]))
    return P.mean(axis=0), e[0] / w, w, h


def positional_light(stage, path: str, spec: dict) -> dict:
    """A lights.json version 2 light (scene-schema: ``shape`` polygon or sphere, world frame) as UsdLux.

    Returns {"prim", "type" (RectLight | MeshLight | SphereLight), "area_m2", "power"} (power = π L A).
    """
    from pxr import UsdGeom, UsdLux
    L = np.asarray(spec["radiance"], np.float64) * float(spec.get("strength", 1.0))
    M = np.eye(4)
    if spec["shape"] == "sphere":
        light = UsdLux.SphereLight.Define(stage, path)
        r = float(spec["radius"])
        light.CreateRadiusAttr(r)
        M[:3, 3] = spec["center"]
        kind, area = "SphereLight", 4 * math.pi * r * r
    else:
        P = np.asarray(spec["polygon"], np.float64)
        n = polygon_vector_area(P)
        area = float(np.linalg.norm(n))
        rect = rectangle_of(P)
        if rect is not None:
            c, x, w, h = rect
            z = -n / np.linalg.norm(n)              # RectLight emits along its local −Z
            M[:3, :3] = np.column_stack([x, np.cross(z, x), z])
            M[:3, 3] = c
            light = UsdLux.RectLight.Define(stage, path)
            light.CreateWidthAttr(w)
            light.CreateHeightAttr(h)
            kind, area = "RectLight", w * h
        else:
            from iblkit.export.usd_geometry import define_mesh
            mesh = define_mesh(stage, path, P, triangulate_polygon(P))
            mesh.CreateDoubleSidedAttr(False)
            light = UsdLux.MeshLightAPI.Apply(mesh.GetPrim())
            kind = "MeshLight"
    if not np.allclose(M, np.eye(4)):
        UsdGeom.Xformable(light.GetPrim()).AddTransformOp().Set(gf_matrix(M))
    _emission(light, L)
    if spec.get("illum", True):
        light.GetPrim().CreateAttribute("iblkit:illum", _bool()).Set(True)
    light.GetPrim().SetDocumentation(f"{spec.get('name') or 'light'}: a positional light of lights.json "
                                     f"version 2 (Fiat Lux); power π L A = {(math.pi * area * L).tolist()}")
    return {"prim": path, "type": kind, "area_m2": area, "power": (math.pi * area * L).tolist()}


# ---------------------------------------------------------------------------
# the baked proxy

def atlas_texture(atlas, radiance: np.ndarray):
    """Pack the bake's per-cell *radiance* (C, 3) into one image; returns (image (H, W, 3), st (F, 3, 2)).

    Blocks of (n_k + 1)² texels are placed on shelves, tallest first (see the module docstring).
    """
    res = np.asarray(atlas.res, np.int64)
    side = res + 1
    order = np.argsort(-side, kind="stable")
    W = int(max(side.max(), math.ceil(math.sqrt(float((side ** 2).sum())) * 1.05)))
    x0 = np.zeros(len(res), np.int64)
    y0 = np.zeros(len(res), np.int64)
    x = y = shelf = 0
    for k in order:
        if x + side[k] > W:
            x, y, shelf = 0, y + shelf, 0
        x0[k], y0[k] = x, y
        x += side[k]
        shelf = max(shelf, side[k])
    H = int(y + shelf)
    img = np.zeros((H, W, 3), np.float32)
    for k in range(len(res)):
        n = int(res[k])
        ii, jj = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")   # texel (col i, row j)
        i = np.minimum(ii, n - 1)
        j = np.minimum(jj, n - 1 - i)                     # past the hypotenuse: the diagonal cell
        cell = atlas.offset[k] + i * n - i * (i - 1) // 2 + j
        img[y0[k] + jj, x0[k] + ii] = radiance[cell]
    # st: t up, row 0 of the image at t = 1 (USD's texture convention)
    corners = np.stack([np.stack([x0, y0], 1), np.stack([x0 + res, y0], 1), np.stack([x0, y0 + res], 1)], 1)
    st = np.stack([corners[..., 0] / W, 1.0 - corners[..., 1] / H], -1)
    return img, st


def emissive_material(stage, path: str, texture: str):
    """A UsdPreviewSurface emitting the *texture* (linear, raw) over a black diffuse."""
    from pxr import Gf, Sdf, UsdShade
    mat = UsdShade.Material.Define(stage, path)
    sh = UsdShade.Shader.Define(stage, f"{path}/Surface")
    sh.CreateIdAttr("UsdPreviewSurface")
    sh.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(0, 0, 0))
    sh.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(1.0)
    from iblkit.export.usd_geometry import uv_texture
    tex = uv_texture(stage, path, texture)
    sh.CreateInput("emissiveColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(tex.ConnectableAPI(), "rgb")
    mat.CreateSurfaceOutput().ConnectToSource(sh.ConnectableAPI(), "surface")
    return mat


def proxy_mesh(stage, path: str, proxy, st: np.ndarray, material, doc: str):
    """The proxy (faces counter-clockwise seen from inside: its front faces the room) with face-varying st."""
    from pxr import UsdGeom, Vt
    from iblkit.export.usd_geometry import bind, define_mesh
    mesh = define_mesh(stage, path, proxy.vertices, proxy.faces)
    mesh.CreateDoubleSidedAttr(False)
    pv = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", _tex2(), UsdGeom.Tokens.faceVarying)
    pv.Set(Vt.Vec2fArray.FromNumpy(np.ascontiguousarray(st.reshape(-1, 2), dtype=np.float32)))
    bind(mesh.GetPrim(), material)
    mesh.GetPrim().SetDocumentation(doc)
    return mesh


def _tex2():
    from pxr import Sdf
    return Sdf.ValueTypeNames.TexCoord2fArray


# ---------------------------------------------------------------------------
# rigs

def proxy_rig(stage, env: dict, exclude, name: str, image_texture, summary) -> list[str]:
    """The ``probes`` environment as its baked proxy (an emissive textured mesh; see the module docstring).

    exclude : positional lights exported beside it (scene-schema area lights): the bake leaves their
        pixels out (``Bake.lighting``), so the rig does not count them twice; None: the full bake.
    """
    from iblkit.fiatlux import bake_probes, read_proxy
    proxy = read_proxy(env["proxy"])
    bake = bake_probes(env, proxy, exclude_lights=exclude or None)
    k = float(env.get("strength", 1.0))
    rad = (bake.radiance if not exclude else bake.lighting) * k
    img, st = atlas_texture(bake.atlas, rad)
    tex = image_texture(f"{name}_proxy", img)
    mat = emissive_material(stage, "/World/Lights/ProxyLook", tex)
    what = "without the positional lights beside it" if exclude else "everything the probes saw"
    proxy_mesh(stage, "/World/Lights/Proxy", proxy, st, mat,
               f"The Fiat Lux proxy {env['proxy']} with the probes baked onto it ({what}): UsdLux has no "
               "light for a radiance field on a surface, so this is an emissive mesh (UsdPreviewSurface "
               "emissiveColor = radiance in the probes' linear units, texture per atlas cell).")
    power = math.pi * (bake.atlas.area[:, None] * rad).sum(axis=0)
    summary.setdefault("proxy", {})[name] = {"texture": tex, "cells": int(bake.atlas.valid.sum()),
                                            "unseen_cells": int(bake.unseen.sum()), "power": power.tolist(),
                                            "radiance": "lighting" if exclude else "radiance"}
    summary.setdefault("notes", []).append(f"rig {name}: the proxy environment has no UsdLux equivalent; "
                                           "exported as its baked proxy, an emissive textured mesh "
                                           "(/World/Lights/Proxy)")
    return ["/World/Lights/Proxy"]


def _scene_centre(scene, default) -> np.ndarray:
    """Centre of the bounding box of the scene's objects (the local scene), or *default*."""
    from iblkit.export.usd_geometry import mesh_arrays
    pts = []
    for o in (scene or {}).get("objects", []):
        if o.get("name") == "ground_plane":
            continue
        if o["kind"] == "sphere":
            pts.append(np.asarray(o["sphere"]["center"], np.float64)[None])
        else:
            try:
                pts.append(mesh_arrays(o)[0])
            except (ValueError, KeyError):
                continue
    if not pts:
        return np.asarray(default, np.float64)
    P = np.concatenate(pts)
    return (P.min(axis=0) + P.max(axis=0)) / 2


def ilf_rig(stage, manifest, scene, image_texture, summary) -> list[str]:
    """An ILF as the DomeLight of its probe nearest the local scene (world frame), with a warning."""
    from iblkit.export.usd_lights import dome_light
    from iblkit.ilf import read_ilf
    from iblkit.probe import envmap_metadata, resample
    f = read_ilf(manifest)
    point = _scene_centre(scene, f.origin)
    i, j = f.nearest_probe(point)
    pos = f.positions()[j, i]
    ll = f.probe_latlong(i, j, height=int(min(512, max(64, 4 * f.tile))))
    exr = resample(ll, "latlong", "latlong", ll.shape[0], dst_convention="openexr")
    tex = image_texture("ilf_probe", exr, envmap_metadata("latlong", "openexr"))
    warn = (f"the incident light field {manifest} has no UsdLux equivalent: exported as the dome of its probe "
            f"({i}, {j}) at {np.round(pos, 4).tolist()}, the nearest to {np.round(point, 4).tolist()}; the "
            "field's change across the plane is lost and directions outside the probe's field are black")
    dome_light(stage, "/World/Lights/Environment", tex, None, "WARNING: " + warn)
    summary["warnings"].append(warn)
    import warnings
    warnings.warn(warn, stacklevel=2)
    summary["ilf"] = {"manifest": str(manifest), "probe": [i, j], "position": pos.tolist(),
                      "nearest_to": point.tolist(), "texture": tex}
    return ["/World/Lights/Environment"]
