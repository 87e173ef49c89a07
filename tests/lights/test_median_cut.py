import numpy as np
import pytest

from iblkit.errors import IblkitError
from iblkit.lights import luminance, map_power, median_cut_Debevec2005
from iblkit.lights._common import latlong_geometry
from iblkit.probe import latlong_direction

from .conftest import sky_map


@pytest.mark.parametrize("n", [1, 2, 3, 5, 7, 16, 31, 64, 100, 256])
def test_exact_count_and_energy(sky, n):
    lights = median_cut_Debevec2005(sky, n)
    assert len(lights) == n
    # Power: Σ lights = ∫ L dΩ of the map, computed independently from the pixel solid angles.
    assert np.allclose(lights.total_power, map_power(sky), rtol=1e-3)
    # The regions partition the map: every pixel in exactly one, counts match.
    assert lights.labels.min() == 1 and lights.labels.max() == n
    assert np.array_equal(np.bincount(lights.labels.ravel())[1:], lights.pixels)
    assert np.allclose(np.linalg.norm(lights.directions, axis=1), 1)
    assert abs(lights.solid_angles.sum() - 4 * np.pi) < 1e-9


def test_regions_hold_equal_energy_for_powers_of_two():
    # A smooth map (no single pixel holds much): every region ≈ E/N.
    h, w = 128, 256
    d, om = latlong_geometry(h, w)
    smooth = (1.0 + 0.8 * d[..., 1:2] + 0.3 * d[..., 0:1]) * np.array([1.0, 0.9, 0.8])
    lights = median_cut_Debevec2005(smooth, 16)
    e = luminance(lights.power)
    assert np.allclose(e, e.mean(), rtol=0.05)


def test_longer_side_is_measured_on_the_sphere():
    from iblkit.lights._common import summed_area_table
    from iblkit.lights.median_cut import _median_split
    h, w = 64, 128
    sat = summed_area_table(np.ones((h, w)))
    # The whole sphere: 2π wide at the equator, π high: cut across longitude, into halves.
    assert sorted(_median_split(sat, (0, h, 0, w), h, w)) == [(0, h, 0, w // 2), (0, h, w // 2, w)]
    # A cap next to the pole, 32 columns (π/2 of longitude) × 8 rows (π/8 of latitude):
    # in the image it is wider than high, on the sphere Δφ·cos(lat) = π/2 · sin(π/16) ≈ 0.31 < π/8 ≈ 0.39,
    # so the cut is across latitude (rows).
    a, b = _median_split(sat, (0, 8, 0, 32), h, w)
    assert a[2:] == b[2:] == (0, 32) and a[1] == b[0]
    # The same rectangle at the equator is cut across longitude (columns).
    a, b = _median_split(sat, (28, 36, 0, 32), h, w)
    assert a[:2] == b[:2] == (28, 36) and a[3] == b[2] == 16


def test_single_bright_pixel_gets_its_own_light():
    h, w = 32, 64
    a = np.full((h, w, 3), 1e-3)
    a[5, 40] = 1e4
    lights = median_cut_Debevec2005(a, 8)
    k = np.argmax(luminance(lights.power))
    assert lights.pixels[k] == 1
    d_expected = latlong_direction((40 + 0.5) / w, (5 + 0.5) / h)
    assert np.allclose(lights.directions[k], d_expected, atol=1e-9)


def test_every_pixel_a_light():
    a = sky_map(4, 8)
    lights = median_cut_Debevec2005(a, 32)
    assert len(lights) == 32 and np.all(lights.pixels == 1)
    d, _ = latlong_geometry(4, 8)
    assert np.allclose(np.sort(lights.directions, axis=0), np.sort(d.reshape(-1, 3), axis=0))


def test_dark_regions_still_count():
    # Light only in one pixel: N lights are still N (zero-power regions), power still exact.
    a = np.zeros((16, 32, 3))
    a[3, 3] = 1.0
    lights = median_cut_Debevec2005(a, 10)
    assert len(lights) == 10
    assert np.allclose(lights.total_power, map_power(a))
    assert np.allclose(np.linalg.norm(lights.directions, axis=1), 1)


def test_deterministic(sky):
    a, b = median_cut_Debevec2005(sky, 37), median_cut_Debevec2005(sky, 37)
    assert np.array_equal(a.directions, b.directions) and np.array_equal(a.labels, b.labels)


def test_light_lies_in_its_region(sky):
    from iblkit.probe import latlong_st
    lights = median_cut_Debevec2005(sky, 64)
    h, w = sky.shape[:2]
    for (y0, y1, x0, x1), d in zip(lights.info["regions"], lights.directions):
        s, t = latlong_st(d)
        assert y0 - 1e-6 <= t * h <= y1 + 1e-6 and x0 - 1e-6 <= s * w <= x1 + 1e-6


@pytest.mark.parametrize("n", [0, -3, 64 * 128 + 1])
def test_bad_counts(sky, n):
    with pytest.raises(IblkitError, match="light"):
        median_cut_Debevec2005(sky, n)


def test_bad_maps():
    with pytest.raises(IblkitError, match="no light"):
        median_cut_Debevec2005(np.zeros((8, 16, 3)), 4)
    a = np.ones((8, 16, 3))
    a[2, 3, 1] = np.nan
    with pytest.raises(IblkitError, match="NaN"):
        median_cut_Debevec2005(a, 4)
    a[2, 3, 1] = -1
    with pytest.raises(IblkitError, match="negative"):
        median_cut_Debevec2005(a, 4)
    with pytest.raises(IblkitError, match="integer"):
        median_cut_Debevec2005(np.ones((8, 16, 3)), 2.5)


def test_rectangle_integrals_match_the_label_integrals(sky):
    # The fast path (cell sums of the rectangles' grid) against plain per-pixel sums over the labels.
    from iblkit.lights import lights_from_labels
    for n in (1, 6, 100):
        fast = median_cut_Debevec2005(sky, n)
        slow = lights_from_labels(sky.astype(np.float64), fast.labels, n, method="check")
        assert np.allclose(fast.power, slow.power, rtol=1e-12, atol=1e-15)
        assert np.allclose(fast.solid_angles, slow.solid_angles, rtol=1e-9)
        assert np.allclose(fast.directions, slow.directions, atol=1e-12)
        assert np.array_equal(fast.pixels, slow.pixels)
