"""Recovered light as UsdLux lights (OpenUSD), in the probe's linear units.

Every light is authored with ``inputs:normalize = false`` and
``inputs:exposure = 0``, so its emitted radiance is
``inputs:intensity × inputs:color`` (UsdLux: intensity is the luminance,
i.e. radiance, of the emitter). Intensities are kept in the probe's units
(no photometric conversion); the colour carries the RGB ratio with its
largest channel 1.

* Distant light (sun, a cone light of ``lights.json``): UsdLux
  ``DistantLight`` emits along its local −Z with angular diameter
  ``inputs:angle`` (degrees); its irradiance normal to the light is
  E = L · Ω, Ω = 2π(1 − cos(angle/2)), as in ``sun.json``.
* Area lights (one-sided Lambertian emitters along local −Z for rect and
  disk): power Φ = π · L · area (sphere: area 4πr²).
* Dome: a lat-long map in OpenEXR's ImfEnvmap convention, the convention
  UsdLux's DomeLight expects with +Y up (OpenUSD DomeLight schema docs).
"""
from __future__ import annotations

import math

import numpy as np


def gf_matrix(m: np.ndarray):
    """A 4×4 column-vector transform (ours) → Gf.Matrix4d (USD's row-vector convention: the transpose)."""
    from pxr import Gf
    return Gf.Matrix4d(np.asarray(m, dtype=np.float64).T.tolist())


def frame_to(z: np.ndarray, up_hint=None) -> np.ndarray:
    """3×3 rotation whose third column is the unit vector *z* (x, y completing a right-handed frame)."""
    z = np.asarray(z, dtype=np.float64)
    z = z / np.linalg.norm(z)
    ref = np.asarray(up_hint, float) if up_hint is not None else (
        np.array([0.0, 0.0, -1.0]) if abs(z[1]) > 0.9 else np.array([0.0, 1.0, 0.0]))
    x = np.cross(ref, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _emission(light, radiance) -> None:
    """Set intensity × colour = *radiance* (RGB), unnormalised, at exposure 0."""
    from pxr import Gf, UsdLux
    L = np.asarray(radiance, dtype=np.float64)
    peak = float(L.max())
    api = UsdLux.LightAPI(light.GetPrim())
    api.CreateIntensityAttr(peak)
    api.CreateColorAttr(Gf.Vec3f(*(L / peak if peak > 0 else np.ones(3)).tolist()))
    api.CreateExposureAttr(0.0)
    api.CreateNormalizeAttr(False)


def cone_solid_angle(angle_deg: float) -> float:
    """Solid angle (sr) of a cone of full apex angle *angle_deg*: Ω = 2π(1 − cos(α/2))."""
    return 2.0 * math.pi * (1.0 - math.cos(math.radians(angle_deg) / 2.0))


def cone_angle_deg(solid_angle: float) -> float:
    """Inverse of :func:`cone_solid_angle`."""
    return math.degrees(2.0 * math.acos(min(max(1.0 - solid_angle / (2.0 * math.pi), -1.0), 1.0)))


def distant_light(stage, path: str, direction, angle_deg: float, radiance, doc: str = ""):
    """A ``DistantLight`` towards *direction* (unit, world): local +Z → direction, so light travels along −direction."""
    from pxr import UsdGeom, UsdLux
    light = UsdLux.DistantLight.Define(stage, path)
    light.CreateAngleAttr(float(angle_deg))
    _emission(light, radiance)
    M = np.eye(4)
    M[:3, :3] = frame_to(direction)
    UsdGeom.Xformable(light).AddTransformOp().Set(gf_matrix(M))
    if doc:
        light.GetPrim().SetDocumentation(doc)
    return light


def dome_light(stage, path: str, texture: str, rotation: np.ndarray | None = None, doc: str = ""):
    """A ``DomeLight`` with a lat-long (ImfEnvmap) *texture* asset path, intensity 1, colour white."""
    from pxr import Sdf, UsdGeom, UsdLux
    light = UsdLux.DomeLight.Define(stage, path)
    light.CreateTextureFileAttr(Sdf.AssetPath(texture))
    light.CreateTextureFormatAttr("latlong")
    _emission(light, [1.0, 1.0, 1.0])
    if rotation is not None and not np.allclose(rotation, np.eye(3)):
        M = np.eye(4)
        M[:3, :3] = rotation
        UsdGeom.Xformable(light).AddTransformOp().Set(gf_matrix(M))
    if doc:
        light.GetPrim().SetDocumentation(doc)
    return light


def area_light(stage, path: str, spec: dict):
    """A scene file's area light (``docs/scene-format.md``, normalised by iblkit.render.load_scene) as UsdLux.

    rectangle → RectLight (width × height), disk → DiskLight (radius), sphere →
    SphereLight (radius), mesh / polygon → a Mesh with MeshLightAPI.
    """
    from pxr import UsdGeom, UsdLux
    shape = spec["shape"]
    M = np.eye(4)
    if shape in ("rectangle", "disk"):
        r = spec["rectangle"]
        F = frame_to(r["normal"], r.get("up"))
        # the lights emit along local −Z: local Z = −normal, local X = the rectangle's x, local Y = −y
        M[:3, :3] = np.column_stack([F[:, 0], -F[:, 1], -F[:, 2]])
        M[:3, 3] = r["center"]
        if shape == "rectangle":
            light = UsdLux.RectLight.Define(stage, path)
            light.CreateWidthAttr(float(r["size"][0]))
            light.CreateHeightAttr(float(r["size"][1]))
        else:
            light = UsdLux.DiskLight.Define(stage, path)
            light.CreateRadiusAttr(float(spec["radius"]))
    elif shape == "sphere":
        light = UsdLux.SphereLight.Define(stage, path)
        light.CreateRadiusAttr(float(spec["radius"]))
        M[:3, 3] = spec["center"]
    else:
        from iblkit.export.usd_geometry import mesh_arrays, define_mesh
        V, Fc = mesh_arrays(spec)
        mesh = define_mesh(stage, path, V, Fc)
        light = UsdLux.MeshLightAPI.Apply(mesh.GetPrim())
    if spec.get("transform") is not None:
        M = np.asarray(spec["transform"], dtype=np.float64) @ M
    if not np.allclose(M, np.eye(4)):
        UsdGeom.Xformable(light.GetPrim()).AddTransformOp().Set(gf_matrix(M))
    _emission(light, spec["radiance"])
    if spec.get("illum"):
        # UsdLux has no standard "invisible to the camera": say it in a custom attribute
        light.GetPrim().CreateAttribute("iblkit:illum", _bool()).Set(True)
    return light


def _bool():
    from pxr import Sdf
    return Sdf.ValueTypeNames.Bool
