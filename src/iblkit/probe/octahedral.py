"""pbrt-v4's equal-area octahedral square map (Clarberg 2008), in the mirror-ball frame.

pbrt-v4 stores image environment maps (``ImageInfiniteLight``) as a square
image addressed by ``EqualAreaSphereToSquare(w_light)``: (p_x, p_y) ∈ [0, 1]²,
p_x along the columns, p_y down the rows (row 0 = first scanline), texel
centres at ((col + ½)/N, (row + ½)/N). In the light frame the square's centre
is +z, the four corners −z:

    (u, v) = 2p − 1,  r = 1 − |1 − |u| − |v||,
    φ = π/4 · ((|v| − |u|)/r + 1),  z = sign(1 − |u| − |v|) (1 − r²),
    (x, y) = sign(u, v) · (cos φ, sin φ) · r √(2 − r²).

pbrt's light frame is z-up; scenes written for a y-up world carry the light
transform ``Rotate -90 1 0 0``, which maps light (x, y, z) to world
(x, z, −y). We adopt exactly that: iblkit direction d = (x_p, z_p, −y_p),
pbrt light direction w = (d_x, −d_z, d_y) — a proper rotation, so the
square's centre is our zenith +Y. The map is equal-area: every texel
subtends 4π/N² sr.
"""
from __future__ import annotations

import numpy as np

from iblkit.probe.panorama import SQUARE, PanoramaFormat, grid_taps, normalised


def equal_area_square_to_sphere(px, py):
    """pbrt-v4 ``EqualAreaSquareToSphere``: p ∈ [0, 1]² → unit vector in pbrt's light frame (…, 3)."""
    u = 2.0 * np.asarray(px, dtype=np.float64) - 1.0
    v = 2.0 * np.asarray(py, dtype=np.float64) - 1.0
    up, vp = np.abs(u), np.abs(v)
    signed = 1.0 - (up + vp)
    r = 1.0 - np.abs(signed)
    with np.errstate(invalid="ignore", divide="ignore"):
        phi = np.where(r == 0, 1.0, (vp - up) / np.where(r == 0, 1.0, r) + 1.0) * (np.pi / 4.0)
    z = np.copysign(1.0 - r * r, signed)
    k = r * np.sqrt(np.maximum(2.0 - r * r, 0.0))
    return np.stack([np.copysign(np.cos(phi), u) * k, np.copysign(np.sin(phi), v) * k, z], axis=-1)


def equal_area_sphere_to_square(w):
    """pbrt-v4 ``EqualAreaSphereToSquare`` (with an exact arctangent): unit vector (…, 3) → (p_x, p_y) ∈ [0, 1]²."""
    w = np.asarray(w, dtype=np.float64)
    w = w / np.linalg.norm(w, axis=-1, keepdims=True)
    x, y, z = np.abs(w[..., 0]), np.abs(w[..., 1]), np.abs(w[..., 2])
    r = np.sqrt(np.maximum(1.0 - z, 0.0))
    a = np.maximum(x, y)
    b = np.minimum(x, y)
    with np.errstate(invalid="ignore", divide="ignore"):
        b = np.where(a == 0, 0.0, b / np.where(a == 0, 1.0, a))
    phi = np.arctan(b) * (2.0 / np.pi)
    phi = np.where(x < y, 1.0 - phi, phi)
    v = phi * r
    u = r - v
    south = w[..., 2] < 0
    u, v = np.where(south, 1.0 - v, u), np.where(south, 1.0 - u, v)
    u = np.copysign(u, w[..., 0])
    v = np.copysign(v, w[..., 1])
    return 0.5 * (u + 1.0), 0.5 * (v + 1.0)


def pbrt_to_iblkit(w):
    """pbrt light-frame vector (…, 3) → iblkit direction (x, z, −y)."""
    w = np.asarray(w, dtype=np.float64)
    return np.stack([w[..., 0], w[..., 2], -w[..., 1]], axis=-1)


def iblkit_to_pbrt(d):
    """iblkit direction (…, 3) → pbrt light-frame vector (x, −z, y)."""
    d = np.asarray(d, dtype=np.float64)
    return np.stack([d[..., 0], -d[..., 2], d[..., 1]], axis=-1)


# --------------------------------------------------------------------------- the octahedral format

def _pixel_to_direction(x, y, h, w, n, conv):
    px = np.clip((x + 0.5) / n, 0.0, 1.0)
    py = np.clip((y + 0.5) / n, 0.0, 1.0)
    return pbrt_to_iblkit(equal_area_square_to_sphere(px, py)), np.ones(x.shape, bool)


def _direction_to_pixel(d, h, w, n, conv):
    px, py = equal_area_sphere_to_square(iblkit_to_pbrt(d))
    return px * n - 0.5, py * n - 0.5


def _pixel_jacobian(x, y, h, w, n, conv):
    """Equal-area: 4π/N² sr per pixel² on the square."""
    inside = (x >= -0.5) & (x <= n - 0.5) & (y >= -0.5) & (y <= n - 0.5)
    return np.where(inside, 4.0 * np.pi / (n * n), 0.0)


def _fold(n):
    """Across an edge of the square the map continues mirrored (the octahedron's fold)."""
    def fold(ix, iy):
        side = (ix < 0) | (ix >= n)
        ix = np.where(ix < 0, -1 - ix, np.where(ix >= n, 2 * n - 1 - ix, ix))
        iy = np.where(side, n - 1 - iy, iy)
        tb = (iy < 0) | (iy >= n)
        iy = np.where(iy < 0, -1 - iy, np.where(iy >= n, 2 * n - 1 - iy, iy))
        ix = np.where(tb, n - 1 - ix, ix)
        return np.clip(ix, 0, n - 1), np.clip(iy, 0, n - 1)
    return fold


def _taps(d, h, w, n, conv, filt):
    return grid_taps(*_direction_to_pixel(normalised(d), h, w, n, conv), w, filt, _fold(n))


OCTAHEDRAL = PanoramaFormat(
    name="octahedral", layout=SQUARE, to_direction=_pixel_to_direction, from_direction=_direction_to_pixel,
    jacobian=_pixel_jacobian, solid_angles=lambda h, w, n, conv: np.full((h, w), 4.0 * np.pi / (n * n)),
    taps=_taps, sphere_pixels=lambda n: n * n, implied=("pbrt",),
    aliases=("equal_area", "equalarea", "octahedral_equal_area"))
