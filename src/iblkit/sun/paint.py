"""P_sun: a mirror-ball image of the sun disk (Fig. 6.15), with antialiased edges."""
from __future__ import annotations

import math

import numpy as np

from iblkit.probe import mirrorball_uv, mirrorball_uv_to_pixel
from iblkit.sun.model import SUN_DIAMETER_DEG, sun_solid_angle, sun_unit_radiance


def sun_disk_coverage(direction, diameter_deg: float, n: int, *, supersample: int = 16) -> np.ndarray:
    """Fraction of each pixel of an n×n mirror ball covered by the sun disk, (n, n) float64.

    The mirror-ball map is equal-area (dΩ = 4 du dv), so the fraction of a
    pixel's (u, v) square inside the disk is also the fraction of its solid
    angle. Pixels near the disk are supersampled ``supersample``² times; the
    result is scaled so that Σ coverage · 16/n² equals the disk's exact solid
    angle 2π(1 − cos a), i.e. a renderer integrating the image gets the sun's
    flux exactly.
    """
    from iblkit.sun.detect import _footprint_radius_px, _pixel_to_direction

    s = np.asarray(direction, dtype=np.float64)
    s = s / np.linalg.norm(s)
    a = math.radians(diameter_deg) / 2.0
    u, v = mirrorball_uv(s)
    x0, y0 = mirrorball_uv_to_pixel(u, v, n)
    rad = _footprint_radius_px(s, diameter_deg, n) + 2.0
    c_lo, c_hi = max(int(math.floor(x0 - rad)), 0), min(int(math.ceil(x0 + rad)), n - 1)
    r_lo, r_hi = max(int(math.floor(y0 - rad)), 0), min(int(math.ceil(y0 + rad)), n - 1)
    cov = np.zeros((n, n))
    k = supersample
    off = (np.arange(k) + 0.5) / k - 0.5
    ox, oy = np.meshgrid(off, off)
    cos_a = math.cos(a)
    for r0 in range(r_lo, r_hi + 1, 16):  # row strips keep memory small for large disks
        rr, cc = np.mgrid[r0:min(r0 + 16, r_hi + 1), c_lo:c_hi + 1]
        px = cc.ravel()[:, None] + ox.ravel()[None, :]
        py = rr.ravel()[:, None] + oy.ravel()[None, :]
        uu = 2.0 * (px + 0.5) / n - 1.0
        vv = 1.0 - 2.0 * (py + 0.5) / n
        on_ball = uu * uu + vv * vv < 1.0
        d = _pixel_to_direction(px, py, n)
        hit = ((d @ s) >= cos_a) & on_ball
        cov[rr.ravel(), cc.ravel()] = hit.mean(axis=1)
    total = cov.sum() * 16.0 / (n * n)
    if total > 0:
        cov *= sun_solid_angle(diameter_deg) / total
    return cov


def sun_probe_image(direction, diameter_deg: float = SUN_DIAMETER_DEG, n: int = 512, *,
                    radiance=None, supersample: int = 16) -> np.ndarray:
    """P_sun: n×n×3 mirror-ball image of a disk sun of ``radiance`` (RGB; default the unit radiance)."""
    L = np.full(3, sun_unit_radiance(diameter_deg)) if radiance is None else np.asarray(radiance, float)
    cov = sun_disk_coverage(direction, diameter_deg, n, supersample=supersample)
    return (cov[..., None] * L).astype(np.float32)
