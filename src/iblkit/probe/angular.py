"""Angular map (HDRShop "light probe" / angular fisheye), in the mirror-ball frame.

Same image frame as the mirror ball (docs/conventions.md): a square N×N image
whose inscribed circle holds the whole sphere, u right, v up, centre = +Z
(towards the camera that photographed the ball), the rim = −Z. The angle α
from +Z is proportional to the radius (Debevec, "Light Probe Image Gallery":
r = acos(D_z) / (π √(D_x² + D_y²)) · (D_x, D_y)):

    r = √(u² + v²),  α = π r,
    D = (sin α · u/r, sin α · v/r, cos α)

and dΩ = π sin(π r)/r du dv.
"""
from __future__ import annotations

import numpy as np


def angular_direction(u, v):
    """Angular-map coordinates (u, v) in the unit disk → unit direction (…, 3).

    Points outside the disk (r > 1) give NaN.
    """
    u = np.asarray(u, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    r = np.hypot(u, v)
    alpha = np.pi * r
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(r > 1e-12, np.sin(alpha) / np.where(r > 1e-12, r, 1.0), np.pi)
    d = np.stack([k * u, k * v, np.cos(alpha)], axis=-1)
    d[r > 1.0] = np.nan
    return d


def angular_uv(d):
    """Inverse of :func:`angular_direction`: unit direction (…, 3) → (u, v), each (…).

    −Z (the whole rim) is returned as (0, −1).
    """
    d = np.asarray(d, dtype=np.float64)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    r = np.arccos(np.clip(d[..., 2], -1.0, 1.0)) / np.pi
    s = np.hypot(d[..., 0], d[..., 1])
    safe = s > 1e-15
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(safe, r * d[..., 0] / np.where(safe, s, 1.0), 0.0)
        v = np.where(safe, r * d[..., 1] / np.where(safe, s, 1.0), -r)
    return u, v


def angular_jacobian(u, v):
    """dΩ / (du dv) = π sin(π r) / r inside the unit disk, 0 outside, (…)."""
    r = np.hypot(np.asarray(u, dtype=np.float64), np.asarray(v, dtype=np.float64))
    with np.errstate(invalid="ignore", divide="ignore"):
        j = np.where(r > 1e-12, np.pi * np.sin(np.pi * r) / np.where(r > 1e-12, r, 1.0), np.pi * np.pi)
    return np.where(r <= 1.0, j, 0.0)
