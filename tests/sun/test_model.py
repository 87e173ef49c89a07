"""The chapter's arithmetic and the disk-sun model (§6.2.1, Table 6.7)."""
import math

import numpy as np
import pytest

from iblkit.sun import (centroid_direction, sun_diffuse_sphere, sun_disk_coverage, sun_disk_samples,
                        sun_probe_image, sun_radiance, sun_solid_angle, sun_unit_radiance,
                        sun_unit_radiance_chapter, mirrorball_centroid)


def sig3(x):
    return float(f"{x:.3g}")


def test_chapter_centroid_to_direction():
    # a saturated region centred on (u, v) = (0.414, 0.110) maps to (0.748, 0.199, 0.633) by eq. 6.1-6.3
    n = 512
    c = (np.arange(n) + 0.5) * 2 / n - 1
    u, v = np.meshgrid(c, -c)
    region = (u - 0.414) ** 2 + (v - 0.110) ** 2 < 0.01 ** 2
    cu, cv = mirrorball_centroid(region)
    assert abs(cu - 0.414) < 1e-3 and abs(cv - 0.110) < 1e-3
    assert np.allclose(centroid_direction(region), [0.748, 0.199, 0.633], atol=1.5e-3)


def test_chapter_unit_radiance_46700():
    assert sig3(sun_unit_radiance_chapter(0.53)) == 46700          # 1/r², the chapter's number
    assert sig3(sun_unit_radiance(0.53)) == 46700                  # exact 1/sin²(a)
    a = math.radians(0.265)
    assert sun_unit_radiance(0.53) == pytest.approx(1 / math.sin(a) ** 2, rel=1e-12)
    # the exact value is a few parts per million above the small-angle one: (1 + a²/3)
    assert sun_unit_radiance(0.53) / sun_unit_radiance_chapter(0.53) - 1 == pytest.approx(a * a / 3, rel=1e-3)


def test_chapter_radiance_arithmetic():
    r = sun_radiance((1.166, 0.973, 0.701), 46700)
    assert [sig3(x) for x in r] == [54500, 45400, 32700]


@pytest.mark.parametrize("diameter", [0.53, 2.0, 5.0])
def test_unit_sun_makes_white_sphere_reflect_one(diameter):
    s = np.array([0.3, 0.5, 0.81])
    s /= np.linalg.norm(s)
    assert sun_diffuse_sphere(s[None], s, diameter)[0] == pytest.approx(1.0, rel=1e-12)
    d, w = sun_disk_samples(s, diameter)
    assert w.sum() == pytest.approx(sun_solid_angle(diameter), rel=1e-12)
    a = math.radians(diameter / 2)
    # the stratified disk integrates ∫ω dω = π sin²a s exactly
    assert np.allclose((d * w[:, None]).sum(0), math.pi * math.sin(a) ** 2 * s, rtol=1e-10, atol=1e-14)


def test_terminator_matches_fine_quadrature():
    # normals whose horizon cuts the disk: compare with a 40x finer disk quadrature
    diameter = 4.0
    a = math.radians(diameter / 2)
    s = np.array([0.0, 0.0, 1.0])
    ang = np.linspace(math.pi / 2 - 1.2 * a, math.pi / 2 + 1.2 * a, 41)  # angle between n and s
    n = np.stack([np.sin(ang), np.zeros_like(ang), np.cos(ang)], axis=-1)
    got = sun_diffuse_sphere(n, s, diameter)
    ref = sun_diffuse_sphere(n, s, diameter, rings=400, azimuths=800)
    peak = 1.0
    assert np.abs(got - ref).max() < 2e-3 * peak * math.sin(a)    # band values are O(sin a)
    assert got[0] > 0 and got[-1] == 0 and np.all(np.diff(got) <= 1e-12)  # monotone set of the sun
    # outside the band: exact n·s
    assert got[0] == pytest.approx(math.cos(ang[0]), rel=1e-12)


@pytest.mark.parametrize("diameter", [0.53, 3.0])
def test_painted_sun_flux_and_position(diameter):
    n = 512
    s = np.array([0.5988, 0.5736, 0.5589])
    s /= np.linalg.norm(s)
    cov = sun_disk_coverage(s, diameter, n)
    assert cov.sum() * 16 / n ** 2 == pytest.approx(sun_solid_angle(diameter), rel=1e-9)
    assert ((cov > 0) & (cov < 0.99)).sum() >= 3                    # antialiased edge
    # the coverage-weighted centre maps back onto the sun within a hundredth of a pixel
    rows, cols = np.nonzero(cov)
    w = cov[rows, cols]
    u = ((2 * (cols + 0.5) / n - 1) * w).sum() / w.sum()
    v = ((1 - 2 * (rows + 0.5) / n) * w).sum() / w.sum()
    from iblkit.probe import mirrorball_uv
    u0, v0 = mirrorball_uv(s)
    assert abs(u - u0) * n / 2 < 0.02 and abs(v - v0) * n / 2 < 0.02
    img = sun_probe_image(s, diameter, n, radiance=(2.0, 1.0, 0.5))
    assert img.shape == (n, n, 3) and np.allclose(img[..., 0], 2 * img[..., 1])
