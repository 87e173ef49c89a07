"""Test helpers for the probe stage: analytic environments and a synthetic ball photograph."""
from __future__ import annotations

import numpy as np

from iblkit.probe import mirrorball_direction, pixel_jacobian, pixel_to_direction, sample, size_for


def smooth_env(d):
    """A smooth positive environment over directions (…, 3) → (…, 3); ∫ over the sphere is analytic."""
    d = np.asarray(d, dtype=np.float64)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    base = 1.0 + 0.5 * x + 0.3 * y * y + 0.2 * np.sin(3 * z)
    return np.stack([base, base * (1 + 0.2 * y), base * (1 - 0.1 * x * z)], axis=-1)


# ∫ smooth_env dΩ: ∫1 = 4π, ∫x = 0, ∫y² = 4π/3, ∫sin(3z) = 0 (odd), ∫y³ = 0, ∫x z = 0, ∫ x² z = 0, ∫ y² x z = 0
SMOOTH_POWER = np.array([4 * np.pi * (1 + 0.1)] * 3)


def render(fmt, n, conv=None, k=4, env=smooth_env):
    """Area-average an analytic environment over every pixel (k×k sub-samples, Jacobian-weighted)."""
    h, w = size_for(fmt, n, conv)
    off = (np.arange(k) + 0.5) / k - 0.5
    yy = np.arange(h)[:, None, None, None] + off[None, None, :, None]
    xx = np.arange(w)[None, :, None, None] + off[None, None, None, :]
    yy, xx = np.broadcast_arrays(yy, xx)
    d, _ = pixel_to_direction(fmt, xx, yy, h, w, conv)
    j = pixel_jacobian(fmt, xx, yy, h, w, conv)
    num = np.einsum("hwab,hwabc->hwc", j, env(d))
    den = j.sum(axis=(2, 3))
    return np.where(den[..., None] > 0, num / np.where(den > 0, den, 1)[..., None], 0.0)


def synth_photo(env_img, fmt, h, w, cx, cy, r, k=4, seed=0, conv=None, env_fn=None):
    """An uncropped photograph: a mirror ball of centre (cx, cy), radius r px over a noisy gradient."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w].astype(float)
    bg = (0.05 + 0.1 * xx / w + 0.05 * yy / h)[..., None] * np.array([1, 0.9, 0.8])
    bg = bg + rng.normal(0, 0.003, (h, w, 3))
    acc = np.zeros((h, w, 3))
    cov = np.zeros((h, w))
    off = (np.arange(k) + 0.5) / k - 0.5
    for oy in off:
        for ox in off:
            u = (xx + ox - cx) / r
            v = -(yy + oy - cy) / r
            ins = u * u + v * v < 1
            d = mirrorball_direction(u[ins], v[ins])
            acc[ins] += env_fn(d) if env_fn is not None else sample(env_img, fmt, d, conv)
            cov += ins
    cov /= k * k
    return acc / (k * k) + (1 - cov)[..., None] * bg
