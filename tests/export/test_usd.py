"""The USD export read back with pxr: lights against sun.json / lights.json / the scene file within 0.1 %."""
import json
import math

import numpy as np
import pytest

import pxr  # noqa: E402  (usd-core is a dependency)
from pxr import Usd, UsdGeom, UsdLux, UsdRender, UsdValidation  # noqa: E402


def _world(prim) -> np.ndarray:
    """Local-to-world 4×4 in column-vector form (USD stores the row-vector transpose)."""
    m = UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode.Default())
    return np.array(m, dtype=np.float64).T


def _emitted(prim) -> np.ndarray:
    """Radiance emitted by a UsdLux light: intensity × colour × 2^exposure (normalize must be off)."""
    api = UsdLux.LightAPI(prim)
    assert api.GetNormalizeAttr().Get() is False
    return api.GetIntensityAttr().Get() * np.array(api.GetColorAttr().Get(), np.float64) * \
        2.0 ** api.GetExposureAttr().Get()


def _omega(angle_deg: float) -> float:
    return 2 * math.pi * (1 - math.cos(math.radians(angle_deg) / 2))


def _angle_between(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return math.degrees(math.acos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1)))


def test_stage_validates(stage):
    ctx = UsdValidation.ValidationContext(UsdValidation.ValidationRegistry().GetOrLoadAllValidators())
    errors = [(e.GetName(), e.GetMessage()) for e in ctx.Validate(stage)]
    assert errors == []
    vset = stage.GetPrimAtPath("/World/Lights").GetVariantSets().GetVariantSet("lighting")
    for name in vset.GetVariantNames():
        vset.SetVariantSelection(name)
        assert [(e.GetName(), e.GetMessage()) for e in ctx.Validate(stage)] == [], name


def test_units_and_frames_in_metadata(stage):
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetDefaultPrim().GetPath() == "/World"
    info = stage.GetRootLayer().customLayerData["iblkit"]
    assert "no photometric conversion" in info["units"] and "ImfEnvmap" in info["dome_convention"]
    assert "irradiance" in stage.GetRootLayer().documentation


def test_sun_direction_size_and_irradiance(stage, run_dir):
    sun = json.loads((run_dir / "sun" / "sun.json").read_text())
    prim = stage.GetPrimAtPath("/World/Lights/Sun")
    assert prim.IsA(UsdLux.DistantLight)
    M = _world(prim)
    # a DistantLight emits along its local −Z: light travels along −(direction to the sun)
    travel = M[:3, :3] @ [0, 0, -1]
    assert _angle_between(-travel, sun["direction"]) < 1e-4
    angle = UsdLux.DistantLight(prim).GetAngleAttr().Get()
    assert angle == pytest.approx(sun["diameter_deg"], rel=1e-6)
    E_usd = _emitted(prim) * _omega(angle)
    E_sun = np.asarray(sun["radiance"]) * _omega(sun["diameter_deg"])
    np.testing.assert_allclose(E_usd, E_sun, rtol=1e-3)
    # and against the synthetic shoot's truth (the recovery's own error, a few %, dominates)
    truth = json.loads((run_dir / "shoot" / "truth.json").read_text())
    np.testing.assert_allclose(E_usd, truth["sun_irradiance_normal_dn"], rtol=0.05)


@pytest.mark.parametrize("rig", ["lights", "sources"])
def test_extracted_lights_direction_size_irradiance(stage, run_dir, rig):
    doc = json.loads((run_dir / rig / "lights.json").read_text())
    vset = stage.GetPrimAtPath("/World/Lights").GetVariantSets().GetVariantSet("lighting")
    vset.SetVariantSelection(rig)
    prims = [p for p in stage.GetPrimAtPath("/World/Lights").GetChildren() if p.IsA(UsdLux.DistantLight)]
    assert len(prims) == len(doc["lights"]) > 0
    for p, light in zip(sorted(prims, key=lambda p: p.GetName()), doc["lights"]):
        M = _world(p)
        assert _angle_between(M[:3, :3] @ [0, 0, 1], light["direction"]) < 1e-4
        angle = UsdLux.DistantLight(p).GetAngleAttr().Get()
        assert _omega(angle) == pytest.approx(light["solid_angle"], rel=1e-3)
        np.testing.assert_allclose(_emitted(p) * _omega(angle), light["irradiance"], rtol=1e-3)
    dome = stage.GetPrimAtPath("/World/Lights/Residual")
    assert dome.IsValid() == bool(doc["residual_map"])


def _ball_lookup(ball: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Nearest texel of a mirror ball (brief's convention, seen along −Z) in directions d (…, 3)."""
    n = ball.shape[0]
    r2 = np.clip((1 - d[..., 2]) / 2, 0, 1)
    s = np.sqrt(np.maximum(1 - r2, 1e-12))
    u, v = d[..., 0] / (2 * s), d[..., 1] / (2 * s)
    col = np.clip(np.floor((u + 1) / 2 * n), 0, n - 1).astype(int)
    row = np.clip(np.floor((1 - v) / 2 * n), 0, n - 1).astype(int)
    return ball[row, col], np.sqrt(r2)


def _openexr_directions(h: int, w: int) -> np.ndarray:
    """OpenEXR's lat-long (as UsdLux DomeLight's docs quote it): pixel (0, 0) at latitude +π/2,
    longitude +π; (W−1, H−1) at −π/2, −π; longitude 0 → +Z, π/2 → +X; latitude ±π/2 → ±Y."""
    lon = np.pi - 2 * np.pi * np.arange(w) / (w - 1)
    lat = np.pi / 2 - np.pi * np.arange(h) / (h - 1)
    LON, LAT = np.meshgrid(lon, lat)
    return np.stack([np.cos(LAT) * np.sin(LON), np.sin(LAT), np.cos(LAT) * np.cos(LON)], -1)


def test_dome_is_the_probe_without_sun_in_usd_convention(stage, run_dir, usd_file):
    from iblkit.io import read_image
    prim = stage.GetPrimAtPath("/World/Lights/Environment")
    dome = UsdLux.DomeLight(prim)
    assert dome.GetTextureFormatAttr().Get() == "latlong"
    np.testing.assert_allclose(_emitted(prim), [1, 1, 1])
    tex = read_image(dome.GetTextureFileAttr().Get().resolvedPath)
    assert tex.shape[1] == 2 * tex.shape[0]
    ball = read_image(run_dir / "sun" / "probe_nosun.exr")
    d = _openexr_directions(*tex.shape[:2])
    ref, r = _ball_lookup(ball, d)
    keep = (r < 0.85) & (ref.sum(-1) > 0)

    def error(turn):
        looked, _ = _ball_lookup(ball, turn(d))
        a, b = tex[keep].sum(-1), looked[keep].sum(-1)
        return np.abs(a - b).mean() / b.mean()

    right = error(lambda v: v)
    wrong = {"turned 180° about +Y": error(lambda v: v * [-1, 1, -1]),
             "mirrored in x": error(lambda v: v * [-1, 1, 1]),
             "turned 90° about +Y": error(lambda v: v[..., [2, 1, 0]] * [-1, 1, 1]),
             "upside down": error(lambda v: v * [1, -1, 1])}
    print(f"dome vs ball: {right:.4f}; other conventions: {wrong}")
    assert right < 0.04
    # the check tells conventions apart: every other orientation is clearly worse
    assert all(w > 1.8 * right for w in wrong.values()), wrong


def test_area_lights_power_and_orientation(stage, area_lights):
    for spec in area_lights:
        prim = stage.GetPrimAtPath(f"/World/AreaLights/{spec['name']}")
        L = _emitted(prim)
        want_L = np.broadcast_to(np.asarray(spec["radiance"], float), 3) * spec.get("strength", 1.0)
        M = _world(prim)
        if spec["shape"] == "rectangle":
            r = UsdLux.RectLight(prim)
            area = r.GetWidthAttr().Get() * r.GetHeightAttr().Get()
            want_area = spec["size"][0] * spec["size"][1]
        elif spec["shape"] == "disk":
            area = math.pi * UsdLux.DiskLight(prim).GetRadiusAttr().Get() ** 2
            want_area = math.pi * spec["radius"] ** 2
        elif spec["shape"] == "sphere":
            area = 4 * math.pi * UsdLux.SphereLight(prim).GetRadiusAttr().Get() ** 2
            want_area = 4 * math.pi * spec["radius"] ** 2
            np.testing.assert_allclose(M[:3, 3], spec["center"], atol=1e-9)
        else:
            assert prim.HasAPI(UsdLux.MeshLightAPI)
            P = np.array(UsdGeom.Mesh(prim).GetPointsAttr().Get(), float)
            idx = np.array(UsdGeom.Mesh(prim).GetFaceVertexIndicesAttr().Get()).reshape(-1, 3)
            area = 0.5 * np.linalg.norm(np.cross(P[idx[:, 1]] - P[idx[:, 0]], P[idx[:, 2]] - P[idx[:, 0]]),
                                        axis=1).sum()
            V = np.asarray(spec["vertices"], float)
            want_area = np.linalg.norm(V[1] - V[0]) * np.linalg.norm(V[3] - V[0])
        np.testing.assert_allclose(math.pi * L * area, math.pi * want_L * want_area, rtol=1e-3)
        if spec["shape"] in ("rectangle", "disk"):
            # they emit along local −Z, which must be the scene's normal
            assert _angle_between(M[:3, :3] @ [0, 0, -1], spec["normal"]) < 1e-4
            np.testing.assert_allclose(M[:3, 3], spec["center"], atol=1e-9)


def test_plate_camera(stage, run_dir):
    cam_doc = json.loads((run_dir / "composite" / "composite.json").read_text())["camera"]
    prim = stage.GetPrimAtPath("/World/PlateCamera")
    cam = UsdGeom.Camera(prim)
    f, va, ha = (cam.GetFocalLengthAttr().Get(), cam.GetVerticalApertureAttr().Get(),
                 cam.GetHorizontalApertureAttr().Get())
    assert math.degrees(2 * math.atan(va / 2 / f)) == pytest.approx(cam_doc["vfov_deg"], rel=1e-5)
    assert ha / va == pytest.approx(cam_doc["width"] / cam_doc["height"], rel=1e-6)
    M = _world(prim)
    np.testing.assert_allclose(M[:3, 3], cam_doc["position"], atol=1e-9)
    look = np.asarray(cam_doc["look_at"]) - np.asarray(cam_doc["position"])
    assert _angle_between(M[:3, :3] @ [0, 0, -1], look) < 1e-4
    assert (M[:3, :3] @ [0, 1, 0]) @ cam_doc["up"] > 0.9
    rs = UsdRender.Settings(stage.GetPrimAtPath("/Render/Settings"))
    assert tuple(rs.GetResolutionAttr().Get()) == (cam_doc["width"], cam_doc["height"])


def test_objects_are_the_scene_meshes(stage, run_dir):
    for name in ("diffuse_sphere", "mirror_sphere"):
        obj = (run_dir / "shoot" / "objects" / f"{name}.obj").read_text().splitlines()
        V = np.array([[float(t) for t in ln.split()[1:4]] for ln in obj if ln.startswith("v ")])
        P = np.array(UsdGeom.Mesh(stage.GetPrimAtPath(f"/World/Scene/{name}")).GetPointsAttr().Get(), float)
        np.testing.assert_allclose(P.min(0), V.min(0), atol=1e-5)
        np.testing.assert_allclose(P.max(0), V.max(0), atol=1e-5)
        nf = sum(ln.startswith("f ") for ln in obj)
        assert len(UsdGeom.Mesh(stage.GetPrimAtPath(f"/World/Scene/{name}")).GetFaceVertexCountsAttr().Get()) >= nf


def test_local_ground_carries_the_albedo_by_projection(stage, run_dir):
    cam = json.loads((run_dir / "composite" / "composite.json").read_text())["camera"]
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Scene/LocalGround"))
    P = np.array(mesh.GetPointsAttr().Get(), float)
    st = np.array(UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st").Get(), float)
    assert abs(P[:, 1]).max() < 1e-3  # on the ground plane y = 0
    # project the vertices with a pinhole built here from composite.json
    p = np.asarray(cam["position"], float)
    z = p - cam["look_at"]
    z /= np.linalg.norm(z)
    x = np.cross(cam["up"], z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    q = (P - p) @ np.stack([x, y, z], 1)
    th = math.tan(math.radians(cam["vfov_deg"]) / 2)
    s = (q[:, 0] / -q[:, 2] / (th * cam["width"] / cam["height"]) + 1) / 2
    t = (q[:, 1] / -q[:, 2] / th + 1) / 2
    np.testing.assert_allclose(np.stack([s, t], 1), st, atol=1e-4)
