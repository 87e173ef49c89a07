"""Solving for the sun's colour and intensity α (§6.2.1, Fig. 6.15–6.18).

With D_complete the real (calibrated, white-scaled) gray sphere, D_incomplete
the white sphere rendered under the incomplete probe and D_sun the one under
the unit sun, lighting is linear, so

    α · D_sun ≈ D_complete − D_incomplete          (Fig. 6.17)

per colour channel: an over-determined linear system in α = (α_r, α_g, α_b).
All images are (N, N, 3) in the gray sphere's pixel grid; masks (N, N).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def sun_fit_pixels(d_sun: np.ndarray, d_complete: np.ndarray, interior: np.ndarray,
                   recorded: np.ndarray | None = None, *, min_sun: float = 0.1) -> np.ndarray:
    """Well-exposed, sun-lit pixels for the α solve, (N, N) bool.

    Interior (whole pixel on the sphere), recorded in some exposure (not
    saturated in all), finite and positive in every channel, and lit by the
    sun at least ``min_sun`` of its face-on value (the sun ≥ 6° above the
    surface's horizon, away from the terminator and the grazing rim).
    """
    ok = interior & np.all(np.isfinite(d_complete), axis=-1) & np.all(d_complete > 0, axis=-1)
    if recorded is not None:
        ok &= recorded
    return ok & (d_sun >= min_sun)


def alpha_weighted_least_squares(d_sun: np.ndarray, d_diff: np.ndarray, weights: np.ndarray,
                                 mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """α minimising Σ w (α D_sun − (D_complete − D_incomplete))² per channel, and the residual.

    α_c = Σ w x y / Σ w x² with x = D_sun, y = D_diff_c over ``mask``. The
    weights (N, N, 3) should be inverse variances; for a photographed sphere
    whose noise is shot noise, var ∝ D_complete. Returns α (3,) and the
    weighted RMS residual per channel (3,) in the units of D.
    """
    x = d_sun[mask].astype(np.float64)
    y = d_diff[mask].astype(np.float64)
    w = weights[mask].astype(np.float64)
    alpha = (w * x[:, None] * y).sum(axis=0) / (w * x[:, None] ** 2).sum(axis=0)
    r = y - alpha * x[:, None]
    return alpha, np.sqrt((w * r * r).sum(axis=0) / w.sum(axis=0))


def alpha_region_mean(d_sun: np.ndarray, d_diff: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The chapter's simple method: α = μ_diff / μ_sun over an illuminated region, and its residual.

    ``mask`` is the region (the caller picks where D_sun is large). Returns α
    (3,) and the RMS of α D_sun − D_diff over the region per channel (3,).
    """
    x = d_sun[mask].astype(np.float64)
    y = d_diff[mask].astype(np.float64)
    alpha = y.mean(axis=0) / x.mean()
    return alpha, np.sqrt(((y - alpha * x[:, None]) ** 2).mean(axis=0))


def shading_direction(normals: np.ndarray, d_diff: np.ndarray, weights: np.ndarray,
                      mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The sun direction the gray sphere's shading implies, (3,), and the per-channel vectors (3, 3).

    Where the whole disk is above a normal's horizon, D_sun(n) = n·s exactly
    (:func:`iblkit.sun.model.sun_diffuse_sphere`), so D_diff_c(n) = n·(α_c s): a
    linear least-squares fit of β_c = α_c s per channel over ``mask`` (which
    must lie clear of the terminator). s = (Σ_c β_c)/|Σ_c β_c|. Independent
    of the probe's pixel grid, so it refines a sun centre that a few saturated
    pixels only pin down to a fraction of a pixel.
    """
    n = normals[mask].astype(np.float64)
    y = d_diff[mask].astype(np.float64)
    w = weights[mask].astype(np.float64)
    betas = np.empty((3, 3))
    for c in range(3):
        sw = np.sqrt(w[:, c])
        betas[c] = np.linalg.lstsq(n * sw[:, None], y[:, c] * sw, rcond=None)[0]
    s = betas.sum(axis=0)
    return s / np.linalg.norm(s), betas


@dataclass
class Verification:
    """Fig. 6.18: rendered vs real diffuse sphere."""
    rendered: np.ndarray         # D_incomplete + α D_sun, (N, N, 3)
    rms: float                   # RMS(rendered − real) / mean(real), all channels, per pixel
    rms_per_channel: np.ndarray  # (3,)
    rms_block: float             # the same on b×b block means (sensor noise averaged down)
    block: int
    mean_bias: np.ndarray        # mean(rendered − real)/mean(real) per channel (3,)
    pixels: int


def _block_means(img: np.ndarray, mask: np.ndarray, b: int) -> tuple[np.ndarray, np.ndarray]:
    n = (img.shape[0] // b) * b
    m = mask[:n, :n].reshape(n // b, b, n // b, b)
    full = m.all(axis=(1, 3))
    means = img[:n, :n].reshape(n // b, b, n // b, b, -1).mean(axis=(1, 3))
    return means, full


def verify_sun(d_incomplete: np.ndarray, d_sun: np.ndarray, alpha, d_complete: np.ndarray,
               mask: np.ndarray, *, block: int = 4) -> Verification:
    """Render the sphere under incomplete probe + recovered sun and compare it with the real one.

    RMS error relative to the mean over ``mask`` (all surface normals seen,
    the chapter reports < 2 %), per pixel and on ``block``×``block`` means
    (only blocks wholly inside ``mask``), which average the photograph's
    per-pixel sensor noise down by ``block`` and leave the model's error.
    """
    rendered = d_incomplete + np.asarray(alpha, dtype=np.float64) * d_sun[..., None]
    diff = rendered[mask] - d_complete[mask]
    mean = d_complete[mask].mean()
    rms = float(np.sqrt((diff ** 2).mean()) / mean)
    per_ch = np.sqrt((diff ** 2).mean(axis=0)) / d_complete[mask].mean(axis=0)
    rb, full = _block_means(rendered, mask, block)
    cb, _ = _block_means(d_complete, mask, block)
    db = rb[full] - cb[full]
    rms_block = float(np.sqrt((db ** 2).mean()) / cb[full].mean()) if full.any() else float("nan")
    bias = diff.mean(axis=0) / d_complete[mask].mean(axis=0)
    return Verification(rendered=rendered, rms=rms, rms_per_channel=per_ch, rms_block=rms_block,
                        block=block, mean_bias=bias, pixels=int(mask.sum()))
