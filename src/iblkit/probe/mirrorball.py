"""Mirror-ball mapping (the chapter's eq. 6.1–6.3).

Frame (docs/conventions.md): a square image whose inscribed circle is the
ball's silhouette, photographed along −Z from +Z (orthographic), image right
= +X, image up = +Y. For pixel (row i from the top, column j from the left)
of an N×N image, u = 2(j + ½)/N − 1, v = 1 − 2(i + ½)/N, r² = u² + v² ≤ 1 and
the reflected direction is

    D = (2u√(1−r²), 2v√(1−r²), 1 − 2r²)            (6.1–6.3)

so (0.414, 0.110) ↦ (0.748, 0.199, 0.633). The map is area-preserving up to a
constant: dΩ = 4 du dv, i.e. each full pixel subtends 16/N² sr.
"""
from __future__ import annotations

import numpy as np

from iblkit.probe.panorama import SQUARE, PanoramaFormat, clamp_taps, grid_taps, normalised


def mirrorball_direction(u, v):
    """Eq. 6.1–6.3: ball coordinates (u, v) ∈ unit disk → unit direction D, shape (…, 3).

    Points outside the disk (r > 1) give NaN.
    """
    u = np.asarray(u, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    r2 = u * u + v * v
    with np.errstate(invalid="ignore"):
        s = np.sqrt(1.0 - r2)
    d = np.stack([2.0 * u * s, 2.0 * v * s, 1.0 - 2.0 * r2], axis=-1)
    d[r2 > 1.0] = np.nan
    return d


def mirrorball_uv(d):
    """Inverse of eq. 6.1–6.3: unit direction (…, 3) → (u, v), each (…).

    u = Dx / √(2(1 + Dz)), v = Dy / √(2(1 + Dz)); the direction −Z (straight
    behind the ball) maps to the rim and is returned as (0, 1)·1 on the circle.
    """
    d = np.asarray(d, dtype=np.float64)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    den = np.sqrt(np.maximum(2.0 * (1.0 + d[..., 2]), 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(den > 1e-12, d[..., 0] / den, 0.0)
        v = np.where(den > 1e-12, d[..., 1] / den, 1.0)
    return u, v


def mirrorball_pixel_uv(n: int):
    """(u, v) of the pixel centres of an n×n mirror-ball image, each (n, n)."""
    c = (np.arange(n) + 0.5) * (2.0 / n) - 1.0
    return np.meshgrid(c, -c)  # u varies along columns, v decreases down the rows


def mirrorball_uv_to_pixel(u, v, n: int):
    """(u, v) → continuous pixel coordinates (x = column, y = row), pixel centres at integers."""
    x = (np.asarray(u) + 1.0) * (n / 2.0) - 0.5
    y = (1.0 - np.asarray(v)) * (n / 2.0) - 0.5
    return x, y


def mirrorball_pixel_to_uv(x, y, n: int):
    """Continuous pixel coordinates (x = column, y = row) of an n×n image → (u, v); inverse of
    :func:`mirrorball_uv_to_pixel`."""
    return (np.asarray(x, np.float64) + 0.5) * (2.0 / n) - 1.0, 1.0 - (np.asarray(y, np.float64) + 0.5) * (2.0 / n)


def _quadrant_disk_area(x, y):
    """Area of the unit disk ∩ [0, x] × [0, y] (signed: odd in x and in y)."""
    sx, sy = np.sign(x), np.sign(y)
    x = np.minimum(np.abs(x), 1.0)
    y = np.minimum(np.abs(y), 1.0)
    inside = x * x + y * y <= 1.0
    s_star = np.sqrt(np.maximum(1.0 - y * y, 0.0))  # where the circle crosses height y

    def h(s):  # ∫_0^s √(1 − t²) dt
        return 0.5 * (s * np.sqrt(np.maximum(1.0 - s * s, 0.0)) + np.arcsin(np.clip(s, -1.0, 1.0)))

    outside = y * s_star + h(x) - h(np.minimum(s_star, x))
    return sx * sy * np.where(inside, x * y, outside)


def disk_rectangle_area(u0, u1, v0, v1):
    """Exact area of the unit disk ∩ the rectangle [u0, u1] × [v0, v1] (arrays broadcast)."""
    f = _quadrant_disk_area
    return f(u1, v1) - f(u0, v1) - f(u1, v0) + f(u0, v0)


def mirrorball_coverage(n: int, supersample: int | None = None) -> np.ndarray:
    """Fraction of each pixel of an n×n image that lies inside the unit disk, (n, n).

    Exact (closed-form area of a square ∩ disk); ``supersample`` is accepted
    for compatibility and ignored.
    """
    e = np.arange(n + 1) * (2.0 / n) - 1.0  # pixel edges in u (and −v)
    area = disk_rectangle_area(e[None, :-1], e[None, 1:], -e[1:, None], -e[:-1, None])
    return np.clip(area / (2.0 / n) ** 2, 0.0, 1.0)  # clip rounding noise (±1e-16)


def mirrorball_solid_angles(n: int) -> np.ndarray:
    """Solid angle (sr) of each pixel of an n×n mirror-ball image, (n, n); exact, sums to 4π."""
    return mirrorball_coverage(n) * (16.0 / (n * n))


def mirrorball_directions(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Directions of pixel centres (n, n, 3) and a mask of centres inside the disk (n, n)."""
    u, v = mirrorball_pixel_uv(n)
    inside = u * u + v * v < 1.0
    d = mirrorball_direction(np.where(inside, u, 0.0), np.where(inside, v, 0.0))
    return d, inside


# --------------------------------------------------------------------------- square images holding the sphere in a disk
# (the mirror ball here, the angular map in iblkit.probe.angular)

def disk_pixel_to_direction(x, y, n, direction):
    """Pixel coordinates → (directions, valid) through *direction(u, v)*; off the disk: −Z, invalid."""
    u, v = mirrorball_pixel_to_uv(x, y, n)
    valid = u * u + v * v < 1.0
    d = direction(np.where(valid, u, 0.0), np.where(valid, v, 0.0))
    d[~valid] = (0.0, 0.0, -1.0)
    return d, valid


_ON_DISK: dict = {}


def texels_on_disk(n):
    """(n, n) bool: texel centre inside the unit disk (cached)."""
    m = _ON_DISK.get(n)
    if m is None:
        c = (np.arange(n) + 0.5) * (2.0 / n) - 1.0
        m = (c[None, :] ** 2 + c[:, None] ** 2) < 1.0
        if len(_ON_DISK) > 16:
            _ON_DISK.clear()
        _ON_DISK[n] = m
    return m


def disk_taps(x, y, n, filt):
    """Lookup taps at pixel coordinates of an n×n disk image: clamped to the square, and bilinear
    weights renormalised over the texels whose centre is on the disk (only those carry data)."""
    idx, wts = grid_taps(x, y, n, filt, clamp_taps(n))
    if filt == "nearest":
        return idx, wts
    ok = [texels_on_disk(n).ravel()[i] for i in idx]
    tot = sum(wt * o for wt, o in zip(wts, ok))
    good = tot > 0
    inv = np.where(good, 1.0 / np.where(good, tot, 1.0), 1.0)
    return idx, [np.where(good, wt * o * inv, wt) for wt, o in zip(wts, ok)]


def _pixel_to_direction(x, y, h, w, n, conv):
    return disk_pixel_to_direction(x, y, n, mirrorball_direction)


def _direction_to_pixel(d, h, w, n, conv):
    return mirrorball_uv_to_pixel(*mirrorball_uv(d), n)


def _pixel_jacobian(x, y, h, w, n, conv):
    """dΩ = 4 du dv on the disk: 16/N² sr per pixel²."""
    u, v = mirrorball_pixel_to_uv(x, y, n)
    return np.where(u * u + v * v <= 1.0, 16.0 / (n * n), 0.0)


def _taps(d, h, w, n, conv, filt):
    return disk_taps(*_direction_to_pixel(normalised(d), h, w, n, conv), n, filt)


MIRRORBALL = PanoramaFormat(
    name="mirrorball", layout=SQUARE, to_direction=_pixel_to_direction, from_direction=_direction_to_pixel,
    jacobian=_pixel_jacobian, solid_angles=lambda h, w, n, conv: mirrorball_solid_angles(n), taps=_taps,
    sphere_pixels=lambda n: np.pi / 4 * n * n, aliases=("mirror_ball", "mirror-ball", "ball", "sphere"))
