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


def test_lights_scene_refuses_a_probe_outside_the_proxy(shared_data, tmp_path):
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
    assert not out.exists()
