"""Scene files, the dict API, flags, AOVs, determinism and the bad-input list of issue 4."""
from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from iblkit.errors import IblkitError
from iblkit.render import load_scene, render, write_render


def _quad(y=0.0, s=1.0):
    v = np.array([[-s, y, -s], [s, y, -s], [s, y, s], [-s, y, s]], np.float32)
    uv = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], np.float32)     # OBJ convention: v up = −z
    return {"vertices": v, "faces": np.array([[0, 2, 1], [0, 3, 2]], np.uint32), "uv": uv}


def _top_view(objects, env=None, n=8, **kw):
    s = {"camera": {"position": [0, 5, 0], "look_at": [0, 0, 0], "up": [0, 0, -1], "projection": "orthographic",
                    "ortho_height": 2.0, "width": n, "height": n},
         "environment": env or {"constant": 1.0}, "objects": objects, "render": {"spp": 16, "max_depth": 2}}
    s.update(kw)
    return s


def test_synthetic_scene_files_load_as_they_are(shared_data):
    for f in sorted((shared_data / "synthetic").glob("*/scene.json")):
        sc = load_scene(f)
        assert sc.spec["camera"]["width"] > 0
        for o in sc.spec["objects"]:
            if isinstance(o.get("mesh"), str):
                assert o["mesh"].startswith(str(f.parent))          # relative to the scene's folder


def test_toml_and_json_are_one_schema(tmp_path):
    d = {"camera": {"position": [0, 0, 3], "look_at": [0, 0, 0], "width": 4, "height": 4},
         "environment": {"constant": [0.5, 0.5, 0.5]},
         "objects": [{"name": "s", "sphere": {"center": [0, 0, 0], "radius": 0.5},
                      "material": {"type": "plastic", "reflectance": 0.3, "roughness": 0.2}}]}
    (tmp_path / "a.json").write_text(json.dumps(d))
    (tmp_path / "a.toml").write_text("""
[camera]
position = [0, 0, 3]
look_at = [0, 0, 0]
width = 4
height = 4
[environment]
constant = [0.5, 0.5, 0.5]
[[objects]]
name = "s"
sphere = { center = [0, 0, 0], radius = 0.5 }
material = { type = "plastic", reflectance = 0.3, roughness = 0.2 }
""")
    assert load_scene(tmp_path / "a.json").spec == load_scene(tmp_path / "a.toml").spec


def test_identical_seeds_give_identical_images():
    sc = _top_view([{"name": "q", "mesh": _quad(), "material": {"type": "diffuse", "reflectance": 0.5}}],
                   sun={"direction": [0.3, 1, 0.2], "diameter_deg": 0.53, "radiance": 1e4})
    a = render(sc, spp=8, seed=3, aovs=()).image
    b = render(sc, spp=8, seed=3, aovs=()).image
    c = render(sc, spp=8, seed=4, aovs=()).image
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_texture_arrays_uv_orientation_and_nearest_filter():
    # a 2×2 texture on a quad seen from above: image top (−z) must show the texture's top row
    tex = np.array([[[0.2, 0.2, 0.2], [0.4, 0.4, 0.4]], [[0.6, 0.6, 0.6], [0.8, 0.8, 0.8]]], np.float32)
    mat = {"type": "diffuse", "texture": tex, "texture_encoding": "linear", "texture_filter": "nearest"}
    sc = _top_view([{"name": "q", "mesh": _quad(), "material": mat}], n=4)
    img = render(sc, spp=64, aovs=("albedo",))
    alb = img.aovs["albedo"][..., 0]
    np.testing.assert_allclose(alb, np.kron(tex[..., 0], np.ones((2, 2))), atol=1e-6)
    # white environment, ρ·E/π with E = π: radiance = albedo
    np.testing.assert_allclose(img.image[..., 0], alb, rtol=0.08)


def test_srgb_texture_encoding_decodes():
    tex = np.full((2, 2, 3), 0.5, np.float32)
    mat = {"type": "diffuse", "texture": tex, "texture_encoding": "srgb", "texture_filter": "nearest"}
    alb = render(_top_view([{"name": "q", "mesh": _quad(), "material": mat}], n=2), spp=4,
                 aovs=("albedo",)).aovs["albedo"]
    np.testing.assert_allclose(alb, ((0.5 + 0.055) / 1.055) ** 2.4, rtol=1e-5)


def test_obj_file_and_array_mesh_agree(tmp_path):
    q = _quad()
    lines = [f"v {x} {y} {z}" for x, y, z in q["vertices"]] + [f"vt {u} {v}" for u, v in q["uv"]]
    lines += [f"f {a + 1}/{a + 1} {b + 1}/{b + 1} {c + 1}/{c + 1}" for a, b, c in q["faces"]]
    (tmp_path / "q.obj").write_text("\n".join(lines) + "\n")
    tex = np.arange(12, dtype=np.float32).reshape(2, 2, 3) / 12
    mat = {"type": "diffuse", "texture": tex, "texture_encoding": "linear", "texture_filter": "nearest"}
    a = render(_top_view([{"name": "q", "mesh": str(tmp_path / "q.obj"), "material": mat}], n=4), spp=4,
               aovs=("albedo",)).aovs["albedo"]
    b = render(_top_view([{"name": "q", "mesh": q, "material": mat}], n=4), spp=4, aovs=("albedo",)).aovs["albedo"]
    np.testing.assert_allclose(a, b, atol=1e-6)


def test_visible_to_camera_and_casts_shadows_flags():
    sun = {"direction": [0, 1, 0], "diameter_deg": 0.53, "radiance": 1e4}
    ground = {"name": "g", "mesh": _quad(0.0, 3.0), "material": {"type": "diffuse", "reflectance": 0.5}}
    blocker = {"name": "b", "mesh": _quad(1.0, 0.5), "material": {"type": "diffuse", "reflectance": 0.9}}
    base = dict(env={"constant": 0.0}, sun=sun, n=8)
    shadowed = render(_top_view([ground, blocker], **base), spp=4, aovs=("mask",))
    assert shadowed.aovs["mask.b"][4, 4] == 1.0
    hidden = render(_top_view([ground, dict(blocker, visible_to_camera=False)], **base), spp=4, aovs=("mask",))
    assert hidden.aovs["mask.b"][4, 4] == 0.0 and hidden.aovs["mask.g"][4, 4] == 1.0
    assert hidden.image[4, 4, 0] < 1e-3                    # the ground under it is still in shadow
    no_shadow = render(_top_view([ground, dict(blocker, visible_to_camera=False, casts_shadows=False)], **base),
                       spp=4, aovs=())
    E = 1e4 * 2 * math.pi * (1 - math.cos(math.radians(0.265)))
    assert abs(no_shadow.image[4, 4, 0] / (0.5 * E / math.pi) - 1) < 1e-3


def test_illum_sun_lights_but_is_not_seen_by_the_camera():
    cam = {"position": [0, 0, 0], "look_at": [0, 0, 1], "vfov_deg": 0.1, "width": 2, "height": 2}
    sun = {"direction": [0, 0, 1], "diameter_deg": 0.53, "radiance": 1e4}
    seen = render({"camera": cam, "sun": sun, "environment": {"constant": 0.25}}, spp=4, aovs=()).image
    hid = render({"camera": cam, "sun": dict(sun, illum=True), "environment": {"constant": 0.25}}, spp=4,
                 aovs=()).image
    np.testing.assert_allclose(seen, 1e4 + 0.25, rtol=1e-5)      # the disk (+ the env behind it)
    np.testing.assert_allclose(hid, 0.25, rtol=1e-5)              # only the environment


def test_lights_json_disks_light_like_a_sun(tmp_path):
    omega = 6.72e-5
    L = {"format": "iblkit-lights/1", "lights": [
        {"type": "disk", "direction": [0, 1, 0], "solid_angle": omega, "radiance": [1e4] * 3,
         "irradiance": [1e4 * omega] * 3, "illum": True}]}
    (tmp_path / "lights.json").write_text(json.dumps(L))
    sc = _top_view([{"name": "g", "mesh": _quad(), "material": {"type": "diffuse", "reflectance": 1.0}}],
                   env={"constant": 0.0})
    sc["lights"] = str(tmp_path / "lights.json")
    img = render(sc, spp=16, aovs=()).image
    np.testing.assert_allclose(img.mean() / (1e4 * omega / math.pi), 1.0, rtol=2e-3)


def test_sun_json_path(tmp_path):
    (tmp_path / "sun.json").write_text(json.dumps({"direction": [0, 1, 0], "diameter_deg": 0.53,
                                                   "radiance": [1, 2, 3], "elevation_deg": 90.0}))
    sc = _top_view([], sun="sun.json")
    sc["_base_dir"] = str(tmp_path)
    s = load_scene(sc).spec["suns"][0]
    assert s["radiance"] == [1, 2, 3] and s["illum"] is False


def test_area_light_emission_and_illum():
    # a camera looking straight at a unit-radiance rectangle light
    cam = {"position": [0, 0, 3], "look_at": [0, 0, 0], "vfov_deg": 5, "width": 4, "height": 4}
    light = {"shape": "rectangle", "center": [0, 0, 0], "normal": [0, 0, 1], "size": [2, 2], "radiance": 2.0}
    img = render({"camera": cam, "area_lights": [light]}, spp=4, aovs=()).image
    np.testing.assert_allclose(img, 2.0, rtol=1e-6)
    img = render({"camera": cam, "area_lights": [dict(light, illum=True)], "environment": {"constant": 0.1}},
                 spp=4, aovs=()).image
    np.testing.assert_allclose(img, 0.1, rtol=1e-5)


def test_emissive_material_texture_is_seen_as_is():
    tex = np.array([[[1, 2, 3], [4, 5, 6]], [[7, 8, 9], [10, 11, 12]]], np.float32)
    sc = _top_view([{"name": "q", "mesh": _quad(), "material": {"type": "emissive", "texture": tex,
                                                                "texture_filter": "nearest",
                                                                "sample_as_light": False}}],
                   env={"constant": 0.0}, n=2)
    np.testing.assert_allclose(render(sc, spp=4, aovs=()).image, tex, rtol=1e-5)


def _mitsuba_furnace_reference(bsdf, medium=None, n=16, spp=512):
    """The _top_view sphere (r = 0.8) in a white furnace, rendered by Mitsuba's own integrator
    (``path``, or ``volpath`` for an absorbing interior) from Mitsuba's plugins as
    docs/scene-format.md names them: the reference for materials without a closed form."""
    from iblkit._mitsuba import mitsuba
    mi = mitsuba()
    shape = {"type": "sphere", "center": [0, 0, 0], "radius": 0.8, "bsdf": bsdf}
    if medium is not None:
        shape["interior"] = medium
    scene = mi.load_dict({
        "type": "scene", "integrator": {"type": "volpath" if medium else "path", "max_depth": -1},
        "sensor": {"type": "orthographic",
                   "to_world": mi.ScalarTransform4f().look_at(origin=[0, 5, 0], target=[0, 0, 0], up=[0, 0, -1]),
                   "film": {"type": "hdrfilm", "width": n, "height": n, "pixel_format": "rgb",
                            "rfilter": {"type": "box"}},
                   "sampler": {"type": "independent", "sample_count": spp}},
        "sky": {"type": "constant", "radiance": {"type": "rgb", "value": 1.0}}, "ball": shape})
    return np.array(mi.render(scene, seed=3), dtype=np.float64)[..., :3]


def test_all_material_types_render():
    # A white furnace (constant environment L = 1) around a convex sphere, every material type:
    # closed forms where there is one (diffuse ρ → ρL; mirror and smooth conductor → reflectivity · L;
    # glass conserves energy → L), Mitsuba's own path tracer on the same plugins elsewhere.
    # Compared over the pixels well inside the silhouette (radius 0.7 of 0.8); measured agreement
    # with Mitsuba ≤ 0.15 %, noise of either mean ≈ 0.1 %.
    n = 16
    c = (np.arange(n) + 0.5) * 2 / n - 1
    inner = np.hypot(*np.meshgrid(c, c)) < 0.7
    onyx_absorption = [-math.log(x) / 0.02 for x in (0.9, 0.75, 0.5)]   # the stone defaults
    cases = [
        ({"type": "diffuse", "reflectance": [0.2, 0.5, 0.8]}, [0.2, 0.5, 0.8]),
        ({"type": "mirror"}, [1.0, 1.0, 1.0]),
        ({"type": "conductor", "reflectivity": 0.8}, [0.8, 0.8, 0.8]),
        ({"type": "glass", "ior": 1.5}, [1.0, 1.0, 1.0]),
        ({"type": "plastic", "reflectance": 0.4},
         {"type": "plastic", "diffuse_reflectance": {"type": "rgb", "value": 0.4}, "int_ior": 1.49}),
        ({"type": "conductor", "metal": "gold", "roughness": 0.2},
         {"type": "roughconductor", "material": "Au", "distribution": "ggx", "alpha": 0.2}),
        ({"type": "dielectric", "ior": 1.33, "roughness": 0.1},
         {"type": "roughdielectric", "int_ior": 1.33, "distribution": "ggx", "alpha": 0.1}),
        ({"type": "stone"},
         ({"type": "roughdielectric", "int_ior": 1.55, "distribution": "ggx", "alpha": 0.3},
          {"type": "homogeneous", "albedo": 0.0, "scale": max(onyx_absorption),     # RGB values must be ≤ 1
           "sigma_t": {"type": "rgb", "value": [x / max(onyx_absorption) for x in onyx_absorption]}})),
    ]
    for m, expected in cases:
        sc = _top_view([{"name": "s", "sphere": {"center": [0, 0, 0], "radius": 0.8}, "material": m}], n=n,
                       render={"spp": 256, "max_depth": -1, "seed": 1})
        img = render(sc, aovs=("albedo", "normal", "depth")).image.astype(np.float64)
        assert np.all(np.isfinite(img))
        got = img[inner].mean(0)
        if isinstance(expected, list):
            ref, tol = np.asarray(expected), 5e-3
        else:
            bsdf, medium = expected if isinstance(expected, tuple) else (expected, None)
            ref, tol = _mitsuba_furnace_reference(bsdf, medium, n=n)[inner].mean(0), 5e-3
        print(f"{m}: iblkit {np.round(got, 4).tolist()}, reference {np.round(ref, 4).tolist()}")
        np.testing.assert_allclose(got, ref, rtol=tol, err_msg=str(m))


def test_time_budget_and_aov_files(tmp_path):
    sc = _top_view([{"name": "q", "mesh": _quad(), "material": {"type": "diffuse"}}], n=16)
    res = render(sc, spp=10 ** 6, time_budget=0.5, aovs=("depth", "normal"))
    assert 1 <= res.spp < 10 ** 6
    np.testing.assert_allclose(res.aovs["depth"][8, 8], 5.0, rtol=1e-5)
    np.testing.assert_allclose(res.aovs["normal"][8, 8], [0, 1, 0], atol=1e-5)
    files = write_render(res, tmp_path / "r.exr", preview=tmp_path / "r.png")
    assert {p.split("/")[-1] for p in files} == {"r.exr", "r.depth.exr", "r.normal.exr", "r.png"}


# ------------------------------------------------------------------------- bad input

def _write(tmp_path, scene, name="scene.json"):
    p = tmp_path / name
    p.write_text(json.dumps(scene))
    return p


def _base():
    return {"camera": {"position": [0, 1, 3], "look_at": [0, 0, 0], "width": 4, "height": 4},
            "environment": {"constant": 1.0},
            "objects": [{"name": "s", "sphere": {"center": [0, 0, 0], "radius": 0.5},
                         "material": {"type": "diffuse", "reflectance": 0.5}}]}


def _exr(d):
    from iblkit.io import write_image
    write_image(d / "env.exr", np.ones((8, 16, 3), np.float32))
    return "env.exr"


def _file(d, name, content):
    (d / name).write_bytes(content if isinstance(content, bytes) else content.encode())
    return name


BAD = [
    ("unknown material type", lambda s, d: s["objects"][0]["material"].update(type="difuse"),
     ["objects[0].material.type", "did you mean 'diffuse'"]),
    ("unknown material key", lambda s, d: s["objects"][0]["material"].update(reflectanse=0.3),
     ["objects[0].material.reflectanse", "did you mean 'reflectance'"]),
    ("unknown top key", lambda s, d: s.update(enviroment={}), ["enviroment", "did you mean 'environment'"]),
    ("missing mesh file", lambda s, d: s["objects"].append({"mesh": "nope.obj"}), ["objects[1].mesh", "nope.obj"]),
    ("NaN vertices", lambda s, d: s["objects"].append(
        {"mesh": _file(d, "nan.obj", "v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n")}), ["objects[1].mesh", "nan.obj", "vertex 2"]),
    ("no faces", lambda s, d: s["objects"].append(
        {"mesh": _file(d, "empty.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n")}), ["objects[1].mesh", "no faces"]),
    ("look_at = position", lambda s, d: s["camera"].update(look_at=[0, 1, 3]), ["camera.look_at"]),
    ("up parallel to view", lambda s, d: s["camera"].update(position=[0, 3, 0], up=[0, 1, 0]), ["camera.up", "parallel"]),
    ("probe that fails to load", lambda s, d: s.update(
        environment={"file": _file(d, "bad.exr", b"not an exr")}), ["environment.file", "bad.exr"]),
    ("missing probe", lambda s, d: s.update(environment={"file": "none.exr"}), ["environment.file", "none.exr"]),
    ("impossible spp", lambda s, d: s.update(render={"spp": 0}), ["render.spp"]),
    ("unknown mapping", lambda s, d: s.update(environment={"file": _exr(d), "mapping": "blendr"}),
     ["environment.mapping", "did you mean 'blender'"]),
    ("mesh without faces (PLY)", lambda s, d: s["objects"].append({"mesh": _file(
        d, "e.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
        "property float z\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n")}),
     ["objects[1].mesh", "no faces"]),
    ("bad AOV-free render value", lambda s, d: s.update(render={"max_depth": 0}), ["render.max_depth"]),
]


@pytest.mark.parametrize("name,edit,words", BAD, ids=[b[0] for b in BAD])
def test_bad_input_is_a_clear_error(tmp_path, name, edit, words):
    s = _base()
    edit(s, tmp_path)
    p = _write(tmp_path, s)
    with pytest.raises(IblkitError) as e:
        render(load_scene(p), spp=1)
    msg = str(e.value)
    for w in words:
        assert w in msg, msg
    assert str(p) in msg, msg                              # names the scene file


def test_cli_bad_input_exits_nonzero_without_output(tmp_path):
    s = _base()
    s["objects"][0]["material"]["type"] = "glas"
    p = _write(tmp_path, s)
    out = tmp_path / "out.exr"
    r = subprocess.run([sys.executable, "-m", "iblkit.cli", "render", str(p), "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode != 0 and not out.exists()
    assert "did you mean 'glass'" in r.stderr and "Traceback" not in r.stderr
    r = subprocess.run([sys.executable, "-m", "iblkit.cli", "render", str(_write(tmp_path, _base(), "ok.json")),
                        "--out", str(out), "--spp", "-3"], capture_output=True, text=True)
    assert r.returncode != 0 and not out.exists() and "spp" in r.stderr


def test_cli_renders_with_json_summary(tmp_path):
    p = _write(tmp_path, _base())
    out = tmp_path / "o.exr"
    r = subprocess.run([sys.executable, "-m", "iblkit.cli", "render", str(p), "--out", str(out), "--spp", "4",
                        "--seed", "2", "--aov", "albedo,mask", "--preview", str(tmp_path / "o.png"), "--json"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert info["spp"] == 4 and out.exists() and (tmp_path / "o.albedo.exr").exists()
    assert (tmp_path / "o.mask.s.exr").exists() and (tmp_path / "o.png").exists()
    assert (tmp_path / "o.index.exr").exists()


def test_opencv_camera_projects_points_where_K_says(helpers):
    # a small sphere at a known point must land at K·[R|t]·X, principal point off-centre
    K = [[60.0, 0, 20.0], [0, 60.0, 13.0], [0, 0, 1]]
    R = np.eye(3)                               # OpenCV camera at the origin looking along +z, y down
    Rt = np.c_[R, [0, 0, 0]]
    X = np.array([0.3, -0.2, 4.0])
    x = np.array(K) @ (Rt @ np.r_[X, 1])
    col, row = x[0] / x[2] - 0.5, x[1] / x[2] - 0.5          # pixel centres at integers
    sc = {"camera": {"intrinsics": K, "world_to_camera": Rt.tolist(), "width": 48, "height": 32},
          "objects": [{"name": "p", "sphere": {"center": X.tolist(), "radius": 0.05}}]}
    m = render(sc, spp=64, aovs=("mask",)).aovs["mask.p"]
    rr, cc = np.mgrid[:32, :48]
    assert m.sum() > 1
    np.testing.assert_allclose([(rr * m).sum() / m.sum(), (cc * m).sum() / m.sum()], [row, col], atol=0.1)


def test_stone_interior_absorbs_like_beer_lambert():
    # the sun through a 0.1 m slab of (nearly smooth) absorbing stone at normal incidence
    sigma, t = 5.0, 0.1
    sc = {"camera": {"position": [0, 0, 0], "look_at": [0, 0, 1], "vfov_deg": 0.1, "width": 2, "height": 2},
          "sun": {"direction": [0, 0, 1], "diameter_deg": 0.53, "radiance": 1000.0},
          "objects": [{"name": "slab", "mesh": _slab(1.0, 1.0 + t),
                       "material": {"type": "stone", "ior": 1.5, "roughness": 0.001,
                                    "absorption": [sigma, 0, 2 * sigma]}}],
          "render": {"max_depth": 40}}
    img = render(sc, spp=4096, aovs=()).image.mean((0, 1))
    R = 0.04
    # relative to the clear (σ = 0) channel: the GGX tails of the slightly rough faces cancel
    for k, s in ((0, sigma), (2, 2 * sigma)):
        a = math.exp(-s * t)
        expect = a * (1 - R * R) / (1 - R * R * a * a)
        assert abs(img[k] / img[1] / expect - 1) < 0.01, (k, img[k] / img[1], expect)
    assert abs(img[1] / (1000 * (1 - R) / (1 + R)) - 1) < 0.05       # the clear slab ≈ glass


def _slab(z0, z1, s=2.0):
    v = np.array([[x, y, z] for z in (z0, z1) for y in (-s, s) for x in (-s, s)], np.float32)
    f = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4], [2, 6, 3], [3, 6, 7],
                  [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]], np.uint32)
    return {"vertices": v, "faces": f}


def test_blender_mapping_reproduces_cycles_lookup(xcheck):
    # Mitsuba's envmap built from env_latlong.exr ("blender") vs the README's own formula,
    # bilinear with texel centres at ((col+½)/W, (row+½)/H), at random directions
    from iblkit._mitsuba import mitsuba
    from iblkit.io import read_image
    from iblkit.render.build import build_mitsuba_scene
    mi = mitsuba()
    import drjit as dr
    env = read_image(xcheck / "env_latlong.exr")
    sc = load_scene({"camera": {"position": [0, 0, 0], "look_at": [0, 0, -1], "width": 2, "height": 2},
                     "environment": {"file": env, "mapping": "blender"}})
    ms, _, _ = build_mitsuba_scene(sc)
    em = ms.environment()
    rng = np.random.default_rng(0)
    d = rng.normal(size=(4000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d = d[np.abs(d[:, 1]) < 0.995]
    si = dr.zeros(mi.SurfaceInteraction3f, len(d))
    si.wi = mi.Vector3f(-d[:, 0], -d[:, 1], -d[:, 2])
    got = np.array(em.eval(si)).T
    h, w = env.shape[:2]
    u = (np.arctan2(-d[:, 2], -d[:, 0]) / (2 * np.pi)) % 1.0
    v = np.arccos(d[:, 1]) / np.pi
    col, row = u * w - 0.5, np.clip(v * h - 0.5, 0, h - 1)
    c0, r0 = np.floor(col).astype(int), np.minimum(np.floor(row).astype(int), h - 2)
    fc, fr = (col - c0)[:, None], (row - r0)[:, None]
    e = np.maximum(env, 0)
    L = lambda r, c: e[r, c % w]
    want = ((L(r0, c0) * (1 - fc) + L(r0, c0 + 1) * fc) * (1 - fr) +
            (L(r0 + 1, c0) * (1 - fc) + L(r0 + 1, c0 + 1) * fc) * fr)
    rel = np.abs(got - want) / np.maximum(want, 1e-3)
    assert np.median(rel) < 1e-5 and np.percentile(rel, 99.9) < 1e-3, (np.median(rel), rel.max())


def test_probe_formats_light_alike():
    # one environment as lat-long, mirror ball and cube (iblkit.probe.resample): same shading
    from iblkit import probe
    d = probe.latlong_directions(64, 128)
    ll = (1 + 0.5 * d[..., 0:1] + 0.3 * d[..., 1:2] * np.array([1, 0.5, 0.2])).astype(np.float32)
    cam = {"position": [0, 0, 3], "look_at": [0, 0, 0], "width": 8, "height": 8, "vfov_deg": 30}
    obj = [{"name": "s", "sphere": {"center": [0, 0, 0], "radius": 0.5},
            "material": {"type": "diffuse", "reflectance": 0.8}}]
    imgs = [render({"camera": cam, "environment": {"file": env, "mapping": m}, "objects": obj}, spp=64, seed=1,
                   aovs=()).image
            for env, m in ((ll, "iblkit"), (probe.resample(ll, "latlong", "mirrorball", size=128), "mirrorball"),
                           (probe.resample(ll, "latlong", "cube", size=64), "cube"))]
    for im in imgs[1:]:
        np.testing.assert_allclose(im.mean((0, 1)), imgs[0].mean((0, 1)), rtol=2e-3)
    # and rotation_deg turns the probe: +X light at 90° about +Y comes from −Z
    hot = np.zeros((32, 64, 3), np.float32)
    hot[..., :] = np.maximum(probe.latlong_directions(32, 64)[..., 0:1], 0) ** 8
    cam2 = {"position": [0, 0, 0], "look_at": [0, 0, -1], "width": 1, "height": 1, "vfov_deg": 1}
    seen = render({"camera": cam2, "environment": {"file": hot, "mapping": "iblkit", "rotation_deg": 90}},
                  spp=4, aovs=()).image
    assert seen.mean() > 0.9


def test_lights_json_written_by_the_lights_stage(tmp_path):
    # median cut (iblkit.lights) of a smooth map → lights.json → the renderer: a white diffuse
    # sphere lit by 64 disks matches the sphere lit by the map itself to the light set's accuracy
    import iblkit.lights as lights
    from iblkit import probe
    d = probe.latlong_directions(32, 64)
    env = (0.5 + 0.4 * np.maximum(d[..., 1:2], 0) + 0.3 * np.maximum(d[..., 0:1], 0) * [1, 0.6, 0.3]).astype(
        np.float32)
    ls = lights.median_cut_Debevec2005(env, 64)
    lights.export_lights(tmp_path, ls)
    cam = {"position": [0, 0, 3], "look_at": [0, 0, 0], "width": 6, "height": 6, "vfov_deg": 12}
    obj = [{"name": "s", "sphere": {"center": [0, 0, 0], "radius": 0.3},
            "material": {"type": "diffuse", "reflectance": 1.0}}]
    by_map = render({"camera": cam, "environment": {"file": env}, "objects": obj}, spp=256, aovs=("mask",))
    by_lights = render({"camera": cam, "lights": str(tmp_path / "lights.json"), "objects": obj}, spp=1024,
                       aovs=()).image
    on = by_map.aovs["mask.s"] == 1.0
    assert on.sum() >= 16
    # one NEE sample per vertex picks one of the 64 disks ∝ power: per-pixel noise ≈ 3 %
    assert abs(by_lights[on].mean() / by_map.image[on].mean() - 1) < 0.02
    np.testing.assert_allclose(by_lights[on] / by_map.image[on], 1.0, atol=0.12)
