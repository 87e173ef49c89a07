import tracemalloc

import numpy as np
import pytest

from iblkit import IblkitError
from iblkit.capture import (assemble_hdr, detect_saturation, frames_from_arrays, hdr_summary, merge_linear,
                            weight_hat, weight_linear_noise, weight_robertson)

from capture_synth import sensor_stack

TIMES = [1 / 60, 1 / 250, 1 / 1000]


def test_weights_vanish_at_black_and_saturation():
    assert weight_hat(0, 0, 255) == 0 and weight_hat(255, 0, 255) == 0 and weight_hat(128, 0, 255) > 0
    assert weight_robertson(0, 0, 255) == 0 and weight_robertson(255, 0, 255) == 0
    assert weight_robertson(127.5, 0, 255) == pytest.approx(1.0)
    y = np.array([0.0, 1000.0, 65535.0])
    w = weight_linear_noise(y, 0.01, 0.01, 65535.0)
    assert w[0] == 0 and w[2] == 0 and w[1] > 0
    # inverse variance: a 4× longer exposure of the same radiance weighs more
    assert weight_linear_noise(4000.0, 0.04, 0.04, 65535.0) > weight_linear_noise(1000.0, 0.01, 0.04, 65535.0)


@pytest.mark.parametrize("weights", ["shot", "variance"])
def test_linear_merge_recovers_radiance_at_the_noise_limit(scene, weights):
    frames = sensor_stack(scene, TIMES)
    res = merge_linear(frames_from_arrays(frames, TIMES), gain=0.6, read_noise=2.0, weights=weights)
    rec = ~res.never_recorded
    # the expected per-pixel noise of an optimal estimate: shot + read noise over all usable frames
    t = np.array(TIMES)
    usable = (scene[..., None] * t) < 60000
    ok = rec[..., None] & (scene * t[-1] > 200)  # above the dark end; every pixel has a usable frame
    tt, t2 = np.maximum((t * usable).sum(-1), 1e-30), np.maximum((t * t * usable).sum(-1), 1e-30)
    sig = np.sqrt(scene / (0.6 * tt) + 4.0 / t2) / scene
    rel = res.radiance / scene - 1
    assert abs(np.median(rel[ok])) < 0.002  # unbiased: weights do not follow the sample's own noise
    assert np.median(np.abs(rel[ok]) / sig[ok]) < 0.8  # Gaussian |N(0,1)| has median 0.674


def test_never_recorded_is_the_sun_and_a_lower_bound(scene):
    frames = sensor_stack(scene, TIMES)
    res = merge_linear(frames_from_arrays(frames, TIMES))
    sun = np.zeros(scene.shape[:2], bool)
    sun[10:14, 20:24] = True
    assert np.array_equal(res.never_recorded, sun)
    assert np.allclose(res.radiance[sun], 65535 * 1000, rtol=1e-6)  # saturation / shortest exposure
    assert hdr_summary(res)["never_recorded"] == 16


def test_saturated_long_exposure_gets_no_weight():
    # OpenCV bug #24966: a clipped sample must not pull the estimate down
    long, short = np.full((4, 8, 3), 65535, np.uint16), np.full((4, 8, 3), 2000, np.uint16)
    long[:, 4:], short[:, 4:] = 5000, 50  # the right half is recorded in both
    res = merge_linear(frames_from_arrays([long, short], [1 / 10, 1 / 1000]))
    assert np.allclose(res.radiance[:, :4], 2000 * 1000, rtol=1e-6) and not res.never_recorded.any()
    assert np.allclose(res.radiance[:, 4:], 5000 * 10, rtol=0.01)


def test_saturation_level_is_read_from_the_data():
    rng = np.random.default_rng(3)
    a = rng.integers(100, 4000, size=(50, 60, 3)).astype(np.uint16)
    a[:10, :, 1] = 4095  # a 12-bit camera clipping green at 4095 in a 16-bit container
    sat = detect_saturation(a, 65535)
    assert sat[1] == 4095 and sat[0] == 65535 and sat[2] == 65535


def test_variance_weights_help_where_read_noise_matters():
    # a dim scene: a few DN in the short frames, where read noise (8 DN here) dominates
    rng = np.random.default_rng(1)
    L = rng.uniform(200, 2000, size=(120, 160, 3))
    times = [1 / 10, 1 / 100]
    frames = sensor_stack(L, times, read_noise=8.0, seed=4)
    err = {}
    for wts in ("shot", "variance"):
        r = merge_linear(frames_from_arrays(frames, times), gain=0.6, read_noise=8.0, weights=wts).radiance
        err[wts] = np.sqrt(np.mean((r / L - 1) ** 2))
    assert err["variance"] < err["shot"]


@pytest.mark.parametrize("weights", ["shot", "variance"])
def test_streaming_peak_memory_below_four_float_images(weights):
    # big enough that the fixed cost (2**16-entry tables) does not count, small enough to be quick
    rng = np.random.default_rng(0)
    shape = (1000, 1500, 3)
    base = rng.integers(0, 16000, size=shape, dtype=np.uint16)
    times = [1 / 30, 1 / 125, 1 / 500, 1 / 2000]
    frames = [np.minimum(base.astype(np.uint32) * (4 ** k) // 16, 65535).astype(np.uint16) for k in range(4)][::-1]
    infos = frames_from_arrays(frames, times)
    out_bytes = shape[0] * shape[1] * 3 * 4
    tracemalloc.start()
    tracemalloc.reset_peak()
    res = merge_linear(infos, weights=weights)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert res.radiance.dtype == np.float32
    assert peak < 4 * out_bytes, peak / out_bytes


def test_deterministic(scene):
    frames = sensor_stack(scene, TIMES)
    a = assemble_hdr(frames_from_arrays(frames, TIMES)).radiance
    b = assemble_hdr(frames_from_arrays(frames, TIMES)).radiance
    assert np.array_equal(a, b)


def test_scale_is_applied_per_channel(scene):
    frames = sensor_stack(scene, TIMES)
    a = assemble_hdr(frames_from_arrays(frames, TIMES)).radiance
    b = assemble_hdr(frames_from_arrays(frames, TIMES), scale=[2.0, 3.0, 4.0]).radiance
    assert np.allclose(b, a * np.array([2.0, 3.0, 4.0], np.float32))


def test_all_saturated_frame_is_an_error():
    f = [np.full((8, 8, 3), 65535, np.uint16), np.full((8, 8, 3), 1000, np.uint16)]
    with pytest.raises(IblkitError, match="every pixel is saturated"):
        merge_linear(frames_from_arrays(f, [1 / 10, 1 / 100], names=["long.tif", "short.tif"]))


def test_float_frames_nan_inf_negative_are_errors():
    good = np.random.default_rng(0).uniform(0.1, 0.5, (8, 8, 3)).astype(np.float32)
    for bad_value, msg in [(np.nan, "NaN"), (np.inf, "infinite"), (-1.0, "negative")]:
        bad = good.copy()
        bad[2, 3, 1] = bad_value
        with pytest.raises(IblkitError, match=msg):
            assemble_hdr(frames_from_arrays([good * 4, bad], [1 / 10, 1 / 40], names=["a.exr", "b.exr"]))
