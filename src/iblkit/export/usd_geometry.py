"""The local scene, its objects and the plate camera as UsdGeom prims (metres, +Y up)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from iblkit.export.usd_lights import frame_to, gf_matrix



def uv_texture(stage, path: str, texture: str):
    """A ``UsdUVTexture`` shader at ``{path}/Texture`` reading *texture* (linear: colour space raw)
    through the mesh's ``st`` primvar; connect its ``rgb`` output where it is needed."""
    from pxr import Sdf, UsdShade
    reader = UsdShade.Shader.Define(stage, f"{path}/st")
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("st")
    tex = UsdShade.Shader.Define(stage, f"{path}/Texture")
    tex.CreateIdAttr("UsdUVTexture")
    tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath(texture))
    tex.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set("raw")
    tex.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(reader.ConnectableAPI(), "result")
    tex.CreateOutput("rgb", Sdf.ValueTypeNames.Float3)
    return tex

def mesh_arrays(spec: dict) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (N, 3) float64, triangles (M, 3) int) of a normalised scene object or area light.

    Mesh files are read by Mitsuba, the renderer that reads them for iblkit's
    renders, so the exported triangles are the rendered ones.
    """
    kind = spec.get("kind") or spec.get("shape")
    if kind == "mesh":
        g = spec["mesh"]
        if isinstance(g, dict):
            return np.asarray(g["vertices"], np.float64), np.asarray(g["faces"], np.int64)
        from iblkit._mitsuba import mitsuba
        mi = mitsuba()
        m = mi.load_dict({"type": Path(g).suffix.lower().lstrip("."), "filename": str(g)})
        V = np.array(m.vertex_positions_buffer(), dtype=np.float64).reshape(-1, 3)
        F = np.array(m.faces_buffer(), dtype=np.int64).reshape(-1, 3)
        return V, F
    if kind == "rectangle":
        r = spec["rectangle"]
        Fr = frame_to(r["normal"], r.get("up"))
        hx, hy = Fr[:, 0] * r["size"][0] / 2, Fr[:, 1] * r["size"][1] / 2
        c = np.asarray(r["center"], np.float64)
        V = np.array([c - hx - hy, c + hx - hy, c + hx + hy, c - hx + hy])
        return V, np.array([[0, 1, 2], [0, 2, 3]])
    if kind == "polygon":
        V = np.asarray(spec["polygon"], np.float64)
        return V, np.array([[0, i, i + 1] for i in range(1, len(V) - 1)])
    raise ValueError(f"no triangle mesh for a {kind}")


def define_mesh(stage, path: str, V: np.ndarray, F: np.ndarray, st: np.ndarray | None = None):
    """A UsdGeom.Mesh of triangles (right-handed winding, as OBJ), with optional vertex ``st``."""
    from pxr import Gf, UsdGeom, Vt
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(V, dtype=np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(F), 3, dtype=np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(np.ascontiguousarray(F, dtype=np.int32).ravel()))
    mesh.CreateSubdivisionSchemeAttr("none")
    lo, hi = V.min(axis=0), V.max(axis=0)
    mesh.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*lo.tolist()), Gf.Vec3f(*hi.tolist())]))
    if st is not None:
        pv = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", _tex_coord_type(), UsdGeom.Tokens.vertex)
        pv.Set(Vt.Vec2fArray.FromNumpy(np.ascontiguousarray(st, dtype=np.float32)))
    return mesh


def _tex_coord_type():
    from pxr import Sdf
    return Sdf.ValueTypeNames.TexCoord2fArray


def preview_material(stage, path: str, m: dict, texture: str | None = None):
    """A UsdPreviewSurface approximating an iblkit material (diffuse, mirror/conductor, glass, plastic, emissive)."""
    from pxr import Gf, Sdf, UsdShade
    mat = UsdShade.Material.Define(stage, path)
    sh = UsdShade.Shader.Define(stage, f"{path}/Surface")
    sh.CreateIdAttr("UsdPreviewSurface")
    t = m.get("type", "diffuse")
    col = lambda v, d=0.5: Gf.Vec3f(*(np.broadcast_to(np.asarray(v if v is not None else d, float), 3)).tolist())  # noqa: E731
    inp = sh.CreateInput
    F3, F1 = Sdf.ValueTypeNames.Color3f, Sdf.ValueTypeNames.Float
    if t in ("mirror", "conductor"):
        inp("diffuseColor", F3).Set(col(m.get("reflectivity"), 1.0))
        inp("metallic", F1).Set(1.0)
        inp("roughness", F1).Set(float(m.get("roughness", 0.0) or 0.0))
    elif t in ("glass", "dielectric", "stone"):
        inp("opacity", F1).Set(0.0)
        inp("ior", F1).Set(float(m.get("ior", 1.5)))
        inp("roughness", F1).Set(float(m.get("roughness", 0.0) or 0.0))
    elif t == "emissive":
        inp("diffuseColor", F3).Set(col(0.0))
        inp("emissiveColor", F3).Set(col(np.asarray(m.get("radiance", 1.0), float) * float(m.get("strength", 1.0))))
    else:
        inp("diffuseColor", F3).Set(col(m.get("reflectance")))
        inp("roughness", F1).Set(float(m.get("roughness", 1.0) if t == "plastic" else 1.0))
    if texture is not None:
        sh.GetInput("diffuseColor").ConnectToSource(uv_texture(stage, path, texture).ConnectableAPI(), "rgb")
    mat.CreateSurfaceOutput().ConnectToSource(sh.ConnectableAPI(), "surface")
    return mat


def bind(prim, material) -> None:
    from pxr import UsdShade
    UsdShade.MaterialBindingAPI.Apply(prim).Bind(material)


def scene_object(stage, path: str, o: dict, material):
    """One normalised scene object (mesh, sphere, rectangle, polygon) as a UsdGeom prim with *material*."""
    from pxr import Gf, UsdGeom
    if o["kind"] == "sphere":
        g = UsdGeom.Sphere.Define(stage, path)
        r = float(o["sphere"]["radius"])
        g.CreateRadiusAttr(r)
        g.CreateExtentAttr([Gf.Vec3f(-r, -r, -r), Gf.Vec3f(r, r, r)])
        M = np.eye(4)
        M[:3, 3] = o["sphere"]["center"]
    else:
        V, F = mesh_arrays(o)
        g = define_mesh(stage, path, V, F)
        M = np.eye(4)
    if o.get("transform") is not None:
        M = np.asarray(o["transform"], np.float64) @ M
    if not np.allclose(M, np.eye(4)):
        UsdGeom.Xformable(g).AddTransformOp().Set(gf_matrix(M))
    bind(g.GetPrim(), material)
    return g


def camera_matrix(cam: dict) -> np.ndarray:
    """Camera-to-world 4×4 of an iblkit camera (position, look_at, up): USD cameras look along −Z, +Y up."""
    p = np.asarray(cam["position"], np.float64)
    z = p - np.asarray(cam["look_at"], np.float64)
    z /= np.linalg.norm(z)
    x = np.cross(np.asarray(cam.get("up", [0, 1, 0]), np.float64), z)
    x /= np.linalg.norm(x)
    M = np.eye(4)
    M[:3, 0], M[:3, 1], M[:3, 2], M[:3, 3] = x, np.cross(z, x), z, p
    return M


#: Horizontal film aperture of the exported camera (USD lens units); only the ratio to the focal length matters.
APERTURE = 36.0


def plate_camera(stage, path: str, cam: dict):
    """The plate camera (composite.json's ``camera``): pinhole, vertical FOV ``vfov_deg``, W × H pixels."""
    from pxr import Gf, UsdGeom
    c = UsdGeom.Camera.Define(stage, path)
    w, h = int(cam["width"]), int(cam["height"])
    va = APERTURE * h / w
    f = va / 2 / math.tan(math.radians(float(cam["vfov_deg"])) / 2)
    c.CreateProjectionAttr(UsdGeom.Tokens.perspective)
    c.CreateHorizontalApertureAttr(APERTURE)
    c.CreateVerticalApertureAttr(va)
    c.CreateFocalLengthAttr(f)
    c.CreateClippingRangeAttr(Gf.Vec2f(0.01, 10000.0))
    UsdGeom.Xformable(c).AddTransformOp().Set(gf_matrix(camera_matrix(cam)))
    return c


def ground_under_camera(cam: dict, point, normal, step: int = 8, max_dist: float = 100.0):
    """The ground plane seen by the plate camera as a grid mesh (every *step* pixels) with plate ``st``.

    Each vertex is the intersection of a pixel corner's camera ray with the
    plane; ``st`` = its place in the plate (s right, t up, [0, 1]), so the
    composite's albedo image maps onto it by projective texturing exactly at
    the vertices. Returns (V (N, 3), F (M, 3), st (N, 2)) or None when no cell is seen.
    """
    w, h = int(cam["width"]), int(cam["height"])
    M = camera_matrix(cam)
    xs = np.unique(np.r_[np.arange(0, w, step), w])
    ys = np.unique(np.r_[np.arange(0, h, step), h])
    X, Y = np.meshgrid(xs.astype(np.float64), ys.astype(np.float64))
    th = math.tan(math.radians(float(cam["vfov_deg"])) / 2)
    d_cam = np.stack([(2 * X / w - 1) * th * w / h, (1 - 2 * Y / h) * th, -np.ones_like(X)], -1)
    d = d_cam @ M[:3, :3].T
    n = np.asarray(normal, np.float64) / np.linalg.norm(normal)
    o = M[:3, 3]
    denom = d @ n
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((np.asarray(point, np.float64) - o) @ n) / denom
    ok = np.isfinite(t) & (t > 0) & (t * np.linalg.norm(d, axis=-1) < max_dist)
    P = o + t[..., None] * d
    idx = -np.ones(X.shape, np.int64)
    idx[ok] = np.arange(ok.sum())
    a, b, c, e = idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]
    cell = (a >= 0) & (b >= 0) & (c >= 0) & (e >= 0)
    if not cell.any():
        return None
    # counter-clockwise seen from above the plane (the normal side)
    F = np.concatenate([np.stack([a[cell], e[cell], c[cell]], -1), np.stack([a[cell], c[cell], b[cell]], -1)])
    st = np.stack([X[ok] / w, 1 - Y[ok] / h], -1)
    V = P[ok]
    tri = V[F]
    if (np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]) @ n).mean() < 0:
        F = F[:, [0, 2, 1]]
    return V, F, st
