"""Render options against closed forms: env_sampling, rr_depth, pixel filters, environment.strength."""
from __future__ import annotations

import math

import numpy as np
import pytest

from iblkit.render import render


def _ortho_ball(material, env, *, n=8, ortho=1.0, **render_opts):
    return {"camera": {"position": [0, 0, 10], "look_at": [0, 0, 0], "projection": "orthographic",
                       "ortho_height": ortho, "width": n, "height": n},
            "environment": env,
            "objects": [{"name": "ball", "sphere": {"center": [0, 0, 0], "radius": 1.0}, "material": material}],
            "render": {"max_depth": 2, "seed": 1, **render_opts}}


def _latlong_dirs(h, w):
    """iblkit lat-long texel centres (docs/conventions.md §3) and their solid angles."""
    th = np.pi * (np.arange(h) + 0.5) / h
    ph = 2 * np.pi * ((np.arange(w) + 0.5) / w - 0.5)
    T, P = np.meshgrid(th, ph, indexing="ij")
    d = np.stack([np.sin(T) * np.sin(P), np.cos(T), -np.sin(T) * np.cos(P)], -1)
    sa = (2 * np.pi / w) * (np.cos(th - np.pi / (2 * h)) - np.cos(th + np.pi / (2 * h)))
    return d, np.broadcast_to(sa[:, None], (h, w))


def _patchy_sky(h=64, w=128):
    """A smooth sky plus a 20°-wide bright cap: hard for BSDF sampling, easy for importance sampling."""
    d, sa = _latlong_dirs(h, w)
    s = np.array([0.3, 0.7, 0.65])
    s /= np.linalg.norm(s)
    sky = (0.6 + 0.4 * d[..., 1:2]) * np.array([0.8, 0.9, 1.0])
    sky = sky + np.where((d @ s)[..., None] > math.cos(math.radians(10)), 10.0, 0.0)
    return sky.astype(np.float32), d, sa


def _pixel_normals(n, ortho):
    c = ((np.arange(n) + 0.5) / n * 2 - 1) * ortho / 2
    u, v = np.meshgrid(c, -c)
    return np.stack([u, v, np.sqrt(1 - u * u - v * v)], -1)


def test_env_sampling_bsdf_converges_to_the_importance_result():
    # a white Lambertian ball: L_o(n) = E(n)/π, E summed over the map's texels
    sky, d, sa = _patchy_sky()
    nrm = _pixel_normals(8, 1.0).reshape(-1, 3)
    w = (sky.astype(np.float64) * sa[..., None]).reshape(-1, 3)
    ref = (np.maximum(nrm @ d.reshape(-1, 3).T, 0) @ w / np.pi).reshape(8, 8, 3)
    env = {"file": sky, "mapping": "iblkit"}
    white = {"type": "diffuse", "reflectance": 1.0}
    imp = render(_ortho_ball(white, env, spp=256), aovs=()).image.astype(np.float64)
    bsdf = render(_ortho_ball(white, env, spp=1024, env_sampling="bsdf"), aovs=()).image.astype(np.float64)
    e_imp, e_bsdf = imp / ref - 1, bsdf / ref - 1
    print(f"\nmean error: importance {100 * e_imp.mean():+.2f} % (RMS {100 * np.sqrt((e_imp ** 2).mean()):.2f} %), "
          f"bsdf {100 * e_bsdf.mean():+.2f} % (RMS {100 * np.sqrt((e_bsdf ** 2).mean()):.2f} %)")
    assert abs(e_imp.mean()) < 5e-3 and abs(e_bsdf.mean()) < 0.02
    assert np.sqrt((e_bsdf ** 2).mean()) < 0.08
    # the option is really another estimator: BSDF sampling misses the cap, 4× the samples still noisier
    assert np.sqrt((e_bsdf ** 2).mean()) > 1.5 * np.sqrt((e_imp ** 2).mean())


def _integrating_sphere(rr_depth, seed=1, spp=256):
    # camera inside a diffuse white-ish sphere (normals flipped inwards) lit by a small emissive ball at its
    # centre; looking at the wall away from the source
    return {"camera": {"position": [0, 0, 0.4], "look_at": [0, 0, 1], "up": [0, 1, 0], "vfov_deg": 40,
                       "width": 8, "height": 8},
            "objects": [{"name": "wall", "sphere": {"center": [0, 0, 0], "radius": 1.0}, "flip_normals": True,
                         "material": {"type": "diffuse", "reflectance": RHO}},
                        {"name": "bulb", "sphere": {"center": [0, 0, 0], "radius": R_BULB},
                         "material": {"type": "emissive", "radiance": L_BULB}}],
            "render": {"spp": spp, "max_depth": -1, "rr_depth": rr_depth, "seed": seed}}


RHO, R_BULB, L_BULB = 0.8, 0.05, 100.0


def test_rr_depth_is_unbiased_in_an_integrating_sphere():
    """By symmetry the wall's radiance B is uniform. A wall point sees the (black) bulb in a
    cosine-weighted fraction f = (r/R)² of its hemisphere: B = ρ/π (π L_bulb f + π B (1 − f)), so
    B = ρ L_bulb f / (1 − ρ (1 − f)) — five bounces on average at ρ = 0.8: Russian roulette matters."""
    f = (R_BULB / 1.0) ** 2
    B = RHO * L_BULB * f / (1 - RHO * (1 - f))
    early = render(_integrating_sphere(1, spp=1024), aovs=()).image.astype(np.float64)   # noisier: σ ≈ 0.25 %
    late = render(_integrating_sphere(64), aovs=()).image.astype(np.float64)
    print(f"\nintegrating sphere: B = {B:.4f}; rr_depth 1: {early.mean():.4f}, rr_depth 64: {late.mean():.4f}")
    assert early.mean() == pytest.approx(B, rel=0.01)
    assert late.mean() == pytest.approx(B, rel=0.01)
    same_spp = render(_integrating_sphere(1), aovs=()).image
    assert not np.array_equal(same_spp, late)       # the option reached the integrator
    # and the depth cap is a real cap: at max_depth 2 only the first bounce of the wall remains
    capped = render({**_integrating_sphere(64), "render": {"spp": 64, "max_depth": 2, "seed": 1}},
                    aovs=()).image.astype(np.float64)
    assert capped.mean() == pytest.approx(RHO * L_BULB * f, rel=0.01)


def _edge(pixel_filter, n=16):
    # an emitting half-plane x < 0 seen from above: the edge lies on the boundary of two pixel columns
    return {"camera": {"position": [0, 5, 0], "look_at": [0, 0, 0], "up": [0, 0, -1], "projection": "orthographic",
                       "ortho_height": 2.0, "width": n, "height": n, "pixel_filter": pixel_filter},
            "environment": {"constant": 0.0},
            "objects": [{"name": "half", "rectangle": {"center": [-2.5, 0, 0], "normal": [0, 1, 0], "size": [5, 5]},
                         "material": {"type": "emissive", "radiance": 1.0}}],
            "render": {"spp": 1024, "max_depth": 1, "seed": 1}}


def _phi(x):
    return 0.5 * (1 + math.erf(x / math.sqrt(2)))


# profile at pixel centres 1.5, 0.5 px inside the bright side and 0.5, 1.5 px outside it:
# ∫ filter(x − c) · step(x) dx / ∫ filter, for Mitsuba's filters (box: 1 px; tent: radius 1 px;
# gaussian: σ = 0.5 px, cut at 4σ)
PROFILES = {"box": [1.0, 1.0, 0.0, 0.0],
            "tent": [1.0, 1 - 0.5 ** 2 / 2, 0.5 ** 2 / 2, 0.0],
            "gaussian": [_phi(3.0), _phi(1.0), 1 - _phi(1.0), 1 - _phi(3.0)]}


@pytest.mark.parametrize("pixel_filter", list(PROFILES))
def test_pixel_filter_edge_profile(pixel_filter):
    img = render(_edge(pixel_filter), aovs=()).image.astype(np.float64).mean(-1)
    profile = img[2:-2].mean(0)                       # rows away from the film's top and bottom
    if profile[0] < profile[-1]:
        profile = profile[::-1]                        # whichever way the film's x runs
    got = profile[6:10]
    print(f"\n{pixel_filter}: edge profile {np.round(got, 4).tolist()} (expected {np.round(PROFILES[pixel_filter], 4).tolist()})")
    np.testing.assert_allclose(got, PROFILES[pixel_filter], atol=0.012)
    np.testing.assert_allclose(profile[:5], 1.0, atol=0.01)
    np.testing.assert_allclose(profile[-5:], 0.0, atol=0.01)


def test_environment_strength_scales_the_environment_only():
    # a diffuse plane under a constant sky L and the sun: L_o = ρ (k·L + L_sun sin²a cos θ)
    s = np.array([0.3, 0.8, -0.2])
    s /= np.linalg.norm(s)
    rho, L_env, L_sun, a = 0.6, 0.7, 5.0e4, math.radians(0.53 / 2)

    def plane(k, env=None):
        return {"camera": {"position": [0, 5, 0.01], "look_at": [0, 0, 0], "up": [0, 0, -1], "vfov_deg": 10,
                           "width": 8, "height": 8},
                "environment": env or {"constant": L_env, "strength": k},
                "sun": {"direction": s.tolist(), "diameter_deg": 0.53, "radiance": [L_sun] * 3},
                "ground_plane": {"point": [0, 0, 0], "normal": [0, 1, 0], "size": 10,
                                 "material": {"type": "diffuse", "reflectance": rho}},
                "render": {"spp": 64, "max_depth": 2, "seed": 1}}
    sun_part = rho * L_sun * math.sin(a) ** 2 * s[1]
    for k in (0.5, 2.0):
        img = render(plane(k), aovs=()).image.astype(np.float64)
        expected = rho * k * L_env + sun_part
        assert img.mean() == pytest.approx(expected, rel=3e-3), (k, img.mean(), expected)
    # an image environment: same random numbers, so strength k is exactly k× the image
    sky, _, _ = _patchy_sky(32, 64)
    one = render(_ortho_ball({"type": "diffuse", "reflectance": 0.8}, {"file": sky, "mapping": "iblkit"}, spp=16),
                 aovs=()).image.astype(np.float64)
    three = render(_ortho_ball({"type": "diffuse", "reflectance": 0.8},
                               {"file": sky, "mapping": "iblkit", "strength": 3.0}, spp=16), aovs=()).image
    np.testing.assert_allclose(three, 3.0 * one, rtol=1e-5)
