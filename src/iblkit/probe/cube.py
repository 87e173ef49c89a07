"""Cube maps: the OpenEXR ``envmap=cube`` strip and the vertical cube cross.

Faces are numbered as OpenEXR's ``ImfEnvmap.h`` (``CUBEFACE_POS_X`` … ``NEG_Z``):
0 = +X, 1 = −X, 2 = +Y, 3 = −Y, 4 = +Z, 5 = −Z. Within a face, local pixel
coordinates (l_x = column, l_y = row, integer = texel centre) map to face-plane
coordinates (a, b) ∈ [−1, 1] by

* convention ``"openexr"`` (ImfEnvmap exactly): a = 2 l_x/(N − 1) − 1 — the edge
  texels' centres lie *on* the cube edges (neighbouring faces share them),
* convention ``"texel"``: a = 2 (l_x + ½)/N − 1 — texels tile the face (GPU style),

and (a, b) to a direction (unnormalised) as ImfEnvmap's ``CubeMap::direction``
after its ``pixelPosition`` re-orientation:

    +X: ( 1, −b,  a)   −X: (−1, −b, −a)   +Y: (a,  1, −b)
    −Y: ( a, −1,  b)   +Z: (−a, −b,  1)   −Z: (a, −b, −1)

i.e. every face is seen from inside the cube with +Y up where that makes
sense (−Z: +X right; +X: +Z right; …). The ``cube`` format stacks the six
faces vertically in this order (image N × 6N). The vertical cross (3N × 4N)
lays out, from the inside, +Y over the front −Z, −X left and +X right of it,
−Y below and +Z at the bottom rotated by 180° (the strip +Y, −Z, −Y, +Z folds
without a seam), HDRShop's layout; its texels always use ``"texel"``.
"""
from __future__ import annotations

import numpy as np

FACE_NAMES = ("+X", "-X", "+Y", "-Y", "+Z", "-Z")
CUBE_CONVENTIONS = ("openexr", "texel")

# cross layout: face -> (grid row, grid column, rotated by 180°)
CROSS_LAYOUT = {0: (1, 2, False), 1: (1, 0, False), 2: (0, 1, False),
                3: (2, 1, False), 4: (3, 1, True), 5: (1, 1, False)}


# direction = A[f]·a + B[f]·b + C[f] (the table above); A, B, C are orthonormal per face
_A = np.array([(0, 0, 1), (0, 0, -1), (1, 0, 0), (1, 0, 0), (-1, 0, 0), (1, 0, 0)], dtype=np.float64)
_B = np.array([(0, -1, 0), (0, -1, 0), (0, 0, -1), (0, 0, 1), (0, -1, 0), (0, -1, 0)], dtype=np.float64)
_C = np.array([(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)], dtype=np.float64)


def cube_face_direction(face, a, b):
    """Face index (…) and face-plane coordinates (a, b) → unit direction (…, 3)."""
    face = np.asarray(face, dtype=np.intp)
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    a, b, face = np.broadcast_arrays(a, b, face)
    d = _A[face] * a[..., None] + _B[face] * b[..., None] + _C[face]
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def cube_face_coords(d):
    """Unit direction (…, 3) → (face, a, b): ImfEnvmap's ``faceAndPixelPosition`` (ties x ≥ y ≥ z)."""
    d = np.asarray(d, dtype=np.float64)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    ax, ay, az = np.abs(x), np.abs(y), np.abs(z)
    onx = (ax >= ay) & (ax >= az)
    ony = ~onx & (ay >= az)
    face = np.where(onx, np.where(x > 0, 0, 1), np.where(ony, np.where(y > 0, 2, 3), np.where(z > 0, 4, 5)))
    m = np.einsum("...i,...i->...", d, _C[face])
    m = np.where(m > 0, m, 1.0)
    a = np.einsum("...i,...i->...", d, _A[face]) / m
    b = np.einsum("...i,...i->...", d, _B[face]) / m
    return face, a, b


def face_plane_coord(l, n: int, convention: str = "openexr"):
    """Local texel coordinate l (integer = centre) → face-plane coordinate a."""
    l = np.asarray(l, dtype=np.float64)
    if convention == "openexr":
        return l * (2.0 / (n - 1)) - 1.0 if n > 1 else np.zeros_like(l)
    return (l + 0.5) * (2.0 / n) - 1.0


def face_texel_coord(a, n: int, convention: str = "openexr"):
    """Inverse of :func:`face_plane_coord`."""
    a = np.asarray(a, dtype=np.float64)
    if convention == "openexr":
        return (a + 1.0) * ((n - 1) / 2.0)
    return (a + 1.0) * (n / 2.0) - 0.5


def rectangle_solid_angle(a0, a1, b0, b1):
    """Exact solid angle of the rectangle [a0, a1] × [b0, b1] on the plane at distance 1.

    Ω = F(a1, b1) − F(a0, b1) − F(a1, b0) + F(a0, b0), F(a, b) = atan(a b / √(1 + a² + b²)).
    """
    def f(a, b):
        return np.arctan2(a * b, np.sqrt(1.0 + a * a + b * b))
    return f(a1, b1) - f(a0, b1) - f(a1, b0) + f(a0, b0)


def face_solid_angles(n: int, convention: str = "openexr") -> np.ndarray:
    """Exact solid angle of each texel of one N×N face, (N, N); six faces sum to 4π.

    With ``"openexr"`` the edge texels straddle the cube edge; only the half
    (quarter at corners) inside the face is counted, since the neighbouring
    face's edge texel covers the rest.
    """
    l = np.arange(n, dtype=np.float64)
    if convention == "openexr":
        h = 1.0 / (n - 1) if n > 1 else 1.0
        c = face_plane_coord(l, n, convention)
        lo, hi = np.clip(c - h, -1, 1), np.clip(c + h, -1, 1)
    else:
        lo, hi = -1.0 + 2.0 * l / n, -1.0 + 2.0 * (l + 1) / n
    return rectangle_solid_angle(lo[None, :], hi[None, :], lo[:, None], hi[:, None])
