"""``render.caustics = "photon"``: the caustic pass against an independent numpy ray tracer.

A glass sphere (IOR 1.5, exact Fresnel) and a mirror sphere (reflectivity 0.9) rest on a
diffuse plane under a 0.53° sun at 60° elevation. The reference (tests/render/_numpy_caustics.py)
traces parallel rays analytically and bins them on the plane; the caustic map is read back on
the same bins. Checks: the caustic power on the plane within 3 %, the mean irradiance over the
reference's peak region (bins above half its maximum) within 5 %.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from _numpy_caustics import sphere_caustic
from iblkit.render import load_scene
from iblkit.render.build import build_mitsuba_scene
from iblkit.render.caustics import irradiance_along

ELEVATION = math.radians(60.0)
SUN = [0.0, math.sin(ELEVATION), math.cos(ELEVATION)]
HALF = math.radians(0.265)
R = 0.3
EXTENT, BINS = 1.5, 300          # the reference's 1 cm bins over [−1.5, 1.5]² m


def _scene(material: dict, photons: int, seed: int = 0) -> dict:
    return {"camera": {"position": [0, 5.0, 0.0], "look_at": [0, 0.0, 0.0], "up": [0, 0, -1],
                       "projection": "orthographic", "ortho_height": 2.0, "width": 8, "height": 8},
            "sun": {"direction": SUN, "diameter_deg": 0.53, "irradiance": 1.0},
            "objects": [
                {"name": "ball", "sphere": {"center": [0, R, 0], "radius": R}, "material": material},
                {"name": "floor", "rectangle": {"center": [0.0, 0.0, 0.0], "normal": [0, 1, 0],
                                                "size": [2 * EXTENT, 2 * EXTENT]},
                 "material": {"type": "diffuse", "reflectance": 0.5}}],
            "render": {"caustics": "photon", "caustic_photons": photons, "seed": seed}}


def _caustic_map(material, photons, seed=0):
    scene = load_scene(_scene(material, photons, seed))
    mscene, integ, _ = build_mitsuba_scene(scene, ())
    cmap = integ.cfg.caustic_map
    assert cmap is not None and cmap.n_deposited > 0
    return mscene, cmap


def _read_back(mscene, cmap, sub=8):
    """The map's E averaged over each reference bin (sub × sub rays from below the plane)."""
    step = 2 * EXTENT / BINS
    c = -EXTENT + (np.arange(BINS * sub) + 0.5) * step / sub
    X, Z = np.meshgrid(c, c)
    o = np.stack([X.ravel(), np.full(X.size, -1.0), Z.ravel()], axis=1)
    d = np.tile([0.0, 1.0, 0.0], (X.size, 1))
    E = irradiance_along(mscene, cmap, o, d)[:, 0].reshape(BINS * sub, BINS * sub)
    return E.reshape(BINS, sub, BINS, sub).mean(axis=(1, 3))


@pytest.mark.parametrize("material, ref_material", [
    ({"type": "glass", "ior": 1.5}, ("glass", 1.5)),
    ({"type": "mirror", "reflectivity": 0.9}, ("mirror", 0.9)),
])
def test_caustic_pass_matches_numpy_reference(material, ref_material):
    # two independent halves of the reference: one picks the peak region, the other measures it
    # (picking bins by their own noisy values would bias their mean upward)
    pick, _, power_a = sphere_caustic([0, R, 0], R, ref_material, SUN, HALF, 1.0, extent=EXTENT, bins=BINS,
                                      n_rays=1_500_000, seed=7)
    ref, _, power_b = sphere_caustic([0, R, 0], R, ref_material, SUN, HALF, 1.0, extent=EXTENT, bins=BINS,
                                     n_rays=1_500_000, seed=8)
    ref_power = (power_a + power_b) / 2
    mscene, cmap = _caustic_map(material, 1 << 22)
    ours = _read_back(mscene, cmap, sub=8)
    # the photons deposited on the plane, and the map read back over the same area
    assert abs(cmap.power[0] / ref_power - 1) < 0.03, (cmap.power, ref_power)
    step = 2 * EXTENT / BINS
    assert abs(ours.sum() * step * step / ref_power - 1) < 0.03
    peak = pick > 0.5 * pick.max()
    assert peak.sum() >= 4
    ratio = ours[peak].mean() / ref[peak].mean()
    assert abs(ratio - 1) < 0.05, (ratio, peak.sum())
    # and the brightest spot sits where the reference has it (within a bin of its peak region)
    iz, ix = np.unravel_index(np.argmax(ours), ours.shape)
    assert peak[max(iz - 1, 0):iz + 2, max(ix - 1, 0):ix + 2].any(), (iz, ix)
