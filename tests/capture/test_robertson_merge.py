"""Robertson et al. 2003's merge (eq. 8) against the radiance it was made from.

Synthetic scene radiance X (six decades, three channels) through a known non-linear 8-bit camera
f(X) = 255 · (X / (X + 1))^(1/2.2) at six exposures two stops apart. References: the true X itself
(up to the response's arbitrary scale), eq. 8 written out here with the true f⁻¹, and OpenCV's
MergeRobertson (an independent implementation) with the same curve.
"""
from __future__ import annotations

import numpy as np
import pytest

from iblkit.capture import Response, assemble_hdr, frames_from_arrays, merge_robertson2003

TIMES = [4.0, 1.0, 1 / 4, 1 / 16, 1 / 64, 1 / 256]


def camera(x):
    return np.clip(np.rint(255.0 * (x / (x + 1.0)) ** (1 / 2.2)), 0, 255).astype(np.uint8)


def f_inverse(z):
    y = (np.asarray(z, float) / 255.0) ** 2.2
    return y / np.maximum(1.0 - y, 1e-12)


@pytest.fixture(scope="module")
def stack():
    rng = np.random.default_rng(11)
    X = np.exp(rng.uniform(np.log(2e-3), np.log(50.0), size=(60, 90)))[..., None] * np.array([1.0, 0.7, 0.4])
    return X, [camera(X * t) for t in TIMES]


def true_response():
    z = np.arange(256.0)
    e = f_inverse(z)
    e[-1] = 2 * e[-2]                     # code 255 is clipped anyway (weight 0); keep the curve finite
    e = e / f_inverse(127.5)
    return Response(np.repeat(e[None], 3, 0), 255.0, method="robertson2003")


def _scale_free(ratio):
    return ratio / np.median(ratio)


def well_exposed(X):
    # recorded unclipped in at least two frames: codes 6–249 somewhere at two exposures
    z = np.stack([camera(X * t) for t in TIMES])
    return (((z > 5) & (z < 250)).sum(0) >= 2).all(-1)


def test_merge_with_the_true_curve_is_the_true_radiance(stack):
    X, frames = stack
    res = merge_robertson2003(frames_from_arrays(frames, TIMES), true_response())
    ok = well_exposed(X)
    assert ok.mean() > 0.9
    ratio = res.radiance[ok].astype(np.float64) / X[ok]
    k = np.median(ratio)
    assert k == pytest.approx(1 / f_inverse(127.5), rel=0.01)        # the curve's own normalisation
    rel = np.abs(ratio / k - 1)
    # Eq. 8 weights each frame by w(z)·t²: the long exposures' codes just below clipping, where this
    # curve is steep (one code ≈ 20 % in X at z = 250), still outweigh the mid-range codes of the short
    # ones — the method's own error, measured 0.94 % median, 4.3 % at the 90th percentile
    print(f"\nRobertson merge, true curve: median |error| {100 * np.median(rel):.3f} %, 90 % {100 * np.quantile(rel, 0.9):.3f} %, "
          f"99 % {100 * np.quantile(rel, 0.99):.3f} %, max {100 * rel.max():.2f} %")
    assert np.median(rel) < 0.012 and np.quantile(rel, 0.9) < 0.05 and np.quantile(rel, 0.99) < 0.13


def test_merge_is_eq8(stack):
    X, frames = stack
    R = true_response()
    res = merge_robertson2003(frames_from_arrays(frames, TIMES), R)
    Z = np.stack(frames).astype(np.float64)                          # (J, H, W, C)
    I = R.exposure[0][Z.astype(int)]
    sat = np.asarray(res.saturation, float)                          # detected clipping level per channel
    assert np.all((sat >= 250) & (sat <= 255))
    w = np.exp(-4 * ((Z - sat / 2) / (sat / 2)) ** 2)                 # Robertson's weight, 0 at 0 and at sat
    w = np.clip((w - np.exp(-4)) / (1 - np.exp(-4)), 0, None) * ((Z > 0) & (Z < sat))
    t = np.asarray(TIMES)[:, None, None, None]
    ref = (w * t * I).sum(0) / np.maximum((w * t * t).sum(0), 1e-300)
    ok = well_exposed(X)
    np.testing.assert_allclose(res.radiance[ok], ref[ok], rtol=1e-5)
    np.testing.assert_allclose(res.radiance, ref, rtol=1e-5)           # everywhere, in fact


def test_agrees_with_opencv_merge_robertson(stack):
    import cv2
    X, frames = stack
    res = merge_robertson2003(frames_from_arrays(frames, TIMES), true_response())
    curve = true_response().exposure[0].astype(np.float32)
    cv = cv2.createMergeRobertson().process([np.ascontiguousarray(f[..., ::-1]) for f in frames],
                                            np.array(TIMES, np.float32),
                                            np.repeat(curve[:, None, None], 3, 2))[..., ::-1]
    ok = well_exposed(X)
    # OpenCV's weight is the plain Gaussian (non-zero at 0 and 255): it differs only where a frame clips
    d = np.abs(res.radiance[ok] / cv[ok] - 1)
    print(f"\nvs OpenCV MergeRobertson: median {100 * np.median(d):.3f} %, 95 % {100 * np.quantile(d, 0.95):.3f} %")
    assert np.median(d) < 1e-4 and np.quantile(d, 0.95) < 0.04


def test_recovered_curve_then_merge_is_no_worse_than_opencv(stack):
    # the whole `--response robertson` path: recover the curve from the stack, merge, compare with X.
    # On 8-bit data two stops apart Robertson's curve iteration ripples (test_response_align_calibration:
    # ±0.4 in ln exposure, as OpenCV's CalibrateRobertson), so the radiance is off by ~15–20 % (median)
    # with either implementation — Debevec & Malik's smoothness term is what fixes it (0.5 % here).
    import cv2
    X, frames = stack
    ok = well_exposed(X)
    res = assemble_hdr(frames_from_arrays(frames, TIMES), response="robertson")
    assert res.method == "robertson2003"
    ours = np.abs(res.radiance[ok] / np.median(res.radiance[ok] / X[ok], axis=0) / X[ok] - 1)
    bgr = [np.ascontiguousarray(f[..., ::-1]) for f in frames]
    t = np.array(TIMES, np.float32)
    cv = cv2.createMergeRobertson().process(bgr, t, cv2.createCalibrateRobertson().process(bgr, t))[..., ::-1]
    peer = np.abs(cv[ok] / np.median(cv[ok] / X[ok], axis=0) / X[ok] - 1)
    deb = assemble_hdr(frames_from_arrays(frames, TIMES), response="debevec").radiance[ok]
    deb = np.abs(deb / np.median(deb / X[ok], axis=0) / X[ok] - 1)
    print(f"\nrecovered curve + merge, median |error| vs the true radiance: Robertson {100 * np.median(ours):.1f} %, "
          f"OpenCV's Robertson {100 * np.median(peer):.1f} %, Debevec {100 * np.median(deb):.2f} %")
    assert np.median(ours) <= 1.1 * np.median(peer)
    assert np.quantile(ours, 0.9) <= 1.1 * np.quantile(peer, 0.9)
    assert np.median(deb) < 0.01
