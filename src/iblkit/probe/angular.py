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

from iblkit.probe.mirrorball import (disk_pixel_to_direction, disk_taps, mirrorball_pixel_to_uv,
                                     mirrorball_uv_to_pixel)
from iblkit.probe.panorama import SQUARE, PanoramaFormat, normalised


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


def angular_solid_angles(n: int) -> np.ndarray:
    """Solid angle (sr) of each pixel of an n×n angular map, (n, n): ∫ J over pixel ∩ disk.

    Gauss–Legendre 4×4 per pixel; the pixels the rim crosses (where the disk's
    indicator is discontinuous) 16×16 midpoint instead; error < 1e-6 of 4π.
    """
    g, gw = np.polynomial.legendre.leggauss(4)
    g, gw = g / 2.0, gw / 2.0
    c = np.arange(n, dtype=np.float64)
    out = np.zeros((n, n))
    for oy, wy in zip(g, gw):
        for ox, wx in zip(g, gw):
            out += wy * wx * _pixel_jacobian(c[None, :] + ox, c[:, None] + oy, n, n, n, None)
    u, v = mirrorball_pixel_to_uv(c[None, :], c[:, None], n)
    rim = np.abs(np.hypot(u, v) - 1.0) < 1.5 * np.sqrt(2.0) / n
    ii, jj = np.nonzero(rim)
    k = 16
    o = (np.arange(k) + 0.5) / k - 0.5
    ox, oy = np.meshgrid(o, o)
    jac = _pixel_jacobian(jj[:, None] + ox.ravel()[None, :], ii[:, None] + oy.ravel()[None, :], n, n, n, None)
    out[ii, jj] = jac.mean(axis=1)
    return out


# --------------------------------------------------------------------------- the angular-map format

def _pixel_to_direction(x, y, h, w, n, conv):
    return disk_pixel_to_direction(x, y, n, angular_direction)


def _direction_to_pixel(d, h, w, n, conv):
    return mirrorball_uv_to_pixel(*angular_uv(d), n)


def _pixel_jacobian(x, y, h, w, n, conv):
    """:func:`angular_jacobian` per pixel² (a pixel is (2/N)² in u, v)."""
    return angular_jacobian(*mirrorball_pixel_to_uv(x, y, n)) * (4.0 / (n * n))


def _taps(d, h, w, n, conv, filt):
    return disk_taps(*_direction_to_pixel(normalised(d), h, w, n, conv), n, filt)


ANGULAR = PanoramaFormat(
    name="angular", layout=SQUARE, to_direction=_pixel_to_direction, from_direction=_direction_to_pixel,
    jacobian=_pixel_jacobian, solid_angles=lambda h, w, n, conv: angular_solid_angles(n), taps=_taps,
    sphere_pixels=lambda n: np.pi / 4 * n * n,
    aliases=("probe", "lightprobe", "light_probe", "angmap", "angular_map"))
