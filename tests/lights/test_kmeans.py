import numpy as np
import pytest

from iblkit.errors import IblkitError
from iblkit.lights import kmeans_Cohen2001, map_power
from iblkit.lights._common import latlong_geometry

from .conftest import sky_map


@pytest.mark.parametrize("n", [1, 3, 16, 50])
def test_exact_count_and_energy(sky, n):
    lights = kmeans_Cohen2001(sky, n)
    assert len(lights) == n
    assert np.allclose(lights.total_power, map_power(sky), rtol=1e-3)
    assert lights.pixels.sum() == sky.shape[0] * sky.shape[1]


def test_objective_never_increases(sky):
    j = kmeans_Cohen2001(sky, 24, tolerance=0.0, iterations=15).info["objective"]
    assert all(b <= a * (1 + 1e-12) for a, b in zip(j, j[1:]))
    assert j[-1] < j[0]


def test_finds_two_blobs():
    # Two compact blobs of light on a faint background: 2 clusters sit on their power centroids.
    h, w = 64, 128
    d, om = latlong_geometry(h, w)
    c1, c2 = np.array([0.6, 0.5, -0.62]), np.array([-0.7, -0.2, 0.68])
    c1, c2 = c1 / np.linalg.norm(c1), c2 / np.linalg.norm(c2)
    a = np.full((h, w, 3), 1e-9)
    for c in (c1, c2):
        a += (d @ c > np.cos(np.radians(8)))[..., None] * 10.0
    lights = kmeans_Cohen2001(a, 2)
    got = sorted(lights.directions.tolist())
    for c in (c1, c2):
        assert max(np.dot(g, c) for g in got) > 0.999


def test_deterministic():
    a = sky_map(32, 64)
    x, y = kmeans_Cohen2001(a, 12), kmeans_Cohen2001(a, 12)
    assert np.array_equal(x.directions, y.directions) and np.array_equal(x.labels, y.labels)


def test_errors(sky):
    with pytest.raises(IblkitError):
        kmeans_Cohen2001(sky, 64 * 128 + 1)


def test_every_pixel_a_cluster():
    a = sky_map(4, 8)
    lights = kmeans_Cohen2001(a, 32)
    assert len(lights) == 32 and np.all(lights.pixels == 1)
    assert np.all(lights.solid_angles > 0)
