"""Optional OIDN denoising: lower error against a converged render, guides through mirrors, clear errors."""
from __future__ import annotations

import numpy as np
import pytest

from iblkit.errors import IblkitError
from iblkit.render import render

import pyoidn  # noqa: E402,F401  (in the test extra)


def _scene(ball="diffuse", sky=(0.4, 0.45, 0.5)):
    mat = {"type": "diffuse", "reflectance": 0.7} if ball == "diffuse" else {"type": "mirror", "reflectivity": 0.9}
    return {"camera": {"position": [0.0, 1.2, 3.0], "look_at": [0.0, 0.3, 0.0], "width": 128, "height": 96},
            "environment": {"constant": list(sky)},
            "sun": {"direction": [0.4, 0.8, 0.45], "diameter_deg": 0.53, "irradiance": 2.0},
            "objects": [
                {"name": "ball", "sphere": {"center": [0, 0.35, 0], "radius": 0.35}, "material": mat},
                {"name": "floor", "rectangle": {"center": [0.0, 0.0, 0.0], "normal": [0, 1, 0], "size": [6.0, 6.0]},
                 "material": {"type": "diffuse", "reflectance": 0.4}}]}


def test_denoise_lowers_rmse_against_converged_render():
    from iblkit.render.denoise import GUIDE_AOVS, denoise_render
    ref = render(_scene(), spp=1024, seed=1, aovs=()).image
    noisy = render(_scene(), spp=4, seed=2, aovs=GUIDE_AOVS)
    den = denoise_render(noisy.image, noisy.aovs)
    e_noisy = np.sqrt(np.mean((noisy.image - ref) ** 2))
    e_den = np.sqrt(np.mean((den - ref) ** 2))
    assert den.shape == ref.shape and den.dtype == np.float32
    assert e_den < e_noisy / 2, (e_noisy, e_den)
    # a denoiser that blurred the picture away would not keep the mean
    assert abs(den.mean() / ref.mean() - 1) < 0.03


def test_guides_look_through_a_mirror():
    """On a mirror sphere the guides are the floor and sky it reflects (×0.9), and the weight is 0:
    the denoised value is not taken there; on the floor it is, and the guide is the floor's."""
    from iblkit.render.denoise import GUIDE_AOVS, denoise_render
    res = render(_scene("mirror", sky=(0.8, 0.8, 0.8)), spp=4, seed=0, aovs=GUIDE_AOVS + ("mask",))
    ball = res.aovs["mask.ball"] >= 1.0
    floor = res.aovs["mask.floor"] >= 1.0
    alb, w = res.aovs["denoise_albedo"], res.aovs["denoise_weight"]
    assert ball.sum() > 500 and floor.sum() > 3000
    np.testing.assert_allclose(alb[floor], 0.4, atol=1e-5)
    assert np.all(w[floor] == 1.0) and np.all(w[ball] == 0.0)
    # the ball's lower half reflects the floor (0.9 × 0.4), its upper half the sky (0.9 × 0.8)
    floor_seen = np.isclose(alb[ball][:, 0], 0.9 * 0.4, atol=2e-3).mean()
    sky_seen = np.isclose(alb[ball][:, 0], 0.9 * 0.8, atol=2e-3).mean()
    assert 0.2 < floor_seen < 0.8 and 0.2 < sky_seen < 0.8 and floor_seen + sky_seen > 0.9
    den = denoise_render(res.image, res.aovs)
    assert np.array_equal(den[ball], res.image[ball])          # kept: weight 0
    assert np.mean(den[floor] != res.image[floor]) > 0.9


def test_denoise_refuses_negative_input():
    from iblkit.render.denoise import denoise_oidn
    with pytest.raises(IblkitError, match="negative"):
        denoise_oidn(-np.ones((4, 4, 3), np.float32))


def test_denoise_render_needs_its_guides():
    from iblkit.render.denoise import denoise_render
    with pytest.raises(IblkitError, match="guide AOVs"):
        denoise_render(np.ones((4, 4, 3), np.float32), {"albedo": np.ones((4, 4, 3))})
