"""sun-dev (Cycles ground truth): albedo, composite and shadows against the truth (issue 5, checks 1–2).

Reduced size for the test budget: the plate, truth and masks are box-downsampled 4× (160×90; a box
filtered plate at 1/4 resolution is exactly the box mean of the full one, so the truth stays the
truth) and rendered at 256 spp. Noise at this size: from 64 to 256 spp the shadow error fell from
4.8 % to 2.7 % and the albedo error from 2.4 % to 1.4 % (∝ 1/√spp, i.e. noise-dominated with a
bias under 0.5 %), so the issue's bars (3 %, 3 %, 5 %) hold with margin at 256 spp; full-size,
higher-spp numbers are in bench/composite.py.

The light here is the shoot's *truth* light (ideal probe with the sun pixels filled, truth sun) so
that these numbers measure the compositing stage alone; test_shoot.py runs the whole pipeline
(assembly + sun recovery + composite).
"""
from __future__ import annotations

import numpy as np
import pytest

from _fixtures import downsampled_scene, truth_lighting

F = 4
SPP = 256


@pytest.fixture(scope="module")
def shoot(shared_data, require_data):
    return require_data(shared_data / "synthetic" / "sun-dev", "the sun-dev shoot")


@pytest.fixture(scope="module")
def lighting(shoot):
    return truth_lighting(shoot)


@pytest.fixture(scope="module")
def result(shoot, lighting, tmp_path_factory):
    from iblkit.composite import composite_scene
    from iblkit.composite.scene import truth_files
    cs = downsampled_scene(shoot, F, lighting)
    cs.truth = truth_files(shoot)
    # the truth holds the mirror sphere's sun caustic only as sparse fireflies (its README): pixel by
    # pixel it is the caustic-free image plus a few hot pixels, so the per-pixel bars compare against
    # plain path tracing, which at this spp finds the caustic as rarely; the caustic pass is checked
    # in sum below (test_shadow_sum_with_caustic_pass) and against its own reference elsewhere
    cs.caustics = "path"
    out = tmp_path_factory.mktemp("sun_dev")
    return composite_scene(cs, out, spp=SPP, mode="differential")


def test_shadow_sum_with_caustic_pass(shoot, lighting):
    """With the caustic pass (the default), the light summed over the shadows — truth fireflies
    included, as they carry the mirror's caustic in expectation — matches the truth."""
    from iblkit.composite import composite_scene
    from iblkit.composite.metrics import box_downsample, shadow_region
    from iblkit.io import read_image
    cs = downsampled_scene(shoot, F, lighting)
    res = composite_scene(cs, None, spp=SPP, mode="differential", figure=False)
    assert res.stats["dimmer_half"] is False and res.stats["dimmer_half_pixels"] == 0
    T = box_downsample(read_image(shoot / "truth_composite.exr"), F)
    M = box_downsample(read_image(shoot / "object_mask.exr")[..., :1], F)[..., 0]
    sh = shadow_region(T, res.plate, M)
    ratio = res.composite[sh].sum(0) / T[sh].sum(0)
    print(f"\nsun-dev shadow sum with the caustic pass, ours / truth: {np.round(ratio, 4).tolist()}")
    np.testing.assert_allclose(ratio, 1.0, atol=0.05)


def test_albedo_matches_truth(result, capsys):
    t = result.stats["truth"]
    with capsys.disabled():
        print(f"\nsun-dev {160}x{90} @ {SPP} spp (truth light): ground albedo median relative error "
              f"{100 * t['albedo_median_rel_error']:.2f} % (bar 3 %), bias per channel "
              f"{np.round(100 * np.asarray(t['albedo_bias']), 2).tolist()} %, over {t['albedo_pixels']} pixels")
    assert t["albedo_pixels"] > 0.5 * result.coverage.size
    assert t["albedo_median_rel_error"] < 0.03
    assert result.albedo_range.count_above == 0


def test_composite_matches_truth(result, capsys):
    t = result.stats["truth"]
    with capsys.disabled():
        print(f"\nsun-dev composite vs truth_composite: relative RMSE {100 * t['rel_rmse_image']:.2f} % over the "
              f"image (bar 3 %), {100 * t['rel_rmse_shadow']:.2f} % in the {t['shadow_pixels']} shadow pixels "
              f"(bar 5 %), {100 * t['rel_rmse_objects']:.2f} % on the objects; excluded: {t['excluded_truth_pixels']} "
              f"pixels (truth unconverged or sun glint) + {t.get('excluded_composite_pixels', 0)} (our fireflies); "
              f"with them: image {100 * t['rel_rmse_image_all']:.1f} %, shadows {100 * t['rel_rmse_shadow_all']:.1f} %")
    assert t["shadow_pixels"] > 100
    assert t["excluded_pixels"] < 0.01 * result.composite.shape[0] * result.composite.shape[1]
    assert t["rel_rmse_image"] < 0.03
    assert t["rel_rmse_shadow"] < 0.05


def test_shadow_is_there_and_dark(result, shoot):
    """The objects darken the ground where the truth does (sun direction, disk size)."""
    from iblkit.composite.metrics import box_downsample, shadow_region
    from iblkit.io import read_image
    T = box_downsample(read_image(shoot / "truth_composite.exr"), F)
    M = box_downsample(read_image(shoot / "object_mask.exr")[..., :1], F)[..., 0]
    sh = shadow_region(T, result.plate, M)
    ratio_truth = np.median((T / result.plate)[sh])
    ratio_ours = np.median((result.composite / result.plate)[sh])
    print(f"\nshadow depth (median composite/plate in the shadow): ours {ratio_ours:.3f}, truth {ratio_truth:.3f}")
    assert abs(ratio_ours - ratio_truth) < 0.03
    ours = shadow_region(result.composite, result.plate, M)
    iou = (ours & sh).sum() / (ours | sh).sum()
    print(f"shadow region overlap (IoU) with the truth's: {iou:.3f}")
    assert iou > 0.8


def test_object_mask_matches_truth(result, shoot):
    from iblkit.composite.metrics import box_downsample
    from iblkit.io import read_image
    M = box_downsample(read_image(shoot / "object_mask.exr")[..., :1], F)[..., 0]
    err = np.abs(result.object_mask - M)
    print(f"\nobject mask vs truth: mean |Δ| {err.mean():.4f}, total coverage {result.object_mask.sum():.1f} vs "
          f"{M.sum():.1f} pixels")
    assert abs(result.object_mask.sum() - M.sum()) < 0.01 * M.sum()
    assert np.quantile(err[M > 0], 0.99) < 0.2   # edge pixels: 256 random samples per pixel


def test_full_mode_reproduces_the_plate(result):
    """The chapter's full mode on the same renders: the local scene is the render itself, which
    reproduces the plate where the objects have no effect — here to float rounding, because the albedo
    render and the final renders share their random numbers."""
    from iblkit.composite import full_composite, render_difference
    C = full_composite(result.plate, result.render_with, result.render_without, result.object_mask,
                       result.local_coverage)
    same = (render_difference(result.render_with, result.render_without) == 0).all(-1) & (result.object_mask == 0)
    rel = np.abs(C[same] - result.plate[same]) / result.plate[same]
    print(f"\nfull mode where the objects have no effect: relative deviation from the plate: median "
          f"{np.median(rel):.1e}, 99.9 % {np.quantile(rel, 0.999):.1e}, max {rel.max():.1e} (rare paths that "
          f"meet the ground twice carry the stand-in's 0.5 in one render and ρ in the other)")
    assert np.median(rel) < 1e-6 and np.quantile(rel, 0.999) < 1e-4 and rel.max() < 0.05
    rel_all = np.abs(result.render_without - result.plate)[result.coverage > 0] / result.plate[result.coverage > 0]
    assert np.median(rel_all) < 1e-6


def test_full_mode_with_independent_samples_is_plate_to_noise(shoot, lighting):
    """With an albedo render independent of the final one, full mode reproduces the plate to noise only."""
    from iblkit.composite import composite_scene
    cs = downsampled_scene(shoot, 8, lighting)
    r = composite_scene(cs, None, spp=64, mode="full", albedo_seed=7)
    from iblkit.composite import render_difference
    far = (r.coverage > 0) & (render_difference(r.render_with, r.render_without) == 0).all(-1)
    rel = (r.composite[far] - r.plate[far]) / r.plate[far]
    print(f"\nfull mode, independent seeds, 80x45 @ 64 spp: plate reproduced with median |error| "
          f"{100 * np.median(np.abs(rel)):.2f} % and mean error {100 * rel.mean():.3f} % (noise, no bias)")
    assert np.median(np.abs(rel)) < 0.05
    assert abs(rel.mean()) < 0.01
    assert np.median(np.abs(rel)) > 1e-4   # really independent: noise is visible


def test_sunless_probe_on_sunny_plate_is_refused(shoot, lighting):
    from iblkit.composite import Lighting, composite_scene
    from iblkit.errors import IblkitError
    sunless = Lighting(probe=lighting.probe, mapping="mirrorball", sun=None)
    cs = downsampled_scene(shoot, 8, sunless)
    with pytest.raises(IblkitError, match="albedo exceeds 1") as e:
        composite_scene(cs, None, spp=16)
    assert e.value.exit_code == 3
    print(f"\nsunless probe: {e.value}")
