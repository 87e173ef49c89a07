"""The render-xcheck scene against Cycles' converged 4096-spp render (reduced for test time).

The full-resolution check with the issue's bars is ``bench/render.py``. Here: the whole
frame at 2 × 64 spp (two independent halves, so that we have our own noise estimate),
compared 2×2-binned (240×135). Our noise at that count (measured: per binned pixel
σ ≈ 0.9 % in the ground) keeps the median per-pixel error under the issue's 1 % bar
(measured 0.62 %); blocks of 4×4 binned pixels (8×8 original) have σ ≈ 0.25 %, far under
2 % (measured 0.61 %). Blocks where either renderer's own noise estimate (Cycles':
cycles_render_sigma.exr; ours: |A − B|/2) exceeds 5 % of the value are fireflies — sun
caustics via the mirror/glass found by chance, in both renderers — which no finite
sample count of the other renderer matches: they are left out and counted (< 1.5 %).
The mirror's sun-disk pixel is rendered alone at 2^18 spp (our σ ≈ 1.5 %).
"""
from __future__ import annotations

import numpy as np
import pytest

from iblkit.render import load_scene, render
from iblkit.render.xcheck import compare_binned, luminance, render_halves


@pytest.fixture(scope="module")
def xrender(xcheck):
    sc = load_scene(xcheck / "scene.json")              # the file as it is
    return sc, render_halves(sc, 128, seeds=(7, 8))


def test_xcheck_scene_loads_as_is(xcheck):
    sc = load_scene(xcheck / "scene.json")
    assert sc.spec["camera"]["width"] == 480 and sc.spec["render"]["max_depth"] == 10
    assert len(sc.spec["suns"]) == 1 and len(sc.spec["objects"]) == 7


def test_xcheck_matches_cycles(xcheck, xrender):
    from iblkit.io import read_image
    _, (img, ours_sigma) = xrender
    ref = read_image(xcheck / "cycles_render.exr")
    sigma = read_image(xcheck / "cycles_render_sigma.exr")
    mask = read_image(xcheck / "sun_caustic_mask.png", channels=1)[..., 0] > 0.5
    m = compare_binned(img, ref, mask, sigma, binning=2, ours_sigma=ours_sigma)
    assert m["median_rel"] < 0.01, m
    assert m["block_rel_rmse"] < 0.02, m
    assert m["noisy_blocks_fraction"] < 0.015, m
    # the patches of the README's table: mean ratio within 1 %
    for (r0, r1), (c0, c1) in [((235, 265), (20, 110)), ((170, 200), (380, 460)), ((135, 157), (137, 159)),
                               ((185, 205), (228, 252)), ((95, 125), (80, 110)), ((0, 40), (0, 480))]:
        ratio = img[r0:r1, c0:c1].mean((0, 1)) / ref[r0:r1, c0:c1].mean((0, 1))
        np.testing.assert_allclose(ratio, 1.0, atol=0.01)


def test_xcheck_mask_aov_names_objects(xcheck):
    sc = load_scene(xcheck / "scene.json")
    res = render(sc, spp=4, aovs=("mask",))
    assert res.object_names == ["ground", "box_red", "box_blue", "sphere_diffuse", "sphere_mirror",
                                "sphere_glass", "suzanne"]
    m = res.aovs["mask.sphere_mirror"]
    assert m[128, 228] == 1.0 and m[10, 10] == 0.0
    assert np.all(res.aovs["mask"].sum(-1) <= 1.0 + 1e-6)
    assert res.aovs["index"][128, 228] == 4 and res.aovs["index"][10, 10] == -1


def test_xcheck_sun_disk_in_the_mirror(xcheck):
    from iblkit.io import read_image
    from iblkit.render.xcheck import sphere_sun_pixel
    ref = read_image(xcheck / "cycles_render.exr")
    sigma = read_image(xcheck / "cycles_render_sigma.exr")
    sc = load_scene(xcheck / "scene.json")
    sun = sc.spec["suns"][0]
    r, c = 122, 234                                     # Cycles' brightest mirror pixel: the disk
    img = luminance(render(sc, spp=1 << 19, seed=3, aovs=(), crop=(r, c, 1, 1)).image[0, 0])
    # an independent numpy ray trace of an exact sphere (no Mitsuba): the disk covers 0.9 % of
    # the pixel; σ ≈ 1.1 % for our render, 1.0 % for the 2^20-ray trace
    ana = luminance(sphere_sun_pixel((r, c), (-0.15, 0.3, -0.6), 0.3, sun["direction"], 0.53, sun["radiance"],
                                     "mirror", n=1 << 20))
    assert abs(img / ana - 1) < 0.05, (img, ana)
    # Cycles: the 10 % bar (its own σ here is 7.6 %, from the sigma map)
    ratio = img / luminance(ref[r, c])
    assert abs(ratio - 1) < 0.10, (ratio, luminance(sigma[r, c]) / luminance(ref[r, c]))
    # a delta sun (or a sun invisible to BSDF rays) would leave only the environment (< 1 %)
    assert img > 100
