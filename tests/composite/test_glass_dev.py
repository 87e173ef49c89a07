"""glass-dev (bench/shoots/glass-dev, Cycles): a glass sphere under a high sun, composited.

The shoot's truth light (ideal probe, truth sun), at 1/2 size (160×90), 64 spp, caustic pass
on (the default). Two references, each for what it is good at:

1. Cycles' truth for the image and both spheres' shadows, with no pixel left out for our own noise
   (only the truth's own unconverged pixels, as test_sun_dev.py), outside the glass sphere's
   sun shadow: there Cycles holds the focused caustic only as fireflies (its README).
   Left out with it: wherever the reference's caustic exceeds 2 % of the plate. Pixel by pixel the
   truth is the image Cycles' path tracing converges to at its spp, which lacks the caustic's light
   scattered on by diffuse surfaces too (found by its rare paths only), so the bars hold plain path
   tracing (``caustics = path``, no dimmer-half rule), as test_sun_dev.py does; the caustic pass's
   composite is held to the image bar and its shadows are printed. The objects' own pixels are
   reported, not held to a bar (the sun's image in the glass is fireflies in Cycles).
2. The independent numpy tracer (tests/render/_numpy_caustics.py) for the glass sphere's sun
   caustic: over its geometric shadow, the sun's caustic light in the composite's local scene
   (its recovered albedo; caustic pass minus ``caustics = off``, sun-only light) within 10 % of
   the reference in sum, the mean over the reference's 50 brightest pixels within 25 %, and
   the brightest of those pixels among the reference's brightest.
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

from _fixtures import downsampled_scene, footprint_mean, ground_points, truth_lighting

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "render"))   # the numpy tracer

SHOOT = Path(__file__).resolve().parents[2] / "bench" / "shoots" / "glass-dev"
F, SPP = 2, int(os.environ.get("IBLKIT_GLASS_DEV_SPP", 64))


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
    cs = downsampled_scene(shoot, F, lighting)
    cs.truth = truth_files(shoot)
    out["auto"] = composite_scene(cs, None, spp=SPP, figure=False)
    cs = downsampled_scene(shoot, F, lighting)
    cs.truth, cs.caustics = truth_files(shoot), "path"
    out["path"] = composite_scene(cs, None, spp=SPP, figure=False, take_dimmer_half=False)
    return lighting, out


@pytest.fixture(scope="module")
def reference(shoot, runs):
    """The numpy tracer's sun caustic as plate radiance per pixel (the recovered albedo, ρ/π E),
    and the truth sun's direction."""
    from _numpy_caustics import sphere_caustic
    t = json.loads((shoot / "truth.json").read_text())
    sun = np.asarray(t["sun_direction"], float)
    half = math.radians(t["sun_angle_deg"] / 2)
    E_sun = np.asarray(t["sun_radiance_dn"], float) * 2 * math.pi * (1 - math.cos(half))
    C, R, ior = _glass(shoot)
    ext, bins = 1.5, 300
    E_map, _, _ = sphere_caustic([0, R, 0], R, ("glass", ior), sun, half, 1.0, extent=ext, bins=bins,
                                 n_rays=2_000_000, seed=5)
    E_px = footprint_mean(shoot, F, E_map, C, ext)
    ph = runs[1]["auto"]
    return ph.albedo / math.pi * E_px[..., None] * E_sun, sun


def _glass(shoot):
    o = next(o for o in json.loads((shoot / "scene.json").read_text())["objects"] if o["material"]["type"] == "glass")
    return np.asarray(o["sphere"]["center"], float), float(o["sphere"]["radius"]), float(o["material"]["ior"])


def _in_sun_shadow(shoot, sun, P):
    """Whether the ground points P (..., 3) are hidden from the sun's centre by the glass sphere."""
    C, R, _ = _glass(shoot)
    v = P - C
    b = v @ sun
    disc = b * b - ((v * v).sum(-1) - R * R)
    return (disc > 0) & (-b + np.sqrt(np.maximum(disc, 0.0)) > 0)


def _sun_shadow(shoot, sun, object_mask):
    """Plate pixels whose ground point the glass sphere hides from the sun's centre."""
    P, down = next(ground_points(shoot, F))
    return down & _in_sun_shadow(shoot, sun, P) & (object_mask <= 0)


def test_composite_matches_cycles_outside_the_caustic(shoot, runs, reference):
    from iblkit.composite.metrics import box_downsample, relative_rmse, shadow_region, unconverged_truth
    from iblkit.io import read_image
    lighting, res = runs
    expected, sun = reference
    ph = res["auto"]
    assert ph.stats["dimmer_half"] is False and ph.stats["dimmer_half_pixels"] == 0
    T = box_downsample(read_image(shoot / "truth_composite.exr"), F)
    M = box_downsample(read_image(shoot / "object_mask.exr")[..., :1], F)[..., 0]
    plate_max = float(read_image(shoot / "plate.exr").max())
    bad = unconverged_truth(str(shoot / "truth_composite.exr"), str(shoot / "truth_composite_relnoise.exr"), plate_max)
    bad = box_downsample(bad[..., None].astype(np.float32), F)[..., 0] > 0
    # where the sun's caustic lies (Cycles has it as fireflies only): the geometric sun shadow and
    # wherever the reference's caustic exceeds 2 % of the plate (the refracted ring reaches beyond it)
    caustic = _sun_shadow(shoot, sun, M) | (expected.max(-1) > 0.02 * ph.plate.max(-1))
    keep = ~bad & ~caustic & (M <= 0)
    sh = shadow_region(T, ph.plate, M) & keep
    # each shadow pixel belongs to the sphere whose ground contact is nearer
    P, _ = next(ground_points(shoot, F))
    C, _, _ = _glass(shoot)
    D = np.asarray(next(o for o in json.loads((shoot / "scene.json").read_text())["objects"]
                        if o["material"]["type"] == "diffuse")["sphere"]["center"], float)
    near_glass = np.hypot(*(P - C)[..., [0, 2]].transpose(2, 0, 1)) < np.hypot(*(P - D)[..., [0, 2]].transpose(2, 0, 1))
    def bars(c):
        return relative_rmse(c.composite, T, keep), relative_rmse(c.composite, T, sh & ~near_glass), \
            relative_rmse(c.composite, T, sh & near_glass)
    pt = res["path"]
    img, shd, shg = bars(pt)
    img_ph, shd_ph, shg_ph = bars(ph)
    obj = ~bad & (M > 0)
    excess = np.mean((ph.composite / T)[sh]) / np.mean((pt.composite / T)[sh]) - 1
    print(f"\nglass-dev 160x90 @ {SPP} spp vs Cycles, off the objects and the caustic: relative RMSE, plain path "
          f"tracing: image {100 * img:.2f} % (bar 3 %), the diffuse sphere's shadow {100 * shd:.2f} % over "
          f"{int((sh & ~near_glass).sum())} px (bar 5 %), the glass sphere's shadow {100 * shg:.2f} % over "
          f"{int((sh & near_glass).sum())} px (bar 5 %); with the caustic pass: image {100 * img_ph:.2f} % (bar 3 %), "
          f"shadows {100 * shd_ph:.2f} % / {100 * shg_ph:.2f} %, their mean ratio to the truth {excess:+.1%} over plain "
          f"path tracing's (the caustic's light scattered on); left out: {int(bad.sum())} unconverged truth pixels, "
          f"{int((caustic & ~bad).sum())} of the caustic (numpy reference below); on the objects (not a bar here): "
          f"{100 * relative_rmse(ph.composite, T, obj):.1f} %, median ratio "
          f"{np.median(ph.composite[obj].sum(-1) / T[obj].sum(-1)):.3f}")
    assert pt.stats["dimmer_half"] is False
    assert bad.sum() < 0.03 * bad.size
    assert (sh & ~near_glass).sum() > 100 and (sh & near_glass).sum() > 40 and keep.sum() > 0.7 * keep.size
    assert img < 0.03 and img_ph < 0.03
    assert shd < 0.05 and shg < 0.05
    # the shadows are there and as dark as the truth's
    for c in (pt, ph):
        for part in (sh & ~near_glass, sh & near_glass):
            assert abs(np.median((c.composite / c.plate)[part]) - np.median((T / c.plate)[part])) < 0.03


def test_glass_caustic_matches_numpy_reference(shoot, runs, reference):
    from iblkit.composite.pipeline import _local_scene
    from iblkit.composite.renders import RenderSettings, local_scene_objects, render_local_scene
    lighting, res = runs
    expected, sun = reference
    ph = res["auto"]
    shadow = _sun_shadow(shoot, sun, ph.object_mask)
    assert shadow.sum() > 30
    # the sun's own caustic in the composite's local scene (its recovered albedo): sun-only light,
    # caustic pass on minus Cycles' caustic filter, paths up to camera → ground → glass → glass → light
    # (max_depth 4), so that neither the sky's caustic nor sunlit ground seen through the glass — real
    # light the numpy reference does not hold — enter; the pass itself covers every chain length
    cs = downsampled_scene(shoot, F, lighting)
    meshes, _ = _local_scene(cs, [])
    rho = np.where(ph.coverage[..., None] > 0, np.maximum(ph.albedo, 0.0), 0.0).astype(np.float32)
    loc = local_scene_objects(meshes, rho, ph.plate)
    sun_only = dataclasses.replace(lighting, probe=None)
    sun_renders = [render_local_scene(cs.camera, sun_only, loc, cs.objects,
                                      RenderSettings(spp=16, seed=cs.seed, max_depth=4, version=cs.version,
                                                     caustics=m)).image for m in ("photon", "off")]
    gained = sun_renders[0] - sun_renders[1]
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
    assert none.mean() > 0.15
    assert np.array_equal(ph.composite[none], ph.plate[none])
