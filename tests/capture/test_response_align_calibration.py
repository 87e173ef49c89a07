import json

import numpy as np
import pytest

from iblkit import IblkitError
from iblkit.capture import (apply_calibration, assemble_hdr, calibration_scale, debevec1997_response,
                            frames_from_arrays, lens_transmission_ratio, load_calibration, load_response,
                            mirror_reflectivity, plot_response, robertson2003_response, sample_reflectance,
                            sample_stack, save_calibration, save_response, ward2003_align_stack,
                            ward2003_offset)


def _camera(x):
    """A known non-linear 8-bit camera: f(X) = 255 · (X / (X + 1))^(1/2.2), X relative exposure."""
    return np.clip(np.rint(255.0 * (x / (x + 1.0)) ** (1 / 2.2)), 0, 255).astype(np.uint8)


def _f_inverse(z):
    y = (np.asarray(z, float) / 255.0) ** 2.2
    return y / (1.0 - y)


@pytest.fixture(scope="module")
def stack8():
    rng = np.random.default_rng(5)
    h, w = 80, 120
    X = np.exp(rng.uniform(np.log(1e-3), np.log(1e2), size=(h, w)))[..., None] * np.array([1.0, 0.7, 0.4])
    times = [4.0, 1.0, 1 / 4, 1 / 16, 1 / 64, 1 / 256]
    frames = [_camera(X * t) for t in times]
    return X, times, frames


def test_debevec1997_recovers_a_known_camera(stack8):
    X, times, frames = stack8
    infos = frames_from_arrays(frames, times)
    R = debevec1997_response(sample_stack(infos, 400), times, 255)
    assert R.is_monotonic()
    z = np.arange(30, 200)
    g = R.log_exposure()[:, z]
    truth = np.log(_f_inverse(z))
    # responses are defined up to a scale: compare after removing the mean offset, per channel
    err = (g - g.mean(axis=1, keepdims=True)) - (truth - truth.mean())
    assert np.abs(err).max() < 0.05, np.abs(err).max()  # 5 % in exposure over codes 30…200
    # and the merged radiance is proportional to the true one
    res = assemble_hdr(infos, response=R)
    ratio = res.radiance / X
    ok = (X * times[0] > 0.05).all(axis=2) & (X * times[-1] < 20).all(axis=2)
    assert np.all(np.std(np.log(ratio[ok]), axis=0) < 0.03)


def test_robertson2003_agrees_with_opencv(stack8):
    # OpenCV's CalibrateRobertson is an independent implementation of the same iteration; on quantised data
    # both converge to the same rippled curve (±0.5 in ln exposure here), which is the method, not a bug
    import cv2
    X, times, frames = stack8
    S = np.stack(frames, axis=2).reshape(-1, len(times), 3).astype(float)  # every pixel, as OpenCV uses
    R = robertson2003_response(S, times, 255, monotonic=False)
    cal = cv2.createCalibrateRobertson()
    ref = cal.process([f[..., ::-1].copy() for f in frames], np.array(times, np.float32))[:, 0, ::-1].T
    z = np.arange(20, 236)
    a = R.log_exposure()[:, z]
    b = np.log(ref[:, z].astype(float))
    d = (a - a.mean(axis=1, keepdims=True)) - (b - b.mean(axis=1, keepdims=True))
    assert np.abs(d).max() < 0.02, np.abs(d).max()


def test_response_file_round_trip_and_plot(tmp_path, stack8):
    X, times, frames = stack8
    res = assemble_hdr(frames_from_arrays(frames, times), response="debevec")
    save_response(tmp_path / "r.json", res.response)
    back = load_response(tmp_path / "r.json")
    assert np.array_equal(back.exposure, res.response.exposure) and back.method == "debevec1997"
    again = assemble_hdr(frames_from_arrays(frames, times), response=str(tmp_path / "r.json"))
    assert np.array_equal(again.radiance, res.radiance)
    plot_response(tmp_path / "r.png", back)
    assert (tmp_path / "r.png").read_bytes()[:4] == b"\x89PNG"
    (tmp_path / "bad.json").write_text(json.dumps({"format": "iblkit-response", "max_code": 255,
                                                   "exposure": [[1, 0.5, 0.2]] * 3}))
    with pytest.raises(IblkitError, match="not increasing"):
        load_response(tmp_path / "bad.json")
    (tmp_path / "junk.json").write_text("{")
    with pytest.raises(IblkitError, match="junk.json"):
        load_response(tmp_path / "junk.json")


def test_linear_response_on_float_stack_is_refused_for_debevec():
    f = [np.random.default_rng(0).random((8, 8, 3)).astype(np.float32) * k for k in (4, 1)]
    with pytest.raises(IblkitError, match="linear already"):
        assemble_hdr(frames_from_arrays(f, [1.0, 0.25]), response="debevec")


def test_ward2003_recovers_a_translation():
    base = _structured(384, 512)
    shifted = np.roll(np.roll(base, 7, axis=0), -11, axis=1)
    dy, dx = ward2003_offset(base, shifted * 0.5 + 20)  # other exposure: MTB does not care
    assert (dy, dx) == (-7, 11)


def _structured(h, w):
    """A photo-like image: smooth large blobs plus finer texture, 0 … 255."""
    from scipy.ndimage import gaussian_filter
    rng = np.random.default_rng(2)
    a = gaussian_filter(rng.random((h, w)), 16) + 0.3 * gaussian_filter(rng.random((h, w)), 3)
    a = (a - a.min()) / (a.max() - a.min())
    return a * 255


def test_align_stack():
    X = np.exp(_structured(256, 320) / 255 * 6 - 3)[..., None] * np.ones(3)  # radiance, e^-3 … e^3
    times = [1.0, 1 / 4, 1 / 16]
    frames = [_camera(X * t) for t in times]
    frames[0] = np.roll(frames[0], (2, -3), axis=(0, 1))  # the long exposure moved: down 2, left 3
    offs = ward2003_align_stack(frames_from_arrays(frames, times))
    assert offs == [(-2, 3), (0, 0), (0, 0)]


def test_calibration_measurements_recover_known_factors():
    rng = np.random.default_rng(1)
    card = rng.uniform(0.9, 1.1, (40, 40, 3)) * 5.0
    k = np.array([1.42, 1.40, 1.38])
    assert np.allclose(lens_transmission_ratio(card, (5, 5, 20, 20), card / k, (5, 5, 20, 20)), k)
    img = np.ones((50, 100, 3))
    img[:, :50] *= 0.9          # white standard
    img[:, 50:] *= np.array([0.3, 0.3, 0.3]) * 0.9
    assert np.allclose(sample_reflectance(img, (60, 10, 20, 20), (10, 10, 20, 20), 0.86), [0.258] * 3)
    rho = np.array([0.632, 0.647, 0.653])
    ball = np.ones((50, 100, 3)) * 2.0
    ball[:, 50:] *= rho
    assert np.allclose(mirror_reflectivity(ball, (10, 10, 20, 20), (60, 10, 20, 20)), rho)
    with pytest.raises(IblkitError, match="outside"):
        mirror_reflectivity(ball, (90, 10, 20, 20), (60, 10, 20, 20))


def test_calibration_file_round_trip_and_scale(tmp_path):
    p = tmp_path / "cal.json"
    save_calibration(p, {"lens_ratio": [1.42, 1.40, 1.38]})
    save_calibration(p, {"mirror_reflectivity": [0.632, 0.647, 0.653]})  # merged with the first
    cal = load_calibration(p)
    assert np.allclose(calibration_scale(cal), np.array([1.42, 1.40, 1.38]) / [0.632, 0.647, 0.653])
    img = np.ones((2, 2, 3), np.float32)
    assert np.allclose(apply_calibration(img, calibration_scale(cal))[0, 0], calibration_scale(cal))
    with pytest.raises(IblkitError):
        apply_calibration(img, [1.0, -1.0, 1.0])
    with pytest.raises(IblkitError):
        save_calibration(p, {"nonsense": [1, 2, 3]})
