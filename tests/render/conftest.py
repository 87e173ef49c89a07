"""Small scenes for the renderer's tests."""
from __future__ import annotations

import numpy as np
import pytest


def sphere_scene(material, env, *, width=16, height=16, spp=64, max_depth=10, ortho=2.2, sun=None):
    """A unit sphere at the origin seen orthographically along −Z from +Z."""
    s = {"camera": {"position": [0, 0, 10], "look_at": [0, 0, 0], "up": [0, 1, 0], "projection": "orthographic",
                    "ortho_height": ortho, "width": width, "height": height},
         "environment": env,
         "objects": [{"name": "ball", "sphere": {"center": [0, 0, 0], "radius": 1.0}, "material": material}],
         "render": {"spp": spp, "max_depth": max_depth, "seed": 1}}
    if sun is not None:
        s["sun"] = sun
    return s


def ortho_pixel_uv(n):
    """(u, v) of pixel centres of an n×n orthographic view of the unit ball (team convention)."""
    j = np.arange(n)
    u = 2 * (j + 0.5) / n - 1
    v = 1 - 2 * (j + 0.5) / n
    return np.meshgrid(u, v)


@pytest.fixture(scope="session")
def xcheck(shared_data, require_data):
    d = shared_data / "synthetic" / "render-xcheck"
    require_data(d / "scene.json", "the render-xcheck shoot")
    return d


class _Helpers:
    sphere_scene = staticmethod(sphere_scene)
    ortho_pixel_uv = staticmethod(ortho_pixel_uv)


@pytest.fixture(scope="session")
def helpers():
    """The scene builders above (test modules cannot import conftest)."""
    return _Helpers
