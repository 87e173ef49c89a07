import numpy as np
import pytest

from iblkit.errors import IblkitError
from iblkit.lights import map_power, median_cut_Debevec2005, variance_minimization_Viriyothai2009
from iblkit.lights._common import energy_map, latlong_geometry


def _summed_variance(a, lights):
    """Σ_regions Σ_p E_p ‖d_p − d̄‖², computed from the label image (independently of the tables)."""
    d, _ = latlong_geometry(*a.shape[:2])
    e = energy_map(np.asarray(a, dtype=np.float64)).ravel()
    dd = d.reshape(-1, 3)
    lab = lights.labels.ravel()
    total = 0.0
    for k in range(1, len(lights) + 1):
        m = lab == k
        if e[m].sum() <= 0:
            continue
        c = (e[m, None] * dd[m]).sum(0) / e[m].sum()
        total += float((e[m] * ((dd[m] - c) ** 2).sum(1)).sum())
    return total


@pytest.mark.parametrize("n", [1, 2, 3, 13, 64, 200])
def test_exact_count_and_energy(sky, n):
    lights = variance_minimization_Viriyothai2009(sky, n)
    assert len(lights) == n
    assert np.allclose(lights.total_power, map_power(sky), rtol=1e-3)
    assert np.array_equal(np.bincount(lights.labels.ravel(), minlength=n + 1)[1:], lights.pixels)
    assert lights.labels.min() == 1


@pytest.mark.parametrize("n", [4, 16, 64])
def test_lower_variance_than_median_cut(sky, n):
    # What the method minimises: the regions' summed power-weighted variance on the sphere.
    v = _summed_variance(sky, variance_minimization_Viriyothai2009(sky, n))
    m = _summed_variance(sky, median_cut_Debevec2005(sky, n))
    assert v < m


def test_two_point_sources_split_apart():
    # Two bright pixels far apart: 2 lights put one on each, with all of its power.
    a = np.full((32, 64, 3), 1e-6)
    a[8, 10] = 100.0
    a[20, 50] = 50.0
    lights = variance_minimization_Viriyothai2009(a, 2)
    lab = lights.labels
    assert lab[8, 10] != lab[20, 50]
    d, om = latlong_geometry(32, 64)
    for i, j in [(8, 10), (20, 50)]:
        k = lab[i, j] - 1
        assert np.dot(lights.directions[k], d[i, j]) > 0.9999


def test_dark_map_parts_do_not_stop_exact_count():
    a = np.zeros((8, 16, 3))
    a[0, 0] = 1.0
    lights = variance_minimization_Viriyothai2009(a, 20)
    assert len(lights) == 20 and np.allclose(lights.total_power, map_power(a))


def test_errors(sky):
    with pytest.raises(IblkitError):
        variance_minimization_Viriyothai2009(sky, 0)
    with pytest.raises(IblkitError):
        variance_minimization_Viriyothai2009(np.zeros((8, 16, 3)), 2)
