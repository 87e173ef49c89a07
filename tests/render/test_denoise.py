"""Optional OIDN denoising: lower error against a converged render, clear errors on bad input."""
from __future__ import annotations

import numpy as np
import pytest

from iblkit.errors import IblkitError
from iblkit.render import render

import pyoidn  # noqa: E402,F401  (in the test extra)


def _scene():
    return {"camera": {"position": [0.0, 1.2, 3.0], "look_at": [0.0, 0.3, 0.0], "width": 128, "height": 96},
            "environment": {"constant": [0.4, 0.45, 0.5]},
            "sun": {"direction": [0.4, 0.8, 0.45], "diameter_deg": 0.53, "irradiance": 2.0},
            "objects": [
                {"name": "ball", "sphere": {"center": [0, 0.35, 0], "radius": 0.35},
                 "material": {"type": "diffuse", "reflectance": 0.7}},
                {"name": "floor", "rectangle": {"center": [0.0, 0.0, 0.0], "normal": [0, 1, 0], "size": [6.0, 6.0]},
                 "material": {"type": "diffuse", "reflectance": 0.4}}]}


def test_denoise_lowers_rmse_against_converged_render():
    from iblkit.render.denoise import denoise_oidn
    ref = render(_scene(), spp=1024, seed=1, aovs=()).image
    noisy = render(_scene(), spp=4, seed=2, aovs=("albedo", "normal"))
    den = denoise_oidn(noisy.image, noisy.aovs["albedo"], noisy.aovs["normal"])
    e_noisy = np.sqrt(np.mean((noisy.image - ref) ** 2))
    e_den = np.sqrt(np.mean((den - ref) ** 2))
    assert den.shape == ref.shape and den.dtype == np.float32
    assert e_den < e_noisy / 2, (e_noisy, e_den)
    # a denoiser that blurred the picture away would not keep the mean
    assert abs(den.mean() / ref.mean() - 1) < 0.03


def test_denoise_refuses_negative_input():
    from iblkit.render.denoise import denoise_oidn
    with pytest.raises(IblkitError, match="negative"):
        denoise_oidn(-np.ones((4, 4, 3), np.float32))
