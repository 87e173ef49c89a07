"""glass-dev (bench/shoots/glass-dev, Cycles): a glass sphere under a high sun, composited.

The shoot's truth light (ideal probe, truth sun), at 1/2 size (160×90), 64 spp, caustic pass
on (the default). Two references, each for what it is good at:

1. Cycles' truth for the image and the shadows, with no pixel left out for our own noise
   (only the truth's own unconverged pixels, as test_sun_dev.py), outside the glass sphere's
   sun shadow: there Cycles holds the focused caustic only as fireflies (its README).
2. The independent numpy tracer (tests/render/_numpy_caustics.py) for the glass sphere's sun
   caustic: over its geometric shadow, the light the composite gains from caustics (the
   composite minus its ``caustics = off`` twin, less the environment's own caustic through
   the glass, path traced without the sun) within 10 % of the reference in sum, the mean over
   the reference's 50 brightest pixels within 25 %, and the brightest gained pixel among them.
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from _fixtures import downsampled_scene, truth_lighting

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "render"))   # the numpy tracer

SHOOT = Path(__file__).resolve().parents[2] / "bench" / "shoots" / "glass-dev"
F, SPP = 2, 64


@pytest.fixture(scope="module")
def shoot():
    shoot = Path(os.environ.get("IBLKIT_GLASS_DEV", SHOOT))
    assert (shoot / "truth.json").is_file(), f"{shoot}: the glass-dev shoot is part of the repository"
    return shoot


@pytest.fixture(scope="module")
def runs(shoot):
    from iblkit.composite import composite_scene
    from iblkit.composite.scene import truth_files
    lighting = truth_lighting(shoot)
    out = {}
    for mode in ("auto", "off"):
        cs = downsampled_scene(shoot, F, lighting)
        cs.truth = truth_files(shoot)
        cs.caustics = mode
        out[mode] = composite_scene(cs, None, spp=SPP, figure=False)
    return lighting, out


def _glass(shoot):
    o = next(o for o in json.loads((shoot / "scene.json").read_text())["objects"] if o["material"]["type"] == "glass")
    return np.asarray(o["sphere"]["center"], float), float(o["sphere"]["radius"]), float(o["material"]["ior"])


def _ground_points(shoot, S=1):
    """Per plate pixel (1/F size) and sub-sample: the ray's point on y = 0 and whether it goes down."""
    cam = json.loads((shoot / "scene.json").read_text())["camera"]
    W, H = cam["width"] // F, cam["height"] // F
    pos = np.asarray(cam["position"], float)
    f = np.asarray(cam["look_at"], float) - pos
    f /= np.linalg.norm(f)
    r = np.cross(f, cam["up"])
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    t = math.tan(math.radians(cam["vfov_deg"] / 2))
    for k in range(S * S):
        cols, rows = np.meshgrid(np.arange(W) + (k % S + 0.5) / S, np.arange(H) + (k // S + 0.5) / S)
        d = f + ((2 * cols / W - 1) * t * W / H)[..., None] * r + ((1 - 2 * rows / H) * t)[..., None] * u
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        down = d[..., 1] < 0
        yield pos + d * (-pos[1] / np.where(down, d[..., 1], -1.0))[..., None], down


def _sun_shadow(shoot, sun, object_mask):
    """Plate pixels whose ground point the glass sphere hides from the sun's centre."""
    C, R, _ = _glass(shoot)
    P, down = next(_ground_points(shoot))
    v = P - C
    b = v @ sun
    disc = b * b - ((v * v).sum(-1) - R * R)
    return down & (disc > 0) & (-b + np.sqrt(np.maximum(disc, 0.0)) > 0) & (object_mask <= 0)


def test_composite_matches_cycles_outside_the_caustic(shoot, runs):
    from iblkit.composite.metrics import box_downsample, relative_rmse, shadow_region, unconverged_truth
    from iblkit.io import read_image
    lighting, res = runs
    ph = res["auto"]
    assert ph.stats["dimmer_half"] is False and ph.stats["dimmer_half_pixels"] == 0
    T = box_downsample(read_image(shoot / "truth_composite.exr"), F)
    M = box_downsample(read_image(shoot / "object_mask.exr")[..., :1], F)[..., 0]
    plate_max = float(read_image(shoot / "plate.exr").max())
    bad = unconverged_truth(str(shoot / "truth_composite.exr"), str(shoot / "truth_composite_relnoise.exr"), plate_max)
    bad = box_downsample(bad[..., None].astype(np.float32), F)[..., 0] > 0
    caustic = _sun_shadow(shoot, np.asarray(lighting.sun["direction"], float), M)
    keep = ~bad & ~caustic
    sh = shadow_region(T, ph.plate, M) & ~caustic
    img, shd = relative_rmse(ph.composite, T, keep), relative_rmse(ph.composite, T, sh & keep)
    print(f"\nglass-dev 160x90 @ {SPP} spp vs Cycles: relative RMSE image {100 * img:.2f} % (bar 3 %), shadow "
          f"{100 * shd:.2f} % over {int((sh & keep).sum())} px (bar 5 %); left out: {int(bad.sum())} unconverged truth "
          f"pixels and the {int(caustic.sum())} pixels of the glass sphere's sun shadow (numpy reference below)")
    assert bad.sum() < 0.01 * bad.size
    assert (sh & keep).sum() > 50
    assert img < 0.03
    assert shd < 0.05
    # the shadow is there and as dark as the truth's
    assert abs(np.median((ph.composite / ph.plate)[sh]) - np.median((T / ph.plate)[sh])) < 0.03


def test_glass_caustic_matches_numpy_reference(shoot, runs):
    from _numpy_caustics import sphere_caustic
    from iblkit.composite.pipeline import _local_scene
    from iblkit.composite.renders import RenderSettings, local_scene_objects, render_local_scene
    lighting, res = runs
    ph, off = res["auto"], res["off"]
    t = json.loads((shoot / "truth.json").read_text())
    sun = np.asarray(t["sun_direction"], float)
    half = math.radians(t["sun_angle_deg"] / 2)
    E_sun = np.asarray(t["sun_radiance_dn"], float) * 2 * math.pi * (1 - math.cos(half))
    C, R, ior = _glass(shoot)
    ext, bins = 1.5, 300
    E_map, _, _ = sphere_caustic([0, R, 0], R, ("glass", ior), sun, half, 1.0, extent=ext, bins=bins,
                                 n_rays=2_000_000, seed=5)
    E_px = 0.0
    S = 4
    for P, down in _ground_points(shoot, S):
        ix = np.floor((P[..., 0] - C[0] + ext) / (2 * ext / bins)).astype(int)
        iz = np.floor((P[..., 2] - C[2] + ext) / (2 * ext / bins)).astype(int)
        ok = down & (ix >= 0) & (ix < bins) & (iz >= 0) & (iz < bins)
        E_px = E_px + np.where(ok, E_map[np.clip(iz, 0, bins - 1), np.clip(ix, 0, bins - 1)], 0.0) / (S * S)
    shadow = _sun_shadow(shoot, sun, ph.object_mask)
    assert shadow.sum() > 30
    expected = ph.albedo / math.pi * E_px[..., None] * E_sun
    # the environment's own caustic through the glass (not in the reference): no sun, same albedo
    cs = downsampled_scene(shoot, F, lighting)
    meshes, _ = _local_scene(cs, [])
    rho = np.where(ph.coverage[..., None] > 0, np.maximum(ph.albedo, 0.0), 0.0).astype(np.float32)
    loc = local_scene_objects(meshes, rho, ph.plate)
    nosun = dataclasses.replace(lighting, sun=None)
    env = [render_local_scene(cs.camera, nosun, loc, cs.objects,
                              RenderSettings(spp=SPP, seed=cs.seed, max_depth=cs.max_depth, version=cs.version,
                                             caustics=m)).image for m in ("path", "off")]
    gained = ph.composite - off.composite - (env[0] - env[1])
    ratio = gained[shadow].sum(0) / expected[shadow].sum(0)
    lum = lambda x: x[..., 0] * 0.2126 + x[..., 1] * 0.7152 + x[..., 2] * 0.0722  # noqa: E731
    top = np.argsort(np.where(shadow, lum(expected), -1.0).ravel())[-50:]
    peak = lum(gained).ravel()[top].mean() / lum(expected).ravel()[top].mean()
    print(f"\nglass-dev caustic over the sun shadow ({int(shadow.sum())} px), ours / numpy: sum "
          f"{np.round(ratio, 3).tolist()}, mean over the reference's 50 brightest {peak:.3f}")
    np.testing.assert_allclose(ratio, 1.0, atol=0.10)
    assert abs(peak - 1) < 0.25
    # the focused spot is there: the brightest gained pixel lies among the reference's brightest
    assert np.argmax(np.where(shadow, lum(gained), -1.0)) in set(top.tolist())


def test_plate_reproduced_where_objects_have_no_effect(runs):
    from iblkit.composite.differential import render_difference
    _, res = runs
    ph = res["auto"]
    none = (render_difference(ph.render_with, ph.render_without) == 0).all(-1) & (ph.object_mask <= 0)
    assert none.mean() > 0.3
    assert np.array_equal(ph.composite[none], ph.plate[none])
