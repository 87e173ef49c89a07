"""Analytic checks of the integrator: furnace, irradiance under Grace, sun on a plane,
the sun disk seen in a mirror and through glass, the mirror-ball round trip (eq. 6.1–6.3)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from iblkit.render import render


SUN_DIAM = 0.53
SUN_OMC = 2 * math.sin(math.radians(SUN_DIAM / 4)) ** 2      # 1 − cos α
SUN_L = np.array([59520.2, 55353.8, 47616.2])


@pytest.mark.parametrize("max_depth", [2, 3, 10, -1])
def test_furnace_white_sphere_reflects_the_environment(max_depth, helpers):
    # a convex white Lambertian sphere in a uniform environment: L_o = ρ E/π = L_env exactly
    sc = helpers.sphere_scene({"type": "diffuse", "reflectance": 1.0}, {"constant": [0.7, 1.0, 1.3]},
                      spp=1024, max_depth=max_depth, ortho=1.6)
    img = render(sc, aovs=()).image
    ratio = img / np.array([0.7, 1.0, 1.3])
    assert abs(ratio.mean() - 1) < 2e-3
    assert np.abs(ratio - 1).max() < 0.04          # per pixel: 1024 spp give σ ≈ 0.8 %


def test_furnace_with_an_envmap_image(helpers):
    # same through the importance-sampled envmap path (an image, not Mitsuba's constant)
    env = np.full((32, 64, 3), 0.5, np.float32)
    sc = helpers.sphere_scene({"type": "diffuse", "reflectance": 1.0}, {"file": env, "mapping": "iblkit"},
                      spp=256, max_depth=4, ortho=1.6)
    img = render(sc, aovs=()).image
    assert abs(img.mean() / 0.5 - 1) < 2e-3


def _irradiance(normals, L, omega, dirs):
    """Exact irradiance of a map: E(n) = Σ L · max(0, n·ω) · dΩ, (N, 3)."""
    w = (L * omega[..., None]).reshape(-1, 3).astype(np.float32)
    D = dirs.reshape(-1, 3).astype(np.float32)
    out = np.empty((len(normals), 3))
    for i in range(0, len(normals), 64):
        c = np.maximum(normals[i:i + 64].astype(np.float32) @ D.T, 0)
        out[i:i + 64] = c @ w
    return out


def test_diffuse_sphere_under_grace_matches_the_irradiance_integral(shared_data, helpers):
    from iblkit.io import read_image
    from iblkit.probe import latlong_directions, latlong_solid_angles
    grace = read_image(shared_data / "real" / "grace_latlong.exr")
    h, w = grace.shape[:2]
    n = 4                                            # 4×4 pixels over the centre of the ball
    rho = 0.8
    sc = helpers.sphere_scene({"type": "diffuse", "reflectance": rho}, {"file": grace, "mapping": "iblkit"},
                      width=n, height=n, ortho=1.0, max_depth=2)
    img = render(sc, spp=1 << 19, aovs=()).image   # σ ≈ 0.13 % per pixel
    # the reference: the pixel mean of ρE(n)/π over a k×k grid of normals in each pixel
    k = 4
    sub = (np.arange(n * k) + 0.5) / (n * k)
    u, v = np.meshgrid((2 * sub - 1) * 0.5, (1 - 2 * sub) * 0.5)
    nrm = np.stack([u, v, np.sqrt(1 - u * u - v * v)], -1).reshape(-1, 3)
    E = _irradiance(nrm, grace, latlong_solid_angles(h, w), latlong_directions(h, w))
    ref = (rho / np.pi * E).reshape(n, k, n, k, 3).mean(axis=(1, 3))
    rel = img / ref - 1
    assert np.abs(rel).max() < 5e-3, rel


def test_white_plane_under_the_sun_alone_is_rho_E_over_pi():
    d = np.array([0.3, 0.8, -0.2])
    d /= np.linalg.norm(d)
    rho = 0.7
    sc = {"camera": {"position": [0, 5, 0.01], "look_at": [0, 0, 0], "up": [0, 0, -1], "vfov_deg": 10,
                     "width": 8, "height": 8},
          "sun": {"direction": d.tolist(), "diameter_deg": SUN_DIAM, "radiance": SUN_L.tolist()},
          "ground_plane": {"point": [0, 0, 0], "normal": [0, 1, 0], "size": 10,
                           "material": {"type": "diffuse", "reflectance": rho}},
          "render": {"max_depth": 2}}
    img = render(sc, spp=256, aovs=()).image   # noise: n·ω varies by ±0.2 % across the cone
    alpha = math.radians(SUN_DIAM / 2)
    E = SUN_L * math.pi * math.sin(alpha) ** 2 * d[1]  # ∫_cone n·ω dΩ = π sin²α (n·d)
    np.testing.assert_allclose(img / (rho * E / np.pi), 1.0, atol=3e-4)


def test_sun_disk_in_a_mirror_has_reflectivity_times_radiance():
    # camera looks at a 0.9 mirror plane along the sun's reflection, 0.1° field inside the disk
    d = np.array([0.0, 0.6, 0.8])
    view = np.array([0.0, -0.6, 0.8])                 # the camera ray that reflects into d
    sc = {"camera": {"position": (-view * 3).tolist(), "look_at": [0, 0, 0], "up": [0, 1, 0], "vfov_deg": 0.1,
                     "width": 4, "height": 4},
          "sun": {"direction": d.tolist(), "diameter_deg": SUN_DIAM, "radiance": SUN_L.tolist()},
          "objects": [{"name": "m", "rectangle": {"center": [0, 0, 0], "normal": [0, 1, 0], "size": [4, 4]},
                       "material": {"type": "mirror", "reflectivity": 0.9}}],
          "render": {"max_depth": 3}}
    img = render(sc, spp=4, aovs=()).image
    np.testing.assert_allclose(img, np.broadcast_to(0.9 * SUN_L, img.shape), rtol=1e-4)


def test_sun_seen_through_a_glass_slab():
    # normal incidence through a 1.5 slab: T = (1−R)/(1+R) summed over internal reflections
    sc = {"camera": {"position": [0, 0, 0], "look_at": [0, 0, 1], "up": [0, 1, 0], "vfov_deg": 0.1,
                     "width": 4, "height": 4},
          "sun": {"direction": [0, 0, 1], "diameter_deg": SUN_DIAM, "radiance": SUN_L.tolist()},
          "objects": [{"name": "slab", "mesh": _box(z0=1.0, z1=1.1), "material": {"type": "glass", "ior": 1.5}}],
          "render": {"max_depth": 40}}
    img = render(sc, spp=4096, aovs=()).image
    R = (0.5 / 2.5) ** 2
    expect = SUN_L * (1 - R) / (1 + R)
    np.testing.assert_allclose(img.mean(axis=(0, 1)) / expect, 1.0, atol=0.01)


def _box(z0, z1, s=2.0):
    v = np.array([[x, y, z] for z in (z0, z1) for y in (-s, s) for x in (-s, s)], np.float32)
    f = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4], [2, 6, 3], [3, 6, 7],
                  [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]], np.uint32)
    return {"vertices": v, "faces": f}


def test_mirror_ball_round_trip_reproduces_the_probe_and_the_sun(helpers):
    # render a mirror ball (reflectivity 1) lit by a smooth probe + explicit sun, read it back
    # with eq. 6.1–6.3 (iblkit.probe.mirrorball_direction) and compare with what lit it
    from iblkit.probe import latlong_directions, mirrorball_direction, mirrorball_solid_angles, sample
    h = 64
    dirs = latlong_directions(h, 2 * h)
    env = (0.6 + 0.3 * dirs[..., 0:1] + 0.2 * dirs[..., 1:2] * np.array([1, 0.5, 0.2])
           + 0.1 * dirs[..., 2:3]).astype(np.float32)
    sun_d = np.array([0.35, 0.45, 0.82])
    sun_d /= np.linalg.norm(sun_d)
    n = 160                                          # pixels ≈ 1.4° on the ball near the sun
    sc = helpers.sphere_scene({"type": "mirror", "reflectivity": 1.0}, {"file": env, "mapping": "iblkit"},
                      width=n, height=n, ortho=2.0, max_depth=3, spp=256,
                      sun={"direction": sun_d.tolist(), "diameter_deg": 2.0, "radiance": [2000, 1800, 1500]})
    img = render(sc, aovs=()).image.astype(np.float64)
    u, v = helpers.ortho_pixel_uv(n)
    r2 = u * u + v * v
    on = r2 < 0.95
    D = np.zeros((n, n, 3))
    D[on] = mirrorball_direction(u[on], v[on])
    probe_val = np.zeros((n, n, 3))
    probe_val[on] = sample(env, "latlong", D[on], convention="iblkit")
    cos_sun = D @ sun_d
    inner = (r2 < 0.8) & (cos_sun < math.cos(math.radians(3)))
    rel = img[inner] / probe_val[inner] - 1
    assert np.median(np.abs(rel)) < 2e-3 and np.abs(rel).max() < 0.03
    # the sun: flux through the ball's image = E_sun, centroid = the sun direction
    om = mirrorball_solid_angles(n)
    near = (r2 < 0.95) & (cos_sun > math.cos(math.radians(4)))
    excess = ((img - probe_val)[..., 1] * om)[near]
    omega = 2 * math.pi * (1 - math.cos(math.radians(1.0)))
    assert abs(excess.sum() / (1800 * omega) - 1) < 0.03
    # centroid in ball coordinates: exact for a box pixel filter (weights ∝ overlap)
    uc, vc = (u[near] * excess).sum() / excess.sum(), (v[near] * excess).sum() / excess.sum()
    c = mirrorball_direction(uc, vc)
    err = math.degrees(math.acos(np.clip(c @ sun_d, -1, 1)))
    assert err < 0.25, err                         # a fifth of a pixel
