"""The render-xcheck scene against Cycles' converged 4096-spp render (reduced for test time).

The full-resolution check with the issue's bars is ``bench/render.py``. Here: the whole
frame at 128 spp, compared 2×2-binned (240×135). Our noise at that count (measured: per
binned pixel σ ≈ 0.9 % in the ground) keeps the median per-pixel error under the issue's
1 % bar; blocks of 4×4 binned pixels (8×8 original) have σ ≈ 0.25 %, far under 2 %. Blocks
where Cycles' own noise estimate (cycles_render_sigma.exr) exceeds 5 % of the value —
its fireflies, which no amount of our samples can match — are left out and counted.
The mirror's sun-disk pixel is rendered alone at 2^18 spp (our σ ≈ 1.5 %).
"""
from __future__ import annotations

import numpy as np
import pytest

from iblkit.render import load_scene, render
from iblkit.render.xcheck import compare_binned, luminance


@pytest.fixture(scope="module")
def xrender(xcheck):
    sc = load_scene(xcheck / "scene.json")              # the file as it is
    return sc, render(sc, spp=128, seed=7, aovs=("mask",))


def test_xcheck_scene_loads_as_is(xcheck):
    sc = load_scene(xcheck / "scene.json")
    assert sc.spec["camera"]["width"] == 480 and sc.spec["render"]["max_depth"] == 10
    assert len(sc.spec["suns"]) == 1 and len(sc.spec["objects"]) == 7


def test_xcheck_matches_cycles(xcheck, xrender):
    from iblkit.io import read_image
    _, res = xrender
    ref = read_image(xcheck / "cycles_render.exr")
    sigma = read_image(xcheck / "cycles_render_sigma.exr")
    mask = read_image(xcheck / "sun_caustic_mask.png", channels=1)[..., 0] > 0.5
    m = compare_binned(res.image, ref, mask, sigma, binning=2)
    assert m["median_rel"] < 0.01, m
    assert m["block_rel_rmse"] < 0.02, m
    assert m["cycles_noisy_blocks_fraction"] < 0.01, m
    # the patches of the README's table: mean ratio within 1 %
    for (r0, r1), (c0, c1) in [((235, 265), (20, 110)), ((170, 200), (380, 460)), ((135, 157), (137, 159)),
                               ((185, 205), (228, 252)), ((95, 125), (80, 110)), ((0, 40), (0, 480))]:
        ratio = res.image[r0:r1, c0:c1].mean((0, 1)) / ref[r0:r1, c0:c1].mean((0, 1))
        np.testing.assert_allclose(ratio, 1.0, atol=0.01)


def test_xcheck_mask_aov_names_objects(xrender):
    sc, res = xrender
    assert res.object_names == ["ground", "box_red", "box_blue", "sphere_diffuse", "sphere_mirror",
                                "sphere_glass", "suzanne"]
    m = res.aovs["mask.sphere_mirror"]
    assert m[128, 228] == 1.0 and m[10, 10] == 0.0
    assert np.all(res.aovs["mask"].sum(-1) <= 1.0 + 1e-6)


def test_xcheck_sun_disk_in_the_mirror(xcheck):
    from iblkit.io import read_image
    ref = read_image(xcheck / "cycles_render.exr")
    sigma = read_image(xcheck / "cycles_render_sigma.exr")
    sc = load_scene(xcheck / "scene.json")
    r, c = 122, 234                                     # Cycles' brightest mirror pixel: the disk
    img = render(sc, spp=1 << 18, seed=3, aovs=(), crop=(r, c, 1, 1)).image[0, 0]
    ratio = luminance(img) / luminance(ref[r, c])
    # the disk covers 0.8 % of this pixel; Cycles' own σ here is 7.6 % (sigma map)
    s = luminance(sigma[r, c]) / luminance(ref[r, c])
    assert abs(ratio - 1) < 0.10 and abs(ratio - 1) < 3 * s + 0.03, (ratio, s)
    # a delta sun (or a sun invisible to BSDF rays) would leave only the environment (< 1 %)
    assert luminance(img) > 100
