import numpy as np

from iblkit.lights import (fibonacci_sphere, irradiance_error, lights_irradiance, map_irradiance,
                           median_cut_Debevec2005)
from iblkit.probe import latlong_directions


def test_fibonacci_sphere_is_even():
    n = fibonacci_sphere(4000)
    assert np.allclose(np.linalg.norm(n, axis=1), 1)
    assert np.all(np.abs(n.mean(axis=0)) < 2e-3)
    assert abs(np.mean(n[:, 1] ** 2) - 1 / 3) < 1e-3


def test_uniform_map_gives_pi_L():
    # E(n) = ∫ L max(0, n·ω) dω = π L for a constant map, every normal.
    a = np.ones((128, 256, 3)) * np.array([1.0, 2.0, 3.0])
    e = map_irradiance(a, fibonacci_sphere(200))
    assert np.allclose(e, np.pi * np.array([1.0, 2.0, 3.0]), rtol=2e-3)


def test_cosine_sky():
    # L = max(0, ω_y): E(+Y) = ∫ cos² = 2π/3, E(−Y) = 0, E(horizontal) = ∫ ω_y ω_x⁺ = 2/3.
    d = latlong_directions(256, 512)
    a = np.repeat(np.maximum(d[..., 1:2], 0.0), 3, axis=2)
    e = map_irradiance(a, np.array([[0, 1, 0], [0, -1, 0], [1, 0, 0]]))[:, 0]
    assert np.allclose(e, [2 * np.pi / 3, 0, 2 / 3], atol=2e-3)


def test_error_of_lights_falls_with_count(sky):
    n = fibonacci_sphere(500)
    ref = map_irradiance(sky, n)
    errs = [irradiance_error(ref, lights_irradiance(median_cut_Debevec2005(sky, k), n)) for k in (4, 16, 64, 256)]
    assert all(b < a for a, b in zip(errs, errs[1:]))
    assert errs[-1] < 0.01
