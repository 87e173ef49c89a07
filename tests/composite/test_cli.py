"""``iblkit composite scene.toml --out DIR``: outputs, and the bad-input list of issue 5 (check 4)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from _fixtures import truth_lighting

F = 8  # 80×45: plumbing and error paths, not accuracy (test_sun_dev.py does that), so the mirror
       # sphere's caustic pass takes 2^18 photons, not the default 2^22


@pytest.fixture(scope="module")
def inputs(shared_data, require_data, tmp_path_factory):
    shoot = require_data(shared_data / "synthetic" / "sun-dev", "the sun-dev shoot")
    from iblkit.composite.metrics import box_downsample
    from iblkit.io import read_image, write_image
    d = tmp_path_factory.mktemp("composite_inputs")
    write_image(d / "plate.exr", box_downsample(read_image(shoot / "plate.exr"), F))
    light = truth_lighting(shoot)
    write_image(d / "probe_nosun.exr", light.probe)
    scene = json.loads((shoot / "scene.json").read_text())
    (d / "sun.json").write_text(json.dumps(light.sun))
    return d, shoot, scene, light


def toml_value(v):
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return repr(float(v)) if isinstance(v, float) else str(v)


def write_toml(path: Path, shoot: Path, scene: dict, *, camera=None, ground=None, objects=None, extra="",
               render_extra="caustic_photons = 262144"):
    cam = dict(scene["camera"]) if camera is None else camera
    cam = {**cam, "width": cam["width"] // F, "height": cam["height"] // F} if camera is None else cam
    lines = ['plate = "plate.exr"', 'sun = "sun.json"', "", "[camera]"]
    lines += [f"{k} = {toml_value(v)}" for k, v in cam.items()]
    lines += ["", "[environment]", 'file = "probe_nosun.exr"', 'mapping = "mirrorball"', ""]
    g = scene["ground_plane"] if ground is None else ground
    lines += ["[ground_plane]"] + [f"{k} = {toml_value(v)}" for k, v in g.items()] + [""]
    for o in (scene["objects"] if objects is None else objects):
        lines += ["[[objects]]", f"name = {toml_value(o['name'])}",
                  f"mesh = {toml_value(str(shoot / o['mesh']) if not Path(o['mesh']).is_absolute() else o['mesh'])}",
                  "[objects.material]"] + [f"{k} = {toml_value(v)}" for k, v in o["material"].items()] + [""]
    lines += ["[render]", "max_depth = 6", render_extra, "", "[composite]", "spp = 8", extra]
    path.write_text("\n".join(lines) + "\n")
    return path


def run_cli(*argv) -> int:
    from iblkit.cli import main
    return main(list(argv))


def test_scene_file_composite(inputs, tmp_path, capsys):
    d, shoot, scene, _ = inputs
    f = write_toml(d / "scene.toml", shoot, scene)
    out = tmp_path / "out"
    assert run_cli("composite", str(f), "--out", str(out), "--json") == 0
    summary = json.loads(capsys.readouterr().out)
    for name in ("composite.exr", "composite.png", "albedo.exr", "irradiance.exr", "object_mask.exr",
                 "albedo_out_of_range.png", "composite_figure.png", "composite.json"):
        assert (out / name).is_file(), name
    assert summary["mode"] == "differential" and summary["spp"] == 8
    from iblkit.io import load_image
    a = load_image(out / "albedo.exr")
    assert a.pixels.shape == (45, 80, 4) and a.pixels[..., 3].max() == 1.0   # alpha = coverage
    # relnoise (A − B)/(A + B) is unbounded where the halves straddle 0: full float, never inf
    from iblkit.io import read_header
    assert read_header(out / "composite_relnoise.exr").bits == 32


def test_full_mode_and_iterations(inputs, tmp_path):
    d, shoot, scene, _ = inputs
    f = write_toml(d / "scene_full.toml", shoot, scene)
    from iblkit.composite import composite_scene_file
    r = composite_scene_file(f, None, mode="full", albedo_iterations=1, spp=8)
    assert r.mode == "full" and r.albedo_iterations == 1
    # a single ground plane has no interreflection: the iteration does not move the albedo
    r0 = composite_scene_file(f, None, mode="full", albedo_iterations=0, spp=8)
    cov = r.coverage > 0
    assert np.median(np.abs(r.albedo[cov] / r0.albedo[cov] - 1)) < 1e-3


def expect_error(tmp_path, f, code, match, capsys):
    out = tmp_path / "out_err"
    rc = run_cli("composite", str(f), "--out", str(out), "--quiet")
    err = capsys.readouterr().err
    print(err)
    assert rc == code, err
    assert match in err
    assert not out.exists() or not any(out.iterdir())   # no output file


def test_plate_size_differs_from_camera(inputs, tmp_path, capsys):
    d, shoot, scene, _ = inputs
    cam = {**scene["camera"], "width": 100, "height": 45}
    expect_error(tmp_path, write_toml(d / "bad_size.toml", shoot, scene, camera=cam), 2, "the plate is 80×45", capsys)


def test_camera_sees_no_local_scene(inputs, tmp_path, capsys):
    d, shoot, scene, _ = inputs
    cam = {**scene["camera"], "width": 80, "height": 45, "look_at": [0.0, 3.0, 0.0], "vfov_deg": 20.0}
    expect_error(tmp_path, write_toml(d / "sky.toml", shoot, scene, camera=cam), 2, "sees none of the local scene",
                 capsys)


def test_object_below_ground(inputs, tmp_path, capsys):
    d, shoot, scene, _ = inputs
    g = {"point": [0.0, 0.1, 0.0], "normal": [0.0, 1.0, 0.0]}   # the ground raised 10 cm into the objects
    expect_error(tmp_path, write_toml(d / "below.toml", shoot, scene, ground=g), 2, "below the ground plane", capsys)


def test_object_intersecting_camera(inputs, tmp_path, capsys):
    d, shoot, scene, _ = inputs
    cam = {**scene["camera"], "width": 80, "height": 45, "position": [-0.6, 0.25, 0.1]}  # inside the sphere
    expect_error(tmp_path, write_toml(d / "inside.toml", shoot, scene, camera=cam), 2, "contains or touches the camera",
                 capsys)


def test_sunless_probe_exits_3(inputs, tmp_path, capsys):
    d, shoot, scene, light = inputs
    f = write_toml(d / "nosun.toml", shoot, scene)
    f.write_text(f.read_text().replace('sun = "sun.json"\n', ""))
    expect_error(tmp_path, f, 3, "albedo exceeds 1", capsys)


def test_degenerate_points(inputs, tmp_path, capsys):
    d, shoot, scene, _ = inputs
    f = write_toml(d / "pts.toml", shoot, scene)
    pts = d / "collinear.csv"
    pts.write_text("x_px,y_px,X,Y,Z\n" + "\n".join(f"{10 + 5 * k},{20 + 3 * k},{0.1 * k},0,{-0.2 * k}"
                                                    for k in range(7)))
    rc = run_cli("composite", str(f), "--out", str(tmp_path / "o"), "--points", str(pts))
    err = capsys.readouterr().err
    assert rc == 2 and "collinear" in err


def test_unknown_keys(inputs, tmp_path, capsys):
    d, shoot, scene, _ = inputs
    f = write_toml(d / "typo.toml", shoot, scene, extra="mdoe = 'full'")
    expect_error(tmp_path, f, 2, "unknown key 'mdoe'", capsys)
    g = write_toml(d / "typo2.toml", shoot, scene)
    g.write_text("plates = 'x.exr'\n" + g.read_text())
    expect_error(tmp_path, g, 2, "did you mean 'plate'", capsys)


def test_probe_rotation_turns_the_sun_too(inputs):
    """Rotating the probe + sun (environment.rotation_deg) and the whole scene by the same angle about +Y
    gives the same composite: the sun is rotated with the probe, the renderer and we agree on the sense."""
    from iblkit.composite import composite_scene, scene_from_dict
    d, shoot, scene, light = inputs
    a = 35.0
    c, s_ = np.cos(np.radians(a)), np.sin(np.radians(a))
    R = np.array([[c, 0, s_], [0, 1, 0], [-s_, 0, c]])
    cam = {**scene["camera"], "width": 80, "height": 45}
    base = {"plate": "plate.exr", "sun": "sun.json", "camera": cam, "ground_plane": scene["ground_plane"],
            "environment": {"file": "probe_nosun.exr", "mapping": "mirrorball"},
            "objects": [{**o, "mesh": str(shoot / o["mesh"])} for o in scene["objects"][:1]],
            "render": {"max_depth": 4}}
    rot = {**base, "environment": {**base["environment"], "rotation_deg": a},
           "camera": {**cam, "position": (R @ cam["position"]).tolist(), "look_at": (R @ cam["look_at"]).tolist()},
           "objects": [{**o, "transform": {"rotate_deg": [0.0, a, 0.0]}} for o in base["objects"]]}
    r0 = composite_scene(scene_from_dict(base, base=d), None, spp=64)
    r1 = composite_scene(scene_from_dict(rot, base=d), None, spp=64)
    m = r0.object_mask > 0.5
    rel_obj = np.abs(r1.composite[m].mean(0) / r0.composite[m].mean(0) - 1)
    rel_alb = np.abs(np.median(r1.albedo[r1.coverage > 0], 0) / np.median(r0.albedo[r0.coverage > 0], 0) - 1)
    print(f"\nrotated scene + probe + sun by {a}°: object mean radiance changes by {100 * rel_obj.max():.2f} %, "
          f"median albedo by {100 * rel_alb.max():.2f} %")
    assert abs(r1.object_mask.sum() - r0.object_mask.sum()) < 0.02 * r0.object_mask.sum()
    assert rel_obj.max() < 0.02 and rel_alb.max() < 0.01


def test_world_frame_sun_json_is_not_rotated_twice(inputs, tmp_path):
    """A sun.json written by `iblkit sun --rotate` is in the world frame already (it says so): with the
    same rotation on the probe, the composite's sun is the probe-frame sun rotated once."""
    from iblkit.composite import scene_from_dict
    from iblkit.probe import as_rotation as rotation_matrix
    d, shoot, scene, light = inputs
    R = rotation_matrix("35")
    sun_w = dict(light.sun, direction=(R @ np.asarray(light.sun["direction"])).tolist(), frame="world",
                 rotation=R.tolist())
    (tmp_path / "sun_world.json").write_text(json.dumps(sun_w))
    cam = {**scene["camera"], "width": 80, "height": 45}
    base = {"plate": str(d / "plate.exr"), "camera": cam, "ground_plane": scene["ground_plane"],
            "environment": {"file": str(d / "probe_nosun.exr"), "mapping": "mirrorball", "rotation_deg": 35.0}}
    a = scene_from_dict({**base, "sun": str(d / "sun.json")}, base=d).lighting.sun["direction"]
    b = scene_from_dict({**base, "sun": str(tmp_path / "sun_world.json")}, base=d).lighting.sun["direction"]
    assert np.allclose(a, R @ np.asarray(light.sun["direction"]) / np.linalg.norm(light.sun["direction"]))
    assert np.allclose(a, b)


def test_sunless_and_malformed_sun_json(inputs, tmp_path):
    """An overcast sun.json (direction null: no sun found) means no explicit sun; a malformed one is an error."""
    from iblkit.composite import scene_from_dict
    from iblkit.errors import IblkitError
    d, shoot, scene, light = inputs
    base = {"plate": str(d / "plate.exr"), "camera": {**scene["camera"], "width": 80, "height": 45},
            "ground_plane": scene["ground_plane"],
            "environment": {"file": str(d / "probe_nosun.exr"), "mapping": "mirrorball"}}
    (tmp_path / "overcast.json").write_text(json.dumps({**light.sun, "direction": None, "radiance": [0, 0, 0]}))
    assert scene_from_dict({**base, "sun": str(tmp_path / "overcast.json")}, base=d).lighting.sun is None
    for bad in ({**light.sun, "direction": [0, 0]}, {**light.sun, "radiance": [-1, 0, 0]}):
        with pytest.raises(IblkitError):
            scene_from_dict({**base, "sun": bad}, base=d)


def test_radiance_billboard_shows_the_plate(inputs):
    """A ``radiance`` surface (the chapter's billboard) reproduces the plate's pixels exactly from the
    camera and is not darkened by the objects; ``distant`` surfaces are left out of the render."""
    from iblkit.composite import composite_scene, scene_from_dict
    d, shoot, scene, light = inputs
    cam = {**scene["camera"], "width": 80, "height": 45}
    wall = {"type": "polygon", "mode": "radiance", "name": "building",
            "vertices": [[-6, 0, -9.5], [6, 0, -9.5], [6, 7, -9.5], [-6, 7, -9.5]]}
    far = {"type": "polygon", "mode": "distant", "name": "far",
           "vertices": [[-9, 0, -20], [9, 0, -20], [9, 9, -20], [-9, 9, -20]]}
    sd = {"plate": "plate.exr", "sun": "sun.json", "camera": cam, "ground_plane": scene["ground_plane"],
          "local_scene": [wall, far], "environment": {"file": "probe_nosun.exr", "mapping": "mirrorball"},
          "objects": [{**o, "mesh": str(shoot / o["mesh"])} for o in scene["objects"]],
          "render": {"max_depth": 4, "caustic_photons": 1 << 18}}
    r = composite_scene(scene_from_dict(sd, base=d), None, spp=16, mode="full")
    # billboard pixels: full coverage by the local scene but no albedo (radiance mode)
    bill = (r.local_coverage >= 1) & (r.coverage == 0) & (r.object_mask == 0)
    assert bill.sum() > 50
    rel = np.abs(r.composite[bill] / r.plate[bill] - 1)
    print(f"\nbillboard: {bill.sum()} pixels, max relative difference to the plate {rel.max():.1e}")
    assert rel.max() < 1e-5


def test_glass_sphere_primitive(inputs):
    """A glass sphere given as a renderer primitive: placement checks read it, the composite refracts
    the (recovered) ground: its pixels differ from the plate and have the brightness of the ground."""
    from iblkit.composite import composite_scene, scene_from_dict
    d, shoot, scene, light = inputs
    cam = {**scene["camera"], "width": 80, "height": 45}
    glass = {"name": "glass", "sphere": {"center": [0.0, 0.3, 0.6], "radius": 0.3},
             "material": {"type": "glass", "ior": 1.5}}
    sd = {"plate": "plate.exr", "sun": "sun.json", "camera": cam, "ground_plane": scene["ground_plane"],
          "environment": {"file": "probe_nosun.exr", "mapping": "mirrorball"}, "objects": [glass],
          "render": {"max_depth": 8, "caustic_photons": 1 << 18}}
    r = composite_scene(scene_from_dict(sd, base=d), None, spp=32)
    m = r.object_mask > 0.99
    assert m.sum() > 20
    assert np.median(np.abs(r.composite[m] / r.plate[m] - 1)) > 0.02
    # mostly the ground seen through it: within a factor 2 of the ground's brightness around it
    ratio = np.median(r.composite[m].mean(-1)) / np.median(r.plate[r.coverage > 0].mean(-1))
    print(f"\nglass sphere: {m.sum()} pixels, median brightness / ground's = {ratio:.2f}")
    assert 0.3 < ratio < 2.0
    sunk = {**glass, "sphere": {"center": [0.0, 0.2, 0.6], "radius": 0.3}}
    from iblkit.errors import IblkitError
    with pytest.raises(IblkitError, match="below the ground"):
        composite_scene(scene_from_dict({**sd, "objects": [sunk]}, base=d), None, spp=4)


def test_deterministic(inputs):
    """Same seed, same composite (bit for bit); another seed, other samples."""
    from iblkit.composite import composite_scene_file
    d, shoot, scene, _ = inputs
    f = write_toml(d / "det.toml", shoot, scene)
    a = composite_scene_file(f, None, spp=4, figure=False)
    b = composite_scene_file(f, None, spp=4, figure=False)
    assert np.array_equal(a.composite, b.composite) and np.array_equal(a.albedo, b.albedo)
    f.write_text(f.read_text().replace("max_depth = 6", "max_depth = 6\nseed = 5"))
    c = composite_scene_file(f, None, spp=4, figure=False)
    assert not np.array_equal(a.composite, c.composite)


def test_render_options_reach_the_composite_renders(inputs):
    # every render option of the scene file reaches the composite's render scenes (the photon count
    # used to be dropped: the composite always traced the default 2^22 photons)
    from iblkit.composite.pipeline import load_composite_scene
    from iblkit.composite.renders import RenderSettings, render_scene_dict
    d, shoot, scene, _ = inputs
    f = write_toml(d / "opts.toml", shoot, scene, render_extra='caustic_photons = 131072\ncaustics = "path"')
    cs = load_composite_scene(f)
    settings = RenderSettings(spp=4, seed=cs.seed, max_depth=cs.max_depth, caustics=cs.caustics,
                              caustic_photons=cs.caustic_photons)
    r = render_scene_dict(cs.camera, cs.lighting, [], [], settings)["render"]
    assert r["caustic_photons"] == 131072 and r["caustics"] == "path" and r["max_depth"] == 6
