"""render(..., passes=(a, b)): a range of the pass schedule, and ranges that merge into the whole render."""
import numpy as np
import pytest

from iblkit.errors import IblkitError
from iblkit.render import render, render_pass_schedule


def _scene(helpers):
    env = {"file": np.random.default_rng(5).random((16, 32, 3)).astype(np.float32) * 4}
    return helpers.sphere_scene({"type": "plastic", "reflectance": 0.4, "roughness": 0.2}, env, width=12, height=10,
                        spp=None, max_depth=4)


def test_pass_ranges_tile_into_the_whole_render(helpers):
    sc = _scene(helpers)
    spp = 26                                        # 120 px: passes [16, 4, 4, 1, 1]
    schedule = render_pass_schedule(sc, spp)
    assert sum(schedule) == spp and len(schedule) >= 4
    one = render(sc, spp=spp, seed=7, aovs=()).image.astype(np.float64)
    cuts = [(0, 1), (1, 3), (3, len(schedule))]
    parts = [render(sc, spp=spp, seed=7, aovs=(), passes=c) for c in cuts]
    assert [p.spp for p in parts] == [sum(schedule[a:b]) for a, b in cuts]
    assert [p.passes for p in parts] == [b - a for a, b in cuts]
    merged = sum(p.image.astype(np.float64) * p.spp for p in parts) / spp
    # the same passes with the same seeds: equal to float32 rounding, far below the noise
    np.testing.assert_allclose(merged, one, rtol=1e-6, atol=1e-6 * one.max())
    other = render(sc, spp=spp, seed=8, aovs=()).image
    assert np.abs(other - one).max() > 1e-3 * one.max()   # the noise the comparison would see
    # each pass has its own seed: the two 4-spp passes of range (1, 3) are not one pass twice
    a = render(sc, spp=spp, seed=7, aovs=(), passes=(1, 2)).image
    b = render(sc, spp=spp, seed=7, aovs=(), passes=(2, 3)).image
    assert schedule[1] == schedule[2] and np.abs(a - b).max() > 1e-3 * one.max()
    # deterministic
    again = render(sc, spp=spp, seed=7, aovs=(), passes=(1, 3)).image
    assert np.array_equal(again, parts[1].image)


def test_bad_pass_ranges_are_errors(helpers):
    sc = _scene(helpers)
    n = len(render_pass_schedule(sc, 26))
    for bad in [(0, 0), (2, 1), (-1, 2), (0, n + 1), (0.5, 2), "ab"]:
        with pytest.raises(IblkitError, match="passes"):
            render(sc, spp=26, aovs=(), passes=bad)
    with pytest.raises(IblkitError, match="time budget"):
        render(sc, spp=26, aovs=(), passes=(0, 1), time_budget=1.0)
