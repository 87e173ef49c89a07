"""D_incomplete: exact irradiance sums of a mirror-ball probe over a diffuse sphere's normals."""
import math

import numpy as np
import pytest

from iblkit.sun import (diffuse_irradiance, diffuse_irradiance_culled, diffuse_sphere_from_probe,
                        diffuse_sphere_normals, harmonic_fill, mirrorball_pixel_directions, probe_flux_elements,
                        sh_diffuse_irradiance, sphere_tiles)


def _smooth_env(n):
    d, _ = mirrorball_pixel_directions(n)
    return np.stack([1.0 + 0.5 * d[..., 1], 0.8 + 0.3 * d[..., 0] * d[..., 2], 0.6 + 0.2 * d[..., 2] ** 2],
                    axis=-1).astype(np.float32)


def test_uniform_environment_gives_its_radiance():
    # a white Lambertian sphere in a uniform environment L reflects exactly L
    L = np.array([2.0, 1.0, 0.5], np.float32)
    probe = np.broadcast_to(L, (256, 256, 3)).copy()
    for size in (None, 128):
        img = diffuse_sphere_from_probe(probe, 64, integration_size=size)
        _, cov = diffuse_sphere_normals(64)
        assert np.allclose(img[cov >= 1], L, rtol=5e-4)


def test_point_source_is_a_clamped_cosine():
    n = 64
    probe = np.zeros((n, n, 3), np.float32)
    probe[20, 40] = 1000.0
    d, sa = mirrorball_pixel_directions(n)
    img = diffuse_sphere_from_probe(probe, 32, integration_size=None)
    nrm, cov = diffuse_sphere_normals(32)
    expected = 1000.0 * sa[20, 40] * np.maximum(nrm @ d[20, 40], 0) / math.pi
    assert np.allclose(img[..., 1][cov > 0], expected[cov > 0], rtol=1e-5, atol=1e-9)


def test_culled_sum_equals_brute_force():
    rng = np.random.default_rng(3)
    probe = _smooth_env(96) * rng.uniform(0.5, 1.5, (96, 96, 1)).astype(np.float32)
    probe[30:33, 50:53] = 500.0                                   # a bright small source
    d, fl = probe_flux_elements(probe)
    nrm, cov = diffuse_sphere_normals(64)
    on = cov > 0
    ref = diffuse_irradiance(nrm[on], d, fl)
    got = diffuse_irradiance_culled(nrm[on], d, fl, sphere_tiles(64)[on])
    assert np.allclose(got, ref, rtol=2e-5, atol=1e-6 * ref.max())


def test_block_merging_keeps_flux_and_is_accurate():
    probe = _smooth_env(256)
    d0, f0 = probe_flux_elements(probe)
    d1, f1 = probe_flux_elements(probe, size=128)
    assert np.allclose(f0.sum(0, dtype=np.float64), f1.sum(0, dtype=np.float64), rtol=1e-6)
    nrm, cov = diffuse_sphere_normals(48)
    on = cov >= 1
    e0 = diffuse_irradiance(nrm[on], d0, f0)
    e1 = diffuse_irradiance(nrm[on], d1, f1)
    assert np.abs(e1 / e0 - 1).max() < 1e-3


def test_sh_order2_misses_a_bright_source_exact_sum_does_not():
    # order-2 spherical harmonics are exact for smooth light only; with a small bright source they err by %
    n = 128
    probe = _smooth_env(n)
    probe[40:43, 80:83] += 3000.0
    d, fl = probe_flux_elements(probe)
    nrm, cov = diffuse_sphere_normals(48)
    on = cov >= 1
    exact = diffuse_irradiance(nrm[on], d, fl)
    sh2 = sh_diffuse_irradiance(nrm[on], d, fl, order=2)
    sh8 = sh_diffuse_irradiance(nrm[on], d, fl, order=8)
    err2 = np.abs(sh2 / exact - 1).max()
    err8 = np.abs(sh8 / exact - 1).max()
    assert err2 > 0.03 and err8 < err2
    # and on light without a source, order 2 is already close (Ramamoorthi & Hanrahan)
    d, fl = probe_flux_elements(_smooth_env(n))
    exact = diffuse_irradiance(nrm[on], d, fl)
    assert np.abs(sh_diffuse_irradiance(nrm[on], d, fl, order=2) / exact - 1).max() < 0.01


def test_harmonic_fill_reproduces_a_linear_ramp():
    y, x = np.mgrid[0:40, 0:40].astype(np.float32)
    img = np.stack([x, y, 3 * x - 2 * y + 7], axis=-1)
    mask = np.zeros((40, 40), bool)
    mask[10:16, 20:27] = True
    mask[30, 5] = True
    bad = img.copy()
    bad[mask] = 1e9
    out = harmonic_fill(bad, mask)
    assert np.allclose(out, img, atol=1e-3)
    # masked pixels without a valid neighbour keep their values
    valid = np.ones((40, 40), bool)
    valid[8:18, 18:29] = False
    valid[mask] = True
    out2 = harmonic_fill(bad, mask, valid)
    assert np.all(out2[10:16, 20:27] == 1e9) and out2[30, 5, 0] == pytest.approx(5.0, abs=1e-3)
