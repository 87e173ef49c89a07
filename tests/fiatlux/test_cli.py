"""``iblkit lights --sources --scene``: files written, bad input refused with no output."""
import json


from iblkit.cli import main


def test_lights_sources_scene_writes_v2_lights(shared_data, tmp_path, capsys):
    d = shared_data / "synthetic" / "fiatlux-dev"
    out = tmp_path / "lights"
    assert main(["lights", "--sources", "--scene", str(d / "scene.json"), "--out", str(out), "--json"]) == 0
    doc = json.loads((out / "lights.json").read_text())
    assert doc["format"] == "iblkit-lights/2" and doc["frame"] == "world"
    assert sorted(a["type"] for a in doc["lights"]) == ["area", "area", "sphere"]
    rep = json.loads((out / "sources.json").read_text())
    assert len(rep["sources"]) == 3
    # the bake's report: resolution, unseen cells (their points in proxy_unseen.obj), agreement
    assert rep["bake"]["cells"] > 0 and len(rep["bake"]["agreement"]) == 1
    pts = [ln for ln in (out / "proxy_unseen.obj").read_text().splitlines() if ln.startswith("v ")]
    assert len(pts) == rep["bake"]["unseen_cells"]
    summary = json.loads(capsys.readouterr().out)
    assert summary["lights"] == 3


def test_lights_scene_needs_sources_or_regions(shared_data, tmp_path):
    d = shared_data / "synthetic" / "fiatlux-dev"
    out = tmp_path / "x"
    assert main(["lights", "--scene", str(d / "scene.json"), "--out", str(out)]) != 0
    assert not out.exists()


def test_lights_scene_refuses_a_probe_outside_the_proxy(shared_data, tmp_path, capsys):
    d = shared_data / "synthetic" / "fiatlux-dev"
    probes = json.loads((d / "probes.json").read_text())
    probes["probes"][1]["position"] = [4.0, 1.0, 0.0]
    for p in probes["probes"]:
        p["file"] = str(d / p["file"])
    (tmp_path / "probes.json").write_text(json.dumps(probes))
    scene = json.loads((d / "scene.json").read_text())
    scene["environment"] = {"probes": str(tmp_path / "probes.json"), "proxy": str(d / "proxy" / "room.obj")}
    scene["plate"] = str(d / "plate.exr")
    for o in scene["objects"]:
        o["mesh"] = str(d / o["mesh"])
    (tmp_path / "scene.json").write_text(json.dumps(scene))
    out = tmp_path / "out"
    assert main(["lights", "--sources", "--scene", str(tmp_path / "scene.json"), "--out", str(out)]) != 0
    err = capsys.readouterr().err
    assert "probe_1 lies outside the proxy" in err and "scene.json" in err, err
    assert not out.exists()


def _dev_copy(d, tmp_path, *, proxy_triangles=None, swap_images=False):
    """The dev shoot's scene in tmp_path with absolute paths; optionally another proxy or swapped images."""
    import numpy as np
    from iblkit.io.mesh import read_obj
    from tests.fiatlux.conftest import write_obj
    probes = json.loads((d / "probes.json").read_text())
    files = [str(d / p["file"]) for p in probes["probes"]]
    if swap_images:
        files = files[::-1]
    for p, f in zip(probes["probes"], files):
        p["file"] = f
    (tmp_path / "probes.json").write_text(json.dumps(probes))
    proxy = d / "proxy" / "room.obj"
    if proxy_triangles is not None:
        V, F = read_obj(proxy)
        proxy = write_obj(tmp_path / "room.obj", proxy_triangles(np.asarray(V)[np.asarray(F)]))
    scene = json.loads((d / "scene.json").read_text())
    scene["environment"] = {"probes": str(tmp_path / "probes.json"), "proxy": str(proxy)}
    scene["plate"] = str(d / "plate.exr")
    for o in scene["objects"]:
        o["mesh"] = str(d / o["mesh"])
    (tmp_path / "scene.json").write_text(json.dumps(scene))
    return tmp_path / "scene.json", proxy


import pytest  # noqa: E402


@pytest.mark.parametrize("case, kw, message, names", [
    ("open proxy", {"proxy_triangles": lambda T: T[:-2]}, "not closed after welding", "room.obj"),
    ("normals out", {"proxy_triangles": lambda T: T[:, ::-1]}, "face out", "room.obj"),
    ("positions contradict", {"swap_images": True}, "contradict what they see", "scene.json"),
])
def test_lights_scene_bad_input_names_file_and_problem(shared_data, tmp_path, capsys, case, kw, message, names):
    d = shared_data / "synthetic" / "fiatlux-dev"
    scene, _ = _dev_copy(d, tmp_path, **kw)
    out = tmp_path / "out"
    assert main(["lights", "--sources", "--scene", str(scene), "--out", str(out)]) != 0
    err = capsys.readouterr().err
    assert message in err and names in err and "Traceback" not in err, err
    assert not out.exists()


def test_lights_scene_polygon_outside_its_probe_image(shared_data, tmp_path, capsys):
    d = shared_data / "synthetic" / "fiatlux-dev"
    reg = tmp_path / "regions.json"
    reg.write_text(json.dumps({"regions": [{"probe": 1, "polygon": [[10, 10], [260, 10], [200, 40]]}]}))
    out = tmp_path / "out"
    assert main(["lights", "--scene", str(d / "scene.json"), "--regions", str(reg), "--out", str(out)]) != 0
    err = capsys.readouterr().err
    assert "regions.json" in err and "outside the 256×256 image" in err and "probe 1" in err, err
    assert not out.exists()


def test_composite_takes_the_dev_shoot_as_it_is(shared_data, tmp_path):
    # a scene-only shoot (scene.json, no shoot.json): `iblkit composite --shoot DIR` must take it
    d = shared_data / "synthetic" / "fiatlux-dev"
    out = tmp_path / "out"
    assert main(["composite", "--shoot", str(d), "--out", str(out), "--spp", "1", "--albedo-spp", "1",
                 "--downsample", "8", "--quiet"]) == 0
    assert (out / "composite.exr").is_file() and (out / "composite.json").is_file()
