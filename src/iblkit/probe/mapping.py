"""Every panoramic format behind one vectorised interface.

All directions are unit vectors in the mirror-ball frame of
docs/conventions.md (right-handed, +Y up, the ball photographed along −Z
from +Z). Pixel coordinates are continuous: ``x`` = column, ``y`` = row from
the top, pixel (row i, column j) has its centre at (x, y) = (j, i) and covers
[j − ½, j + ½] × [i − ½, i + ½].

Formats (``FORMATS``) and conventions (docs/conventions.md gives each formula):

* ``mirrorball`` — eq. 6.1–6.3 of the chapter (:mod:`iblkit.probe.mirrorball`),
* ``angular`` — HDRShop light probe / angular map (:mod:`iblkit.probe.angular`),
* ``latlong`` — equirectangular, conventions ``iblkit`` (ours), ``blender``
  (Cycles), ``mitsuba`` (Mitsuba 3 ``envmap``), ``openexr`` (ImfEnvmap.h
  LatLong) and ``pbrt`` (pbrt-v4's equal-area octahedral square, which is the
  ``octahedral`` format),
* ``cross`` — vertical cube cross (HDRShop),
* ``cube`` — OpenEXR ``envmap=cube`` (six faces stacked vertically), conventions
  ``openexr`` (ImfEnvmap exactly) and ``texel``,
* ``octahedral`` — pbrt-v4 equal-area square (:mod:`iblkit.probe.octahedral`).
"""
from __future__ import annotations

import difflib
from typing import NamedTuple

import numpy as np

from iblkit.errors import IblkitError
from iblkit.probe.rotation import as_rotation, rotation_matrix  # noqa: F401  (one rotation type)
from iblkit.probe import angular as _ang
from iblkit.probe import cube as _cube
from iblkit.probe import octahedral as _oct
from iblkit.probe.latlong import latlong_st
from iblkit.probe.mirrorball import mirrorball_direction, mirrorball_solid_angles, mirrorball_uv

FORMATS = ("mirrorball", "angular", "latlong", "cross", "cube", "octahedral")
LATLONG_CONVENTIONS = ("iblkit", "blender", "mitsuba", "openexr", "pbrt")
CUBE_CONVENTIONS = _cube.CUBE_CONVENTIONS
CONVENTIONS = {"latlong": LATLONG_CONVENTIONS, "cube": CUBE_CONVENTIONS}

_ALIASES = {"mirror_ball": "mirrorball", "mirror-ball": "mirrorball", "ball": "mirrorball",
            "sphere": "mirrorball", "probe": "angular", "lightprobe": "angular", "light_probe": "angular",
            "angmap": "angular", "angular_map": "angular", "equirect": "latlong",
            "equirectangular": "latlong", "lat-long": "latlong", "lat_long": "latlong",
            "longlat": "latlong", "vcross": "cross", "cubecross": "cross", "cube_cross": "cross",
            "equal_area": "octahedral", "equalarea": "octahedral", "octahedral_equal_area": "octahedral"}

# lat-long conventions as affine maps onto iblkit's (s, t):
#   s_iblkit = (x + a) / (W - dw) + c,   t = (y + b) / (H - dh)
_LL = {"iblkit": (0.5, 0, 0.0, 0.5, 0), "blender": (0.5, 0, 0.25, 0.5, 0),
       "mitsuba": (0.5, 0, 0.5, 0.0, 1), "openexr": (0.0, 1, 0.5, 0.0, 1)}


class Mapping(NamedTuple):
    """A format and its convention (``None`` where the format has only one)."""
    fmt: str
    convention: str | None


def _unknown(kind: str, name, choices) -> IblkitError:
    close = difflib.get_close_matches(str(name), list(choices), n=1)
    hint = (f"did you mean '{close[0]}'? " if close else "") + "choose one of: " + ", ".join(choices)
    return IblkitError(f"unknown {kind} '{name}'", hint=hint)


def resolve(fmt: str, convention: str | None = None) -> Mapping:
    """Normalise a format name (aliases accepted) and its convention; raises IblkitError.

    ``latlong`` defaults to convention ``iblkit``, ``cube`` to ``openexr``;
    ``latlong`` + ``pbrt`` is the ``octahedral`` format; convention ``iblkit``
    on any other format means its default. A lat-long convention
    name given as the format (``"blender"``) means that lat-long.
    """
    if not isinstance(fmt, str):
        raise IblkitError(f"format must be a name, got {fmt!r}", hint="choose one of: " + ", ".join(FORMATS))
    f = fmt.strip().lower()
    f = _ALIASES.get(f, f)
    if f in LATLONG_CONVENTIONS and f not in FORMATS:
        if convention not in (None, f):
            raise IblkitError(f"format '{fmt}' is the lat-long convention '{f}' but convention '{convention}' was given")
        f, convention = "latlong", f
    if f not in FORMATS:
        raise _unknown("panorama format", fmt, FORMATS)
    c = None if convention is None else str(convention).strip().lower()
    if c == "iblkit" and f != "latlong":
        c = None  # "iblkit's frame": every other format has one definition (or a default) in it
    if f == "latlong":
        c = c or "iblkit"
        if c not in LATLONG_CONVENTIONS:
            raise _unknown("lat-long convention", convention, LATLONG_CONVENTIONS)
        if c == "pbrt":
            return Mapping("octahedral", None)
        return Mapping("latlong", c)
    if f == "cube":
        c = c or "openexr"
        if c not in CUBE_CONVENTIONS:
            raise _unknown("cube convention", convention, CUBE_CONVENTIONS)
        return Mapping("cube", c)
    if f == "octahedral" and c in (None, "pbrt"):
        return Mapping("octahedral", None)
    if f == "cross" and c in (None, "texel"):
        return Mapping("cross", None)
    if c not in (None,):
        raise IblkitError(f"format '{f}' has no conventions, got '{convention}'",
                          hint="leave the convention out (only latlong and cube have conventions)")
    return Mapping(f, None)


def parse_mapping(name: str) -> Mapping:
    """A scene file's ``environment.mapping`` (``"blender"``, ``"latlong"``, ``"mirrorball"``,
    ``"cube:texel"``, ``"latlong:mitsuba"`` …) → :class:`Mapping`."""
    if not isinstance(name, str):
        raise IblkitError(f"mapping must be a string, got {name!r}")
    fmt, _, conv = name.partition(":")
    return resolve(fmt, conv or None)


def check_shape(fmt: str, h: int, w: int, convention: str | None = None) -> int:
    """Raise IblkitError unless an H×W image can hold *fmt*; returns its side/face size N."""
    fmt, conv = resolve(fmt, convention)
    h, w = int(h), int(w)
    if h < 2 or w < 2:
        raise IblkitError(f"a {fmt} image must be at least 2×2 pixels, got {w}×{h} (W×H)")
    if fmt == "latlong":
        if w != 2 * h:
            raise IblkitError(f"a lat-long image must be twice as wide as high, got {w}×{h} (W×H)",
                              hint="check --from / the format, or resample it to 2:1 first")
        return h
    if fmt in ("mirrorball", "angular", "octahedral"):
        if w != h:
            raise IblkitError(f"a {fmt} image must be square, got {w}×{h} (W×H)",
                              hint="crop the ball first (iblkit convert --crop-ball) or check the format")
        return h
    if fmt == "cube":
        if h != 6 * w:
            raise IblkitError(f"an OpenEXR cube map is 6 faces stacked vertically (H = 6·W), got {w}×{h} (W×H)")
        return w
    if fmt == "cross":
        if w % 3 or h % 4 or w // 3 != h // 4:
            raise IblkitError(f"a vertical cube cross is 3N×4N (W×H), got {w}×{h}")
        return w // 3
    raise _unknown("panorama format", fmt, FORMATS)  # pragma: no cover


# --------------------------------------------------------------------------- pixel ↔ direction

def _ball_uv(x, y, n):
    return (np.asarray(x, np.float64) + 0.5) * (2.0 / n) - 1.0, 1.0 - (np.asarray(y, np.float64) + 0.5) * (2.0 / n)


def _cross_lookup(n):
    grid = -np.ones((4, 3), dtype=np.int64)
    rot = np.zeros((4, 3), dtype=bool)
    for f, (r, c, rotated) in _cube.CROSS_LAYOUT.items():
        grid[r, c] = f
        rot[r, c] = rotated
    return grid, rot


def _cube_local(fmt, x, y, n):
    """Image coordinates → (face, l_x, l_y) in canonical face coordinates, valid mask."""
    x = np.asarray(x, np.float64)
    y = np.asarray(y, np.float64)
    if fmt == "cube":
        face = np.clip(np.floor((y + 0.5) / n), 0, 5).astype(np.int64)
        return face, x, y - face * n, np.ones(np.broadcast(x, y).shape, bool)
    grid, rot = _cross_lookup(n)
    col = np.floor((x + 0.5) / n).astype(np.int64)
    row = np.floor((y + 0.5) / n).astype(np.int64)
    inside = (col >= 0) & (col < 3) & (row >= 0) & (row < 4)
    cc, rr = np.clip(col, 0, 2), np.clip(row, 0, 3)
    face = np.where(inside, grid[rr, cc], -1)
    lx, ly = x - cc * n, y - rr * n
    r = rot[rr, cc]
    lx, ly = np.where(r, (n - 1) - lx, lx), np.where(r, (n - 1) - ly, ly)
    return face, lx, ly, face >= 0


def _cube_image_xy(fmt, face, lx, ly, n):
    """Canonical face coordinates → image coordinates (x, y)."""
    face = np.asarray(face)
    if fmt == "cube":
        return np.asarray(lx, np.float64), face * n + np.asarray(ly, np.float64)
    rows = np.array([_cube.CROSS_LAYOUT[f][0] for f in range(6)])
    cols = np.array([_cube.CROSS_LAYOUT[f][1] for f in range(6)])
    rot = np.array([_cube.CROSS_LAYOUT[f][2] for f in range(6)])
    r = rot[face]
    lx = np.where(r, (n - 1) - lx, lx)
    ly = np.where(r, (n - 1) - ly, ly)
    return cols[face] * n + lx, rows[face] * n + ly


def _cube_conv(fmt, conv):
    return conv if fmt == "cube" else "texel"


def pixel_to_direction(fmt: str, x, y, h: int, w: int, convention: str | None = None):
    """Continuous pixel coordinates (x = column, y = row) → (unit directions (…, 3), valid (…)).

    ``valid`` is False where the point holds no direction (outside the ball's
    disk, the empty cells of a cross); such points get the unit vector −Z.
    """
    fmt, conv = resolve(fmt, convention)
    n = check_shape(fmt, h, w, conv)
    x = np.asarray(x, np.float64)
    y = np.asarray(y, np.float64)
    x, y = np.broadcast_arrays(x, y)
    if fmt == "latlong":
        a, dw, c, b, dh = _LL[conv]
        s = (x + a) / (w - dw) + c
        t = (y + b) / (h - dh)
        theta = np.pi * t
        phi = 2.0 * np.pi * (s - 0.5)
        st = np.sin(theta)
        d = np.stack([st * np.sin(phi), np.cos(theta), -st * np.cos(phi)], axis=-1)
        return d, np.ones(x.shape, bool)
    if fmt in ("mirrorball", "angular"):
        u, v = _ball_uv(x, y, n)
        valid = u * u + v * v < 1.0
        uu, vv = np.where(valid, u, 0.0), np.where(valid, v, 0.0)
        d = mirrorball_direction(uu, vv) if fmt == "mirrorball" else _ang.angular_direction(uu, vv)
        d[~valid] = (0.0, 0.0, -1.0)
        return d, valid
    if fmt == "octahedral":
        px = np.clip((x + 0.5) / n, 0.0, 1.0)
        py = np.clip((y + 0.5) / n, 0.0, 1.0)
        return _oct.pbrt_to_iblkit(_oct.equal_area_square_to_sphere(px, py)), np.ones(x.shape, bool)
    cc = _cube_conv(fmt, conv)
    face, lx, ly, valid = _cube_local(fmt, x, y, n)
    a = _cube.face_plane_coord(lx, n, cc)
    b = _cube.face_plane_coord(ly, n, cc)
    d = _cube.cube_face_direction(np.where(valid, face, 5), np.where(valid, a, 0.0), np.where(valid, b, 0.0))
    return d, valid


def direction_to_pixel(fmt: str, d, h: int, w: int, convention: str | None = None):
    """Directions (…, 3) (need not be unit) → continuous pixel coordinates (x = column, y = row), each (…).

    Inverse of :func:`pixel_to_direction`; lat-long columns are wrapped into
    [−½, W − ½) (``openexr``: [0, W − 1)).
    """
    fmt, conv = resolve(fmt, convention)
    n = check_shape(fmt, h, w, conv)
    d = _unit(d)
    if fmt == "latlong":
        a, dw, c, b, dh = _LL[conv]
        s, t = latlong_st(d)
        x = np.mod(s - c, 1.0) * (w - dw) - a
        if conv != "openexr":
            x = np.where(x >= w - 0.5, x - w, x)
        return x, t * (h - dh) - b
    if fmt in ("mirrorball", "angular"):
        u, v = mirrorball_uv(d) if fmt == "mirrorball" else _ang.angular_uv(d)
        return (u + 1.0) * (n / 2.0) - 0.5, (1.0 - v) * (n / 2.0) - 0.5
    if fmt == "octahedral":
        px, py = _oct.equal_area_sphere_to_square(_oct.iblkit_to_pbrt(d))
        return px * n - 0.5, py * n - 0.5
    cc = _cube_conv(fmt, conv)
    face, a, b = _cube.cube_face_coords(d)
    lx = _cube.face_texel_coord(a, n, cc)
    ly = _cube.face_texel_coord(b, n, cc)
    return _cube_image_xy(fmt, face, lx, ly, n)


def directions(fmt: str, h: int, w: int, convention: str | None = None):
    """Directions of all pixel centres: ((H, W, 3) unit vectors, (H, W) valid mask)."""
    yy, xx = np.meshgrid(np.arange(h, dtype=np.float64), np.arange(w, dtype=np.float64), indexing="ij")
    return pixel_to_direction(fmt, xx, yy, h, w, convention)


def _unit(d):
    d = np.asarray(d, dtype=np.float64)
    if d.shape[-1:] != (3,):
        raise IblkitError(f"directions must have shape (…, 3), got {d.shape}")
    nrm = np.linalg.norm(d, axis=-1, keepdims=True)
    if not np.all(np.isfinite(nrm)) or np.any(nrm == 0):
        raise IblkitError("directions contain NaN, Inf or zero vectors",
                          hint="pass finite, non-zero direction vectors")
    return d / nrm


# --------------------------------------------------------------------------- solid angles

def pixel_jacobian(fmt: str, x, y, h: int, w: int, convention: str | None = None):
    """dΩ per unit pixel area (sr / pixel²) at continuous pixel coordinates, (…).

    Zero outside the format's domain (outside the disk, the empty cross cells,
    past the clipped edges of the ``openexr`` lat-long and cube grids), so
    ∫ J dx dy over the image is exactly 4π.
    """
    fmt, conv = resolve(fmt, convention)
    n = check_shape(fmt, h, w, conv)
    x = np.asarray(x, np.float64)
    y = np.asarray(y, np.float64)
    x, y = np.broadcast_arrays(x, y)
    if fmt == "latlong":
        a, dw, c, b, dh = _LL[conv]
        t = (y + b) / (h - dh)
        j = np.sin(np.pi * t) * (np.pi / (h - dh)) * (2.0 * np.pi / (w - dw))
        inside = (t >= 0.0) & (t <= 1.0)
        if conv == "openexr":
            inside &= (x >= 0.0) & (x <= w - 1)
        return np.where(inside, j, 0.0)
    if fmt == "mirrorball":
        u, v = _ball_uv(x, y, n)
        return np.where(u * u + v * v <= 1.0, 16.0 / (n * n), 0.0)
    if fmt == "angular":
        u, v = _ball_uv(x, y, n)
        return _ang.angular_jacobian(u, v) * (4.0 / (n * n))
    if fmt == "octahedral":
        inside = (x >= -0.5) & (x <= n - 0.5) & (y >= -0.5) & (y <= n - 0.5)
        return np.where(inside, 4.0 * np.pi / (n * n), 0.0)
    cc = _cube_conv(fmt, conv)
    face, lx, ly, valid = _cube_local(fmt, x, y, n)
    a = _cube.face_plane_coord(lx, n, cc)
    b = _cube.face_plane_coord(ly, n, cc)
    scale = (2.0 / (n - 1)) ** 2 if cc == "openexr" else (2.0 / n) ** 2
    inside = valid & (np.abs(a) <= 1.0) & (np.abs(b) <= 1.0)
    return np.where(inside, scale / (1.0 + a * a + b * b) ** 1.5, 0.0)


def _disk_solid_angles(fmt, n):
    """Angular map: per-pixel ∫ J over the pixel ∩ disk (Gauss 4×4; rim pixels 16×16 midpoint)."""
    g, gw = np.polynomial.legendre.leggauss(4)
    g, gw = g / 2.0, gw / 2.0
    c = np.arange(n, dtype=np.float64)
    out = np.zeros((n, n))
    for oy, wy in zip(g, gw):
        for ox, wx in zip(g, gw):
            out += wy * wx * pixel_jacobian(fmt, c[None, :] + ox, c[:, None] + oy, n, n)
    # pixels the rim crosses: the indicator is discontinuous there, so integrate finely
    u, v = _ball_uv(c[None, :], c[:, None], n)
    rim = np.abs(np.hypot(u, v) - 1.0) < 1.5 * np.sqrt(2.0) / n
    ii, jj = np.nonzero(rim)
    k = 16
    o = (np.arange(k) + 0.5) / k - 0.5
    ox, oy = np.meshgrid(o, o)
    jac = pixel_jacobian(fmt, jj[:, None] + ox.ravel()[None, :], ii[:, None] + oy.ravel()[None, :], n, n)
    out[ii, jj] = jac.mean(axis=1)
    return out


def solid_angles(fmt: str, h: int, w: int, convention: str | None = None) -> np.ndarray:
    """Solid angle (sr) of every pixel, (H, W); sums to 4π.

    Exact (closed form) for lat-long (Δφ (cos θ₀ − cos θ₁)), cube and cross
    (planar-rectangle formula), octahedral (4π/N²) and mirror ball (4 × the
    exact area of pixel ∩ disk); the angular map integrates its exact Jacobian
    over each pixel (Gauss 4×4, rim pixels 16×16; error < 1e-6 of the total).
    """
    fmt, conv = resolve(fmt, convention)
    n = check_shape(fmt, h, w, conv)
    if fmt == "latlong":
        a, dw, c, b, dh = _LL[conv]
        i = np.arange(h, dtype=np.float64)
        t0 = np.clip((i - 0.5 + b) / (h - dh), 0.0, 1.0)
        t1 = np.clip((i + 0.5 + b) / (h - dh), 0.0, 1.0)
        band = np.cos(np.pi * t0) - np.cos(np.pi * t1)
        j = np.arange(w, dtype=np.float64)
        if conv == "openexr":
            width = np.clip(j + 0.5, 0, w - 1) - np.clip(j - 0.5, 0, w - 1)
        else:
            width = np.ones(w)
        return band[:, None] * (width * (2.0 * np.pi / (w - dw)))[None, :]
    if fmt == "mirrorball":
        return mirrorball_solid_angles(n)
    if fmt == "angular":
        return _disk_solid_angles(fmt, n)
    if fmt == "octahedral":
        return np.full((h, w), 4.0 * np.pi / (n * n))
    cc = _cube_conv(fmt, conv)
    face_sa = _cube.face_solid_angles(n, cc)
    out = np.zeros((h, w))
    ly, lx = np.meshgrid(np.arange(n, dtype=np.float64), np.arange(n, dtype=np.float64), indexing="ij")
    for f in range(6):
        x, y = _cube_image_xy(fmt, np.full(lx.shape, f), lx, ly, n)
        out[np.rint(y).astype(int), np.rint(x).astype(int)] = face_sa
    return out


# --------------------------------------------------------------------------- lookup

def _check_image(image, what="image"):
    img = np.asarray(image)
    if img.ndim == 2:
        img = img[:, :, None]
    if img.ndim != 3:
        raise IblkitError(f"{what} must be (H, W) or (H, W, C), got shape {img.shape}")
    if not np.issubdtype(img.dtype, np.number):
        raise IblkitError(f"{what} must be numeric, got dtype {img.dtype}")
    if not np.all(np.isfinite(img)):
        bad = int((~np.isfinite(img)).any(axis=-1).sum())
        raise IblkitError(f"{what} contains NaN or Inf values in {bad} pixels",
                          hint="fix or mask those pixels first (e.g. assemble with a never-recorded mask)")
    return img


def _axis_taps(c, filt):
    """1-D taps along one axis: (integer index arrays, weight arrays)."""
    if filt == "nearest":
        return [np.floor(c + 0.5).astype(np.intp)], [None]
    c0 = np.floor(c)
    f = c - c0
    i0 = c0.astype(np.intp)
    return [i0, i0 + 1], [1.0 - f, f]


def _grid_taps(fmt, conv, x, y, h, w, n, filt):
    """Flat pixel indices and weights, lists of T arrays (…), for a lookup at (x, y)."""
    xs, wx = _axis_taps(x, filt)
    ys, wy = _axis_taps(y, filt)
    if fmt == "latlong":
        # separable: wrap (or clamp, openexr) in longitude, clamp at the poles
        xs = [np.clip(i, 0, w - 1) if conv == "openexr" else np.mod(i, w) for i in xs]
        ys = [np.clip(i, 0, h - 1) * w for i in ys]
        idx = [yi + xi for yi in ys for xi in xs]
        wts = [_mul(a, b) for a in wy for b in wx]
        return idx, wts
    idx, wts = [], []
    for iy, ay in zip(ys, wy):
        for ix, ax in zip(xs, wx):
            wt = _mul(ay, ax)
            if fmt == "octahedral":
                # the octahedral fold: across a square edge the map continues mirrored
                side = (ix < 0) | (ix >= n)
                ix = np.where(ix < 0, -1 - ix, np.where(ix >= n, 2 * n - 1 - ix, ix))
                iy = np.where(side, n - 1 - iy, iy)
                tb = (iy < 0) | (iy >= n)
                iy = np.where(iy < 0, -1 - iy, np.where(iy >= n, 2 * n - 1 - iy, iy))
                ix = np.where(tb, n - 1 - ix, ix)
                ix, iy = np.clip(ix, 0, n - 1), np.clip(iy, 0, n - 1)
            else:
                ix, iy = np.clip(ix, 0, n - 1), np.clip(iy, 0, n - 1)
            idx.append(iy * w + ix)
            wts.append(wt)
    if fmt in ("mirrorball", "angular") and filt != "nearest":
        # only texels whose centre is on the ball carry data: renormalise over those
        ok = [_ball_ok(n).ravel()[i] for i in idx]
        tot = sum(wt * o for wt, o in zip(wts, ok))
        good = tot > 0
        inv = np.where(good, 1.0 / np.where(good, tot, 1.0), 1.0)
        wts = [np.where(good, wt * o * inv, wt) for wt, o in zip(wts, ok)]
    return idx, wts


def _mul(a, b):
    if a is None:
        return b
    if b is None:
        return a
    return a * b


_BALL_CACHE: dict = {}


def _ball_ok(n):
    """(n, n) bool: texel centre inside the unit disk (cached)."""
    m = _BALL_CACHE.get(n)
    if m is None:
        c = (np.arange(n) + 0.5) * (2.0 / n) - 1.0
        m = (c[None, :] ** 2 + c[:, None] ** 2) < 1.0
        if len(_BALL_CACHE) > 16:
            _BALL_CACHE.clear()
        _BALL_CACHE[n] = m
    return m


def _cube_taps(fmt, conv, d, n, w, filt):
    cc = _cube_conv(fmt, conv)
    face, a, b = _cube.cube_face_coords(d)
    lx = _cube.face_texel_coord(a, n, cc)
    ly = _cube.face_texel_coord(b, n, cc)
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
        # a tap past the face edge: continue the face plane, find the texel of the
        # face that direction lands on (seamless bilinear across cube edges)
        dd = _cube.cube_face_direction(face[out], _cube.face_plane_coord(ix[out], n, cc),
                                       _cube.face_plane_coord(iy[out], n, cc))
        f2, a2, b2 = _cube.cube_face_coords(dd)
        face = face.copy()
        ix, iy = ix.copy(), iy.copy()
        face[out] = f2
        ix[out] = np.floor(_cube.face_texel_coord(a2, n, cc) + 0.5)
        iy[out] = np.floor(_cube.face_texel_coord(b2, n, cc) + 0.5)
    ix = np.clip(ix, 0, n - 1)
    iy = np.clip(iy, 0, n - 1)
    x, y = _cube_image_xy(fmt, face, ix, iy, n)
    idx = np.rint(y).astype(np.intp) * w + np.rint(x).astype(np.intp)
    return [idx[..., t] for t in range(idx.shape[-1])], [wt[..., t] for t in range(wt.shape[-1])]


def sample(image, fmt: str, d, convention: str | None = None, filter: str = "bilinear") -> np.ndarray:
    """Radiance of *image* (H, W[, C]) in *fmt* looked up in directions *d* (…, 3) → (…, C).

    ``filter="bilinear"`` interpolates the four nearest texel centres (lat-long
    wraps in longitude and clamps at the poles; cube and cross continue across
    face seams; the octahedral map folds across its edges; the mirror ball and
    angular map use only texels on the ball); ``"nearest"`` takes the texel
    containing the point.
    """
    if filter not in ("bilinear", "nearest"):
        raise _unknown("filter", filter, ("bilinear", "nearest"))
    fmt, conv = resolve(fmt, convention)
    img = _check_image(image).astype(np.float64, copy=False)
    check_shape(fmt, img.shape[0], img.shape[1], conv)
    return _lookup(img, fmt, conv, _unit(d), filter)


def _lookup(img, fmt, conv, d, filt):
    """:func:`sample` without the checks: img (H, W, C) finite, d (…, 3) unit."""
    h, w, ch = img.shape
    n = {"cube": w, "cross": w // 3}.get(fmt, h)
    if fmt in ("cube", "cross"):
        idx, wts = _cube_taps(fmt, conv, d, n, w, filt)
    else:
        x, y = direction_to_pixel(fmt, d, h, w, conv)
        idx, wts = _grid_taps(fmt, conv, x, y, h, w, n, filt)
    flat = img.reshape(h * w, ch)
    out = None
    for i, wt in zip(idx, wts):
        v = np.take(flat, i, axis=0)
        if wt is not None:
            v *= wt[..., None]
        out = v if out is None else out + v
    return out


# --------------------------------------------------------------------------- integrals and resampling

def integrate(image, fmt: str, convention: str | None = None) -> np.ndarray:
    """Solid-angle-weighted integral ∫ L dΩ ≈ Σ L_ij Ω_ij over the sphere, (C,) (W·sr per m² · … units)."""
    fmt, conv = resolve(fmt, convention)
    img = _check_image(image)
    om = solid_angles(fmt, img.shape[0], img.shape[1], conv)
    return np.einsum("ij,ijc->c", om, img.astype(np.float64))


def _valid_pixels(fmt, n):
    return {"latlong": 2 * n * n, "mirrorball": np.pi / 4 * n * n, "angular": np.pi / 4 * n * n,
            "octahedral": n * n, "cube": 6 * n * n, "cross": 6 * n * n}[fmt]


def default_size(src_fmt: str, src_shape, dst_fmt: str, src_convention=None, dst_convention=None):
    """Output (H, W) with about as many pixels on the sphere as the source has."""
    sf, sc = resolve(src_fmt, src_convention)
    df, dc = resolve(dst_fmt, dst_convention)
    n_src = _valid_pixels(sf, check_shape(sf, src_shape[0], src_shape[1], sc))
    return size_for(df, max(2, int(round(np.sqrt(n_src / _valid_pixels(df, 1))))), dc)


def size_for(fmt: str, n: int, convention: str | None = None):
    """(H, W) of a *fmt* image whose natural size parameter is n (lat-long height, ball side, cube face)."""
    fmt, _ = resolve(fmt, convention)
    n = int(n)
    return {"latlong": (n, 2 * n), "cube": (6 * n, n), "cross": (4 * n, 3 * n)}.get(fmt, (n, n))


#: limits of :func:`resample`: k × k sub-samples per pixel (the automatic k is ≤ 16), output samples (4 GiB float32)
MAX_SUPERSAMPLE = 64
MAX_OUTPUT_SAMPLES = 1 << 30


def resample(image, src_fmt: str, dst_fmt: str, size=None, rotation=None, *,
             src_convention: str | None = None, dst_convention: str | None = None,
             supersample: int | None = None, filter: str = "bilinear", max_samples: int = 1 << 19):
    """Convert *image* from one panorama format to another, preserving power.

    Each output pixel is the solid-angle-weighted mean of k × k stratified
    sub-samples over its area (weights = the exact Jacobian dΩ/dpixel at each
    sub-sample), each looked up in the source with *filter*. ``supersample``
    None picks k = clip(⌈2·√(n_src/n_dst)⌉, 2, 16) so that sub-samples are
    finer than the source texels (area-weighted downsampling, antialiased
    upsampling).

    size : None (about as many pixels as the source), an int (lat-long height,
        ball/square side, cube face) or (H, W).
    rotation : None, 3×3 matrix or (yaw, pitch, roll) degrees (:func:`rotation_matrix`):
        out(R d) = in(d).
    Returns float32 (H, W, C); pixels without a direction (outside the ball,
    empty cross cells) are 0.
    """
    sf, sc = resolve(src_fmt, src_convention)
    df, dc = resolve(dst_fmt, dst_convention)
    img = _check_image(image)
    sh, sw = img.shape[:2]
    ns = check_shape(sf, sh, sw, sc)
    if size is None:
        h, w = default_size(sf, (sh, sw), df, sc, dc)
    elif np.ndim(size) == 0:
        h, w = size_for(df, size, dc)
    else:
        h, w = (int(v) for v in size)
    nd = check_shape(df, h, w, dc)
    if h * w * img.shape[2] > MAX_OUTPUT_SAMPLES:
        raise IblkitError(f"an output of {w}×{h} pixels is too large ({h * w * img.shape[2] * 4 / 2 ** 30:.1f} GiB "
                          f"as float32; at most {MAX_OUTPUT_SAMPLES // 3:,} RGB pixels)", hint="ask for a smaller --size")
    if filter not in ("bilinear", "nearest"):
        raise _unknown("filter", filter, ("bilinear", "nearest"))
    rot = as_rotation(rotation)
    if supersample is None:
        ratio = np.sqrt(_valid_pixels(sf, ns) / _valid_pixels(df, nd))
        k = int(np.clip(np.ceil(2.0 * ratio), 2, 16))
    else:
        k = int(supersample)
        if not 1 <= k <= MAX_SUPERSAMPLE:
            raise IblkitError(f"supersample must be between 1 and {MAX_SUPERSAMPLE}, got {supersample}",
                              hint="k × k sub-samples per output pixel; the automatic choice is 2 … 16")
    off = (np.arange(k) + 0.5) / k - 0.5
    out = np.zeros((h, w, img.shape[2]), dtype=np.float32)
    rows_per = max(1, int(max_samples // (w * k * k)))
    cols = np.arange(w, dtype=np.float64)
    src = img.astype(np.float64) if img.dtype != np.float64 else img
    for r0 in range(0, h, rows_per):
        rows = np.arange(r0, min(h, r0 + rows_per), dtype=np.float64)
        yy = rows[:, None, None, None] + off[None, None, :, None]
        xx = cols[None, :, None, None] + off[None, None, None, :]
        yy, xx = np.broadcast_arrays(yy, xx)
        d, valid = pixel_to_direction(df, xx, yy, h, w, dc)
        jac = pixel_jacobian(df, xx, yy, h, w, dc)
        ds = d @ rot  # R^T d for row vectors: the source direction
        val = _lookup(src, sf, sc, ds, filter)
        num = np.einsum("rwab,rwabc->rwc", jac, val)
        den = jac.sum(axis=(2, 3))
        # where every sub-sample has J = 0 but a direction (a pole texel's centre with k = 1),
        # the plain mean of the valid sub-samples
        cnt = valid.sum(axis=(2, 3))
        plain = np.einsum("rwab,rwabc->rwc", valid.astype(np.float64), val) / np.maximum(cnt, 1)[..., None]
        out[r0:r0 + len(rows)] = np.where(den[..., None] > 0, num / np.where(den > 0, den, 1.0)[..., None],
                                          np.where(cnt[..., None] > 0, plain, 0.0))
    return out


# --------------------------------------------------------------------------- format detection

def detect_format(image, metadata: dict | None = None) -> Mapping:
    """Guess (format, convention) of a panorama from its metadata and aspect ratio.

    *image* is an array (H, W[, C]), an :class:`iblkit.io.Image` or a shape.
    Order: iblkit's own ``iblkit:format`` / ``iblkit:convention`` attributes,
    then OpenEXR's ``envmap`` (``latlong`` → ImfEnvmap's ``openexr``
    convention, ``cube`` → ``cube``), then the aspect ratio: 2:1 lat-long
    (``iblkit``), 1:6 cube, 3:4 cross, 1:1 mirror ball (an angular map has the
    same shape: say ``--from angular``). Raises IblkitError otherwise.
    """
    meta = dict(getattr(image, "metadata", None) or {})
    meta.update(metadata or {})
    if hasattr(image, "pixels"):
        shape = image.pixels.shape
    elif isinstance(image, tuple):
        shape = image
    else:
        shape = np.shape(image)
    h, w = int(shape[0]), int(shape[1])
    fmt = meta.get("iblkit:format")
    if fmt:
        m = resolve(str(fmt), meta.get("iblkit:convention") or None)
        check_shape(m.fmt, h, w, m.convention)
        return m
    env = getattr(image, "envmap", None) or meta.get("envmap")
    if env is None:  # OpenImageIO reports OpenEXR's envmap as textureformat
        tf = str(meta.get("textureformat", "")).lower()
        env = "latlong" if tf.startswith("latlong") else "cube" if tf.startswith("cubeface") else None
    if env is not None:
        env = {0: "latlong", 1: "cube"}.get(env, env) if isinstance(env, int) else str(env).lower()
        if env in ("latlong", "cube"):
            m = resolve(env, "openexr")
            check_shape(m.fmt, h, w, m.convention)
            return m
    if w == 2 * h:
        return Mapping("latlong", "iblkit")
    if h == 6 * w:
        return Mapping("cube", "openexr")
    if 3 * h == 4 * w and w % 3 == 0:
        return Mapping("cross", None)
    if w == h:
        return Mapping("mirrorball", None)
    raise IblkitError(f"cannot tell the panorama format of a {w}×{h} (W×H) image",
                      hint="lat-long is 2:1, cube 1:6, cross 3:4, mirror ball / angular map square; "
                           "give the format explicitly (--from)")


def envmap_metadata(fmt: str, convention: str | None = None) -> dict:
    """OpenEXR attributes to write with a *fmt* image.

    ``iblkit:format`` / ``iblkit:convention`` always (so the exact convention
    survives a round trip), and OpenEXR's own ``envmap`` (``latlong`` /
    ``cube``) where the pixels follow ImfEnvmap.h (convention ``openexr``):
    a reader that knows only ``envmap`` would misplace an ``iblkit`` or
    ``blender`` lat-long by 180° or 90°, so such files carry no ``envmap``.
    """
    fmt, conv = resolve(fmt, convention)
    meta = {"iblkit:format": fmt, "iblkit:convention": conv or ""}
    if fmt in ("latlong", "cube") and conv == "openexr":
        meta["envmap"] = fmt
    return meta
