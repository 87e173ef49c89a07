"""Finding, cropping and filling a mirror ball in an uncropped photograph."""
import numpy as np
import pytest

from iblkit import IblkitError
from iblkit.probe import directions, resample
from iblkit.probe.ball import crop_ball, fill_hidden, find_ball

from ._helpers import render, smooth_env, synth_photo


def test_find_ball_sub_pixel_on_smooth_and_real_environments(shared_data):
    from iblkit.io import read_image
    grace = resample(read_image(shared_data / "real" / "grace_latlong.exr"), "latlong", "latlong", 128, supersample=2)
    for cx, cy, r, env in [(300.3, 250.7, 150.4, None), (412.8, 201.2, 97.6, grace)]:
        photo = synth_photo(env, "latlong", 480, 640, cx, cy, r, env_fn=None if env is not None else smooth_env)
        c = find_ball(photo)
        assert abs(c.x - cx) < 0.1 and abs(c.y - cy) < 0.1 and abs(c.radius - r) < 0.1, c  # measured ≤ 0.05 px


def test_crop_ball_reproduces_the_probe():
    cx, cy, r = 200.6, 180.3, 120.2
    photo = synth_photo(None, "latlong", 360, 420, cx, cy, r, env_fn=smooth_env)
    crop, mask, c = crop_ball(photo, (cx, cy, r), size=128, hidden_deg=20)
    ref = render("mirrorball", 128)
    d, valid = directions("mirrorball", 128, 128)
    beta = np.degrees(np.arccos(np.clip(-d[..., 2], -1, 1)))
    assert np.array_equal(mask, ~valid | (beta < 20))  # exactly the hidden cone and the outside
    ok = valid & (beta > 30)
    rel = np.abs(crop - ref)[ok] / ref[ok]
    assert np.median(rel) < 2e-3 and rel.max() < 0.02
    assert np.all(crop[~valid] == 0) and np.all(np.isfinite(crop))


def test_fill_hidden_is_continuous_with_the_ring():
    ball = render("mirrorball", 256)
    filled, hidden = fill_hidden(ball, 20.0)
    d, valid = directions("mirrorball", 256, 256)
    beta = np.degrees(np.arccos(np.clip(-d[..., 2], -1, 1)))
    assert np.array_equal(hidden, valid & (beta < 20))
    assert np.array_equal(filled[~hidden], ball[~hidden])
    inner = hidden & (beta > 18)  # just inside the ring: close to the recorded data just outside
    truth = smooth_env(d)
    assert np.abs(filled[inner] - truth[inner]).max() / truth[inner].mean() < 0.05
    lo, hi = ball[valid & (beta > 20) & (beta < 22)].min(), ball[valid & (beta > 20) & (beta < 22)].max()
    assert filled[hidden].min() >= lo - 1e-6 and filled[hidden].max() <= hi + 1e-6


def test_find_ball_fails_cleanly():
    flat = np.full((200, 300, 3), 0.2)
    with pytest.raises(IblkitError, match="center"):
        find_ball(flat)
    with pytest.raises(IblkitError, match="not inside"):
        crop_ball(flat, (10, 10, 50))
    bad = flat.copy()
    bad[5, 5] = np.nan
    with pytest.raises(IblkitError, match="NaN"):
        find_ball(bad)


def test_find_ball_on_the_cycles_probe(shared_data):
    """sun-dev's probe (rendered by Cycles, ball = inscribed circle) pasted into a larger frame."""
    from iblkit.io import read_image
    p = read_image(shared_data / "synthetic" / "sun-dev" / "probe_float.exr")
    n = p.shape[0]
    big = np.full((n + 200, n + 300, 3), 0.02, np.float32)
    big[80:80 + n, 130:130 + n] = p
    c = find_ball(big)
    assert abs(c.x - (130 + (n - 1) / 2)) < 0.1 and abs(c.y - (80 + (n - 1) / 2)) < 0.1 and abs(c.radius - n / 2) < 0.1
