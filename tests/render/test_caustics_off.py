"""``render.caustics = "off"``: after a diffuse vertex, purely specular surfaces absorb the ray."""
from __future__ import annotations

import numpy as np

from iblkit.render import render


def _scene(caustics: str) -> dict:
    # a diffuse floor (ρ = 0.5) beside a huge vertical mirror wall at x = 0 facing +X, under a uniform
    # sky of radiance 1. Seen from a floor point 1–5 cm from the wall, the wall fills half of the
    # hemisphere, and exactly half of the cosine-weighted one (the wall's plane contains the normal):
    # with the mirror reflecting the sky E = π (radiance ρ = 0.5); absorbing after the diffuse
    # vertex E = π/2 (radiance 0.25). Both analytic, independent of the renderer.
    return {"camera": {"position": [0.03, 5.0, 0.0], "look_at": [0.03, 0.0, 0.0], "up": [0, 0, -1],
                       "projection": "orthographic", "ortho_height": 0.04, "width": 4, "height": 4},
            "environment": {"constant": 1.0},
            "objects": [
                {"name": "floor", "rectangle": {"center": [5.0, 0.0, 0.0], "normal": [0, 1, 0],
                                                "size": [10.0, 4000.0]},
                 "material": {"type": "diffuse", "reflectance": 0.5}},
                {"name": "wall", "rectangle": {"center": [0.0, 1000.0, 0.0], "normal": [1, 0, 0],
                                               "size": [4000.0, 2000.0]},
                 "material": {"type": "mirror", "reflectivity": 1.0}}],
            "render": {"max_depth": 4, "caustics": caustics}}


def test_caustics_off_absorbs_specular_after_diffuse():
    on = render(_scene("path"), spp=1024, seed=1, aovs=()).image.mean()
    off = render(_scene("off"), spp=1024, seed=1, aovs=()).image.mean()
    assert abs(on / 0.5 - 1) < 0.02, on
    assert abs(off / 0.25 - 1) < 0.02, off
