"""One scene model: what a scene file says means the same in `iblkit render` and `iblkit composite`.

Frames (docs/scene-format.md): inline suns are in the world frame in every command; a sun.json or a
lights.json is in the probe's frame (it turns with environment.rotation_deg) unless it says
"frame": "world". Rotations are read by one function (probe.as_rotation) everywhere, object
transforms included; scene files carry a version.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from iblkit.composite import Camera, Lighting, RenderSettings, load_composite_scene, render_scene_dict
from iblkit.composite.renders import export_render_scene
from iblkit.errors import IblkitError
from iblkit.io import write_image
from iblkit.probe import as_rotation
from iblkit.render import load_scene, render
from iblkit.render.build import build_mitsuba_scene
from iblkit.render.lookup import DiskLights

YPR = [30.0, 20.0, -10.0]


def _sky(h=32, w=64):
    """A lat-long sky with structure (so that a wrong rotation shows)."""
    rr, cc = np.mgrid[:h, :w].astype(np.float32)
    return np.stack([1 + cc / w, 1 + rr / h, 1 + np.sin(cc / 5) ** 2], -1).astype(np.float32)


@pytest.fixture
def scene_dir(tmp_path):
    write_image(tmp_path / "sky.exr", _sky())
    write_image(tmp_path / "plate.exr", np.full((24, 32, 3), 0.3, np.float32))
    (tmp_path / "sun.json").write_text(json.dumps({"direction": [0.3, 0.8, 0.5], "diameter_deg": 0.53,
                                                   "radiance": [5e4, 4e4, 3e4]}))
    (tmp_path / "sun_world.json").write_text(json.dumps({"direction": [0.3, 0.8, 0.5], "diameter_deg": 0.53,
                                                         "radiance": [5e4, 4e4, 3e4], "frame": "world"}))
    (tmp_path / "lights.json").write_text(json.dumps({"format": "iblkit-lights/1", "lights": [
        {"type": "disk", "direction": [-0.5, 0.7, 0.2], "solid_angle": 1e-3, "radiance": [7.0, 8.0, 9.0]}]}))
    return tmp_path


def _scene(d, **kw) -> dict:
    s = {"version": 2, "plate": "plate.exr",
         "camera": {"position": [0, 1, 4], "look_at": [0, 0.3, 0], "vfov_deg": 40, "width": 32, "height": 24},
         "environment": {"file": "sky.exr", "mapping": "iblkit", "rotation_deg": YPR},
         "ground_plane": {"point": [0, 0, 0], "normal": [0, 1, 0]},
         "objects": [{"name": "ball", "sphere": {"center": [0, 0.3, 0], "radius": 0.3},
                      "material": {"type": "diffuse", "reflectance": 0.6}}],
         "render": {"max_depth": 4}}
    s.update(kw)
    (d / "scene.json").write_text(json.dumps(s))
    return s


def _disks(scene) -> list:
    """The distant disk lights the renderer builds: [(direction, 1 − cos α, radiance)]."""
    _, integrator, _ = build_mitsuba_scene(load_scene(scene), aovs=())
    out = []
    for lk in integrator.cfg.lookups:
        if isinstance(lk, DiskLights):
            out += [(np.asarray(s.direction), s.one_minus_cos, np.asarray(s.radiance)) for s in lk.lights]
    return out


def _composite_render_scene(d) -> dict:
    cs = load_composite_scene(d / "scene.json")
    return render_scene_dict(cs.camera, cs.lighting, [], cs.objects,
                             RenderSettings(spp=4, seed=0, max_depth=cs.max_depth, version=cs.version))


@pytest.mark.parametrize("sun", ["inline", "sun.json", "sun_world.json", "lights.json"])
def test_render_and_composite_build_identical_lights(scene_dir, sun):
    R = as_rotation(YPR)
    d0 = np.array([0.3, 0.8, 0.5]) / np.linalg.norm([0.3, 0.8, 0.5])
    extra = {"inline": {"sun": {"direction": [0.3, 0.8, 0.5], "diameter_deg": 0.53, "radiance": [5e4, 4e4, 3e4]}},
             "sun.json": {"sun": "sun.json"}, "sun_world.json": {"sun": "sun_world.json"},
             "lights.json": {"lights": "lights.json"}}[sun]
    _scene(scene_dir, **extra)
    via_render = _disks(scene_dir / "scene.json")
    via_composite = _disks(_composite_render_scene(scene_dir))
    assert len(via_render) == len(via_composite) == 1
    (a, ca, La), (b, cb, Lb) = via_render[0], via_composite[0]
    np.testing.assert_allclose(a, b, atol=1e-12)
    assert abs(ca / cb - 1) < 1e-9
    np.testing.assert_allclose(La, Lb, rtol=1e-12)
    # and the frame rule itself: inline and world-frame files as written, probe-frame files turned
    if sun in ("inline", "sun_world.json"):
        np.testing.assert_allclose(a, d0, atol=1e-12)
    elif sun == "sun.json":
        np.testing.assert_allclose(a, R @ d0, atol=1e-12)
    else:
        dl = np.array([-0.5, 0.7, 0.2]) / np.linalg.norm([-0.5, 0.7, 0.2])
        np.testing.assert_allclose(a, R @ dl, atol=1e-12)
        assert abs(ca - 1e-3 / (2 * math.pi)) < 1e-15


def test_render_and_composite_build_identical_environments(scene_dir):
    # [yaw, pitch, roll] is read by both (the composite used to refuse it), into the same emitter
    _scene(scene_dir)
    ma = build_mitsuba_scene(load_scene(scene_dir / "scene.json"), aovs=())[0].environment()
    mb = build_mitsuba_scene(load_scene(_composite_render_scene(scene_dir)), aovs=())[0].environment()
    import drjit as dr
    from iblkit._mitsuba import mitsuba
    mi = mitsuba()
    rng = np.random.default_rng(2)
    dw = rng.normal(size=(2000, 3))
    dw /= np.linalg.norm(dw, axis=1, keepdims=True)
    si = dr.zeros(mi.SurfaceInteraction3f, len(dw))
    si.wi = mi.Vector3f(*(-dw.T))
    np.testing.assert_array_equal(np.array(ma.eval(si)), np.array(mb.eval(si)))
    # the rotation is the documented one: what the probe shows along d is seen along R·d
    ref = load_scene({"camera": {"position": [0, 0, 0], "look_at": [0, 0, -1], "width": 1, "height": 1},
                      "environment": {"file": str(scene_dir / "sky.exr"), "mapping": "iblkit",
                                      "rotation_deg": as_rotation(YPR).tolist()}})
    mr = build_mitsuba_scene(ref, aovs=())[0].environment()
    np.testing.assert_array_equal(np.array(ma.eval(si)), np.array(mr.eval(si)))


def test_exported_composite_scene_renders_like_the_composite(scene_dir, tmp_path):
    # the composite's render scene written as a scene file (meshes → PLY, textures → EXR) and rendered
    # by `iblkit render` gives the composite's own render at the same seed
    _scene(scene_dir, sun="sun.json")
    cs = load_composite_scene(scene_dir / "scene.json")
    from iblkit.composite import build_local_meshes, local_scene_objects
    meshes = build_local_meshes(cs.camera, cs.local, [], cs.lighting.sun["direction"])
    tex = np.full((cs.camera.height, cs.camera.width, 3), 0.4, np.float32)
    tex[::2] = 0.7                                     # stripes: a texture mix-up would show
    local = local_scene_objects(meshes, tex, cs.plate)
    scene = render_scene_dict(cs.camera, cs.lighting, local, cs.objects,
                              RenderSettings(spp=8, seed=5, max_depth=4, version=cs.version))
    own = render(scene, spp=8, seed=5, aovs=()).image
    out = tmp_path / "export" / "scene.json"
    export_render_scene(out, scene)
    r = subprocess.run([sys.executable, "-m", "iblkit.cli", "render", str(out), "--out", str(tmp_path / "r.exr"),
                        "--spp", "8", "--seed", "5", "--quiet"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    from iblkit.io import read_image
    got = read_image(tmp_path / "r.exr", channels=3)
    assert own.mean() > 0
    np.testing.assert_allclose(got, own, rtol=1e-5, atol=1e-7)


def test_scene_versions_read_object_rotations_as_they_were_meant():
    cam = {"position": [0, 0, 3], "look_at": [0, 0, 0], "width": 2, "height": 2}
    obj = {"name": "q", "sphere": {"center": [0, 0, 0], "radius": 0.1},
           "transform": {"rotate_deg": [30.0, 20.0, -10.0]}}
    v2 = load_scene({"version": 2, "camera": cam, "objects": [obj]}).spec["objects"][0]["transform"]
    np.testing.assert_allclose(np.asarray(v2)[:3, :3], as_rotation([30.0, 20.0, -10.0]), atol=1e-12)
    v1 = load_scene({"camera": cam, "objects": [obj]}).spec["objects"][0]["transform"]
    # version 1 (no version key): [rx, ry, rz], x first — R_Z(−10)·R_Y(20)·R_X(30), built independently here
    rx, ry, rz = np.radians([30.0, 20.0, -10.0])
    Rx = np.array([[1, 0, 0], [0, np.cos(rx), -np.sin(rx)], [0, np.sin(rx), np.cos(rx)]])
    Ry = np.array([[np.cos(ry), 0, np.sin(ry)], [0, 1, 0], [-np.sin(ry), 0, np.cos(ry)]])
    Rz = np.array([[np.cos(rz), -np.sin(rz), 0], [np.sin(rz), np.cos(rz), 0], [0, 0, 1]])
    np.testing.assert_allclose(np.asarray(v1)[:3, :3], Rz @ Ry @ Rx, atol=1e-12)
    assert not np.allclose(Rz @ Ry @ Rx, as_rotation([30.0, 20.0, -10.0]))   # the change is real
    with pytest.raises(IblkitError, match="newer"):
        load_scene({"version": 3, "camera": cam})


def test_one_rotation_type_everywhere():
    # a yaw number (it used to raise), [yaw, pitch, roll], a matrix, text for flags
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    yaw = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    for v in (30, 30.0, [30.0], "30", [30, 0, 0], yaw, yaw.ravel().tolist()):
        np.testing.assert_allclose(as_rotation(v), yaw, atol=1e-12)
    np.testing.assert_allclose(as_rotation([0, 0, 90]) @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    for bad in ([1, 2], np.eye(3) * 2, "a,b", float("nan")):
        with pytest.raises(IblkitError):
            as_rotation(bad)
    cam = {"position": [0, 0, 3], "look_at": [0, 0, 0], "width": 2, "height": 2}
    for v in (30, [30, 0, 0], yaw.tolist()):
        env = load_scene({"camera": cam, "environment": {"constant": 1.0, "rotation_deg": v}}).spec["environment"]
        np.testing.assert_allclose(env["rotation"], yaw, atol=1e-12)


def test_composite_scene_typos_name_the_file(scene_dir):
    s = _scene(scene_dir)
    s["ground_plane"] = {"point": [0, 0, 0], "nromal": [0, 1, 0]}
    (scene_dir / "scene.json").write_text(json.dumps(s))
    with pytest.raises(IblkitError) as e:
        load_composite_scene(scene_dir / "scene.json")
    assert str(scene_dir / "scene.json") in str(e.value) and "ground_plane.nromal" in str(e.value)
    assert "did you mean 'normal'" in str(e.value)


def test_new_environment_kinds_load_and_render_refuses_them_clearly(shared_data):
    for name, kind in (("ilf-dev", "ilf"), ("fiatlux-dev", "probes")):
        f = shared_data / "synthetic" / name / "scene.json"
        sc = load_scene(f)
        assert sc.spec["environment"]["kind"] == kind
        assert load_composite_scene(f).lighting.environment is not None
        from iblkit.render.lookup import ENVIRONMENT_KINDS
        if kind not in ENVIRONMENT_KINDS:
            with pytest.raises(IblkitError, match=f"environment kind '{kind}'"):
                render(sc, spp=1, aovs=())


def test_only_one_copy_of_each_parser():
    # one did-you-mean, one rotation parser, one sun.json reader, one lights.json reader in src/
    from pathlib import Path
    src = Path(__file__).resolve().parents[2] / "src" / "iblkit"
    text = {p: p.read_text() for p in src.rglob("*.py")}
    count = lambda needle: sorted(str(p.relative_to(src)) for p, t in text.items() if needle in t)  # noqa: E731
    assert count("get_close_matches") == ["validate.py"]
    assert count("def as_rotation") == ["probe/rotation.py"]
    assert count("def read_sun_light") == ["sun/outputs.py"]
    assert count("def read_lights_json") == ["lights/export.py"]
    assert count("def validate_scene") == ["render/schema/__init__.py"]
