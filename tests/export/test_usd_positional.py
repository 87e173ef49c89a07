"""USD export of light with a position, read back with pxr: Fiat Lux lights (lights.json version 2), the
baked proxy as an emissive textured mesh, an ILF as its nearest-probe dome."""
import json
import math

import numpy as np
import pytest

from pxr import Usd, UsdGeom, UsdLux, UsdShade, UsdValidation



def _world(prim) -> np.ndarray:
    """Local-to-world 4×4 in column-vector form (USD stores the row-vector transpose)."""
    return np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode.Default()), float).T


def _emitted(prim) -> np.ndarray:
    """Radiance emitted by a UsdLux light: intensity × colour × 2^exposure (normalize must be off)."""
    api = UsdLux.LightAPI(prim)
    assert api.GetNormalizeAttr().Get() is False
    return api.GetIntensityAttr().Get() * np.array(api.GetColorAttr().Get(), float) * 2.0 ** api.GetExposureAttr().Get()


def _openexr_directions(h: int, w: int) -> np.ndarray:
    """OpenEXR's lat-long (UsdLux DomeLight's): pixel (0, 0) at latitude +π/2, longitude +π; longitude 0 → +Z,
    π/2 → +X; latitude ±π/2 → ±Y."""
    lon = np.pi - 2 * np.pi * np.arange(w) / (w - 1)
    lat = np.pi / 2 - np.pi * np.arange(h) / (h - 1)
    LON, LAT = np.meshgrid(lon, lat)
    return np.stack([np.cos(LAT) * np.sin(LON), np.sin(LAT), np.cos(LAT) * np.cos(LON)], -1)


def _stage(positional_usd, key, rig=None):
    st = Usd.Stage.Open(str(positional_usd[key][0]))
    if rig is not None:
        st.GetPrimAtPath("/World/Lights").GetVariantSets().GetVariantSet("lighting").SetVariantSelection(rig)
    return st


def _plane_area(P) -> float:
    """Area of a planar polygon: the 2-D shoelace formula in its best-fit plane (SVD)."""
    c = np.asarray(P, float) - np.mean(P, axis=0)
    e = np.linalg.svd(c)[2][:2]
    x, y = c @ e[0], c @ e[1]
    return 0.5 * abs(x @ np.roll(y, -1) - y @ np.roll(x, -1))


def _mesh(prim):
    m = UsdGeom.Mesh(prim)
    P = np.array(m.GetPointsAttr().Get(), float)
    F = np.array(m.GetFaceVertexIndicesAttr().Get()).reshape(-1, 3)
    assert set(m.GetFaceVertexCountsAttr().Get()) == {3}
    return P, F


def _tri_normals(P, F):
    return np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]]) / 2


@pytest.mark.parametrize("key", ["A", "B"])
def test_positional_stages_validate(positional_usd, key):
    st = _stage(positional_usd, key)
    ctx = UsdValidation.ValidationContext(UsdValidation.ValidationRegistry().GetOrLoadAllValidators())
    vset = st.GetPrimAtPath("/World/Lights").GetVariantSets().GetVariantSet("lighting")
    names = vset.GetVariantNames()
    assert names
    for name in names:
        vset.SetVariantSelection(name)
        assert [(e.GetName(), e.GetMessage()) for e in ctx.Validate(st)] == [], name
    info = st.GetRootLayer().customLayerData["iblkit"]
    assert "emissive" in info["positional"] and "nearest" in info["positional"]
    assert "emissive mesh" in st.GetRootLayer().documentation


def _check_light(st, spec):
    """One lights.json v2 light against its USD prim: place, size, emitting side and power Φ = π L A."""
    prim = st.GetPrimAtPath(f"/World/Lights/{spec['name']}")
    assert prim.IsValid(), spec["name"]
    L = _emitted(prim)
    np.testing.assert_allclose(L, spec["radiance"], rtol=1e-6)
    assert bool(prim.GetAttribute("iblkit:illum").Get()) == spec.get("illum", True)
    M = _world(prim)
    if spec["type"] == "sphere":
        assert prim.IsA(UsdLux.SphereLight)
        r = UsdLux.SphereLight(prim).GetRadiusAttr().Get()
        np.testing.assert_allclose(M[:3, 3], spec["center"], atol=1e-6)
        assert r == pytest.approx(spec["radius"], rel=1e-6)
        area, want = 4 * math.pi * r * r, 4 * math.pi * spec["radius"] ** 2
    else:
        V = np.asarray(spec["vertices"], float)
        newell = np.cross(V, np.roll(V, -1, axis=0)).sum(0)
        if prim.IsA(UsdLux.RectLight):
            rl = UsdLux.RectLight(prim)
            w, h = rl.GetWidthAttr().Get(), rl.GetHeightAttr().Get()
            corners = np.array([[sx * w / 2, sy * h / 2, 0, 1] for sx in (-1, 1) for sy in (-1, 1)]) @ M.T
            # the same four corners as the file's
            d = np.linalg.norm(corners[:, None, :3] - V[None], axis=2)
            assert d.min(axis=1).max() < 1e-5
            area = w * h
            # a RectLight emits along its local −Z: the side the polygon's winding says it lights
            emit = M[:3, :3] @ [0, 0, -1]
        else:
            assert prim.HasAPI(UsdLux.MeshLightAPI)
            P, F = _mesh(prim)
            np.testing.assert_allclose(P, V, atol=1e-5)
            nrm = _tri_normals(P, F)
            area = np.linalg.norm(nrm, axis=1).sum()
            emit = nrm.sum(0)
            # every triangle faces the lit side (no folded-back triangle: area = the polygon's)
            assert (nrm @ newell > 0).all()
        assert emit @ newell > 0.9999 * np.linalg.norm(emit) * np.linalg.norm(newell)
        want = _plane_area(V)
    np.testing.assert_allclose(math.pi * L * area, math.pi * np.asarray(spec["radiance"]) * want, rtol=1e-3)


def test_synthetic_positional_lights(positional_usd, positional_inputs):
    POSITIONAL = positional_inputs["lights"]
    st = _stage(positional_usd, "B", "rig")
    kinds = {s["name"]: st.GetPrimAtPath(f"/World/Lights/{s['name']}") for s in POSITIONAL}
    assert kinds["window"].IsA(UsdLux.RectLight) and kinds["ell"].HasAPI(UsdLux.MeshLightAPI)
    for spec in POSITIONAL:
        _check_light(st, spec)
    # the L-shaped hexagon: 2 × 2 m less a 1 × 1 m corner, by hand
    P, F = _mesh(kinds["ell"])
    assert np.linalg.norm(_tri_normals(P, F), axis=1).sum() == pytest.approx(3.0, rel=1e-6)
    info = {i["prim"]: i for i in positional_usd["B"][1]["positional_lights"]}
    assert info["/World/Lights/window"]["power"] == pytest.approx((math.pi * 1.2 * 0.8 * np.array([30, 28, 25])).tolist(),
                                                                  rel=1e-6)


def test_fiat_lux_lights(positional_usd, positional_dirs):
    doc = json.loads((positional_dirs[0] / "fiatlux" / "lights.json").read_text())
    assert doc["format"] == "iblkit-lights/2" and doc["lights"]
    st = _stage(positional_usd, "A", "fiatlux")
    for spec in doc["lights"]:
        _check_light(st, spec)
    # the rig holds the rest of the room as the proxy baked without the lights' pixels
    assert st.GetPrimAtPath("/World/Lights/Proxy").IsValid()


def _trace(P, F, o, d):
    """First hits of rays o + t d against triangles (numpy Möller–Trumbore) → (triangle, b1, b2)."""
    e1, e2 = P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]]
    best = np.full(len(d), np.inf)
    tri = np.full(len(d), -1)
    B1, B2 = np.zeros(len(d)), np.zeros(len(d))
    for k in range(len(F)):
        p = np.cross(d, e2[k])
        det = p @ e1[k]
        with np.errstate(divide="ignore", invalid="ignore"):
            s = o - P[F[k, 0]]
            u = (p @ s) / det
            q = np.cross(s, e1[k])
            v = (d @ q) / det
            t = (q @ e2[k]) / det
        hit = (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-6) & (t < best)
        best[hit], tri[hit], B1[hit], B2[hit] = t[hit], k, u[hit], v[hit]
    return tri, B1, B2


def test_proxy_is_an_emissive_textured_mesh_of_the_bake(positional_usd, positional_dirs):
    """The exported proxy, traced here from the Fiat Lux stage's viewpoint through its USD triangles and st,
    shows the radiance the stage's own panorama of the bake (proxy_radiance.exr) shows."""
    from iblkit.io import read_image
    from iblkit.probe import directions
    st = _stage(positional_usd, "A", "proxy")
    prim = st.GetPrimAtPath("/World/Lights/Proxy")
    assert "emissive mesh" in prim.GetDocumentation()
    P, F = _mesh(prim)
    uv = np.array(UsdGeom.PrimvarsAPI(prim).GetPrimvar("st").Get(), float).reshape(-1, 3, 2)
    assert UsdGeom.PrimvarsAPI(prim).GetPrimvar("st").GetInterpolation() == UsdGeom.Tokens.faceVarying
    mat = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()[0]
    surf = UsdShade.Shader(mat.GetSurfaceOutput().GetConnectedSources()[0][0].source.GetPrim())
    src = surf.GetInput("emissiveColor").GetConnectedSources()[0][0].source
    tex_path = UsdShade.Shader(src.GetPrim()).GetInput("file").Get().resolvedPath
    np.testing.assert_allclose(surf.GetInput("diffuseColor").Get(), [0, 0, 0])
    tex = read_image(tex_path)
    rep = json.loads((positional_dirs[0] / "fiatlux" / "sources.json").read_text())
    pano = read_image(positional_dirs[0] / "fiatlux" / rep["coverage"]["radiance_file"])
    H = pano.shape[0]
    d, _ = directions("latlong", H, 2 * H)
    d = d.reshape(-1, 3)
    tri, b1, b2 = _trace(P, F, np.asarray(rep["coverage"]["viewpoint"], float), d)
    assert (tri >= 0).all()
    s = uv[tri, 0] * (1 - b1 - b2)[:, None] + uv[tri, 1] * b1[:, None] + uv[tri, 2] * b2[:, None]
    h, w = tex.shape[:2]
    col = np.clip(np.floor(s[:, 0] * w), 0, w - 1).astype(int)
    row = np.clip(np.floor((1 - s[:, 1]) * h), 0, h - 1).astype(int)     # USD: t up, row 0 at t = 1
    got, want = tex[row, col], pano.reshape(-1, 3)
    close = np.all(np.abs(got - want) <= 1e-4 * np.maximum(np.abs(want), 1e-3), axis=1)
    assert close.mean() > 0.99          # a few rays land on a cell boundary and take its neighbour
    # the full bake holds the sources too: more power than the one beside the positional lights
    pw = positional_usd["A"][1]["proxy"]
    assert np.all(np.asarray(pw["proxy"]["power"]) > np.asarray(pw["fiatlux"]["power"]))
    assert any("emissive textured mesh" in w for w in positional_usd["A"][1]["notes"])


def test_ilf_is_its_nearest_probe_as_a_dome_with_a_warning(positional_usd, positional_inputs):
    ilf_sky, ilf_scale = positional_inputs["sky"], positional_inputs["scale"]
    from iblkit.io import read_image
    path, summary = positional_usd["B"]
    st = _stage(positional_usd, "B", "ilf_nearest_probe")
    prim = st.GetPrimAtPath("/World/Lights/Environment")
    assert prim.IsA(UsdLux.DomeLight) and prim.GetDocumentation().startswith("WARNING")
    assert any("no UsdLux equivalent" in w and "(1, 1)" in w for w in summary["warnings"])
    # the grid is 3 × 3 about (0, 0.8, 0): the probe nearest its centre is the middle one
    assert summary["ilf"]["probe"] == [1, 1]
    np.testing.assert_allclose(summary["ilf"]["position"], [0.0, 0.8, 0.0], atol=1e-9)
    tex = read_image(UsdLux.DomeLight(prim).GetTextureFileAttr().Get().resolvedPath)
    d = _openexr_directions(*tex.shape[:2])
    up = d[..., 1] > 0.15                               # inside the probe's hemisphere, off its rim
    want = ilf_scale(1, 1) * ilf_sky(d)[up]
    rel = np.abs(tex[up] - want) / want
    assert np.median(rel) < 0.01 and np.percentile(rel, 95) < 0.05
    assert tex[d[..., 1] < -0.15].max() == 0           # below the plane: no data, black


def test_export_cli_warns_about_the_ilf(positional_dirs, tmp_path, capsys):
    from iblkit.cli import main
    out = tmp_path / "b.usda"
    assert main(["export", str(positional_dirs[1]), "--usd", str(out)]) == 0
    io = capsys.readouterr()
    assert "ilf_nearest_probe" in io.out and "no UsdLux equivalent" in io.err
    assert main(["export", str(positional_dirs[1]), "--usd", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc["rigs"]) == {"rig", "ilf_nearest_probe"}
    assert sum("no UsdLux equivalent" in w for w in doc["warnings"]) == 1
