"""The sun solver against a reference built without iblkit's own sun model.

tests/sun/test_recover.py makes its analytic cases with the solver's own functions
(``sun_disk_coverage``, ``sun_diffuse_sphere``). Here the incomplete probe and the gray sphere are
computed another way, from the conventions alone (docs/conventions.md §2.1):

* the disk's coverage of each mirror-ball pixel by brute-force supersampling of the pixel in (u, v)
  (dΩ = 4 du dv, so the covered area fraction is the solid-angle fraction), through eq. 6.1–6.3;
* the gray sphere's radiance, (L/π) ∫_disk max(0, n·ω) dω, by a midpoint rule on a Cartesian grid
  in the disk's tangent (gnomonic) plane, dω = dx dy / (1 + x² + y²)^{3/2}: a different
  parametrisation and quadrature from the solver's rings × azimuths.

The Cycles shoot (test_recover.py::sun-dev) stays the main evidence; this checks the analytic model.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from iblkit.sun import angle_between_deg, recover_sun, sun_diffuse_sphere


def _frame(s):
    e1 = np.cross(s, [0.0, 1.0, 0.0] if abs(s[1]) < 0.9 else [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(s, e1)


def gnomonic_disk(s, half_angle, k=600):
    """Directions (M, 3) and solid-angle weights (M,) of a k×k midpoint grid over the disk's tangent plane."""
    t = math.tan(half_angle)
    c = (np.arange(k) + 0.5) / k * 2 * t - t
    x, y = np.meshgrid(c, c)
    inside = x * x + y * y <= t * t
    x, y = x[inside], y[inside]
    e1, e2 = _frame(s)
    p = s[None] + x[:, None] * e1[None] + y[:, None] * e2[None]
    r2 = 1.0 + x * x + y * y
    return p / np.sqrt(r2)[:, None], (2 * t / k) ** 2 / r2 ** 1.5


def disk_cosine_integral(normals, s, half_angle):
    """∫_disk max(0, n·ω) dω for each normal (N, 3): closed form where the disk is wholly above or below
    the horizon (∫ω dω over a cap = π sin²a · s), the gnomonic quadrature in the terminator band."""
    cos_ns = normals @ s
    out = np.where(cos_ns >= math.sin(half_angle), math.pi * math.sin(half_angle) ** 2 * cos_ns, 0.0)
    band = np.flatnonzero(np.abs(cos_ns) < math.sin(half_angle))
    if band.size:
        d, w = gnomonic_disk(s, half_angle)
        for i in range(0, band.size, 64):
            b = band[i:i + 64]
            out[b] = np.maximum(normals[b] @ d.T, 0.0) @ w
    return out


def ball_normals(m):
    """Outward normals at the pixel centres of an m×m orthographic view of a sphere seen from +Z,
    (m, m, 3), and which centres lie on the sphere."""
    c = (np.arange(m) + 0.5) * 2 / m - 1
    u, v = np.meshgrid(c, -c)
    on = u * u + v * v < 1
    r = np.maximum(np.hypot(u, v), 1.0)
    u, v = u / r, v / r
    return np.stack([u, v, np.sqrt(np.maximum(0, 1 - u * u - v * v))], -1), on


def mirrorball_coverage(s, half_angle, n, k=48):
    """Fraction of each pixel of an n×n mirror ball whose reflected direction lies in the disk (n, n),
    by k×k sub-pixel samples of every pixel near the sun (eq. 6.1–6.3)."""
    u0, v0 = s[0] / math.sqrt(2 * (1 + s[2])), s[1] / math.sqrt(2 * (1 + s[2]))   # inverse of eq. 6.1–6.3
    col, row = (u0 + 1) * n / 2, (1 - v0) * n / 2
    cov = np.zeros((n, n))
    reach = int(math.ceil(4 * half_angle / (2 / n) / math.sqrt(max(1 + s[2], 1e-3)))) + 3
    sub = (np.arange(k) + 0.5) / k
    cos_a = math.cos(half_angle)
    for i in range(max(0, int(row) - reach), min(n, int(row) + reach + 1)):
        for j in range(max(0, int(col) - reach), min(n, int(col) + reach + 1)):
            u, v = np.meshgrid(2 * (j + sub) / n - 1, 1 - 2 * (i + sub) / n)
            r2 = u * u + v * v
            q = np.sqrt(np.maximum(0, 1 - r2))
            d = np.stack([2 * u * q, 2 * v * q, 1 - 2 * r2], -1)
            cov[i, j] = ((d @ s >= cos_a) & (r2 <= 1)).mean()
    return cov


@pytest.fixture(scope="module")
def sun_case():
    s = np.array([0.45, 0.6, 0.66])
    s /= np.linalg.norm(s)
    return s, math.radians(0.53 / 2)


def test_the_references_integrate_the_cap(sun_case):
    # the references themselves: the cap's solid angle 2π(1 − cos a), and its cosine-weighted integral
    s, a = sun_case
    d, w = gnomonic_disk(s, a)
    omega = 2 * math.pi * (1 - math.cos(a))
    assert w.sum() == pytest.approx(omega, rel=5e-4)
    np.testing.assert_allclose((d * w[:, None]).sum(0), math.pi * math.sin(a) ** 2 * s, rtol=5e-4)
    cov = mirrorball_coverage(s, a, 256)
    assert cov.sum() * 16 / 256 ** 2 == pytest.approx(omega, rel=2e-3)


@pytest.mark.parametrize("diameter", [0.53, 4.0])
def test_the_models_white_sphere_matches_the_gnomonic_quadrature(diameter):
    # sun_diffuse_sphere (rings × azimuths on the disk) vs the Cartesian gnomonic grid, terminator included
    s = np.array([0.2, 0.5, 0.84])
    s /= np.linalg.norm(s)
    a = math.radians(diameter / 2)
    nrm, on = ball_normals(96)
    ang = np.linspace(math.pi / 2 - 1.5 * a, math.pi / 2 + 1.5 * a, 61)       # normals across the terminator
    e1, _ = _frame(s)
    band = np.cos(ang)[:, None] * s + np.sin(ang)[:, None] * e1
    n = np.concatenate([nrm[on], band])
    ref = disk_cosine_integral(n, s, a) / (math.pi * math.sin(a) ** 2)    # unit radiance: L sin²a = 1
    got = sun_diffuse_sphere(n, s, diameter)
    assert np.abs(got - ref).max() < 2e-3 * math.sin(a)                   # band values are O(sin a)
    out_of_band = np.abs(n @ s) >= math.sin(a)                             # closed form on both sides
    np.testing.assert_allclose(got[out_of_band], ref[out_of_band], rtol=1e-12, atol=1e-15)
    assert (ref[-61:] > 0).sum() > 20 and (ref[-61:] == 0).sum() > 10      # the band was really crossed


def test_recovery_from_an_independently_made_probe_and_gray_sphere(sun_case):
    s, a = sun_case
    L_sun = np.array([5.0e4, 4.6e4, 4.0e4])
    env = np.array([1.0, 0.9, 1.2])
    cov = mirrorball_coverage(s, a, 256)
    probe = (env + cov[..., None] * L_sun).astype(np.float32)
    never = cov > 2e-3
    probe[never] = 50.0 * env                               # clipped: what an assembly reports
    nrm, on = ball_normals(128)
    gray = env + (L_sun / math.pi) * disk_cosine_integral(nrm.reshape(-1, 3), s, a).reshape(128, 128, 1)
    gray[~on] = 0.0
    res = recover_sun(probe, never, gray.astype(np.float32), diameter_deg=0.53)
    assert res.found
    print(f"\nindependent reference: radiance ratio {np.round(res.radiance / L_sun, 5).tolist()}, direction "
          f"{angle_between_deg(res.direction, s):.4f}° off")
    assert np.all(np.abs(res.radiance / L_sun - 1) < 2e-3), res.radiance / L_sun
    assert angle_between_deg(res.direction, s) < 0.05
    # the completed probe carries the disk's flux L·Ω
    omega = 2 * math.pi * (1 - math.cos(a))
    flux = (res.probe_complete - res.probe_nosun).astype(np.float64).sum(axis=(0, 1)) * 16 / 256 ** 2
    np.testing.assert_allclose(flux, L_sun * omega, rtol=3e-3)
