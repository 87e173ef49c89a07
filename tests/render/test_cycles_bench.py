"""Tests of bench/render_cycles.py's pure helpers (the Cycles time-to-RMSE bench).

The Cycles rebuild itself needs ``bpy`` (Blender as a Python module, a bench-only install), which
``make test`` never has: a test for it would always skip. The bench checks it instead and exits 1
when the rebuild is wrong: ``python bench/render_cycles.py --verify 64 --scale 10`` (a 48×27 render
of render-xcheck whose sky must be within 1 % and whole frame within 3 % of cycles_render.exr).
"""
from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

BENCH = Path(__file__).resolve().parents[2] / "bench" / "render_cycles.py"


@pytest.fixture(scope="module")
def rc():
    spec = importlib.util.spec_from_file_location("render_cycles_bench", BENCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_time_to_rmse_interpolates_log_log(rc):
    t = [1.0, 4.0, 16.0]
    e = [0.1, 0.05, 0.025]            # pure noise: e ∝ t^−½
    got, how = rc.time_to_rmse(t, e, 0.05 / math.sqrt(2))
    assert how == "" and got == pytest.approx(8.0)
    got, how = rc.time_to_rmse(t, e, 0.0125)          # beyond the ladder, still noise-limited
    assert how == "~" and got == pytest.approx(64.0)
    assert rc.time_to_rmse(t, [0.1, 0.05, 0.049], 0.01) == (None, None)   # a bias floor
    assert rc.time_to_rmse(t, e, 0.2) == (1.0, "<")


def test_time_to_rmse_ignores_a_lucky_early_rung(rc):
    # the error dips below the target at rung 2, then a firefly lifts it: the crossing that
    # counts is the one after which it stays below
    got, how = rc.time_to_rmse([1, 2, 4, 8], [0.08, 0.03, 0.06, 0.02], 0.04)
    assert how == "" and 4 < got < 8


def test_downsample_is_a_box_mean(rc):
    a = np.arange(4 * 6 * 3, dtype=np.float64).reshape(4, 6, 3)
    d = rc.downsample(a, 2)
    assert d.shape == (2, 3, 3)
    np.testing.assert_allclose(d[0, 0], a[:2, :2].mean((0, 1)))


def test_w_to_blender_is_the_readme_rotation(rc):
    assert rc.w_to_blender((1.0, 2.0, 3.0)) == (1.0, -3.0, 2.0)
