"""The whole pipeline from a shoot folder: ``iblkit composite --shoot`` (assembly → sun → composite).

sun-dev at 1/4 resolution (160×90, box-downsampled plate and truth) and 256 spp: see test_sun_dev.py
for why these bars hold at this size with margin (noise measured at 64 and 256 spp). Full size is in
bench/composite.py. Nothing here is tuned to sun-dev: the sun and probe come from the sun stage.
"""
from __future__ import annotations

import json

import numpy as np
import pytest


@pytest.fixture(scope="module")
def shoot(shared_data, require_data):
    return require_data(shared_data / "synthetic" / "sun-dev", "the sun-dev shoot")


def test_shoot_end_to_end(shoot, tmp_path, capsys):
    from iblkit.cli import main
    out = tmp_path / "out"
    # per-pixel bars against a truth whose mirror caustic is sparse fireflies: compare plain path
    # tracing (test_sun_dev.py checks the caustic pass in the shadows' sum)
    rc = main(["composite", "--shoot", str(shoot), "--out", str(out), "--spp", "256", "--downsample", "4", "--json",
               "--caustics", "path"])
    assert rc == 0
    s = json.loads(capsys.readouterr().out)
    t = s["stats"]["truth"]
    with capsys.disabled():
        print(f"\niblkit composite --shoot sun-dev (160x90, 256 spp, sun from the sun stage): "
              f"albedo median error {100 * t['albedo_median_rel_error']:.2f} % (bar 3 %), composite relative "
              f"RMSE {100 * t['rel_rmse_image']:.2f} % (bar 3 %), shadows {100 * t['rel_rmse_shadow']:.2f} % "
              f"(bar 5 %), objects {100 * t['rel_rmse_objects']:.2f} %; {s['stats']['timings']['total_s']:.1f} s")
    assert t["albedo_median_rel_error"] < 0.03
    assert t["rel_rmse_image"] < 0.03
    assert t["rel_rmse_shadow"] < 0.05
    assert s["albedo"]["out_of_range_above_1"] == 0
    for name in ("composite.exr", "composite.png", "albedo.exr", "irradiance.exr", "object_mask.exr",
                 "composite_figure.png"):
        assert (out / name).is_file()


def test_shoot_camera_from_points(shoot, tmp_path):
    """--points: the camera solved from marked correspondences (here: made from the scene's camera
    with 0.3 px of marking noise) gives the composite, and the solve is reported."""
    from iblkit.composite import camera_from_dict, composite_shoot
    cam = camera_from_dict(json.loads((shoot / "scene.json").read_text())["camera"])
    rng = np.random.default_rng(0)
    P = np.c_[rng.uniform(-2, 2, 12), rng.uniform(0, 0.6, 12), rng.uniform(-3, 1, 12)]
    xy, _ = cam.project(P)
    xy = xy + rng.normal(0, 0.3, xy.shape)
    f = tmp_path / "points.csv"
    f.write_text("x_px,y_px,X,Y,Z\n" + "\n".join(",".join(f"{v:.6f}" for v in (*a, *b)) for a, b in zip(xy, P)))
    r = composite_shoot(shoot, None, spp=4, points=f, downsample=8, figure=False)
    cs = r.camera_solve
    assert cs is not None and cs.focal_solved
    assert cs.reprojection_rms_px < 1.0
    assert abs(cs.camera.vfov_deg - 40.0) < 0.5
    assert "camera_solve" in r.summary()


def test_truth_files_read_both_layouts(shared_data):
    # sun shoots: truth_composite.exr + object_mask.exr; scene-only shoots: truth.exr + mask_<object>.exr
    from iblkit.composite.scene import truth_files
    sun = truth_files(shared_data / "synthetic" / "sun-dev")
    assert sun["layout"] == "sun" and sun["composite"].endswith("truth_composite.exr") and "object_mask" in sun
    ilf = truth_files(shared_data / "synthetic" / "ilf-dev", ["sphere_white", "suzanne", "nothing"])
    assert ilf["layout"] == "scene-only" and ilf["composite"].endswith("truth.exr")
    assert ilf["composite_nocaustics"].endswith("truth_nocaustics.exr")
    assert sorted(ilf["object_masks"]) == ["sphere_white", "suzanne"]
