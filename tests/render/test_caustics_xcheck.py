"""The caustic pass on render-xcheck (its meshes as they are), smaller than bench/caustics.py.

1. The caustic irradiance the pass leaves on the ground mesh against the independent numpy
   tracer (tests/render/_numpy_caustics.py) for the README's analytic mirror sphere
   (reflectivity 0.9) and glass sphere (IOR 1.5) under its 0.53° sun, binned at 2 cm; other
   objects are not in the reference (their shadows on these caustics are small): sum within
   3 %, mean over the reference's brightest bins (> 5 % of its peak) within 5 %.
2. A crop around the two spheres at 2 × 32 spp against Cycles: outside ``sun_caustic_mask.png``
   no 4×4 block whose Cycles block σ ≤ 5 % is off by more than 25 %; inside it, our own
   per-pixel noise (two seeds) has a median under 10 %. (Inside the mask Cycles' blocks do not
   hold the caustics — its 4096 spp find the mirror's reflected sunlight ~0.3 times per block —
   so they are no reference there; check 1 is.)
"""
from __future__ import annotations

import math

import numpy as np

from _numpy_caustics import sphere_caustic
from iblkit.render import load_scene, render
from iblkit.render.build import build_mitsuba_scene
from iblkit.render.caustics import irradiance_along
from iblkit.render.xcheck import block_means, luminance

EXT, BINS = 2.0, 200          # 2 cm bins over x, z ∈ [−2, 2]


def test_xcheck_ground_caustic_matches_numpy_reference(xcheck):
    sc = load_scene(xcheck / "scene.json")
    assert sc.spec["render"]["caustics"] == "auto"
    sun = sc.spec["suns"][0]
    E = np.asarray(sun["radiance"]) * 2 * math.pi * sun["one_minus_cos"]
    ref = np.zeros((BINS, BINS))
    for k, (c, mat) in enumerate([((-0.15, 0.3, -0.6), ("mirror", 0.9)), ((0.75, 0.3, 0.2), ("glass", 1.5))]):
        # the reference puts the sphere above the origin on 1 cm bins: shift it to its place
        e, _, _ = sphere_caustic([0, 0.3, 0], 0.3, mat, sun["direction"], math.radians(0.265), E[0], extent=EXT,
                                 bins=2 * BINS, n_rays=1_000_000, seed=11 + k)
        e = np.roll(np.roll(e, int(round(c[2] / 0.01)), axis=0), int(round(c[0] / 0.01)), axis=1)
        ref += e.reshape(BINS, 2, BINS, 2).mean(axis=(1, 3))
    mscene, integ, _ = build_mitsuba_scene(sc, ())
    cmap = integ.cfg.caustic_map
    assert cmap is not None
    sub = 4
    x = -EXT + (np.arange(BINS * sub) + 0.5) * (2 * EXT / BINS) / sub
    X, Z = np.meshgrid(x, x)
    o = np.stack([X.ravel(), np.full(X.size, -1.0), Z.ravel()], axis=1)   # from below: the ground first
    ours = irradiance_along(mscene, cmap, o, np.tile([0.0, 1.0, 0.0], (X.size, 1)))[:, 0]
    ours = ours.reshape(BINS * sub, BINS * sub).reshape(BINS, sub, BINS, sub).mean(axis=(1, 3))
    assert abs(ours.sum() / ref.sum() - 1) < 0.03, ours.sum() / ref.sum()
    bright = ref > 0.05 * ref.max()
    assert bright.sum() > 20
    assert abs(ours[bright].mean() / ref[bright].mean() - 1) < 0.05


def test_xcheck_crop_against_cycles(xcheck):
    from iblkit.io import read_image
    sc = load_scene(xcheck / "scene.json")
    r0, c0, h, w = 120, 196, 64, 144          # both spheres, their shadows and caustics
    a, b = (render(sc, spp=32, seed=s, aovs=(), crop=(r0, c0, h, w)).image.astype(np.float64) for s in (1, 2))
    ref = read_image(xcheck / "cycles_render.exr").astype(np.float64)[r0:r0 + h, c0:c0 + w]
    sig = read_image(xcheck / "cycles_render_sigma.exr").astype(np.float64)[r0:r0 + h, c0:c0 + w]
    mask = (read_image(xcheck / "sun_caustic_mask.png", channels=1)[..., 0] > 0.5)[r0:r0 + h, c0:c0 + w]
    assert mask.mean() > 0.1
    cb = luminance(block_means(ref))
    keep = (np.sqrt(block_means(luminance(sig) ** 2) / 16) <= 0.05 * cb) & ~(block_means(mask.astype(float)) > 0)
    assert keep.sum() > 100
    rel = np.abs(luminance(block_means((a + b) / 2)) / cb - 1)
    assert np.all(rel[keep] < 0.25), rel[keep].max()
    ya, yb = luminance(a), luminance(b)
    noise = np.abs(ya - yb) / math.sqrt(2) / np.maximum((ya + yb) / 2, 1e-6)
    assert np.median(noise[mask]) < 0.10, np.median(noise[mask])
