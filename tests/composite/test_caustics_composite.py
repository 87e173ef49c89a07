"""A glass sphere composited into sun-dev: its focused caustic is there, and measured.

sun-dev's plate and light (its truth light, at 1/4 size), a glass sphere (IOR 1.5) on the
ground in place of the mirror sphere. There is no Cycles render of this shoot (bpy is not
installed here), so the reference is the independent numpy tracer
(tests/render/_numpy_caustics.py) for the sun's caustic of an analytic sphere on a plane,
averaged over each pixel's footprint on the ground and turned into the composite's units
with the recovered albedo (differential compositing adds ρ/π · ΔE). Over the sphere's
geometric sun shadow, the light the composite gains from caustics — the photon composite
minus the ``caustics = off`` one, less the environment's own caustic through the glass
(path traced, no sun, same albedo) — is within 10 % of the reference in sum, and its mean
over the reference's 50 brightest pixels within 25 %. With the caustic pass on, the
dimmer-half rule is off by default, and pixels the objects do not affect reproduce the
plate exactly, with and without ``denoise``.
"""
from __future__ import annotations

import dataclasses
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from _fixtures import downsampled_scene, footprint_mean, ground_points, truth_lighting

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "render"))   # the numpy tracer lives there

F, SPP = 4, 64
C, R = np.array([0.9, 0.25, 0.8]), 0.25


@pytest.fixture(scope="module")
def shoot(shared_data, require_data):
    return require_data(shared_data / "synthetic" / "sun-dev", "the sun-dev shoot")


def _scene(shoot, lighting, caustics):
    cs = downsampled_scene(shoot, F, lighting)
    cs.objects = [o for o in cs.objects if "mirror" not in o["name"]] + [
        {"name": "glass_sphere", "sphere": {"center": C.tolist(), "radius": R},
         "material": {"type": "glass", "ior": 1.5}}]
    cs.caustics = caustics
    return cs


@pytest.fixture(scope="module")
def runs(shoot):
    from iblkit.composite import composite_scene
    lighting = truth_lighting(shoot)
    out = {m: composite_scene(_scene(shoot, lighting, m), None, spp=SPP, figure=False)
           for m in ("auto", "off")}
    out["denoised"] = composite_scene(_scene(shoot, lighting, "auto"), None, spp=SPP, figure=False, denoise=True)
    return lighting, out


def test_glass_caustic_in_composite_matches_numpy_reference(shoot, runs):
    from _numpy_caustics import sphere_caustic  # noqa: E402
    from iblkit.composite.pipeline import _local_scene
    from iblkit.composite.renders import RenderSettings, local_scene_objects, render_local_scene
    lighting, res = runs
    ph, off = res["auto"], res["off"]
    assert ph.stats["dimmer_half"] is False and ph.stats["dimmer_half_pixels"] == 0
    t = json.loads((shoot / "truth.json").read_text())
    sun = np.asarray(t["sun_direction"], float)
    half = math.radians(t["sun_angle_deg"] / 2)
    E_sun = np.asarray(t["sun_radiance_dn"], float) * 2 * math.pi * (1 - math.cos(half))
    ext, bins = 1.5, 300
    E_map, _, _ = sphere_caustic([0, R, 0], R, ("glass", 1.5), sun, half, 1.0, extent=ext, bins=bins,
                                 n_rays=2_000_000, seed=5)
    E_px = footprint_mean(shoot, F, E_map, C, ext)
    P, down = next(ground_points(shoot, F))
    v = P - C
    b = v @ sun
    disc = b * b - ((v * v).sum(-1) - R * R)
    shadow = down & (disc > 0) & (-b + np.sqrt(np.maximum(disc, 0.0)) > 0) & (ph.object_mask <= 0)
    assert shadow.sum() > 30
    expected = ph.albedo / math.pi * E_px[..., None] * E_sun
    # the environment's own caustic through the glass (not in the reference): no sun, same albedo
    cs = _scene(shoot, lighting, "path")
    meshes, _ = _local_scene(cs, [])
    rho = np.where(ph.coverage[..., None] > 0, np.maximum(ph.albedo, 0.0), 0.0).astype(np.float32)
    loc = local_scene_objects(meshes, rho, ph.plate)
    nosun = dataclasses.replace(lighting, sun=None)
    env = [render_local_scene(cs.camera, nosun, loc, cs.objects,
                              RenderSettings(spp=256, seed=cs.seed, max_depth=cs.max_depth, version=cs.version,
                                             caustics=m)).image for m in ("path", "off")]
    gained = ph.composite - off.composite - (env[0] - env[1])
    ratio = gained[shadow].sum(0) / expected[shadow].sum(0)
    np.testing.assert_allclose(ratio, 1.0, atol=0.10)
    lum = lambda x: x[..., 0] * 0.2126 + x[..., 1] * 0.7152 + x[..., 2] * 0.0722  # noqa: E731
    top = np.argsort(np.where(shadow, lum(expected), -1.0).ravel())[-50:]
    assert abs(lum(gained).ravel()[top].mean() / lum(expected).ravel()[top].mean() - 1) < 0.25
    # the focused spot is there: the brightest gained pixel lies among the reference's brightest
    assert np.argmax(np.where(shadow, lum(gained), -1.0)) in set(top.tolist())
    # and denoising keeps it (the caustic pass's light is kept out of the denoiser: blurred, the
    # spot's brightest pixels lost a third of their light)
    gained_dn = res["denoised"].composite - off.composite - (env[0] - env[1])
    np.testing.assert_allclose(gained_dn[shadow].sum(0) / expected[shadow].sum(0), 1.0, atol=0.10)
    assert abs(lum(gained_dn).ravel()[top].mean() / lum(expected).ravel()[top].mean() - 1) < 0.25


def test_plate_reproduced_where_objects_have_no_effect(runs):
    from iblkit.composite.differential import render_difference
    _, res = runs
    ph, dn = res["auto"], res["denoised"]
    none = (render_difference(ph.render_with, ph.render_without) == 0).all(-1) & (ph.object_mask <= 0)
    assert none.mean() > 0.3
    assert np.array_equal(ph.composite[none], ph.plate[none])
    # denoised (its renders also take the albedo and normal AOVs: other kernels, other rounding):
    # where the objects have no effect still the plate bit for bit, and the rest changed
    none_dn = (render_difference(dn.render_with, dn.render_without) == 0).all(-1) & (dn.object_mask <= 0)
    assert dn.stats["denoised"] and none_dn.mean() > 0.3
    assert np.array_equal(dn.composite[none_dn], dn.plate[none_dn])
    assert np.mean(dn.composite[~none_dn] != ph.composite[~none_dn]) > 0.5
