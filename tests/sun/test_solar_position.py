"""The sun's direction from date, time and place (``iblkit sun --time --lat --lon --north-yaw``).

iblkit uses NREL's SPA through pvlib. The references here are independent of it:

* the SPA paper's own worked example (Reda & Andreas 2004, NREL/TP-560-34302, Table A5.1: Golden,
  Colorado, 2003-10-17 12:30:30 −7 h, topocentric zenith 50.11162°, azimuth 194.34024°, at
  820 mbar / 11 °C);
* the Astronomical Almanac's low-precision solar coordinates (section C, "Sun, low precision":
  0.01° over 1950–2050), written out below, with Bennett's refraction — several places and seasons;
* the frame (docs/conventions.md, north yaw ψ: north = (sin ψ, 0, −cos ψ), east = (cos ψ, 0, sin ψ)).
"""
from __future__ import annotations

import json
import math
from datetime import datetime, timezone

import numpy as np
import pytest

from iblkit.cli import main
from iblkit.io import write_image
from iblkit.sun import angle_between_deg, solar_direction, sun_diffuse_sphere, sun_probe_image


def frame_direction(elevation_deg, azimuth_deg, north_yaw_deg=0.0):
    el, az, psi = (math.radians(x) for x in (elevation_deg, azimuth_deg, north_yaw_deg))
    north = np.array([math.sin(psi), 0.0, -math.cos(psi)])
    east = np.array([math.cos(psi), 0.0, math.sin(psi)])
    return math.cos(el) * (math.cos(az) * north + math.sin(az) * east) + math.sin(el) * np.array([0, 1.0, 0])


def almanac_sun(when: datetime, lat_deg: float, lon_deg: float):
    """Apparent elevation and azimuth (degrees, azimuth from north towards east) of the Sun, from the
    Astronomical Almanac's low-precision formulae and Bennett's (1982) refraction."""
    n = when.timestamp() / 86400.0 + 2440587.5 - 2451545.0          # days from J2000.0
    L = (280.460 + 0.9856474 * n) % 360.0
    g = math.radians((357.528 + 0.9856003 * n) % 360.0)
    lam = math.radians(L + 1.915 * math.sin(g) + 0.020 * math.sin(2 * g))
    eps = math.radians(23.439 - 4.0e-7 * n)
    ra = math.atan2(math.cos(eps) * math.sin(lam), math.cos(lam))
    dec = math.asin(math.sin(eps) * math.sin(lam))
    gmst_deg = (280.46061837 + 360.98564736629 * n) % 360.0
    H = math.radians(gmst_deg + lon_deg) - ra
    phi = math.radians(lat_deg)
    el = math.degrees(math.asin(math.sin(phi) * math.sin(dec) + math.cos(phi) * math.cos(dec) * math.cos(H)))
    az = math.degrees(math.atan2(-math.sin(H), math.tan(dec) * math.cos(phi) - math.sin(phi) * math.cos(H))) % 360
    el += 1.02 / math.tan(math.radians(el + 10.3 / (el + 5.11))) / 60.0    # refraction (arcmin → °)
    return el, az


def test_spa_papers_worked_example():
    # the example is at 1830 m (pvlib's pressure there: ≈ 814 mbar vs the paper's 820 mbar, a few
    # thousandths of a degree of refraction)
    d, info = solar_direction("2003-10-17T12:30:30-07:00", 39.742476, -105.1786, altitude=1830.14)
    assert 90 - info["elevation_deg"] == pytest.approx(50.11162, abs=3e-3)
    assert info["azimuth_deg"] == pytest.approx(194.34024, abs=3e-3)
    assert angle_between_deg(d, frame_direction(90 - 50.11162, 194.34024)) < 3e-3


CASES = [("2024-06-20T12:00:00+00:00", 51.48, 0.0, 0.0),        # Greenwich, midsummer noon
         ("2025-12-21T03:00:00+00:00", -33.87, 151.21, 30.0),   # Sydney, midsummer afternoon
         ("2026-03-20T15:00:00+01:00", 43.27, -2.93, -75.0),    # Bilbao, equinox afternoon
         ("2024-09-01T07:30:00+00:00", 64.13, -21.9, 180.0)]    # Reykjavík, low morning sun


@pytest.mark.parametrize("when, lat, lon, yaw", CASES)
def test_matches_the_almanac(when, lat, lon, yaw):
    el, az = almanac_sun(datetime.fromisoformat(when), lat, lon)
    assert el > 5                                                   # refraction models agree up there
    d, info = solar_direction(when, lat, lon, yaw)
    assert info["elevation_deg"] == pytest.approx(el, abs=0.03)
    assert angle_between_deg(d, frame_direction(el, az, yaw)) < 0.03, (info, el, az)
    assert np.linalg.norm(d) == pytest.approx(1.0, abs=1e-12)


def test_no_time_zone_means_utc():
    a, info = solar_direction("2024-06-20T12:00:00", 51.48, 0.0)
    b, _ = solar_direction(datetime(2024, 6, 20, 12, tzinfo=timezone.utc), 51.48, 0.0)
    assert np.allclose(a, b, atol=1e-12) and "UTC assumed" in info["time"]


def _write_sphere_pair(tmp_path, s, *, sun_in_probe: bool):
    env = np.array([1.0, 0.9, 1.2])
    L_sun = np.array([5.0e4, 4.6e4, 4.0e4])
    probe = np.broadcast_to(env, (256, 256, 3)).astype(np.float32).copy()
    mask = np.zeros((256, 256), np.float32)
    if sun_in_probe:
        sun = sun_probe_image(s, 0.53, 256, radiance=L_sun)
        probe = probe + sun.astype(np.float32)
        mask[sun.max(-1) > 2e-3 * L_sun.max()] = 1.0
        probe[mask > 0] = 50 * env
    c = (np.arange(128) + 0.5) * 2 / 128 - 1
    u, v = np.meshgrid(c, -c)
    on = u * u + v * v < 1
    nrm = np.stack([u, v, np.sqrt(np.maximum(0, 1 - u * u - v * v))], -1)
    gray = np.stack([sun_diffuse_sphere(nrm, s, 0.53, radiance=x) for x in L_sun], -1) + env
    gray[~on] = 0
    write_image(tmp_path / "probe.exr", probe)
    write_image(tmp_path / "gray.exr", gray.astype(np.float32))
    write_image(tmp_path / "mask.exr", np.repeat(mask[..., None], 3, -1))
    return L_sun


@pytest.mark.parametrize("sun_in_probe", [True, False])
def test_cli_lat_lon(tmp_path, capsys, sun_in_probe):
    # with the sun in the probe, the solar position is a cross-check; without it (hidden, or a probe
    # shot in shade) it is the direction the sun is solved along
    when, lat, lon, yaw = CASES[2]
    el, az = almanac_sun(datetime.fromisoformat(when), lat, lon)
    s = frame_direction(el, az, yaw)
    L_sun = _write_sphere_pair(tmp_path, s, sun_in_probe=sun_in_probe)
    rc = main(["sun", "--probe", str(tmp_path / "probe.exr"), "--probe-mask", str(tmp_path / "mask.exr"),
               "--diffuse", str(tmp_path / "gray.exr"), "--reflectance", "1", "--time", when, "--lat", str(lat),
               "--lon", str(lon), "--north-yaw", str(yaw), "--no-figure", "--out", str(tmp_path / "o"), "--json"])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    doc = json.loads((tmp_path / "o" / "sun.json").read_text())
    assert angle_between_deg(doc["solar"]["direction"], s) < 0.03
    assert summary["direction_source"] == ("detected" if sun_in_probe else "solar")
    assert angle_between_deg(doc["direction"], s) < (0.05 if sun_in_probe else 0.03)
    np.testing.assert_allclose(doc["radiance"], L_sun, rtol=5e-3)
    if sun_in_probe:
        assert doc["solar"]["angle_to_used_direction_deg"] < 0.05


def test_cli_needs_time_lat_and_lon_together(tmp_path, capsys):
    _write_sphere_pair(tmp_path, np.array([0.0, 0.6, 0.8]), sun_in_probe=True)
    rc = main(["sun", "--probe", str(tmp_path / "probe.exr"), "--diffuse", str(tmp_path / "gray.exr"),
               "--reflectance", "1", "--lat", "43.27", "--lon", "-2.93", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc != 0 and "--time, --lat and --lon together" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()
