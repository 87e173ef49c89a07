"""Issue 4, bullet by bullet: materials against analytic or published values, shapes and
transforms, environment conventions by their defining formulas, area lights, time budgets,
lights.json of any solid angle, and bad input through the CLI."""
from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from iblkit.errors import IblkitError
from iblkit.render import load_scene, render

SUN_DIAM = 0.53
SUN_OMEGA = 2 * math.pi * 2 * math.sin(math.radians(SUN_DIAM / 4)) ** 2


def _ortho_ball(material, env=1.0, n=16, spp=64, max_depth=-1):
    return {"camera": {"position": [0, 0, 10], "look_at": [0, 0, 0], "projection": "orthographic",
                       "ortho_height": 2.2, "width": n, "height": n},
            "environment": {"constant": env},
            "objects": [{"name": "ball", "sphere": {"center": [0, 0, 0], "radius": 1.0}, "material": material}],
            "render": {"spp": spp, "max_depth": max_depth, "seed": 3}}


def _fresnel_dielectric(cos_i, n):
    """Unpolarised Fresnel reflectance from air into index n (Born & Wolf)."""
    sin_t = math.sqrt(max(0.0, 1 - cos_i ** 2)) / n
    cos_t = math.sqrt(1 - sin_t ** 2)
    rs = (cos_i - n * cos_t) / (cos_i + n * cos_t)
    rp = (n * cos_i - cos_t) / (n * cos_i + cos_t)
    return 0.5 * (rs * rs + rp * rp)


# ------------------------------------------------------------------------------ materials

def test_smooth_conductor_and_mirror_reflect_reflectivity_times_environment():
    for m, k in (({"type": "mirror", "reflectivity": [0.9, 0.5, 0.2]}, [0.9, 0.5, 0.2]),
                 ({"type": "conductor", "reflectivity": 0.6}, [0.6] * 3)):
        img = render(_ortho_ball(m, env=2.0), spp=4, aovs=()).image
        np.testing.assert_allclose(img[5:11, 5:11], np.broadcast_to(2.0 * np.array(k), (6, 6, 3)), rtol=1e-5)


def test_named_metals_at_normal_incidence_match_published_reflectance():
    # R = ((n−1)² + k²)/((n+1)² + k²) with Johnson & Christy (1972) n, k at 650 / 550 / 450 nm:
    # gold (0.166, 3.15) (0.43, 2.455) (1.38, 1.92); silver (0.14, 4.15) (0.12, 3.34) (0.13, 2.6)
    def R(n, k):
        return ((n - 1) ** 2 + k * k) / ((n + 1) ** 2 + k * k)
    ref = {"gold": [R(0.166, 3.15), R(0.43, 2.455), R(1.38, 1.92)],
           "silver": [R(0.14, 4.15), R(0.12, 3.34), R(0.13, 2.6)]}
    for metal, want in ref.items():
        img = render(_ortho_ball({"type": "conductor", "metal": metal}), spp=4, aovs=()).image
        centre = img[7:9, 7:9].reshape(-1, 3).mean(0)          # normals within 6° of the view
        # Mitsuba's RGB variants apply Fresnel to RGB-averaged n, k (not the mean of spectral R):
        # 0.09 off at most in the blue of gold; a wrong metal is off by 0.3 or more
        np.testing.assert_allclose(centre, want, atol=0.1, err_msg=metal)
    gold = render(_ortho_ball({"type": "conductor", "metal": "Au"}), spp=4, aovs=()).image[8, 8]
    assert gold[0] > gold[1] > 1.5 * gold[2]                      # yellow, by symbol too


def test_glass_and_rough_dielectric_conserve_energy_in_a_furnace():
    # lossless interfaces in a uniform environment: everything that enters leaves again
    img = render(_ortho_ball({"type": "glass", "ior": 1.5}, env=0.7), spp=64, aovs=()).image
    np.testing.assert_allclose(img[3:13, 3:13], 0.7, rtol=2e-3)
    rough = render(_ortho_ball({"type": "dielectric", "ior": 1.33, "roughness": 0.1}, env=0.7), spp=256,
                   aovs=()).image[5:11, 5:11].mean()
    assert abs(rough / 0.7 - 1) < 0.03                            # GGX single-scattering loss only


@pytest.mark.parametrize("material,F0", [({"type": "conductor", "reflectivity": 1.0, "roughness": 0.2}, 1.0),
                                         ({"type": "dielectric", "ior": 1.5, "roughness": 0.2}, 0.04)])
def test_rough_lobes_spread_the_sun_like_ggx(material, F0):
    # camera and sun both along the normal of a rough plane: L = F(0)·E·D(n)/4 with the GGX
    # D(n) = 1/(π α²) (Walter et al. 2007; G ≈ 1 at normal incidence), E = L_sun·Ω
    alpha, Ls = material["roughness"], 1.0e4
    sc = {"camera": {"position": [0, 0, 2], "look_at": [0, 0, 0], "projection": "orthographic",
                     "ortho_height": 0.01, "width": 2, "height": 2},
          "sun": {"direction": [0, 0, 1], "diameter_deg": SUN_DIAM, "radiance": Ls},
          "objects": [{"name": "p", "rectangle": {"center": [0, 0, 0], "normal": [0, 0, 1], "size": [40, 40]},
                       "material": material}],
          "render": {"max_depth": 2}}
    img = render(sc, spp=1024, aovs=()).image.mean()
    want = F0 * Ls * SUN_OMEGA / (4 * math.pi * alpha ** 2)
    assert abs(img / want - 1) < 0.03, (img, want)


@pytest.mark.parametrize("rough", [0.0, 0.05])
def test_plastic_shows_the_sun_with_fresnel_weight(rough):
    # a plastic plane seen at 45° along the sun's mirror direction: the disk appears with
    # F(45°, n = 1.49) × L_sun (black diffuse part: every sample takes the specular lobe)
    d = np.array([0.0, math.sqrt(0.5), math.sqrt(0.5)])
    sc = {"camera": {"position": [0, 3 * d[1], -3 * d[2]], "look_at": [0, 0, 0], "vfov_deg": 0.05,
                     "width": 2, "height": 2},
          "sun": {"direction": d.tolist(), "diameter_deg": SUN_DIAM, "radiance": 1e4},
          "objects": [{"name": "p", "rectangle": {"center": [0, 0, 0], "normal": [0, 1, 0], "size": [20, 20]},
                       "material": {"type": "plastic", "reflectance": 0.0, "roughness": rough}}],
          "render": {"max_depth": 3}}
    img = render(sc, spp=64, aovs=()).image.mean()
    smooth = _fresnel_dielectric(math.sqrt(0.5), 1.49) * 1e4
    if rough == 0.0:
        assert abs(img / smooth - 1) < 2e-3, (img, smooth)
    else:                                          # a rough lobe spreads the disk: far dimmer peak
        assert img < 0.2 * smooth


def test_bilinear_texture_interpolates_between_texel_centres():
    tex = np.array([[[0.2] * 3, [0.8] * 3]], np.float32)           # 1×2 texels, linear
    quad = {"vertices": np.array([[-1, 0, -1], [1, 0, -1], [1, 0, 1], [-1, 0, 1]], np.float32),
            "faces": np.array([[0, 2, 1], [0, 3, 2]], np.uint32),
            "uv": np.array([[0, 1], [1, 1], [1, 0], [0, 0]], np.float32)}
    sc = {"camera": {"position": [0, 5, 0], "look_at": [0, 0, 0], "up": [0, 0, -1], "projection": "orthographic",
                     "ortho_height": 2.0, "width": 8, "height": 1},
          "environment": {"constant": 1.0}, "objects": [{"name": "q", "mesh": quad, "material": {
              "type": "diffuse", "texture": tex, "texture_encoding": "linear", "texture_filter": "bilinear"}}]}
    sc["camera"]["ortho_height"] = 0.25                            # 8×1 pixels over x ∈ [−1, 1]
    alb = render(sc, spp=256, aovs=("albedo",)).aovs["albedo"][0, :, 0]
    u = (np.arange(8) + 0.5) / 8
    want = np.interp(u, [0.25, 0.75], [0.2, 0.8])                  # clamp outside the centres
    np.testing.assert_allclose(alb, want, atol=0.01)
    nearest = render({**sc, "objects": [{**sc["objects"][0], "material": {**sc["objects"][0]["material"],
                                                                          "texture_filter": "nearest"}}]},
                     spp=16, aovs=("albedo",)).aovs["albedo"][0, :, 0]
    np.testing.assert_allclose(nearest, np.where(u < 0.5, 0.2, 0.8), atol=1e-6)


def test_texture_file_encoding_linear_srgb_and_auto(tmp_path):
    import OpenImageIO as oiio
    out = oiio.ImageOutput.create(str(tmp_path / "t.png"))
    out.open(str(tmp_path / "t.png"), oiio.ImageSpec(2, 2, 3, oiio.UINT8))
    out.write_image(np.full((2, 2, 3), 128, np.uint8))
    out.close()
    sc = {"camera": {"position": [0, 5, 0], "look_at": [0, 0, 0], "up": [0, 0, -1], "projection": "orthographic",
                     "ortho_height": 1.0, "width": 2, "height": 2}, "_base_dir": str(tmp_path),
          "objects": [{"name": "q", "rectangle": {"center": [0, 0, 0], "normal": [0, 1, 0], "size": [4, 4]},
                       "material": {"type": "diffuse", "texture": "t.png"}}]}
    got = {}
    for enc in ("linear", "srgb", "auto"):
        sc["objects"][0]["material"]["texture_encoding"] = enc
        got[enc] = render(sc, spp=1, aovs=("albedo",)).aovs["albedo"].mean()
    v = 128 / 255
    np.testing.assert_allclose(got["linear"], v, rtol=1e-5)
    np.testing.assert_allclose(got["srgb"], ((v + 0.055) / 1.055) ** 2.4, rtol=1e-5)
    assert got["auto"] == got["srgb"]                              # 8-bit files are sRGB unless told


# ------------------------------------------------------------------------- shapes, transforms

def _top(objects, n=32, h=4.0):
    return {"camera": {"position": [0, 5, 0], "look_at": [0, 0, 0], "up": [0, 0, -1], "projection": "orthographic",
                       "ortho_height": h, "width": n, "height": n},
            "environment": {"constant": 1.0}, "objects": objects}


def _area_centroid(mask, n=32, h=4.0):
    """Area (m²) and world (x, z) centroid of a top-view mask (image right = +x, image up = −z)."""
    px = h / n
    rr, cc = np.mgrid[:n, :n]
    x, z = (cc + 0.5) * px - h / 2, (rr + 0.5) * px - h / 2
    a = mask.sum()
    return a * px * px, (x * mask).sum() / a, (z * mask).sum() / a


def test_rectangle_polygon_sphere_and_transforms_land_where_specified():
    quad = {"vertices": np.array([[-0.25, 0, -0.25], [0.25, 0, -0.25], [0.25, 0, 0.25], [-0.25, 0, 0.25]],
                                 np.float32), "faces": np.array([[0, 2, 1], [0, 3, 2]], np.uint32)}
    objs = [{"name": "rect", "rectangle": {"center": [-1.0, 0, -1.0], "normal": [0, 1, 0], "size": [0.8, 0.4]}},
            {"name": "tri", "polygon": [[0.5, 0, 0.5], [1.5, 0, 0.5], [0.5, 0, 1.5]]},
            {"name": "moved", "mesh": quad,
             "transform": {"translate": [0.9, 0, -0.9], "rotate_deg": [0, 45, 0], "scale": 2.0}},
            {"name": "ball", "sphere": {"center": [-1.0, 0, 1.0], "radius": 0.4}},
            {"name": "edge_on", "mesh": quad, "transform": {"rotate_deg": [90, 0, 0]}}]
    m = render(_top(objs), spp=64, aovs=("mask",)).aovs
    for name, area, cx, cz in (("rect", 0.32, -1.0, -1.0), ("tri", 0.5, 0.5 + 1 / 3, 0.5 + 1 / 3),
                               ("moved", 1.0, 0.9, -0.9), ("ball", math.pi * 0.16, -1.0, 1.0)):
        a, x, z = _area_centroid(m[f"mask.{name}"])
        assert abs(a / area - 1) < 0.04, (name, a, area)
        assert abs(x - cx) < 0.02 and abs(z - cz) < 0.02, (name, x, z)
    assert m["mask.edge_on"].sum() < 1.0                          # rotated 90° about X: seen edge-on
    # a rectangle is oriented as its size says (0.8 along x, 0.4 along z)
    rect = m["mask.rect"] > 0.5
    cols, rows = np.any(rect, axis=0).sum(), np.any(rect, axis=1).sum()
    assert cols > rows


def test_ply_mesh_file_renders_like_the_same_arrays(tmp_path):
    V = np.array([[-0.5, 0, -0.5], [0.5, 0, -0.5], [0.5, 0, 0.5], [-0.5, 0, 0.5]], np.float32)
    F = np.array([[0, 2, 1], [0, 3, 2]])
    ply = ["ply", "format ascii 1.0", "element vertex 4", "property float x", "property float y", "property float z",
           "element face 2", "property list uchar int vertex_indices", "end_header"]
    ply += [" ".join(map(str, v)) for v in V] + ["3 " + " ".join(map(str, f)) for f in F]
    (tmp_path / "q.ply").write_text("\n".join(ply) + "\n")
    t = {"translate": [0.3, 0, 0.2], "rotate_deg": [0, 30, 0]}
    a = render(_top([{"name": "q", "mesh": str(tmp_path / "q.ply"), "transform": t}]), spp=16,
               aovs=("mask", "depth", "normal")).aovs
    b = render(_top([{"name": "q", "mesh": {"vertices": V, "faces": F.astype(np.uint32)}, "transform": t}]),
               spp=16, aovs=("mask", "depth", "normal")).aovs
    assert a["mask.q"].sum() > 50
    for k in ("mask.q", "depth", "normal"):
        np.testing.assert_allclose(a[k], b[k], atol=1e-5)


# ------------------------------------------------------------------------------ area lights

#: an L-shaped (non-convex) outline, x–z in metres, listed from a corner that cannot see every
#: other corner: a fan from point 0 would fold back over the notch and count part of it twice
L_OUTLINE = [[1.0, 0.0], [0.0, 0.0], [0.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]]


@pytest.mark.parametrize("shape", ["disk", "sphere", "rectangle", "polygon"])
def test_area_lights_give_the_analytic_irradiance_and_illum_hides_them(shape):
    # a white Lambertian plane under a light of radiance L, point below its centre:
    # disk (radius R at height h, facing down) E = πL R²/(h² + R²); sphere (radius R, centre at
    # height D) E = πL R²/D²; square (side 2a at height h) E = 4L·atan(a²/(h√(2a²+h²)))·... (Lambert's
    # polygon formula, evaluated below). The camera looks from above through the illum light.
    L, h, R = 3.0, 1.0, 0.5
    light = {"shape": shape, "radiance": L, "illum": True}
    if shape == "disk":
        light.update(center=[0, h, 0], normal=[0, -1, 0], radius=R)
        E = math.pi * L * R * R / (h * h + R * R)
    elif shape == "sphere":
        light.update(center=[0, h, 0], radius=R)
        E = math.pi * L * R * R / (h * h)
    elif shape == "rectangle":
        light.update(center=[0, h, 0], normal=[0, -1, 0], size=[2 * R, 2 * R])
        E = _square_irradiance(L, R, h)
    else:
        P = np.array([[x * R + 0.1, h, z * R - 0.05] for x, z in L_OUTLINE])
        if np.cross(P, np.roll(P, -1, axis=0)).sum(axis=0)[1] > 0:
            P = P[::-1].copy()                      # wound to face down (−Y), towards the plane
        light.update(vertices=P.tolist())
        E = _polygon_irradiance(L, P)
    sc = {"camera": {"position": [0, 3, 0], "look_at": [0, 0, 0], "up": [0, 0, -1], "projection": "orthographic",
                     "ortho_height": 0.02, "width": 2, "height": 2},
          "area_lights": [light],
          "objects": [{"name": "g", "rectangle": {"center": [0, 0, 0], "normal": [0, 1, 0], "size": [50, 50]},
                       "material": {"type": "diffuse", "reflectance": 1.0}}],
          "render": {"max_depth": 2}}
    img = render(sc, spp=2048, aovs=()).image.mean()
    assert abs(img / (E / math.pi) - 1) < 0.02, (shape, img, E / math.pi)


def _polygon_irradiance(L, P):
    """Irradiance at the origin of a plane facing +Y from a planar polygon (K, 3) of radiance L above
    it, any outline: Lambert's boundary integral E = L/2 |Σ_edges γ_i (ŷ · (r_i × r_{i+1})/|…|)|."""
    E = 0.0
    for i in range(len(P)):
        p, q = P[i] / np.linalg.norm(P[i]), P[(i + 1) % len(P)] / np.linalg.norm(P[(i + 1) % len(P)])
        c = np.cross(p, q)
        E += math.acos(np.clip(p @ q, -1, 1)) * c[1] / np.linalg.norm(c)
    return 0.5 * L * abs(E)


def _square_irradiance(L, a, h):
    """Irradiance below the centre of a square (side 2a, height h): Lambert's polygon formula
    E = L/2 Σ_edges γ_i (n · (r_i × r_{i+1})/|…|)."""
    P = np.array([[-a, h, -a], [a, h, -a], [a, h, a], [-a, h, a]], float)
    E = 0.0
    for i in range(4):
        p, q = P[i] / np.linalg.norm(P[i]), P[(i + 1) % 4] / np.linalg.norm(P[(i + 1) % 4])
        c = np.cross(p, q)
        E += math.acos(np.clip(p @ q, -1, 1)) * abs(c[1]) / np.linalg.norm(c)
    return 0.5 * L * E


# ------------------------------------------------------------------- environment conventions

def _pbrt_sphere_to_square(w):
    """pbrt-v4 EqualAreaSphereToSquare (exact arctangent), w in pbrt's light frame."""
    x, y, z = np.abs(w[:, 0]), np.abs(w[:, 1]), np.abs(w[:, 2])
    r = np.sqrt(np.maximum(1 - z, 0))
    a, b = np.maximum(x, y), np.minimum(x, y)
    b = np.where(a == 0, 0, b / np.where(a == 0, 1, a))
    phi = np.arctan(b) * 2 / np.pi
    phi = np.where(x < y, 1 - phi, phi)
    v = phi * r
    u = r - v
    neg = w[:, 2] < 0
    u, v = np.where(neg, 1 - v, u), np.where(neg, 1 - u, v)
    u, v = np.copysign(u, w[:, 0]), np.copysign(v, w[:, 1])
    return 0.5 * (u + 1), 0.5 * (v + 1)


def _expected_pixel(mapping, d, h, w):
    """(column, row) of direction d in each convention, from its published definition."""
    x, y, z = d[:, 0], d[:, 1], d[:, 2]
    th = np.arccos(np.clip(y, -1, 1))
    if mapping == "iblkit":        # centre = −Z, s = ¾ → +X, row 0 = +Y (iblkit.probe.latlong)
        s = (0.5 + np.arctan2(x, -z) / (2 * np.pi)) % 1.0
        return s * w - 0.5, th / np.pi * h - 0.5
    if mapping == "blender":       # render-xcheck README: u = atan2(−z, −x)/2π
        u = (np.arctan2(-z, -x) / (2 * np.pi)) % 1.0
        return u * w - 0.5, th / np.pi * h - 0.5
    if mapping == "mitsuba":       # Mitsuba 3 envmap: u = atan2(x, −z)/2π, rows on the poles
        u = (np.arctan2(x, -z) / (2 * np.pi)) % 1.0
        return u * w - 0.5, th / np.pi * (h - 1)
    if mapping == "openexr":       # ImfEnvmap LatLong: lon = −2π(px/(W−1) − ½), lat = −π(py/(H−1) − ½)
        lon, lat = np.arctan2(x, z), np.arcsin(np.clip(y, -1, 1))
        return (w - 1) * (0.5 - lon / (2 * np.pi)), (h - 1) * (0.5 - lat / np.pi)
    if mapping == "mirrorball":    # team brief: D = (2u√(1−r²), 2v√(1−r²), 1−2r²), seen along −Z
        nrm = d + np.array([0.0, 0.0, 1.0])
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        u, v = nrm[:, 0], nrm[:, 1]
        ok = u * u + v * v < 0.8                  # away from the rim (−Z, singular)
        return np.where(ok, (u + 1) * w / 2 - 0.5, -9), (1 - v) * h / 2 - 0.5
    if mapping == "pbrt":          # pbrt-v4 equal-area square; light frame w = (x, −z, y) (+Y up → +z)
        u, v = _pbrt_sphere_to_square(np.stack([x, -z, y], -1))
        return u * w - 0.5, v * h - 0.5
    raise AssertionError(mapping)


@pytest.mark.parametrize("mapping", ["iblkit", "blender", "mitsuba", "openexr", "pbrt", "mirrorball"])
def test_environment_mappings_follow_their_definitions(mapping):
    # a map whose texels hold their own (column, row): the renderer's environment, seen along d,
    # must give the pixel position the convention's definition assigns to d (bilinear of a
    # linear function is exact), for a yaw and a matrix rotation too
    from iblkit._mitsuba import mitsuba
    from iblkit.render.build import build_mitsuba_scene
    from iblkit.probe import as_rotation as rotation_matrix
    mi = mitsuba()
    import drjit as dr
    h, w = (64, 64) if mapping in ("pbrt", "mirrorball") else (32, 64)
    rr, cc = np.mgrid[:h, :w].astype(np.float32)
    env = np.stack([cc, rr, np.ones_like(cc)], -1)
    rng = np.random.default_rng(5)
    dw = rng.normal(size=(3000, 3))
    dw /= np.linalg.norm(dw, axis=1, keepdims=True)
    Rm = rotation_matrix([30.0, 20.0, -10.0])
    for rot, R in ((0.0, np.eye(3)), (90.0, rotation_matrix(90.0)), (Rm.tolist(), Rm)):
        sc = load_scene({"camera": {"position": [0, 0, 0], "look_at": [0, 0, -1], "width": 2, "height": 2},
                         "environment": {"file": env, "mapping": mapping, "rotation_deg": rot,
                                         **({"resolution": 1024} if mapping in ("pbrt", "mirrorball")
                                            else {})}})
        em = build_mitsuba_scene(sc)[0].environment()
        si = dr.zeros(mi.SurfaceInteraction3f, len(dw))
        si.wi = mi.Vector3f(*(-dw.T))
        got = np.array(em.eval(si)).T
        dp = dw @ R                                   # probe-frame direction: world d = R · d_probe
        col, row = _expected_pixel(mapping, dp, h, w)
        ok = (col > 1) & (col < w - 2) & (row > 1) & (row < h - 2)      # away from seams, poles, folds
        assert ok.sum() > 1000
        err = np.hypot(got[ok, 0] - col[ok], got[ok, 1] - row[ok])
        assert np.median(err) < 0.02 and np.percentile(err, 99) < 0.3, (mapping, rot, np.median(err), err.max())
    if mapping == "iblkit":                           # the yaw's sense: −Z swings to −X
        np.testing.assert_allclose(rotation_matrix(90.0) @ [0, 0, -1], [-1, 0, 0], atol=1e-12)


def test_environment_format_is_detected_from_the_file(shared_data, require_data):
    # no 'mapping': OpenEXR's envmap tag says cube / latlong (ImfEnvmap); the Stage pair must
    # light a mirror ball alike, and reading the lat-long as iblkit's (180° off) must not
    real = shared_data / "real"
    require_data(real / "openexr_StageEnvCube.exr", "the OpenEXR Stage maps")

    def ball(f, **env):
        return render({"camera": {"position": [0, 0, 10], "look_at": [0, 0, 0], "projection": "orthographic",
                                  "ortho_height": 2.0, "width": 16, "height": 16},
                       "environment": {"file": str(f), **env},
                       "objects": [{"name": "b", "sphere": {"radius": 1.0}, "material": {"type": "mirror"}}],
                       "render": {"max_depth": 3}}, spp=8, aovs=("mask",))
    cube = ball(real / "openexr_StageEnvCube.exr")
    on = cube.aovs["mask.b"] > 0.999
    for env, lo, hi in (({}, 0.0, 0.02), ({"mapping": "iblkit"}, 0.3, np.inf)):
        ll = ball(real / "openexr_StageEnvLatLong.exr", **env).image
        err = np.median(np.abs(ll[on].mean(-1) / cube.image[on].mean(-1) - 1))
        assert lo <= err < hi, (env, err)


# -------------------------------------------------------------------------- lights.json

@pytest.mark.parametrize("count", [1, 2])
def test_lights_json_regions_up_to_the_whole_sphere(tmp_path, count):
    # median cut of a uniform map: N = 1 is one light of Ω = 4π, N = 2 two hemispheres of 2π.
    # Each light is a uniform cone of its region's solid angle, so both cover the sphere exactly
    # and a white diffuse ball must see the map's radiance (the furnace) from the lights alone.
    import iblkit.lights as lights
    env = np.full((32, 64, 3), 0.8, np.float32)
    ls = lights.median_cut_Debevec2005(env, count)
    lights.export_lights(tmp_path, ls, source_image=tmp_path / "probe.exr")
    doc = json.loads((tmp_path / "lights.json").read_text())
    assert abs(sum(x["solid_angle"] for x in doc["lights"]) - 4 * math.pi) < 1e-6
    sc = _ortho_ball({"type": "diffuse", "reflectance": 1.0}, spp=256)
    del sc["environment"]
    sc["lights"] = str(tmp_path / "lights.json")
    img = render(sc, aovs=()).image
    np.testing.assert_allclose(img[4:12, 4:12].mean(), 0.8, rtol=5e-3)


def test_lights_json_bad_solid_angle_is_an_error(tmp_path):
    doc = {"format": "iblkit-lights/1", "lights": [{"direction": [0, 1, 0], "solid_angle": 13.0, "radiance": 1}]}
    (tmp_path / "lights.json").write_text(json.dumps(doc))
    with pytest.raises(IblkitError) as e:
        load_scene({"camera": {"position": [0, 0, 1], "look_at": [0, 0, 0], "width": 2, "height": 2},
                    "lights": str(tmp_path / "lights.json")})
    assert "lights[0].solid_angle" in str(e.value) and "lights.json" in str(e.value)


# --------------------------------------------------------------------------- time budget

def test_time_budget_run_is_the_fixed_run_of_the_samples_it_took():
    sc = _ortho_ball({"type": "diffuse", "reflectance": 0.5}, n=64, spp=None)
    sc["render"].pop("spp")
    sc["render"]["pass_spp"] = 4
    sc["environment"] = {"file": np.random.default_rng(1).random((16, 32, 3)).astype(np.float32)}
    res = render(sc, time_budget=1.0, aovs=())     # (no timing assertion: shared machine)
    assert res.passes >= 1 and 1 <= res.spp < 2 ** 20
    again = render(sc, spp=res.spp, aovs=())
    assert np.array_equal(res.image, again.image)


# ------------------------------------------------------------------------ bad input (CLI)

def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "iblkit.cli", *map(str, args)], check=False,
                          capture_output=True, text=True, cwd=cwd)


BAD_MESHES = {
    "nan.ply": ("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n"),
    "badidx.obj": "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n",
    "nan.obj": "v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n",
    "empty.obj": "v 0 0 0\nv 1 0 0\nv 0 1 0\n",
}


@pytest.mark.parametrize("mesh", sorted(BAD_MESHES))
def test_cli_bad_mesh_names_key_and_file_and_writes_nothing(tmp_path, mesh):
    (tmp_path / mesh).write_text(BAD_MESHES[mesh])
    scene = {"camera": {"position": [0, 1, 3], "look_at": [0, 0, 0], "width": 4, "height": 4},
             "objects": [{"name": "s", "sphere": {"radius": 0.5}}, {"mesh": mesh}]}
    (tmp_path / "scene.json").write_text(json.dumps(scene))
    r = _cli("render", "scene.json", "--out", "o.exr", cwd=tmp_path)
    assert r.returncode != 0 and not (tmp_path / "o.exr").exists()
    assert "Traceback" not in r.stderr
    assert "objects[1].mesh" in r.stderr and mesh in r.stderr and "scene.json" in r.stderr, r.stderr


def test_cli_bad_texture_names_key_and_scene(tmp_path):
    (tmp_path / "t.png").write_text("not a png")
    scene = {"camera": {"position": [0, 1, 3], "look_at": [0, 0, 0], "width": 4, "height": 4},
             "objects": [{"name": "s", "sphere": {"radius": 0.5}, "material": {"type": "diffuse", "texture": "t.png"}}]}
    (tmp_path / "scene.json").write_text(json.dumps(scene))
    r = _cli("render", "scene.json", "--out", "o.exr", cwd=tmp_path)
    assert r.returncode != 0 and not (tmp_path / "o.exr").exists() and "Traceback" not in r.stderr
    assert "objects[0].material.texture" in r.stderr and "t.png" in r.stderr and "scene.json" in r.stderr


@pytest.mark.parametrize("flags", [["--spp", "0"], ["--spp", "x"], ["--time", "-1"], ["--aov", "albdo"],
                                   ["--seed", "-1"], ["--max-depth", "0"]])
def test_cli_bad_flags_exit_nonzero_without_output(tmp_path, flags):
    scene = {"camera": {"position": [0, 1, 3], "look_at": [0, 0, 0], "width": 4, "height": 4}}
    (tmp_path / "scene.json").write_text(json.dumps(scene))
    r = _cli("render", "scene.json", "--out", "o.exr", *flags, cwd=tmp_path)
    assert r.returncode != 0 and not (tmp_path / "o.exr").exists() and "Traceback" not in r.stderr


def test_identical_seeds_are_bit_identical_for_any_spp():
    # 700 spp on 64×64 pixels: a single pass of 700 would let Dr.Jit's threads add a pixel's
    # samples in either order; the power-of-two passes keep it bit-exact
    sc = _ortho_ball({"type": "diffuse", "reflectance": 0.5}, n=64)
    sc["environment"] = {"file": np.random.default_rng(1).random((16, 32, 3)).astype(np.float32)}
    a, b = (render(sc, spp=700, seed=9, aovs=()).image for _ in range(2))
    assert np.array_equal(a, b)


def test_every_named_metal_builds():
    from iblkit._mitsuba import mitsuba
    from iblkit.render.schema import METALS
    mi = mitsuba()
    for sym in sorted(set(METALS.values())):
        mi.load_dict({"type": "conductor", "material": sym})      # raises if Mitsuba has no data
    with pytest.raises(IblkitError) as e:
        load_scene({"camera": {"position": [0, 0, 1], "look_at": [0, 0, 0], "width": 2, "height": 2},
                    "objects": [{"sphere": {}, "material": {"type": "conductor", "metal": "iron"}}]})
    assert "objects[0].material.metal" in str(e.value)


def test_progress_bar_only_on_a_terminal(tmp_path):
    import os
    import pty
    scene = {"camera": {"position": [0, 1, 3], "look_at": [0, 0, 0], "width": 8, "height": 8},
             "environment": {"constant": 1.0}, "objects": [{"name": "s", "sphere": {"radius": 0.5}}]}
    (tmp_path / "scene.json").write_text(json.dumps(scene))
    cmd = [sys.executable, "-m", "iblkit.cli", "render", "scene.json", "--out", "o.exr", "--spp", "64"]
    piped = subprocess.run(cmd, check=False, capture_output=True, text=True, cwd=tmp_path)
    assert piped.returncode == 0 and "spp" not in piped.stderr and "\r" not in piped.stderr
    import fcntl
    import struct
    import termios
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))   # tqdm needs a width
    try:
        p = subprocess.run(cmd + ["--out", "t.exr"], stdout=subprocess.DEVNULL, stderr=slave, cwd=tmp_path,
                           check=False)
        os.close(slave)
        out = b""
        while True:
            try:
                chunk = os.read(master, 4096)
            except OSError:
                break
            if not chunk:
                break
            out += chunk
    finally:
        os.close(master)
    assert p.returncode == 0 and b"render" in out and b"spp" in out     # tqdm's bar
    quiet = subprocess.run(cmd + ["--quiet"], check=False, capture_output=True, text=True, cwd=tmp_path)
    assert quiet.returncode == 0 and quiet.stdout == "" and "spp" not in quiet.stderr


def test_cli_never_overwrites_an_input(tmp_path):
    from iblkit.io import write_image
    env = np.ones((8, 16, 3), np.float32)
    write_image(tmp_path / "env.exr", env)
    scene = {"camera": {"position": [0, 1, 3], "look_at": [0, 0, 0], "width": 4, "height": 4},
             "environment": {"file": "env.exr"}}
    (tmp_path / "scene.json").write_text(json.dumps(scene))
    before = (tmp_path / "env.exr").read_bytes()
    r = _cli("render", "scene.json", "--out", "env.exr", cwd=tmp_path)
    assert r.returncode != 0 and "overwrite" in r.stderr and "Traceback" not in r.stderr
    assert (tmp_path / "env.exr").read_bytes() == before


def test_sun_json_without_a_sun_means_no_sun_light(tmp_path):
    # `iblkit sun` on an overcast probe writes direction null: the probe is then the whole light, in
    # `iblkit render` as in `iblkit composite` (one reader); a sun.json with a sun still gives one
    (tmp_path / "sun.json").write_text(json.dumps({"direction": None, "diameter_deg": 0.53, "radiance": [0, 0, 0],
                                                   "alpha": [0, 0, 0], "unit_radiance": 1.0, "method": "none"}))
    cam = {"position": [0, 0, 1], "look_at": [0, 0, 0], "width": 2, "height": 2}
    sc = load_scene({"camera": cam, "sun": "sun.json", "_base_dir": str(tmp_path)})
    assert sc.spec["suns"] == []
    (tmp_path / "sun2.json").write_text(json.dumps({"direction": [0, 2, 0], "diameter_deg": 0.53,
                                                    "radiance": [1, 2, 3]}))
    sc = load_scene({"camera": cam, "sun": "sun2.json", "_base_dir": str(tmp_path)})
    assert len(sc.spec["suns"]) == 1 and sc.spec["suns"][0]["frame"] == "probe"
    assert sc.spec["suns"][0]["direction"] == [0.0, 1.0, 0.0]


def test_opencv_pose_camera_to_world_and_world_to_camera_agree():
    # an OpenCV camera at (0, 0, 5) looking down −Z (x right, y down = world −Y, z forward = −Z):
    # a small sphere at X lands at K·R^T(X − t), whichever way round the pose is given
    K = [[50.0, 0, 22.0], [0, 50.0, 15.0], [0, 0, 1]]
    C = np.array([[1.0, 0, 0, 0], [0, -1, 0, 0], [0, 0, -1, 5], [0, 0, 0, 1]])
    X = np.array([0.3, 0.2, 0.0])
    xc = C[:3, :3].T @ (X - C[:3, 3])
    col, row = K[0][0] * xc[0] / xc[2] + K[0][2] - 0.5, K[1][1] * xc[1] / xc[2] + K[1][2] - 0.5
    rr, cc = np.mgrid[:30, :40]
    for pose in ({"camera_to_world": C.tolist()}, {"world_to_camera": np.linalg.inv(C)[:3].tolist()}):
        sc = {"camera": {"intrinsics": K, "width": 40, "height": 30, **pose},
              "objects": [{"name": "p", "sphere": {"center": X.tolist(), "radius": 0.15}}]}
        m = render(sc, spp=64, aovs=("mask",)).aovs["mask.p"]
        assert m.sum() > 1
        np.testing.assert_allclose([(rr * m).sum() / m.sum(), (cc * m).sum() / m.sum()], [row, col], atol=0.1)


def test_stone_colour_after_distance_sets_the_absorption():
    sc = load_scene({"camera": {"position": [0, 0, 1], "look_at": [0, 0, 0], "width": 2, "height": 2},
                     "objects": [{"sphere": {}, "material": {"type": "stone", "color": [0.5, 0.25, 1.0],
                                                             "distance": 0.1}}]})
    np.testing.assert_allclose(sc.spec["objects"][0]["material"]["absorption"],
                               [math.log(2) / 0.1, math.log(4) / 0.1, 0.0], atol=1e-12)
