"""Accuracy bars of issue 2 on the shared data (skipped where ../shared/data is absent)."""
import glob

import numpy as np
import pytest

from iblkit.capture import assemble_hdr, assemble_shoot, hdr_summary, read_times_file
from iblkit.io import load_image
from iblkit.probe import mirrorball_uv, mirrorball_uv_to_pixel


@pytest.fixture(scope="module")
def sun_dev(shared_data):
    return assemble_shoot(shared_data / "synthetic" / "sun-dev")


def _noise_sigma(env_plate, shoot, times):
    """Relative std of the ideal (inverse-variance) estimate from the shoot's sensor model in truth.json."""
    s = shoot.truth["sensor"]
    lens = shoot.calibration["lens_ratio"]
    refl = shoot.calibration["mirror_reflectivity"]
    x = env_plate * refl / lens  # DN/s at the sensor
    t = np.asarray(times)
    usable = x[..., None] * t < 0.95 * s["full_well_dn"]
    tt = (t * usable).sum(-1)
    t2 = (t * t * usable).sum(-1)
    return np.sqrt(x / (s["k_e_electrons_per_dn"] * tt) + s["read_noise_dn"] ** 2 / np.maximum(t2, 1e-30)) / x


def test_sun_dev_probe_matches_probe_float(sun_dev, shared_data):
    """Issue 2's bar "within 1 % median relative error on recorded pixels", measured two ways, plus the noise floor.

    Recorded pixels = on the ball, not never-recorded (the sun). Per pixel the brackets carry the sensor's
    shot and read noise, so the median *absolute* per-pixel error is ~1.9 % whatever the merge does (the
    noise floor, checked in 2. against the shoot's own sensor model); the bar is therefore checked as
    1. the signed median of (assembled / probe_float − 1) per channel: the bias (measured 0.02–0.12 %), and
    3. the median absolute error of 4×4-block means, where the noise averages down by 4 (measured 0.45–0.50 %).
    They are asserted below ½ and ¾ of the bar, so a regression shows before the bar itself is lost.
    """
    ref = load_image(shared_data / "synthetic" / "sun-dev" / "probe_float.exr").pixels[..., :3]
    env = sun_dev.probe_plate_units()  # DN/s × lens_ratio / mirror_reflectivity
    m = ~sun_dev.probe_never_recorded & (ref.min(axis=2) > 0)
    rel = env[m] / ref[m] - 1.0
    # 1. the signed median relative error (bias) is far inside 1 %
    assert np.all(np.abs(np.median(rel, axis=0)) < 0.005), np.median(rel, axis=0)
    # 2. per pixel the error is what the sensor's shot and read noise allow and no more
    #    (|N(0, 1)| has median 0.674; the Cycles render adds ~0.2 % of its own)
    times = sorted(sun_dev.meta["exposures"][k] for k in sun_dev.meta["exposures"] if k.startswith("probe"))
    sig = _noise_sigma(ref[m], sun_dev, times)
    assert np.all(np.median(np.abs(rel) / sig, axis=0) < 0.75)
    # 3. averaged over 4×4 blocks (noise ÷ 4) the median absolute relative error is below 1 %
    n = ref.shape[0] // 4
    blk = lambda a: a[: n * 4, : n * 4].reshape(n, 4, n, 4, -1).mean(axis=(1, 3))
    mb = blk(m[..., None].astype(np.float32))[..., 0] == 1
    relb = blk(env)[mb] / blk(ref)[mb] - 1
    assert np.all(np.median(np.abs(relb), axis=0) < 0.0075), np.median(np.abs(relb), axis=0)


def test_sun_dev_never_recorded_covers_the_sun(sun_dev):
    d = np.asarray(sun_dev.truth["sun_direction"])
    u, v = mirrorball_uv(d)
    x, y = mirrorball_uv_to_pixel(u, v, sun_dev.probe.shape[0])
    mask = sun_dev.probe_never_recorded
    # the sun disk (0.53°) is ~0.5 px across at 512²: the pixels around its centre are never recorded …
    r, c = int(np.floor(y)), int(np.floor(x))
    assert mask[r: r + 2, c: c + 2].all()
    # … and nothing far from it (only the sun is clipped in all three brackets, truth.json notes)
    rows, cols = np.nonzero(mask)
    assert np.hypot(rows - y, cols - x).max() < 3


def test_sun_dev_gray_matches_gray_float(sun_dev, shared_data):
    # gray_float.exr is the ideal *white* (albedo 1) sphere in plate units: gray DN/s × lens / gray_reflectance
    ref = load_image(shared_data / "synthetic" / "sun-dev" / "gray_float.exr").pixels[..., :3]
    white = sun_dev.gray_white_plate_units()
    assert not sun_dev.gray_never_recorded.any()
    m = ref.min(axis=2) > 0.05 * ref.max()
    rel = white[m] / ref[m] - 1.0
    assert np.all(np.abs(np.median(rel, axis=0)) < 0.01)
    assert np.all(np.median(np.abs(rel), axis=0) < 0.01)


def test_shoot_fields(sun_dev):
    s = sun_dev
    assert s.probe.dtype == np.float32 and s.probe.shape == (512, 512, 3)
    assert s.probe_never_recorded.dtype == bool and s.probe_never_recorded.shape == (512, 512)
    assert s.gray.shape == (512, 512, 3)
    assert np.allclose(s.calibration["lens_ratio"], [1.42, 1.40, 1.38])
    assert s.sun_diameter_deg == pytest.approx(0.53)
    assert s.plate_path.name == "plate.exr" and s.plate_path.exists()
    assert s.scene_path.name == "scene.json" and s.truth is not None


@pytest.fixture(scope="module")
def memorial(shared_data):
    d = shared_data / "real" / "memorial-stack"
    files = sorted(glob.glob(str(d / "memorial*.png")))
    return assemble_hdr(files, read_times_file(d / "shutter_times.txt"), response="debevec")


def test_memorial_debevec_response_is_plausible(memorial):
    R = memorial.response
    assert R.method == "debevec1997" and R.is_monotonic()
    g = R.log_exposure()
    # a film/camera curve: steeper in ln-exposure at the toe than in the middle, spanning many stops,
    # and the three channels agree within a couple of stops in the middle of the range
    assert np.all(g[:, -1] - g[:, 0] > np.log(2 ** 8))
    assert np.all(np.abs(g[:, 64] - g[:, 64].mean()) < np.log(4))
    assert np.all(np.abs(g[:, 192] - g[:, 192].mean()) < np.log(4))


def test_memorial_radiance_spans_1e5(memorial):
    s = hdr_summary(memorial)
    assert s["dynamic_range"] > 1e5
    lum = memorial.radiance @ np.array([0.2126, 0.7152, 0.0722], np.float32)
    assert np.isfinite(lum).all() and lum.min() > 0
    assert lum.max() / lum.min() > 1e5
    assert memorial.radiance.shape == (768, 512, 3)


def test_memorial_debevec_and_robertson_agree(memorial, shared_data):
    # two independent estimators of the same radiance map: log radiance must agree up to one scale
    d = shared_data / "real" / "memorial-stack"
    files = sorted(glob.glob(str(d / "memorial*.png")))
    rob = assemble_hdr(files, read_times_file(d / "shutter_times.txt"), response="robertson")
    from scipy.stats import spearmanr
    a = memorial.radiance[..., 1].ravel()[::5]
    b = rob.radiance[..., 1].ravel()[::5]
    assert rob.response.is_monotonic()
    assert spearmanr(a, b).correlation > 0.98


def test_memorial_map_agrees_with_opencv_robertson(memorial, shared_data):
    # OpenCV's CalibrateRobertson + MergeRobertson: an independent implementation (own sampling, own weights),
    # measured 0.12–0.16 stops RMS from Debevec's published map of this stack (OpenCV's CalibrateDebevec +
    # MergeDebevec: 0.34–0.57, 1.2 stops in the shadows, so it is no reference); the two log radiance maps
    # must agree up to one scale, within about that error
    import cv2
    d = shared_data / "real" / "memorial-stack"
    files = sorted(glob.glob(str(d / "memorial*.png")))
    imgs = [cv2.imread(f) for f in files]
    t = np.array(read_times_file(d / "shutter_times.txt"), np.float32)
    ref = cv2.createMergeRobertson().process(imgs, t, cv2.createCalibrateRobertson().process(imgs, t))[..., ::-1]
    a = np.log(memorial.radiance.mean(axis=2)).ravel()
    b = np.log(np.maximum(ref.mean(axis=2), 1e-30)).ravel()
    assert np.corrcoef(a, b)[0, 1] > 0.995
    assert np.std(a - b) < 0.15  # ≈ 0.2 stops after removing the scale


def test_ward2003_aligns_the_dark_memorial_frames(shared_data):
    # The memorial stack moved by known whole-pixel shifts. Its short exposures are mostly black (median at the
    # black level): Ward's median bitmap is noise there, so the threshold moves to a shared higher percentile.
    from iblkit.capture import frames_from_arrays, ward2003_align_stack
    d = shared_data / "real" / "memorial-stack"
    files = sorted(glob.glob(str(d / "memorial*.png")))
    times = read_times_file(d / "shutter_times.txt")
    rng = np.random.default_rng(1)
    shifts = [tuple(int(v) for v in rng.integers(-6, 7, 2)) for _ in files]
    frames = [np.roll(load_image(f, native=True).pixels, s, axis=(0, 1)) for f, s in zip(files, shifts)]
    offsets = ward2003_align_stack(frames_from_arrays(frames, times))
    ref = shifts[int(np.argsort(times)[len(times) // 2])]
    want = [(ref[0] - s[0], ref[1] - s[1]) for s in shifts]
    # every frame but the darkest (1/1024 s: 0.9 % of its pixels off the black level) lands exactly
    assert [tuple(o) for o in offsets[:-1]] == want[:-1]
    assert np.abs(np.subtract(offsets[-1], want[-1])).max() <= 3
    # and the whole hand-held assembly runs: its frame-order check is not fooled by the moved dark frames
    res = assemble_hdr(frames_from_arrays(frames, times), response="debevec", align=True)
    assert res.offsets == offsets and hdr_summary(res)["dynamic_range"] > 1e5


def test_ward2003_aligns_linear_16bit_brackets(shared_data):
    # sun-dev's linear 16-bit brackets: the 1/1000 s frame lies within 3 of 255 gray levels of black unless the
    # gray image is gamma-encoded first (Ward's exclusion band is ±4 levels of an 8-bit camera image)
    from iblkit.capture import frames_from_arrays, ward2003_align_stack
    d = shared_data / "synthetic" / "sun-dev"
    frames = [load_image(d / f"probe_t{t}.tif", native=True).pixels for t in ("0060", "0250", "1000")]
    times = [1 / 60, 1 / 250, 1 / 1000]
    assert ward2003_align_stack(frames_from_arrays(frames, times)) == [(0, 0)] * 3  # registered: no shift
    shifts = [(3, 3), (-5, 1), (7, -6)]
    moved = [np.roll(f, s, axis=(0, 1)) for f, s in zip(frames, shifts)]
    want = [(shifts[1][0] - s[0], shifts[1][1] - s[1]) for s in shifts]  # onto the middle exposure
    assert [tuple(o) for o in ward2003_align_stack(frames_from_arrays(moved, times))] == want
