import json

import numpy as np
import pytest

from iblkit.cli import main
from iblkit.io import write_image

from .conftest import sky_map


@pytest.fixture()
def probe(tmp_path):
    p = tmp_path / "sky.exr"
    write_image(p, sky_map(32, 64))
    return p


@pytest.mark.parametrize("method", ["median-cut", "variance", "kmeans"])
def test_methods(tmp_path, probe, method, capsys):
    out = tmp_path / f"out-{method}"
    assert main(["lights", str(probe), "--out", str(out), "--method", method, "--count", "24", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["lights"] == 24 and summary["power_error"] < 1e-3
    doc = json.loads((out / "lights.json").read_text())
    assert len(doc["lights"]) == 24 and doc["method"] == method
    for f in ("lights.rad", "lights_mitsuba.xml", "labels.exr", "labels_preview.png"):
        assert (out / f).is_file()


def test_sources_and_combined(tmp_path, probe, capsys):
    out = tmp_path / "src"
    assert main(["lights", str(probe), "--out", str(out), "--sources", "--threshold", "20x", "--quiet"]) == 0
    doc = json.loads((out / "lights.json").read_text())
    assert doc["residual_map"] == "residual.exr" and all(x["illum"] for x in doc["lights"])
    out2 = tmp_path / "both"
    assert main(["lights", str(probe), "--out", str(out2), "--sources", "--count", "8", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    doc = json.loads((out2 / "lights.json").read_text())
    assert doc["residual_map"] is None and s["power_error"] < 1e-3
    assert sum(x["illum"] for x in doc["lights"]) == s["area_lights"] and len(doc["lights"]) == s["area_lights"] + 8


def test_regions_file(tmp_path, probe):
    r = tmp_path / "regions.json"
    r.write_text(json.dumps({"regions": [{"polygon": [[39.5, 4.5], [49.5, 4.5], [49.5, 11.5], [39.5, 11.5]]}]}))
    out = tmp_path / "reg"
    assert main(["lights", str(probe), "--out", str(out), "--regions", str(r), "--quiet"]) == 0
    doc = json.loads((out / "lights.json").read_text())
    assert len(doc["lights"]) == 1 and doc["lights"][0]["pixels"] == 70


def _fails(args, capsys, match):
    code = main(args)
    err = capsys.readouterr().err
    assert code == 2, err
    assert match in err and "Traceback" not in err


@pytest.mark.parametrize("count,match", [("0", "at least 1"), (str(32 * 64 + 1), "cannot make")])
def test_bad_counts(tmp_path, probe, capsys, count, match):
    out = tmp_path / "bad"
    _fails(["lights", str(probe), "--out", str(out), "--count", count], capsys, match)
    assert not out.exists()


def test_bad_maps(tmp_path, capsys):
    z = tmp_path / "zero.exr"
    write_image(z, np.zeros((16, 32, 3), np.float32))
    _fails(["lights", str(z), "--out", str(tmp_path / "o1")], capsys, "no light")
    n = tmp_path / "nan.exr"
    a = sky_map(16, 32)
    a[3, 4] = np.nan
    write_image(n, a)
    _fails(["lights", str(n), "--out", str(tmp_path / "o2")], capsys, "NaN")
    assert not (tmp_path / "o1").exists() and not (tmp_path / "o2").exists()


def test_regions_outside(tmp_path, probe, capsys):
    r = tmp_path / "regions.json"
    r.write_text(json.dumps({"regions": [[[60, 5], [70, 5], [70, 12]]]}))
    _fails(["lights", str(probe), "--out", str(tmp_path / "o"), "--regions", str(r)], capsys, "outside")
    assert not (tmp_path / "o").exists()


def test_missing_probe(tmp_path, capsys):
    _fails(["lights", str(tmp_path / "nope.exr"), "--out", str(tmp_path / "o")], capsys, "not found")


def test_mirror_ball_probe_and_regions_drawn_on_it(tmp_path, capsys):
    # A sky with a bright disk towards +Z (the ball's centre), as a 128² mirror ball.
    from iblkit.lights import map_power
    from iblkit.probe import latlong_directions, mirrorball_uv, mirrorball_uv_to_pixel, resample
    d = latlong_directions(128, 256)
    sun = np.array([0.3, 0.5, 0.81])
    sun /= np.linalg.norm(sun)
    ll = 0.2 + 0.3 * np.maximum(d[..., 1:2], 0) + 500.0 * (d @ sun > np.cos(np.radians(3)))[..., None]
    ll = np.repeat(ll, 3, axis=2).astype(np.float32)
    ball = resample(ll, "latlong", "mirrorball", size=128)
    p = tmp_path / "ball.exr"
    write_image(p, ball)
    out = tmp_path / "ball-out"
    assert main(["lights", str(p), "--out", str(out), "--format", "mirrorball", "--count", "16", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["probe_mapping"] == "mirrorball" and s["lights"] == 16
    # Power survives the ball → lat-long resampling (the ball hides little of this sky).
    assert np.allclose(s["map_power"], map_power(ll), rtol=0.02)
    # An outline clicked around the sun on the *ball* image becomes a source in the lat-long.
    u, v = mirrorball_uv(sun)
    x, y = mirrorball_uv_to_pixel(u, v, 128)
    r = 6
    reg = tmp_path / "regions.json"
    reg.write_text(json.dumps({"regions": [[[x - r, y - r], [x + r, y - r], [x + r, y + r], [x - r, y + r]]]}))
    out2 = tmp_path / "ball-src"
    assert main(["lights", str(p), "--out", str(out2), "--format", "mirrorball", "--regions", str(reg), "--quiet"]) == 0
    doc = json.loads((out2 / "lights.json").read_text())
    assert len(doc["lights"]) == 1 and doc["lights"][0]["illum"]
    assert np.dot(doc["lights"][0]["direction"], sun) > np.cos(np.radians(1.0))
    # Nearly all of the sun's power is in the light (what the disk adds above the sky, in the lat-long).
    from iblkit.probe import latlong_solid_angles
    sun_power = 500.0 * np.sum((d @ sun > np.cos(np.radians(3))) * latlong_solid_angles(128, 256))
    assert abs(doc["lights"][0]["irradiance"][0] / sun_power - 1) < 0.01


@pytest.mark.parametrize("flags", [["--sources"], ["--count", "64"], ["--sources", "--count", "16"]])
def test_cli_lights_json_renders_like_the_map(tmp_path, probe, flags):
    # iblkit lights … → lights.json (+ residual) → iblkit render with `lights`: a white diffuse
    # ball sees the same mean radiance as under the map itself (power is kept exactly; the
    # lights' cones blur the map, which a diffuse ball barely sees)
    import iblkit.render as render_mod
    out = tmp_path / "l"
    assert main(["lights", str(probe), "--out", str(out), *flags, "--quiet"]) == 0
    ball = {"camera": {"position": [0, 0, 10], "look_at": [0, 0, 0], "projection": "orthographic",
                       "ortho_height": 2.2, "width": 16, "height": 16},
            "objects": [{"name": "b", "sphere": {"radius": 1.0}, "material": {"type": "diffuse", "reflectance": 1.0}}]}
    by_map = render_mod.render({**ball, "environment": {"file": str(probe)}}, spp=256, aovs=("mask",))
    by_lights = render_mod.render({**ball, "lights": str(out / "lights.json")}, spp=256, aovs=()).image
    on = by_map.aovs["mask.b"] > 0.999
    ratio = by_lights[on].mean() / by_map.image[on].mean()
    tol = 0.01 if flags == ["--sources"] else 0.03          # exact split vs. a light set
    assert abs(ratio - 1) < tol, ratio
