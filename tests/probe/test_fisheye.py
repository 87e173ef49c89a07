"""Fisheye hemispheres (equidistant, equisolid): directions, inverse, Jacobian, solid angles."""
import numpy as np
import pytest

from iblkit.probe.fisheye import (fisheye_direction, fisheye_directions, fisheye_jacobian, fisheye_solid_angles,
                                  fisheye_uv)

CASES = [("equidistant", 180.0), ("equidistant", 150.0), ("equisolid", 180.0), ("equisolid", 200.0)]


@pytest.mark.parametrize("proj,fov", CASES)
def test_round_trip_and_rim_angle(proj, fov):
    rng = np.random.default_rng(1)
    u, v = rng.uniform(-0.7, 0.7, (2, 500))
    d = fisheye_direction(u, v, proj, fov)
    assert np.allclose(np.linalg.norm(d, axis=-1), 1.0)
    u2, v2 = fisheye_uv(d, proj, fov)
    assert np.allclose(u2, u, atol=1e-9) and np.allclose(v2, v, atol=1e-9)
    # the rim is fov/2 from the axis, the centre is the axis, u right = +X, v up = +Y
    rim = fisheye_direction(1.0, 0.0, proj, fov)
    assert np.degrees(np.arccos(rim[2])) == pytest.approx(fov / 2, abs=1e-9)
    assert rim[0] > 0 or fov > 180
    assert np.allclose(fisheye_direction(0.0, 0.0, proj, fov), [0, 0, 1])
    assert fisheye_direction(0.0, 0.5, proj, fov)[1] > 0
    assert np.all(np.isnan(fisheye_direction(0.8, 0.8, proj, fov)))


@pytest.mark.parametrize("proj,fov", CASES)
def test_jacobian_matches_finite_differences(proj, fov):
    """dΩ/(du dv) = |∂D/∂u × ∂D/∂v| · (D · ...): the area of the image of a tiny square on the sphere."""
    rng = np.random.default_rng(2)
    r = rng.uniform(0.05, 0.95, 50)
    a = rng.uniform(0, 2 * np.pi, 50)
    u, v = r * np.cos(a), r * np.sin(a)
    h = 1e-6
    du = (fisheye_direction(u + h, v, proj, fov) - fisheye_direction(u - h, v, proj, fov)) / (2 * h)
    dv = (fisheye_direction(u, v + h, proj, fov) - fisheye_direction(u, v - h, proj, fov)) / (2 * h)
    area = np.linalg.norm(np.cross(du, dv), axis=-1)
    assert np.allclose(fisheye_jacobian(u, v, proj, fov), area, rtol=1e-5)


@pytest.mark.parametrize("proj,fov", CASES)
@pytest.mark.parametrize("n", [16, 41])
def test_solid_angles_sum_to_the_cap(proj, fov, n):
    om = fisheye_solid_angles(n, proj, fov)
    cap = 2 * np.pi * (1 - np.cos(np.radians(fov / 2)))
    assert om.shape == (n, n) and np.all(om >= 0)
    assert om.sum() == pytest.approx(cap, rel=1e-4)
    # a cap of half the field: pixels well inside it carry its solid angle (within the boundary pixels' share)
    d, inside = fisheye_directions(n, proj, fov)
    t = np.degrees(np.arccos(np.clip(d[..., 2], -1, 1)))
    half = inside & (t < fov / 4)
    cap_half = 2 * np.pi * (1 - np.cos(np.radians(fov / 4)))
    assert om[half].sum() == pytest.approx(cap_half, rel=4.0 / n)


def test_equisolid_is_equal_area():
    om = fisheye_solid_angles(32, "equisolid", 180.0)
    full = om[8:24, 8:24]
    assert np.ptp(full) < 1e-12 and full[0, 0] == pytest.approx(2 * np.pi * (2 / 32) ** 2 / np.pi)


def test_unknown_projection():
    with pytest.raises(ValueError):
        fisheye_solid_angles(8, "stereographic")


@pytest.mark.parametrize("fmt,proj", [("fisheye", "equidistant"), ("equisolid", "equisolid")])
def test_in_the_format_table_resampling_keeps_the_hemisphere(fmt, proj):
    """Through the generic interface: directions agree with the module, a lat-long conversion keeps the
    upper hemisphere's power and leaves the lower one empty (the rim's discretisation costs ~0.5/n·100 %)."""
    from iblkit import probe
    n = 96
    d, ok = probe.directions(fmt, n, n)
    d2, inside = fisheye_directions(n, proj)
    assert np.array_equal(ok, inside & (np.hypot(*np.meshgrid(np.arange(n) + 0.5 - n / 2, np.arange(n) + 0.5 - n / 2))
                                        < n / 2)) or ok.sum() == inside.sum()
    assert np.allclose(d[ok], d2[ok])
    assert np.isclose(probe.solid_angles(fmt, n, n).sum(), 2 * np.pi, rtol=1e-4)
    img = np.repeat((1.0 + d[..., :1]).astype(np.float32), 3, axis=2) * ok[..., None]
    ll = probe.resample(img, fmt, "latlong", size=2 * n)
    p_in = probe.integrate(img, fmt)
    p_out = probe.integrate(ll, "latlong")
    assert np.allclose(p_out, p_in, rtol=0.01)
    dl, _ = probe.directions("latlong", *ll.shape[:2])
    assert np.all(ll[dl[..., 2] < -0.05] == 0)
