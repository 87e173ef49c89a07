import json

import numpy as np
import pytest

from iblkit.errors import IblkitError
from iblkit.lights import (extract_sources, fill_regions, map_power, polygon_regions, read_regions_json,
                           spherical_components, threshold_regions)
from iblkit.lights._common import latlong_geometry


def _windows(h=64, w=128, background=(0.3, 0.35, 0.4)):
    a = np.ones((h, w, 3)) * np.array(background)
    wins = [(10, 16, 20, 30, (50.0, 45.0, 40.0)), (30, 34, 70, 76, (20.0, 25.0, 30.0)),
            (40, 46, 100, 104, (80.0, 80.0, 70.0))]
    for i0, i1, j0, j1, v in wins:
        a[i0:i1, j0:j1] = v
    return a, wins


def test_components_wrap_around_longitude_and_pole():
    m = np.zeros((16, 32), bool)
    m[5:8, :2] = True        # left edge …
    m[6:9, -3:] = True       # … and right edge: one region on the sphere
    m[0, 3] = True           # top row, column 3 …
    m[0, 3 + 16] = True      # … and across the pole
    m[12, 10] = True         # alone
    lab, n = spherical_components(m)
    assert n == 3
    assert lab[5, 0] == lab[6, -1]
    assert lab[0, 3] == lab[0, 19]
    assert len({lab[5, 0], lab[0, 3], lab[12, 10]}) == 3


def test_threshold_finds_the_windows_in_power_order():
    a, wins = _windows()
    lab = threshold_regions(a, 5.0)
    assert lab.max() == 3
    _, om = latlong_geometry(*lab.shape)
    for i0, i1, j0, j1, _ in wins:
        assert len(np.unique(lab[i0:i1, j0:j1])) == 1
    assert (lab > 0).sum() == sum((i1 - i0) * (j1 - j0) for i0, i1, j0, j1, _ in wins)
    # Label 1 is the most powerful window (the 6×10 one at 50).
    assert lab[12, 25] == 1
    # The default threshold (20 × mean luminance) finds the same windows here.
    assert np.array_equal(threshold_regions(a) > 0, lab > 0)


def test_sources_and_residual_hold_exactly_the_map_power():
    a, wins = _windows()
    lab = threshold_regions(a, 5.0)
    for fill in ("harmonic", "border-mean", "none"):
        lights, res = extract_sources(a, lab, fill=fill)
        assert np.allclose(map_power(res) + lights.total_power, map_power(a), rtol=1e-9)
        assert np.all(lights.illum) and np.all(lights.power >= 0)


def test_uniform_surroundings_give_the_window_excess():
    # On a constant background both fills are the background exactly, so each light's radiance is
    # window − background, its solid angle the window's, its direction the window's centroid.
    a, wins = _windows()
    lab = threshold_regions(a, 5.0)
    d, om = latlong_geometry(*lab.shape)
    for fill in ("harmonic", "border-mean"):
        lights, res = extract_sources(a, lab, fill=fill)
        assert np.allclose(res, np.array([0.3, 0.35, 0.4]), rtol=1e-9)
        for k in range(3):
            m = lab == k + 1
            i0, i1, j0, j1, v = [w for w in wins if m[w[0], w[2]]][0]
            assert np.allclose(lights.radiance[k], np.array(v) - [0.3, 0.35, 0.4], rtol=1e-9)
            assert np.isclose(lights.solid_angles[k], om[m].sum())
            c = (d[m] * om[m, None]).sum(0)
            assert np.allclose(lights.directions[k], c / np.linalg.norm(c), atol=1e-9)


def test_harmonic_fill_is_smooth_across_the_seam():
    # A region straddling the seam in a field that is harmonic on the sphere away from the
    # poles, u = ln tan(θ/2) (Δu = (1/sin θ) ∂θ(sin θ ∂θ u) = 0): the membrane reproduces it.
    h, w = 64, 128
    theta = np.pi * (np.arange(h) + 0.5) / h
    u = 2.0 + 0.3 * np.log(np.tan(theta / 2))
    a = np.repeat(np.repeat(u[:, None, None], w, axis=1), 3, axis=2)
    lab = np.zeros((h, w), int)
    lab[20:30, -5:] = 1
    lab[20:30, :4] = 1
    f = fill_regions(a, lab, "harmonic")
    # The field spans 0.17 over the region; the 5-point Laplace–Beltrami stencil is exact to O(Δθ²).
    assert np.max(np.abs(f - a)) < 1e-4


def test_polygons_rasterise_by_pixel_centres():
    # Pixel centres at integers (docs/conventions.md): [1.5, 5.5] × [2.5, 4.5] holds columns 2–5, rows 3–4.
    lab = polygon_regions((16, 32), [[[1.5, 2.5], [5.5, 2.5], [5.5, 4.5], [1.5, 4.5]],
                                     [[9.5, -0.5], [11.5, -0.5], [11.5, 15.5], [9.5, 15.5]]])
    assert (lab == 1).sum() == 4 * 2 and lab[3, 2] == 1 and lab[4, 5] == 1 and lab[5, 2] == 0 and lab[3, 1] == 0
    assert (lab == 2).sum() == 2 * 16 and lab[0, 10] == 2 and lab[15, 11] == 2


def test_regions_json(tmp_path):
    p = tmp_path / "regions.json"
    # Drawn on a half-size preview (16×8): scaled to the 32×16 map.
    # [0.5, 2.5] × [0.5, 1.5] on the 16×8 preview is [1.5, 5.5] × [1.5, 3.5] on the map: 4 × 2 pixels.
    p.write_text(json.dumps({"image_size": [16, 8], "regions": [{"name": "w", "polygon": [[0.5, 0.5], [2.5, 0.5], [2.5, 1.5], [0.5, 1.5]]}]}))
    lab = read_regions_json(p, (16, 32))
    assert (lab == 1).sum() == 4 * 2 and lab[2, 2] == 1 and lab[3, 5] == 1


@pytest.mark.parametrize("poly", [[[-1, 0], [3, 0], [3, 3]], [[0, 0], [31.6, 0], [31, 3]], [[0, 0], [3, 0], [3, 15.6]]])
def test_regions_outside_the_image_are_errors(poly):
    with pytest.raises(IblkitError, match="outside"):
        polygon_regions((16, 32), [poly])


def test_bad_regions():
    with pytest.raises(IblkitError, match="no pixel"):
        polygon_regions((16, 32), [[[1.1, 1.1], [1.2, 1.1], [1.2, 1.2]]])
    with pytest.raises(IblkitError, match="3"):
        polygon_regions((16, 32), [[[1, 1], [2, 2]]])
    a, _ = _windows()
    with pytest.raises(IblkitError, match="no source"):
        extract_sources(a, threshold_regions(a, 1e6))
    with pytest.raises(IblkitError, match="whole map"):
        extract_sources(a, np.ones(a.shape[:2], int))


def test_min_pixels_and_grow():
    a, wins = _windows()
    a[50, 5] = 100.0                                     # a one-pixel speck
    assert threshold_regions(a, 5.0).max() == 4
    assert threshold_regions(a, 5.0, min_pixels=2).max() == 3
    grown = threshold_regions(a, 5.0, grow=1)
    i0, i1, j0, j1, _ = wins[0]
    assert (grown > 0)[i0 - 1:i1 + 1, j0 - 1:j1 + 1].all() and grown.max() == 4
    # Growing wraps around longitude too.
    b = np.full((16, 32, 3), 0.1)
    b[5:7, 0] = 50.0
    g = threshold_regions(b, 5.0, grow=1)
    assert g[5, -1] == g[5, 0] == 1
