"""Synthetic stacks with known radiance, made the way a linear sensor makes them."""
from __future__ import annotations

import numpy as np


def sensor_stack(radiance, times, *, k_e=0.6, read_noise=2.0, full=65535, seed=0):
    """DN = clip(round(Poisson(L·t·k_e)/k_e + N(0, σ_r)), 0, full) for each time, as uint16 (H, W, C)."""
    rng = np.random.default_rng(seed)
    out = []
    for t in times:
        e = rng.poisson(radiance * t * k_e) / k_e + rng.normal(0.0, read_noise, radiance.shape)
        out.append(np.clip(np.rint(e), 0, full).astype(np.uint16))
    return out


