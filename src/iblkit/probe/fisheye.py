"""Fisheye hemispheres: equidistant and equisolid (equal-area) projections.

Image frame as for the mirror ball and the angular map (docs/conventions.md):
a square N×N image whose inscribed circle holds the field of view, u right,
v up, u, v ∈ [−1, 1] over the image (pixel centres at u = 2 (col + ½)/N − 1,
v = 1 − 2 (row + ½)/N), the optical axis = +Z. With r = √(u² + v²) ≤ 1 and
θ_max = fov/2 the angle of the rim from the axis:

* **equidistant** (f·θ lens): θ = θ_max r, dΩ/(du dv) = θ_max sin(θ_max r)/r;
* **equisolid** (2f sin(θ/2) lens, equal-area): r = sin(θ/2)/sin(θ_max/2),
  dΩ/(du dv) = 4 sin²(θ_max/2) (constant);

and in both D = (sin θ · u/r, sin θ · v/r, cos θ). A 180° lens records the
hemisphere Z ≥ 0 (2π sr); pixels with r > 1 hold no data.
"""
from __future__ import annotations

import numpy as np

from iblkit.probe.mirrorball import mirrorball_coverage

FISHEYE_PROJECTIONS = ("equidistant", "equisolid")


def _theta_max(fov_deg: float) -> float:
    if not 0.0 < fov_deg <= 360.0:
        raise ValueError(f"fisheye field of view must be in (0, 360] degrees, got {fov_deg}")
    return np.radians(fov_deg) / 2.0


def fisheye_theta(r, projection: str = "equidistant", fov_deg: float = 180.0):
    """Angle θ (rad) from the optical axis of image radius r ∈ [0, 1]."""
    tm = _theta_max(fov_deg)
    r = np.asarray(r, dtype=np.float64)
    if projection == "equidistant":
        return tm * r
    if projection == "equisolid":
        return 2.0 * np.arcsin(np.clip(r * np.sin(tm / 2.0), -1.0, 1.0))
    raise ValueError(f"unknown fisheye projection {projection!r}; use one of {FISHEYE_PROJECTIONS}")


def fisheye_radius(theta, projection: str = "equidistant", fov_deg: float = 180.0):
    """Inverse of :func:`fisheye_theta`: image radius of the angle θ (rad) from the axis."""
    tm = _theta_max(fov_deg)
    theta = np.asarray(theta, dtype=np.float64)
    if projection == "equidistant":
        return theta / tm
    if projection == "equisolid":
        return np.sin(theta / 2.0) / np.sin(tm / 2.0)
    raise ValueError(f"unknown fisheye projection {projection!r}; use one of {FISHEYE_PROJECTIONS}")


def fisheye_direction(u, v, projection: str = "equidistant", fov_deg: float = 180.0):
    """Fisheye coordinates (u, v) → unit direction (…, 3); NaN outside the unit disk."""
    u = np.asarray(u, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    r = np.hypot(u, v)
    t = fisheye_theta(np.minimum(r, 1.0), projection, fov_deg)
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(r > 1e-12, np.sin(t) / np.where(r > 1e-12, r, 1.0), 0.0)
    d = np.stack([k * u, k * v, np.cos(t)], axis=-1)
    d[r > 1.0] = np.nan
    return d


def fisheye_uv(d, projection: str = "equidistant", fov_deg: float = 180.0):
    """Inverse of :func:`fisheye_direction`: unit direction (…, 3) → (u, v); r > 1 outside the field."""
    d = np.asarray(d, dtype=np.float64)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    theta = np.arccos(np.clip(d[..., 2], -1.0, 1.0))
    r = fisheye_radius(theta, projection, fov_deg)
    if projection == "equisolid":
        r = np.where(theta > 2.0 * _theta_max(fov_deg), np.inf, r)   # beyond the lens: no image point
    s = np.hypot(d[..., 0], d[..., 1])
    safe = s > 1e-15
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(safe, r * d[..., 0] / np.where(safe, s, 1.0), 0.0)
        v = np.where(safe, r * d[..., 1] / np.where(safe, s, 1.0), 0.0)
    return u, v


def fisheye_jacobian(u, v, projection: str = "equidistant", fov_deg: float = 180.0):
    """dΩ / (du dv) inside the unit disk, 0 outside, (…)."""
    tm = _theta_max(fov_deg)
    r = np.hypot(np.asarray(u, dtype=np.float64), np.asarray(v, dtype=np.float64))
    if projection == "equidistant":
        with np.errstate(invalid="ignore", divide="ignore"):
            j = np.where(r > 1e-12, tm * np.sin(tm * r) / np.where(r > 1e-12, r, 1.0), tm * tm)
    elif projection == "equisolid":
        j = np.full(r.shape, 4.0 * np.sin(tm / 2.0) ** 2)
    else:
        raise ValueError(f"unknown fisheye projection {projection!r}; use one of {FISHEYE_PROJECTIONS}")
    return np.where(r <= 1.0, j, 0.0)


def fisheye_pixel_uv(n: int):
    """(u, v) of the pixel centres of an n×n fisheye image, each (n, n)."""
    c = (np.arange(n) + 0.5) * (2.0 / n) - 1.0
    return np.broadcast_to(c[None, :], (n, n)).copy(), np.broadcast_to(-c[:, None], (n, n)).copy()


def fisheye_directions(n: int, projection: str = "equidistant", fov_deg: float = 180.0):
    """Directions of pixel centres (n, n, 3) (zero outside the disk) and the inside mask (n, n)."""
    u, v = fisheye_pixel_uv(n)
    inside = u * u + v * v <= 1.0
    d = fisheye_direction(np.where(inside, u, 0.0), np.where(inside, v, 0.0), projection, fov_deg)
    d[~inside] = 0.0
    return d, inside


def fisheye_solid_angles(n: int, projection: str = "equidistant", fov_deg: float = 180.0) -> np.ndarray:
    """Solid angle (sr) of each pixel of an n×n fisheye image, (n, n); sums to 2π(1 − cos θ_max).

    Equisolid: exact (constant Jacobian × the exact area of pixel ∩ disk). Equidistant: the
    Jacobian integrated over each pixel (Gauss 4×4; pixels the rim crosses 16×16 midpoint).
    """
    if projection == "equisolid":
        return mirrorball_coverage(n) * (4.0 / (n * n)) * fisheye_jacobian(0.0, 0.0, projection, fov_deg)
    fisheye_jacobian(0.0, 0.0, projection, fov_deg)          # validates the name
    h = 2.0 / n
    c = (np.arange(n) + 0.5) * h - 1.0
    g, gw = np.polynomial.legendre.leggauss(4)
    out = np.zeros((n, n))
    for oy, wy in zip(g, gw):
        for ox, wx in zip(g, gw):
            out += (wy * wx / 4.0) * fisheye_jacobian(c[None, :] + ox * h / 2, -(c[:, None] + oy * h / 2),
                                                       projection, fov_deg)
    U, V = np.meshgrid(c, -c)
    rim = np.abs(np.hypot(U, V) - 1.0) < 0.75 * np.sqrt(2.0) * h
    ii, jj = np.nonzero(rim)
    k = 16
    o = ((np.arange(k) + 0.5) / k - 0.5) * h
    ox, oy = np.meshgrid(o, o)
    jac = fisheye_jacobian(U[ii, jj][:, None] + ox.ravel()[None, :], V[ii, jj][:, None] + oy.ravel()[None, :],
                           projection, fov_deg)
    out[ii, jj] = jac.mean(axis=1)
    return out * h * h


# --------------------------------------------------------------------------- the panorama-format table's entries
# 180° fisheye hemispheres (optical axis +Z, the mirror-ball image frame): directions below the
# horizon hold no data, so lookups there get no taps' weight.

def _format(projection: str, name: str, aliases: tuple):
    from iblkit.probe.mirrorball import disk_pixel_to_direction, disk_taps, mirrorball_pixel_to_uv, mirrorball_uv_to_pixel
    from iblkit.probe.panorama import SQUARE, PanoramaFormat, normalised

    def to_direction(x, y, h, w, n, conv):
        return disk_pixel_to_direction(x, y, n, lambda u, v: fisheye_direction(u, v, projection))

    def from_direction(d, h, w, n, conv):
        u, v = fisheye_uv(d, projection)
        return mirrorball_uv_to_pixel(np.where(np.isfinite(u), u, 0.0), np.where(np.isfinite(v), v, -1.0), n)

    def jacobian(x, y, h, w, n, conv):
        return fisheye_jacobian(*mirrorball_pixel_to_uv(x, y, n), projection) * (4.0 / (n * n))

    def taps(d, h, w, n, conv, filt):
        d = normalised(d)
        idx, wts = disk_taps(*from_direction(d, h, w, n, conv), n, filt)
        above = (d[..., 2] >= 0.0).astype(np.float64)
        return idx, [above if wt is None else wt * above for wt in wts]

    return PanoramaFormat(name=name, layout=SQUARE, to_direction=to_direction, from_direction=from_direction,
                          jacobian=jacobian, solid_angles=lambda h, w, n, conv: fisheye_solid_angles(n, projection),
                          taps=taps, sphere_pixels=lambda n: np.pi / 4 * n * n, aliases=aliases)


FISHEYE_EQUIDISTANT = _format("equidistant", "fisheye", ("equidistant", "fisheye_equidistant"))
FISHEYE_EQUISOLID = _format("equisolid", "equisolid", ("fisheye_equisolid", "equal_area_fisheye"))
