"""Fiat Lux composites on the dev shoot against its Cycles truth (the issue's bars, at 1/4 resolution:
each pixel is then a 4×4 block of the full plate, so the per-pixel relative RMSE is the 4×4-block one)."""
import json
import os

import numpy as np
import pytest

F = 4          # downsample factor
SPP = 128


def _shoot_copy(src, tmp_path, scene):
    d = tmp_path / "shoot"
    d.mkdir()
    for p in src.iterdir():
        if p.name != "scene.json":
            os.symlink(p, d / p.name)
    (d / "scene.json").write_text(json.dumps(scene))
    return d


def _measure(shoot, truth_dir):
    from iblkit.composite.metrics import box_downsample
    from iblkit.composite.pipeline import composite_shoot
    from iblkit.io import read_image
    res = composite_shoot(shoot, None, spp=SPP, downsample=F, figure=False)
    t = box_downsample(read_image(truth_dir / "truth.exr"), F)
    c = res.composite
    means, inside = {}, np.zeros(c.shape[:2], bool)
    for mf in sorted(truth_dir.glob("mask_*.exr")):
        m = box_downsample(read_image(mf)[..., :1], F)[..., 0] >= 0.999     # block wholly inside the object
        inside |= m
        means[mf.stem[5:]] = c[m].mean(0) / t[m].mean(0)
    rmse = float(np.sqrt(np.mean(((c[inside] - t[inside]) / np.maximum(t[inside], 1e-6)) ** 2)))
    return means, rmse, np.asarray(res.albedo_range.summary()["median_albedo"])


@pytest.fixture(scope="module")
def dev(shared_data):
    d = shared_data / "synthetic" / "fiatlux-dev"
    return d, json.loads((d / "truth.json").read_text()), json.loads((d / "scene.json").read_text())


@pytest.fixture(scope="module")
def proxy_result(dev):
    d, _, _ = dev
    return _measure(d, d)                  # the shoot as it is


def test_proxy_composite_meets_the_object_and_albedo_bars(dev, proxy_result):
    _, truth, _ = dev
    means, rmse, albedo = proxy_result
    for name, m in means.items():
        np.testing.assert_allclose(m, 1.0, atol=0.03, err_msg=name)
    assert rmse <= 0.05
    np.testing.assert_allclose(albedo / np.asarray(truth["walls_albedo"]["floor"]), 1.0, atol=0.03)


def test_nearest_probe_as_a_distant_map_is_at_least_3x_worse(dev, proxy_result, tmp_path):
    d, truth, scene = dev
    env = json.loads((d / "probes.json").read_text())["probes"]
    centroid = np.mean([o["center"] for o in truth["objects"]], axis=0)
    near = min(env, key=lambda p: np.linalg.norm(np.subtract(p["position"], centroid)))
    distant = {**scene, "environment": {"file": near["file"], "mapping": near["mapping"]}}
    _, rmse_distant, _ = _measure(_shoot_copy(d, tmp_path, distant), d)
    assert rmse_distant >= 3 * proxy_result[1]
