"""Camera response recovery over the whole code range: synthetic cameras with known curves, and the memorial stack.

The synthetic stacks are 16 frames one stop apart (as the memorial stack) of a scene whose radiance spans
the stack's range, through three known camera curves, with shot noise (a sensor of 20 000 electrons at
code 255, a typical full well at base ISO), read noise of 0.5 code and 8-bit quantisation. The truth is the
curve and the radiance the stack was made from; nothing in the checks comes from the code under test.
"""
import glob
import os

import numpy as np
import pytest

from iblkit import IblkitError
from iblkit.capture import (assemble_hdr, frames_from_arrays, load_response,
                            noise_aware_response, plot_response, read_times_file, save_response)
from iblkit.capture.response_fit import (debevec1997_normal_equations, detect_black_floor, hat_weight_levels,
                                         sample_stack_by_code)

TIMES = [2.0 ** k for k in range(5, -11, -1)]  # 32 s … 1/1024 s


def gamma22(y):
    return np.clip(y, 0, 1) ** (1 / 2.2)


def srgb_toe(y):
    y = np.clip(y, 0, 1)
    return np.where(y <= 0.0031308, 12.92 * y, 1.055 * y ** (1 / 2.4) - 0.055)


def filmic(y):
    """An S-curve in log-log: power-law toe (slope 1.3), rational shoulder, clipped at y = 1."""
    p, k = 1.3, 0.18
    return np.clip((y ** p / (y ** p + k ** p)) * (1 + k ** p), 0, 1)


CURVES = {"gamma2.2": gamma22, "srgb-toe": srgb_toe, "filmic": filmic}


def true_log_inverse(curve, z):
    """ln f⁻¹(z) of the camera, by inverting 255·curve(y) on a fine log grid."""
    y = np.exp(np.linspace(np.log(1e-9), 0.0, 400001))
    return np.log(np.interp(z, 255.0 * CURVES[curve](y), y))


def synthetic_stack(curve, *, seed=0, full_well=20000.0, read_noise=0.5, pedestal=0.0, h=128, w=192):
    """(radiance (h, w, 3), 8-bit frames) of a smooth textured scene spanning codes ≈ 14 (32 s) … 240 (1/1024 s)."""
    from scipy.ndimage import gaussian_filter
    rng = np.random.default_rng(seed)
    tex = gaussian_filter(rng.random((h, w)), 6)
    u = 0.7 * np.linspace(0, 1, w)[None, :] + 0.3 * (tex - tex.min()) / np.ptp(tex)
    lo = true_log_inverse(curve, 14.0) - np.log(TIMES[0])
    hi = true_log_inverse(curve, 240.0) - np.log(TIMES[-1])
    X = np.exp(lo + u * (hi - lo))[..., None] * (np.array([1.0, 0.8, 0.6]) / 0.8)
    frames = []
    for t in TIMES:
        y = rng.poisson(np.clip(X * t, 0, 2) * full_well) / full_well
        z = pedestal + (255.0 - pedestal) * CURVES[curve](y) + rng.normal(0, read_noise, X.shape)
        frames.append(np.clip(np.rint(z), 0, 255).astype(np.uint8))
    return X, frames


def recorded(curve, X):
    """Pixels the stack records in every channel: ≥ code 10 in the longest frame, ≤ 250 in the shortest."""
    return ((X * TIMES[0] >= np.exp(true_log_inverse(curve, 10.0))).all(axis=2)
            & (X * TIMES[-1] <= np.exp(true_log_inverse(curve, 250.0))).all(axis=2))


def curve_error_stops(R, curve):
    """Largest |g − ln f⁻¹| over codes 10…245 per channel, in stops, after the best additive constant."""
    z = np.arange(10, 246)
    d = R.log_exposure()[:, z] - true_log_inverse(curve, z)
    d -= 0.5 * (d.max(axis=1, keepdims=True) + d.min(axis=1, keepdims=True))
    return np.abs(d).max(axis=1) / np.log(2)


@pytest.mark.parametrize("curve", list(CURVES))
def test_recovered_curve_and_merge_hold_over_the_whole_range(curve):
    X, frames = synthetic_stack(curve, seed=list(CURVES).index(curve))
    infos = frames_from_arrays(frames, TIMES)
    res = assemble_hdr(infos)  # the default for 8-bit: noise-aware
    assert res.method == "noise-aware"
    err = curve_error_stops(res.response, curve)
    assert np.all(err < 0.05), err
    ok = recorded(curve, X) & ~res.never_recorded
    d = np.log2(res.radiance[ok] / X[ok])
    d -= np.median(d, axis=0)  # one scale per channel
    rms = np.sqrt(np.mean(d * d, axis=0))
    assert np.all(rms < 0.05), rms
    # the classic hat-weighted merge of the same curve is worse: the noise-aware weights are what the default buys
    hat = assemble_hdr(infos, response="debevec")
    dh = np.log2(hat.radiance[ok] / X[ok])
    dh -= np.median(dh, axis=0)
    assert np.all(np.sqrt(np.mean(dh * dh, axis=0)) > rms)


def test_a_different_scene_and_a_noisier_sensor_keep_the_curve():
    # other numbers in the same layout: another scene (seed), 8 000 electrons at code 255 (2.5× the shot noise)
    X, frames = synthetic_stack("gamma2.2", seed=7, full_well=8000.0)
    R = noise_aware_response(sample_stack_by_code(frames_from_arrays(frames, TIMES)), TIMES, 255)
    assert np.all(curve_error_stops(R, "gamma2.2") < 0.05)


def test_eliminating_the_radiances_leaves_the_same_objective():
    # Σ_i min_E Σ_j a (g(Z) − ln E − ln t)² evaluated directly equals g·A·g − 2 b·g + const
    rng = np.random.default_rng(3)
    Z = rng.integers(0, 256, (40, 6))
    log_t = rng.normal(size=6)
    a_lev = hat_weight_levels(256, 0, 255)
    A, b, _ = debevec1997_normal_equations(Z, log_t, a_lev)
    for _ in range(3):
        g = rng.normal(size=256)
        a = a_lev[Z]
        r = g[Z] - log_t
        lnE = (a * r).sum(1) / a.sum(1)
        direct = np.sum(a * (r - lnE[:, None]) ** 2)
        const = np.sum((a * log_t ** 2).sum(1) - (a * log_t).sum(1) ** 2 / a.sum(1))
        assert direct == pytest.approx(g @ A @ g - 2 * b @ g + const, rel=1e-9)


def test_black_floor_is_detected_and_censored():
    # a camera whose black sits at code 16 (a pedestal, as the memorial stack's at 13–18) with 1 code of noise
    X, frames = synthetic_stack("srgb-toe", seed=4, read_noise=1.0, pedestal=16.0)
    short = frames[-1][..., 1].ravel()
    floor = detect_black_floor(short, 256)
    assert 16 <= floor <= 21
    assert detect_black_floor(np.linspace(0, 255, 5000).astype(int), 256) == 0  # no pile: no floor
    res = assemble_hdr(frames_from_arrays(frames, TIMES))
    assert np.all(np.asarray(res.response.black) >= 16)
    # the floor codes of the short frames must not pull the dark pixels' radiance towards the pedestal
    dark = (X[..., 1] * TIMES[0] < np.exp(true_log_inverse("srgb-toe", 60.0))) & ~res.never_recorded
    ok = recorded("srgb-toe", X) & ~res.never_recorded
    d = np.log2(res.radiance[..., 1] / X[..., 1])
    d -= np.median(d[ok])
    assert np.sqrt(np.mean(d[dark & ok] ** 2)) < 0.15


def test_frame_consistency_points_at_a_mislabelled_frame():
    X, frames = synthetic_stack("filmic", seed=5)
    times = list(TIMES)
    times[6] *= 1.5  # frame 6's exposure time is wrong by 0.58 stop
    R = noise_aware_response(sample_stack_by_code(frames_from_arrays(frames, times)), times, 255)
    st = np.array([c["rms_stops"] for c in R.params["consistency"]])  # (C, P)
    assert np.all(np.nanargmax(st, axis=1) == 6)
    good = noise_aware_response(sample_stack_by_code(frames_from_arrays(frames, TIMES)), TIMES, 255)
    assert all(c["rms_stops_all"] < 0.1 for c in good.params["consistency"])
    assert all(c["rms_stops_all"] > 1.5 * g["rms_stops_all"]
               for c, g in zip(R.params["consistency"], good.params["consistency"]))


def test_response_with_black_and_noise_round_trips_and_plots(tmp_path):
    X, frames = synthetic_stack("gamma2.2", seed=2, h=48, w=64)
    res = assemble_hdr(frames_from_arrays(frames, TIMES))
    save_response(tmp_path / "r.json", res.response)
    back = load_response(tmp_path / "r.json")
    assert np.array_equal(back.noise, res.response.noise) and np.array_equal(back.black, res.response.black)
    again = assemble_hdr(frames_from_arrays(frames, TIMES), response=str(tmp_path / "r.json"))
    assert again.method == "noise-aware" and np.array_equal(again.radiance, res.radiance)
    plot_response(tmp_path / "r.png", back)
    from iblkit.io import load_image
    img = load_image(tmp_path / "r.png").pixels
    assert img.shape[1] > 1.5 * img.shape[0]  # two panels: the curve and the frame consistency
    import json
    doc = json.loads((tmp_path / "r.json").read_text())
    doc["noise"] = [[1.0, 2.0]]
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    with pytest.raises(IblkitError, match="noise"):
        load_response(tmp_path / "bad.json")


def test_cli_help_says_which_response_to_use(capsys):
    from iblkit.cli import main
    with pytest.raises(SystemExit):
        main(["assemble", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "noise-aware for 8-bit" in out and "cross-validation" in out


# ---------------------------------------------------------------------------
# memorial stack: leave-one-frame-out prediction at full resolution

@pytest.fixture(scope="module")
def memorial_frames(shared_data):
    import cv2
    d = shared_data / "real" / "memorial-stack"
    files = sorted(glob.glob(str(d / "memorial*.png")))
    if len(files) != 16 and os.environ.get("CI"):
        pytest.fail("memorial stack incomplete")
    rgb = [cv2.imread(f, cv2.IMREAD_UNCHANGED)[..., ::-1].copy() for f in files]
    return rgb, np.array(read_times_file(d / "shutter_times.txt"))


def held_out_prediction_error(rgb, times, j, merge):
    """Median |predicted − observed| code of frame j (per channel) over its unclipped pixels (codes 25…249),
    predicted from a radiance map and response made without it: merge(frames, times) → (radiance, exposure table)."""
    keep = [k for k in range(len(rgb)) if k != j]
    X, table = merge([rgb[k] for k in keep], times[keep])
    z = rgb[j].astype(np.float64)
    out = []
    for c in range(3):
        e = np.maximum.accumulate(np.nan_to_num(table[c])) + np.arange(table.shape[1]) * 1e-12
        pred = np.interp(X[..., c] * times[j], e, np.arange(table.shape[1], dtype=np.float64))
        ok = (z[..., c] >= 25) & (z[..., c] < 250)
        out.append(np.median(np.abs(pred[ok] - z[..., c][ok])))
    return np.array(out)


def _ours(response):
    def merge(frames, times):
        res = assemble_hdr(frames_from_arrays(frames, list(times)), response=response)
        return res.radiance.astype(np.float64), res.response.lut()
    return merge


def _opencv_debevec(frames, times):
    import cv2
    bgr = [f[..., ::-1].copy() for f in frames]
    t = np.asarray(times, np.float32)
    crf = cv2.createCalibrateDebevec().process(bgr, t)
    return cv2.createMergeDebevec().process(bgr, t, crf)[..., ::-1].astype(np.float64), crf[:, 0, ::-1].T.astype(float)


@pytest.mark.parametrize("j,bound", [(0, 7.0), (4, 3.0)])  # 32 s: the toe of the others; 2 s: the middle
def test_memorial_held_out_frame_is_predicted_by_the_others(memorial_frames, j, bound):
    rgb, times = memorial_frames
    ours = held_out_prediction_error(rgb, times, j, _ours("noise-aware"))
    deb = held_out_prediction_error(rgb, times, j, _ours("debevec"))
    peer = held_out_prediction_error(rgb, times, j, _opencv_debevec)
    assert np.all(ours < bound), ours
    assert np.all(deb < bound), deb
    assert np.all(ours < peer) and np.all(deb < peer), (ours, deb, peer)
