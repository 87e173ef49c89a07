"""The caustic pass and the path tracer share the work without counting anything twice.

Under a large "sun" (15°), plain path tracing finds the caustic of a glass sphere well:
its long render is the reference. With ``caustics = "photon"`` the path tracer leaves out
the paths diffuse → specular⁺ → sun and the photon pass adds them back; the sum must match
the reference in expectation (here: over the image and over blocks around the caustic),
while leaving the paths out without adding them back ("off") must not.
"""
from __future__ import annotations

import math

import numpy as np

from iblkit.render import render

EL = math.radians(55.0)


def _scene(mode: str, material=None) -> dict:
    return {"camera": {"position": [0.0, 1.6, -2.2], "look_at": [0.0, 0.0, -0.3], "up": [0, 1, 0],
                       "vfov_deg": 30.0, "width": 48, "height": 36},
            "sun": {"direction": [0.3, math.sin(EL), math.cos(EL)], "diameter_deg": 15.0, "irradiance": 3.0},
            "environment": {"constant": 0.05},
            "objects": [
                {"name": "ball", "sphere": {"center": [0, 0.3, 0], "radius": 0.3},
                 "material": material or {"type": "glass", "ior": 1.5}},
                {"name": "floor", "rectangle": {"center": [0.0, 0.0, 0.0], "normal": [0, 1, 0], "size": [4.0, 4.0]},
                 "material": {"type": "diffuse", "reflectance": 0.6}}],
            "render": {"max_depth": 16, "caustics": mode, "caustic_photons": 1 << 21}}


def _blocks(img, b=4):
    y = img.mean(axis=2)
    h, w = y.shape
    return y[:h - h % b, :w - w % b].reshape(h // b, b, w // b, b).mean(axis=(1, 3))


def test_photon_plus_path_equals_path_traced_reference():
    ref = render(_scene("path"), spp=4096, seed=3, aovs=()).image
    ours = render(_scene("photon"), spp=256, seed=4, aovs=()).image
    off = render(_scene("off"), spp=256, seed=5, aovs=()).image
    br, bo, bf = _blocks(ref), _blocks(ours), _blocks(off)
    caustic = (br - bf) > 0.1 * br          # blocks where the covered paths carry > 10 % of the light
    assert caustic.sum() >= 3
    # leaving the paths out is visible there …
    assert np.mean(bf[caustic]) < 0.8 * np.mean(br[caustic])
    # … and the photon pass puts exactly them back: over the caustic blocks and over the image
    assert abs(np.mean(bo[caustic]) / np.mean(br[caustic]) - 1) < 0.03
    assert abs(ours.mean() / ref.mean() - 1) < 0.01
    assert np.max(np.abs(bo[caustic] / br[caustic] - 1)) < 0.15
