"""``iblkit demo`` as a user runs it: the default synthetic shoot, and ``--shoot`` on the Cycles sun-dev shoot.

Both at their full size; the composite renders at a reduced spp to bound the time (measured: the
default demo at 16 spp takes 25 s of CPU — 92 s wall on the shared, loaded 2-core box —, sun-dev at
4 spp 58 s wall there; the shoot synthesis and the sun-dev assembly dominate). Accuracy of each stage is tested
in its own package; here the stages must hand over correctly: the sun recovered from the assembled
brackets matches the shoot's truth, and the composite has the plate's size and reproduces the plate
away from the objects.
"""
from __future__ import annotations

import json

import numpy as np

from iblkit.cli import main
from iblkit.io import read_image


def _angle_deg(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.degrees(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))))


def test_default_demo(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)                       # the default --out is ./iblkit-demo
    assert main(["demo", "--spp", "16", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    out = tmp_path / "iblkit-demo"
    truth = json.loads((out / "shoot" / "truth.json").read_text())
    scene = json.loads((out / "shoot" / "scene.json").read_text())
    assert s["sun"]["found"]
    assert _angle_deg(s["sun"]["direction"], truth["sun_direction"]) < 0.1
    np.testing.assert_allclose(s["sun"]["radiance"], truth["sun_radiance_dn"], rtol=0.01)
    comp = read_image(out / "composite" / "composite.exr")
    plate = read_image(out / "shoot" / "plate.exr")
    assert comp.shape == plate.shape == (scene["camera"]["height"], scene["camera"]["width"], 3)
    assert np.isfinite(comp).all()
    # the objects changed the image (they are in it), the local scene reproduces the plate to noise
    assert s["composite"]["stats"]["object_pixels"] > 100
    assert s["composite"]["stats"]["plate_reproduction_median_rel"] < 0.02
    for name in ["probe.exr", "never_recorded.png", "probe_latlong.exr", "probe.png", "sun/sun.json",
                 "sun/sun.rad", "composite/composite.png"]:
        assert (out / name).is_file(), name


def test_demo_on_the_sun_dev_shoot(shared_data, require_data, tmp_path, capsys):
    shoot = require_data(shared_data / "synthetic" / "sun-dev", "the sun-dev shoot")
    out = tmp_path / "out"
    assert main(["demo", "--shoot", str(shoot), "--out", str(out), "--spp", "4", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    truth = json.loads((shoot / "truth.json").read_text())
    assert s["sun"]["found"]
    assert _angle_deg(s["sun"]["direction"], truth["sun_direction"]) < 0.2
    np.testing.assert_allclose(s["sun"]["radiance"], truth["sun_radiance_dn"], rtol=0.02)
    comp = read_image(out / "composite" / "composite.exr")
    assert comp.shape == read_image(shoot / "plate.exr").shape
    t = s["composite"]["stats"]["truth"]
    # 4 spp: noisy, but against Cycles' truth composite (measured 2.4 % at 4 spp, 1.2 % at 16)
    assert t["rel_rmse_outside_objects"] < 0.03 and t["rel_rmse_image"] < 0.05
    assert not (out / "shoot").exists()                              # the given shoot is used, none made
