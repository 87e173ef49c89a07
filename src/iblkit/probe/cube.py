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

from iblkit.probe.panorama import Layout, PanoramaFormat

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


# --------------------------------------------------------------------------- the cube strip and the cross as formats
# Both go through a face's canonical texel coordinates (l_x, l_y); ``cross`` says which image layout holds them.

def _cross_lookup():
    grid = -np.ones((4, 3), dtype=np.int64)
    rot = np.zeros((4, 3), dtype=bool)
    for f, (r, c, rotated) in CROSS_LAYOUT.items():
        grid[r, c] = f
        rot[r, c] = rotated
    return grid, rot


def _face_local(cross, x, y, n):
    """Image coordinates → (face, l_x, l_y) in canonical face coordinates, valid mask."""
    x = np.asarray(x, np.float64)
    y = np.asarray(y, np.float64)
    if not cross:
        face = np.clip(np.floor((y + 0.5) / n), 0, 5).astype(np.int64)
        return face, x, y - face * n, np.ones(np.broadcast(x, y).shape, bool)
    grid, rot = _cross_lookup()
    col = np.floor((x + 0.5) / n).astype(np.int64)
    row = np.floor((y + 0.5) / n).astype(np.int64)
    inside = (col >= 0) & (col < 3) & (row >= 0) & (row < 4)
    cc, rr = np.clip(col, 0, 2), np.clip(row, 0, 3)
    face = np.where(inside, grid[rr, cc], -1)
    lx, ly = x - cc * n, y - rr * n
    r = rot[rr, cc]
    lx, ly = np.where(r, (n - 1) - lx, lx), np.where(r, (n - 1) - ly, ly)
    return face, lx, ly, face >= 0


def _face_image_xy(cross, face, lx, ly, n):
    """Canonical face coordinates → image coordinates (x, y)."""
    face = np.asarray(face)
    if not cross:
        return np.asarray(lx, np.float64), face * n + np.asarray(ly, np.float64)
    rows = np.array([CROSS_LAYOUT[f][0] for f in range(6)])
    cols = np.array([CROSS_LAYOUT[f][1] for f in range(6)])
    rot = np.array([CROSS_LAYOUT[f][2] for f in range(6)])
    r = rot[face]
    lx = np.where(r, (n - 1) - lx, lx)
    ly = np.where(r, (n - 1) - ly, ly)
    return cols[face] * n + lx, rows[face] * n + ly


def _texels(cross, conv):
    """The texel convention: the cross always tiles its faces (``texel``)."""
    return "texel" if cross else conv


def _pixel_to_direction(cross, x, y, h, w, n, conv):
    cc = _texels(cross, conv)
    face, lx, ly, valid = _face_local(cross, x, y, n)
    a = face_plane_coord(lx, n, cc)
    b = face_plane_coord(ly, n, cc)
    d = cube_face_direction(np.where(valid, face, 5), np.where(valid, a, 0.0), np.where(valid, b, 0.0))
    return d, valid


def _direction_to_pixel(cross, d, h, w, n, conv):
    cc = _texels(cross, conv)
    face, a, b = cube_face_coords(d)
    return _face_image_xy(cross, face, face_texel_coord(a, n, cc), face_texel_coord(b, n, cc), n)


def _pixel_jacobian(cross, x, y, h, w, n, conv):
    """dΩ = da db / (1 + a² + b²)^{3/2} on the face plane, times (da/dl)²; 0 off the faces."""
    cc = _texels(cross, conv)
    face, lx, ly, valid = _face_local(cross, x, y, n)
    a = face_plane_coord(lx, n, cc)
    b = face_plane_coord(ly, n, cc)
    scale = (2.0 / (n - 1)) ** 2 if cc == "openexr" else (2.0 / n) ** 2
    inside = valid & (np.abs(a) <= 1.0) & (np.abs(b) <= 1.0)
    return np.where(inside, scale / (1.0 + a * a + b * b) ** 1.5, 0.0)


def _solid_angles(cross, h, w, n, conv):
    """:func:`face_solid_angles` laid out into the image; empty cross cells 0."""
    face_sa = face_solid_angles(n, _texels(cross, conv))
    out = np.zeros((h, w))
    ly, lx = np.meshgrid(np.arange(n, dtype=np.float64), np.arange(n, dtype=np.float64), indexing="ij")
    for f in range(6):
        x, y = _face_image_xy(cross, np.full(lx.shape, f), lx, ly, n)
        out[np.rint(y).astype(int), np.rint(x).astype(int)] = face_sa
    return out


def _taps(cross, d, h, w, n, conv, filt):
    """Bilinear within a face; a tap past the face edge continues the face plane onto the
    face that direction lands on (seamless across cube edges)."""
    cc = _texels(cross, conv)
    face, a, b = cube_face_coords(d)
    lx = face_texel_coord(a, n, cc)
    ly = face_texel_coord(b, n, cc)
    if filt == "nearest":
        ix = np.floor(lx + 0.5)[..., None]
        iy = np.floor(ly + 0.5)[..., None]
        wt = np.ones(ix.shape)
    else:
        x0, y0 = np.floor(lx), np.floor(ly)
        fx, fy = (lx - x0)[..., None], (ly - y0)[..., None]
        ix = x0[..., None] + np.array([0.0, 1.0, 0.0, 1.0])
        iy = y0[..., None] + np.array([0.0, 0.0, 1.0, 1.0])
        wt = np.concatenate([(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy], axis=-1)
    face = np.broadcast_to(face[..., None], ix.shape)
    out = (ix < 0) | (ix > n - 1) | (iy < 0) | (iy > n - 1)
    if out.any():
        dd = cube_face_direction(face[out], face_plane_coord(ix[out], n, cc), face_plane_coord(iy[out], n, cc))
        f2, a2, b2 = cube_face_coords(dd)
        face = face.copy()
        ix, iy = ix.copy(), iy.copy()
        face[out] = f2
        ix[out] = np.floor(face_texel_coord(a2, n, cc) + 0.5)
        iy[out] = np.floor(face_texel_coord(b2, n, cc) + 0.5)
    ix = np.clip(ix, 0, n - 1)
    iy = np.clip(iy, 0, n - 1)
    x, y = _face_image_xy(cross, face, ix, iy, n)
    idx = np.rint(y).astype(np.intp) * w + np.rint(x).astype(np.intp)
    return [idx[..., t] for t in range(idx.shape[-1])], [wt[..., t] for t in range(wt.shape[-1])]


def _cube_format(cross: bool, **record) -> PanoramaFormat:
    def on(f):
        return lambda *args: f(cross, *args)
    return PanoramaFormat(to_direction=on(_pixel_to_direction), from_direction=on(_direction_to_pixel),
                          jacobian=on(_pixel_jacobian), solid_angles=on(_solid_angles), taps=on(_taps),
                          sphere_pixels=lambda n: 6 * n * n, **record)


CUBE = _cube_format(False, name="cube", conventions=CUBE_CONVENTIONS, label="cube", exr_envmap="cube", layout=Layout(
    fits=lambda h, w: h == 6 * w, side=lambda h, w: w, size=lambda n: (6 * n, n),
    problem="an OpenEXR cube map is 6 faces stacked vertically (H = 6·W), got {w}×{h} (W×H)"))
CROSS = _cube_format(True, name="cross", implied=("texel",), aliases=("vcross", "cubecross", "cube_cross"),
                     layout=Layout(fits=lambda h, w: not (w % 3 or h % 4 or w // 3 != h // 4),
                                   side=lambda h, w: w // 3, size=lambda n: (4 * n, 3 * n),
                                   problem="a vertical cube cross is 3N×4N (W×H), got {w}×{h}"))
