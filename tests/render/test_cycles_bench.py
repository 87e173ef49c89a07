"""Smoke tests of bench/render_cycles.py (the Cycles time-to-RMSE bench of issue 4).

The pure helpers are tested everywhere; the Cycles rebuild only where ``bpy`` imports (it
is skipped cleanly otherwise): a 48×27, 64-spp render of render-xcheck must show the sky where
``cycles_render.exr`` has it — camera, environment mapping and world colour space together.
"""
from __future__ import annotations

import importlib.util
import math
import subprocess
import sys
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


def _bpy_ok():
    try:
        r = subprocess.run([sys.executable, "-c", "import bpy"], capture_output=True, timeout=120, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return r.returncode == 0


def test_cycles_rebuild_sky_matches_reference(rc, shared_data, tmp_path):
    xc = shared_data / "synthetic" / "render-xcheck"
    if not xc.is_dir():
        pytest.skip("render-xcheck data absent")
    if importlib.util.find_spec("bpy") is None or not _bpy_ok():
        pytest.skip("bpy (Blender as a Python module) not importable")
    from iblkit.io import read_image
    w = rc.CyclesWorker(sys.executable, xc / "scene.json", 48, 27, tmp_path / "blender.log")
    try:
        assert "error" not in w.hello, w.hello
        assert w.hello["normals"]["sphere_mirror"] == "smooth" and w.hello["normals"]["ground"] == "flat"
        w.render(64, 3, tmp_path / "c.exr")
    finally:
        w.close()
    assert w.p.poll() is not None                    # no Blender left running
    img = read_image(tmp_path / "c.exr").astype(np.float64)
    ref = rc.downsample(read_image(xc / "cycles_render.exr").astype(np.float64), 10)
    assert img.shape == ref.shape == (27, 48, 3)
    # rows 0–3 (0–40 at full size): sky only; 64 samples per 10×10-px area of a detailed sky
    # leave ~0.5 % noise, a wrong mapping or camera is off by tens of per cent (data README)
    np.testing.assert_allclose(img[:4].mean((0, 1)), ref[:4].mean((0, 1)), rtol=1e-2)
    # the whole frame (ground, objects, sun): within a few per cent
    np.testing.assert_allclose(img.mean((0, 1)), ref.mean((0, 1)), rtol=0.03)
