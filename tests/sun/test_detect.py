"""Finding the sun: disk-footprint fit, glints, plateaus, solar position."""
import math

import numpy as np
import pytest

from iblkit.probe import mirrorball_direction
from iblkit.sun import (angle_between_deg, detect_sun, saturated_plateau, solar_direction, sun_disk_coverage)


def _saturated(s, diameter, n):
    # a sensor saturates where the sun covers more than 0.2 % of a pixel (the shared shoots' level)
    return sun_disk_coverage(s, diameter, n) > 2e-3


@pytest.mark.parametrize("diameter", [0.53, 2.0])
def test_footprint_fit_is_within_its_uncertainty(diameter):
    rng = np.random.default_rng(5)
    n = 512
    errs, cerrs = [], []
    for _ in range(6):
        s = mirrorball_direction(*rng.uniform(-0.6, 0.6, 2))
        det = detect_sun(_saturated(s, diameter, n), diameter)
        assert det.found and det.fit.mismatch == 0
        err = angle_between_deg(det.direction, s)
        assert err < 3 * det.fit.uncertainty_deg + 0.01
        errs.append(err)
        cerrs.append(angle_between_deg(det.centroid_direction, s))
    # a pixel of a 512² ball is ≈0.45°; the footprint pins the centre to a fraction of it, and a
    # larger disk (more boundary pixels) better than the centroid does
    assert max(errs) < 0.3
    if diameter > 1:
        assert np.mean(errs) < np.mean(cerrs)


def test_glints_are_not_the_sun():
    n = 256
    s = mirrorball_direction(0.3, 0.4)
    mask = _saturated(s, 2.0, n)
    mask[200, 40] = True                       # a one-pixel glint
    mask[30:38, 150:158] = True                # a large saturated window
    det = detect_sun(mask, 2.0)
    assert det.found and angle_between_deg(det.direction, s) < 0.3
    chosen = [r for r in det.regions if r["chosen"]]
    assert len(chosen) == 1 and chosen[0]["pixels"] == int(_saturated(s, 2.0, n).sum())
    # glints alone are no sun
    only = np.zeros((n, n), bool)
    only[200, 40] = True
    only[30:38, 150:158] = True
    det = detect_sun(only, 2.0)
    assert not det.found and "none shaped like" in det.reason
    assert not detect_sun(np.zeros((n, n), bool), 0.53).found


def test_plateau_without_a_mask():
    rng = np.random.default_rng(0)
    probe = rng.uniform(0.5, 2.0, (64, 64, 3)).astype(np.float32)
    assert not saturated_plateau(probe).any()             # an unclipped maximum is no plateau
    probe[10:12, 20:23] = 1000.0
    assert saturated_plateau(probe).sum() == 6


def test_solar_position_frame():
    # Greenwich at the June solstice, 12:00 UTC: the sun is due south, at 90° − 51.48° + 23.44° elevation
    d, info = solar_direction("2024-06-20T12:00:00Z", 51.4769, 0.0, north_yaw_deg=0.0)
    assert info["azimuth_deg"] == pytest.approx(180.0, abs=1.5)
    assert info["elevation_deg"] == pytest.approx(90 - 51.4769 + 23.44, abs=0.3)
    # north = −Z with yaw 0, so south is +Z; up is +Y
    assert d[2] == pytest.approx(math.cos(math.radians(info["elevation_deg"])), abs=1e-3) and abs(d[0]) < 0.03 and d[1] == pytest.approx(math.sin(math.radians(info["elevation_deg"])))
    d90, _ = solar_direction("2024-06-20T12:00:00Z", 51.4769, 0.0, north_yaw_deg=90.0)
    # north along +X: south along −X
    assert d90[0] == pytest.approx(-d[2], abs=1e-9) and d90[2] == pytest.approx(d[0], abs=1e-9)
