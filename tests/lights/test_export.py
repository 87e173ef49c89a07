import json
import xml.etree.ElementTree as ET

import numpy as np

from iblkit.lights import (export_lights, extract_sources, median_cut_Debevec2005, mitsuba_text, radiance_text,
                           read_lights_json, threshold_regions)
from iblkit.lights.export import cone_angle_degrees

LIGHT_KEYS = {"type", "direction", "solid_angle", "radiance", "irradiance", "illum", "label", "pixels"}


def test_cone_angle():
    # Ω = 2π(1 − cos(α/2)): a hemisphere is a 180° cone, the sun (0.53°) 6.8e-5 sr.
    assert np.isclose(cone_angle_degrees(2 * np.pi), 180.0)
    assert np.isclose(cone_angle_degrees(2 * np.pi * (1 - np.cos(np.radians(0.265)))), 0.53)


def test_lights_json_schema_and_round_trip(tmp_path, sky):
    lights = median_cut_Debevec2005(sky, 8)
    files = export_lights(tmp_path, lights, source_image=tmp_path / "probe.exr")
    doc = json.loads((tmp_path / "lights.json").read_text())
    assert set(doc) == {"format", "method", "source_image", "lights", "residual_map"}
    assert doc["format"] == "iblkit-lights/1" and doc["method"] == "median-cut" and doc["residual_map"] is None
    assert len(doc["lights"]) == 8
    for i, item in enumerate(doc["lights"]):
        assert set(item) == LIGHT_KEYS and item["type"] == "disk" and item["illum"] is False
        assert np.isclose(np.linalg.norm(item["direction"]), 1)
        assert np.allclose(np.array(item["radiance"]) * item["solid_angle"], item["irradiance"])
        assert item["label"] == i + 1
    back = read_lights_json(tmp_path / "lights.json")["arrays"]
    assert np.allclose(back["irradiance"], lights.power) and np.allclose(back["directions"], lights.directions)
    for k in ("labels", "labels_preview", "radiance_scene", "mitsuba"):
        assert (tmp_path / files[k].split("/")[-1]).is_file()
    from iblkit.io import read_image
    lab = read_image(tmp_path / "labels.exr", channels=1)[..., 0]
    assert np.array_equal(lab.astype(int), lights.labels)


def test_sources_export_residual(tmp_path):
    a = np.full((32, 64, 3), 0.2)
    a[5:9, 10:16] = 30.0
    lights, res = extract_sources(a, threshold_regions(a, 5.0))
    export_lights(tmp_path, lights, residual=res)
    doc = json.loads((tmp_path / "lights.json").read_text())
    assert doc["residual_map"] == "residual.exr" and doc["lights"][0]["illum"] is True
    from iblkit.io import load_image
    img = load_image(tmp_path / "residual.exr")
    assert np.allclose(img.pixels[..., :3], res, rtol=1e-6)
    # Tagged as iblkit's lat-long, not OpenEXR's envmap (that would be ImfEnvmap's convention).
    from iblkit.probe import detect_format
    assert tuple(detect_format(img)) == ("latlong", "iblkit")


def test_radiance_text():
    a = np.full((32, 64, 3), 0.2)
    a[5:9, 10:16] = 30.0
    src, _ = extract_sources(a, threshold_regions(a, 5.0))
    dist = median_cut_Debevec2005(a, 3)
    for lights, mat in ((dist, "light"), (src, "illum")):
        text = radiance_text(lights)
        words = [ln.split() for ln in text.splitlines() if ln and not ln.startswith("#")]
        mats = [w for w in words if len(w) == 3 and w[0] == "void"]
        srcs = [w for w in words if len(w) == 3 and w[1] == "source"]
        assert len(mats) == len(srcs) == len(lights) and all(m[1] == mat for m in mats)
        args = [list(map(float, w[1:])) for w in words if w[0] == "4"]
        for (x, y, z, ang), d, om in zip(args, lights.directions, lights.solid_angles):
            assert np.allclose([x, y, z], d, atol=1e-8)
            assert np.isclose(2 * np.pi * (1 - np.cos(np.radians(ang / 2))), om, rtol=1e-6)
        rgb = [list(map(float, w[1:])) for w in words if w[0] == "3"]
        assert np.allclose(rgb, lights.radiance, rtol=1e-8)


def test_mitsuba_fragment_loads(sky):
    lights = median_cut_Debevec2005(sky, 4)
    text = mitsuba_text(lights)
    root = ET.fromstring(text)
    em = root.findall("emitter")
    assert len(em) == 4 and all(e.get("type") == "directional" for e in em)
    v = em[0].find("vector")
    # Mitsuba's direction is where the light travels: away from the light.
    assert np.allclose([float(v.get(k)) for k in "xyz"], -lights.directions[0], atol=1e-8)
    from iblkit._mitsuba import mitsuba
    mi = mitsuba()
    scene = mi.load_string(text)
    assert len(scene.emitters()) == 4
    # Sampled from a point, each emitter lies along the light's direction with its power as irradiance.
    import drjit as dr
    it = dr.zeros(mi.Interaction3f)
    it.p = mi.Point3f(0, 0, 0)
    for e, d, p in zip(scene.emitters(), lights.directions, lights.power):
        ds, weight = e.sample_direction(it, mi.Point2f(0.5, 0.5))
        assert np.allclose(np.array(ds.d).ravel(), d, atol=1e-6)
        assert np.allclose(np.array(weight).ravel(), p, rtol=1e-5)


def test_mitsuba_residual_envmap_orientation(tmp_path):
    # The residual envmap, rotated as the fragment says, shows iblkit's lat-long in place.
    from iblkit._mitsuba import mitsuba
    from iblkit.io import write_image
    from iblkit.probe import latlong_st
    mi = mitsuba()
    import drjit as dr
    h, w = 32, 64
    img = np.full((h, w, 3), 0.01, np.float32)
    target = np.array([0.6, 0.3, -0.74])
    target /= np.linalg.norm(target)
    s, t = latlong_st(target)
    img[int(t * h) - 1:int(t * h) + 2, int(s * w) - 1:int(s * w) + 2] = 5.0
    write_image(tmp_path / "residual.exr", img)
    lights = median_cut_Debevec2005(np.ones((4, 8, 3)), 1)
    text = mitsuba_text(lights, residual_map=str(tmp_path / "residual.exr"))
    scene = mi.load_string(text)
    env = [e for e in scene.emitters() if "envmap" in str(e).lower() or e.is_environment()][0]
    si = dr.zeros(mi.SurfaceInteraction3f)
    si.wi = mi.Vector3f(*(float(v) for v in -target))
    assert float(np.array(env.eval(si)).ravel()[0]) > 4.0
    si.wi = mi.Vector3f(*(float(v) for v in target * [1, -1, 1]))  # −(the 180°-wrong place)
    assert float(np.array(env.eval(si)).ravel()[0]) < 0.1
