"""The demo's synthetic shoot is itself checked against analytic expectations."""
import json

import numpy as np

from iblkit.demo.synthetic import SyntheticSky, render_diffuse_sphere, render_mirrorball, make_shoot


import pytest


@pytest.mark.parametrize("diameter", [2.0, 8.0])
def test_sun_flux_in_mirrorball_equals_its_irradiance(diameter):
    sky = SyntheticSky(sun_diameter_deg=diameter)
    n = 128
    with_sun = render_mirrorball(sky, n, supersample=1)
    without = render_mirrorball(sky, n, supersample=1, include_sun=False)
    assert (with_sun - without).max() > 0
    # dΩ = 16/N² sr per pixel on a mirror ball: Σ ΔL·dΩ is the sun's irradiance normal to it
    flux = (with_sun - without).reshape(-1, 3).sum(0) * 16.0 / n**2
    assert np.allclose(flux, sky.sun_irradiance, rtol=0.01)


def test_white_sphere_facing_sun_and_sky():
    # a sky of constant radiance L and no sun: a white sphere shows L everywhere (furnace)
    sky = SyntheticSky(sun_irradiance=(0, 0, 0), zenith=(1, 1, 1), horizon=(1, 1, 1), glow=(0, 0, 0),
                       ground_albedo=((1, 1, 1), (1, 1, 1)))
    img = render_diffuse_sphere(sky, 32, env_res=64)
    u = (np.arange(32) + 0.5) / 16 - 1
    top = img[8, 16]          # normal pointing up: sees the whole sky
    assert np.allclose(top, 1.0, rtol=0.02)


def test_make_shoot_is_deterministic_and_saturates_sun(tmp_path):
    import tifffile
    a = make_shoot(tmp_path / "a", probe_size=64, gray_size=32, seed=3)
    b = make_shoot(tmp_path / "b", probe_size=64, gray_size=32, seed=3)
    for name in json.loads((a / "shoot.json").read_text())["exposures"]:
        assert np.array_equal(tifffile.imread(a / name), tifffile.imread(b / name))
    shortest = tifffile.imread(a / "probe_t1000.tif")
    assert (shortest == 65535).all(axis=-1).any()      # the sun clips even at 1/1000 s
