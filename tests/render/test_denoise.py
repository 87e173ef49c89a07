"""Optional OIDN denoising: the render's split, the delta-emission pass, lower error against a
converged render, guides through mirrors, clear errors."""
from __future__ import annotations

import math

import numpy as np
import pytest

from iblkit.errors import IblkitError
from iblkit.render import render

import pyoidn  # noqa: E402,F401  (in the test extra)

SKY, SUN_E, FLOOR, MIRROR = 0.8, 2.0, 0.4, 0.9
SUN_D = np.array([0.4, 0.8, 0.45]) / np.linalg.norm([0.4, 0.8, 0.45])


def _scene(ball="diffuse", sky=(0.4, 0.45, 0.5), sun=True, width=128, height=96):
    mat = {"type": "diffuse", "reflectance": 0.7} if ball == "diffuse" else {"type": "mirror", "reflectivity": MIRROR}
    sc = {"camera": {"position": [0.0, 1.2, 3.0], "look_at": [0.0, 0.3, 0.0], "width": width, "height": height},
          "environment": {"constant": list(sky)},
          "objects": [
              {"name": "ball", "sphere": {"center": [0, 0.35, 0], "radius": 0.35}, "material": mat},
              {"name": "floor", "rectangle": {"center": [0.0, 0.0, 0.0], "normal": [0, 1, 0], "size": [6.0, 6.0]},
               "material": {"type": "diffuse", "reflectance": FLOOR}}]}
    if sun:
        sc["sun"] = {"direction": SUN_D.tolist(), "diameter_deg": 0.53, "irradiance": SUN_E}
    return sc


def test_denoise_lowers_rmse_against_converged_render():
    from iblkit.render.denoise import GUIDE_AOVS, GUIDE_OUTPUTS, denoise_render
    ref = render(_scene(), spp=1024, seed=1, aovs=()).image
    noisy = render(_scene(), spp=4, seed=2, aovs=GUIDE_AOVS)
    assert set(GUIDE_OUTPUTS) <= set(noisy.aovs)
    den = denoise_render(_scene(), noisy)
    e_noisy = np.sqrt(np.mean((noisy.image - ref) ** 2))
    e_den = np.sqrt(np.mean((den - ref) ** 2))
    assert den.shape == ref.shape and den.dtype == np.float32
    assert e_den < e_noisy / 2, (e_noisy, e_den)
    # a denoiser that blurred the picture away would not keep the mean
    assert abs(den.mean() / ref.mean() - 1) < 0.03


def test_split_parts_are_the_sun_and_what_the_mirror_shows():
    """Analytic checks of the split on a mirror ball over a floor, constant sky, a sun:
    S on the open floor is ρ/π · E_sun · cos θ (noise-free, whatever the samples); E is the sky
    seen directly (L) and in the mirror (0.9 L) and 0 on the floor; the rest N = I − E − S is
    the sky's light on the floor, ρ L (1 − occlusion) ≤ ρ L."""
    from iblkit.render.denoise import GUIDE_AOVS
    # plain path tracing: with the caustic pass S would also hold the sun the mirror throws on the floor
    sc = {**_scene("mirror", sky=(SKY,) * 3), "render": {"caustics": "path"}}
    res = render(sc, spp=16, seed=3, aovs=GUIDE_AOVS + ("mask",))
    a = res.aovs
    ball, floor = a["mask.ball"] >= 1.0, a["mask.floor"] >= 1.0
    sky = (a["mask.ball"] + a["mask.floor"]) <= 0.0
    E, S = a["denoise_emission"], a["denoise_sun"]
    assert ball.sum() > 500 and floor.sum() > 3000 and sky.sum() > 500
    np.testing.assert_allclose(E[sky], SKY, rtol=1e-5)
    assert np.all(E[floor] == 0.0)
    # the guides look through the mirror: the ball's lower half shows the floor (0.9 · 0.4), its
    # upper half the sky (0.9 · 0.8); the first-hit kinds are exact
    alb = a["denoise_albedo"]
    np.testing.assert_allclose(alb[floor], FLOOR, atol=1e-5)
    floor_seen = np.isclose(alb[ball][:, 0], MIRROR * FLOOR, atol=2e-3).mean()
    sky_seen = np.isclose(alb[ball][:, 0], MIRROR * SKY, atol=2e-3).mean()
    assert 0.2 < floor_seen < 0.8 and 0.2 < sky_seen < 0.8 and floor_seen + sky_seen > 0.9
    assert np.all(a["denoise_weight"][floor] == 1.0) and np.all(a["denoise_weight"][ball] == 0.0)
    assert np.all(a["denoise_specular"][ball] == 1.0) and np.all(a["denoise_specular"][floor | sky] == 0.0)
    # the ball's pixels that see only sky in the mirror (guide albedo 0.9 · 0.8): E = 0.9 L exactly
    sees_sky = ball & np.isclose(a["denoise_albedo"][..., 0], MIRROR * SKY, atol=1e-6)
    assert sees_sky.sum() > 100
    np.testing.assert_allclose(E[sees_sky], MIRROR * SKY, rtol=1e-4)
    # S on the floor in full sun: ρ/π E cos θ, with no noise (the floor's normal is +Y)
    s_floor = FLOOR / math.pi * SUN_E * SUN_D[1]
    lit = floor & (S[..., 0] > 0.5 * s_floor)
    assert lit.sum() > 2000
    assert np.median(np.abs(S[lit][:, 0] / s_floor - 1)) < 1e-4
    # and in the ball's sun shadow S is 0 while N still holds the sky's light
    N = res.image - E - S
    shadow = floor & (S[..., 0] == 0.0)
    assert shadow.sum() > 50
    assert np.all(N[shadow][:, 0] > 0.2 * FLOOR * SKY) and np.all(N[floor] <= FLOOR * SKY * 1.2)
    # with the caustic pass S adds the mirror's reflected sun (the photon map's light) to the same direct
    # light, and the image's total stays the same in expectation
    ph = render(_scene("mirror", sky=(SKY,) * 3), spp=16, seed=3, aovs=GUIDE_AOVS + ("mask",))
    S_ph = ph.aovs["denoise_sun"]
    sunlit = floor & (np.abs(S[..., 0] / s_floor - 1) < 1e-3)
    assert sunlit.sum() > 1500
    assert np.all(S_ph[sunlit][:, 0] >= S[sunlit][:, 0] * (1 - 1e-5))
    assert (S_ph[sunlit][:, 0] - S[sunlit][:, 0]).max() > 1e-3 * s_floor
    assert abs(ph.image[floor].mean() / res.image[floor].mean() - 1) < 0.02


def test_delta_emission_component_is_the_split_emission():
    """``component="delta_emission"`` renders exactly the image's E part (same seed, same samples)."""
    from iblkit.render.denoise import GUIDE_AOVS
    full = render(_scene("mirror"), spp=8, seed=5, aovs=GUIDE_AOVS)
    em = render(_scene("mirror"), spp=8, seed=5, aovs=(), component="delta_emission")
    np.testing.assert_allclose(em.image, full.aovs["denoise_emission"], rtol=1e-5, atol=1e-7)
    with pytest.raises(IblkitError, match="component"):
        render(_scene(), spp=1, component="caustics")


def test_delta_emission_component_stops_at_a_plastic_coat():
    """A smooth plastic has a delta coat over a diffuse base: E stops there in the render's split as
    in the delta-emission pass (else the coat's reflection seen in a mirror would be in one, not the
    other), so E and the pass agree on a mirror that reflects a plastic floor."""
    from iblkit.render.denoise import GUIDE_AOVS
    sc = _scene("mirror", sky=(0.3, 0.5, 0.9))
    sc["objects"][1]["material"] = {"type": "plastic", "reflectance": 0.4}
    full = render(sc, spp=8, seed=5, aovs=GUIDE_AOVS)
    em = render(sc, spp=8, seed=5, aovs=(), component="delta_emission")
    np.testing.assert_allclose(em.image, full.aovs["denoise_emission"], rtol=1e-5, atol=1e-7)
    # the coat's reflection of the sky on the floor is in N, not in E
    floor = full.aovs["denoise_specular"] <= 0
    assert np.all(full.aovs["denoise_emission"][floor & (full.aovs["denoise_weight"] >= 1)] == 0.0)


def test_delta_emission_pass_converges_on_the_mirror():
    """The pass re-estimates E on the ball's pixels only, with many samples: against a 4096-spp
    render of E its error is several times below the 4-spp render's own E."""
    from iblkit.render.denoise import GUIDE_AOVS, delta_emission_pass
    sc = _scene("mirror", sky=(0.3, 0.5, 0.9))
    noisy = render(sc, spp=4, seed=2, aovs=GUIDE_AOVS + ("mask",))
    ref = render(sc, spp=4096, seed=9, aovs=(), component="delta_emission").image
    E, where = delta_emission_pass(sc, noisy.aovs, 1024, seed=2)
    spec = noisy.aovs["denoise_specular"] > 0
    assert np.array_equal(where, spec)
    assert np.array_equal(E[~where], noisy.aovs["denoise_emission"][~where])
    sel = where & (noisy.aovs["mask.ball"] < 1.0)       # the ball's outline: sky, floor and mirror mixed
    assert sel.sum() > 50
    err_pass = np.sqrt(np.mean((E[sel] - ref[sel]) ** 2))
    err_own = np.sqrt(np.mean((noisy.aovs["denoise_emission"][sel] - ref[sel]) ** 2))
    assert err_pass < err_own / 4, (err_pass, err_own)


def test_delta_emission_pass_ignores_the_scenes_time_budget():
    """A scene's render.time_budget is for the render: the pass still takes its samples."""
    from iblkit.render.denoise import GUIDE_AOVS, delta_emission_pass
    sc = _scene("mirror", width=64, height=48)
    res = render(sc, spp=4, seed=2, aovs=GUIDE_AOVS)
    # enough samples for the render to take them in more than one pass (a budget stops after the first)
    E, where = delta_emission_pass(sc, res.aovs, 8192, seed=1)
    Eb, wb = delta_emission_pass({**sc, "render": {"time_budget": 0.001}}, res.aovs, 8192, seed=1)
    assert where.sum() > 100 and np.array_equal(where, wb) and np.array_equal(E, Eb)


def test_delta_emission_pass_in_a_cropped_render():
    """A render of a crop window has its AOVs in the window: the pass finds the same pixels."""
    from iblkit.render.denoise import GUIDE_AOVS, delta_emission_pass
    sc = _scene("mirror")
    full = render(sc, spp=4, seed=2, aovs=GUIDE_AOVS)
    crop = (20, 30, 50, 60)
    part = render(sc, spp=4, seed=2, aovs=GUIDE_AOVS, crop=crop)
    Ef, wf = delta_emission_pass(sc, full.aovs, 256, seed=1)
    Ec, wc = delta_emission_pass(sc, part.aovs, 256, seed=1, crop=crop)
    win = (slice(20, 70), slice(30, 90))
    assert np.array_equal(wc, part.aovs["denoise_specular"] > 0) and wc.sum() > 300
    both = wc & wf[win]               # (edge pixels may be hit by one render's samples only)
    assert both.sum() > 0.97 * wc.sum()
    # the same rays' light up to noise (other windows, other random numbers)
    assert abs(Ec[both].mean() / Ef[win][both].mean() - 1) < 0.02
    with pytest.raises(IblkitError, match="the scene's image"):
        delta_emission_pass(sc, part.aovs, 16)


def test_specular_windows_merge_close_regions():
    from iblkit.render.denoise import specular_windows
    m = np.zeros((40, 60), np.float32)
    m[0:5, 2:6] = 1.0          # touches the top edge
    m[20:30, 40:50] = 0.5
    m[20:30, 53:55] = 1.0      # 3 pixels from the second region: merged with it
    wins = sorted(specular_windows(m, merge=3))
    assert wins == [(0, 2, 5, 4), (20, 40, 10, 15)]
    assert len(specular_windows(m, merge=1)) == 3
    assert specular_windows(np.zeros((4, 4))) == []


def test_denoise_refuses_negative_input():
    from iblkit.render.denoise import denoise_oidn
    with pytest.raises(IblkitError, match="negative"):
        denoise_oidn(-np.ones((4, 4, 3), np.float32))


def test_denoise_split_needs_its_guides():
    from iblkit.render.denoise import denoise_split
    with pytest.raises(IblkitError, match="guide AOVs"):
        denoise_split(np.ones((4, 4, 3), np.float32), {"albedo": np.ones((4, 4, 3))})
