"""The ILF render against Cycles on ilf-dev (``truth_nocaustics.exr``, caustics off), on a crop around
the objects. What it checks: the lighting (the lookup, its sampling, the captured card), with the
table's albedo taken from ``truth.json`` (the composite recovers it from the plate instead; that
path, at full size, is ``bench/ilf.py`` section 4)."""
import json

import numpy as np

CROP = (55, 95, 120, 150)          # rows, cols, height, width: the three objects on the 320 × 240 plate


def _scene(dev, env, spp):
    from iblkit.ilf import captured_in
    from iblkit.io.mesh import read_obj
    sc = json.loads((dev / "scene.json").read_text())
    mats = json.loads((dev / "truth.json").read_text())["scene_notes"]["local_scene_materials"]
    objs = []
    for o in sc["local_scene"]:
        V, _ = read_obj(dev / o["mesh"])
        captured = "ilf" in env and captured_in(dev / env["ilf"], {"mesh": {"vertices": V}})
        objs.append({"name": o["name"], "mesh": str(dev / o["mesh"]), "material": mats[o["mesh"]],
                     **({"captured": True} if captured else {})})
    objs += [{"name": o["name"], "mesh": str(dev / o["mesh"]), "material": o["material"]} for o in sc["objects"]]
    return {"camera": sc["camera"], "environment": env, "objects": objs, "_base_dir": str(dev),
            "render": {"max_depth": sc["render"].get("max_depth", 10), "spp": spp, "caustics": "off"}}


def test_ilf_render_meets_the_bars_on_the_objects(ilf_dev, tmp_path):
    """Over the diffuse objects' pixels (mask > 0.99), all RGB together: relative RMSE ≤ 8 % and each
    object's mean within 4 %, at 128 spp (the RMSE's noise part at 128 spp is ≈ 3.9 %, from 64 and
    256 spp runs of bench/ilf.py, so this is stricter than the bar, which allows any spp); the nearest
    probe used as a distant map ≥ 3× worse."""
    from iblkit.ilf import read_ilf
    from iblkit.io import read_image, write_image
    from iblkit.render.api import render
    r0, c0, h, w = CROP
    truth = read_image(ilf_dev / "truth_nocaustics.exr")[r0:r0 + h, c0:c0 + w]
    names = [o["name"] for o in json.loads((ilf_dev / "scene.json").read_text())["objects"]
             if o["material"]["type"] == "diffuse"]
    masks = {n: read_image(ilf_dev / f"mask_{n}.exr")[r0:r0 + h, c0:c0 + w, 0] > 0.99 for n in names}
    allm = np.any(np.stack(list(masks.values())), axis=0)
    assert allm.sum() > 2000

    def rmse(img):
        return float(np.sqrt(np.mean((img[allm] - truth[allm]) ** 2)) / truth[allm].mean())

    ilf = render(_scene(ilf_dev, {"ilf": "ilf.json", "outside": "clamp"}, 128), spp=128, seed=3, aovs=(),
                 crop=CROP).image
    e = rmse(ilf)
    assert e <= 0.08, e
    for n, m in masks.items():
        assert abs(ilf[m].mean() / truth[m].mean() - 1) <= 0.04, n
    # the single probe nearest the objects, as a distant map
    f = read_ilf(ilf_dev / "ilf.json")
    i, j = f.nearest_probe([0.03, 0.045, 0.0])
    write_image(tmp_path / "probe.exr", f.probe_latlong(i, j, 128))
    env = {"file": str(tmp_path / "probe.exr"), "mapping": "latlong", "convention": "iblkit"}
    one = render(_scene(ilf_dev, env, 32), spp=32, seed=3, aovs=(), crop=CROP).image
    assert rmse(one) >= 3 * e
