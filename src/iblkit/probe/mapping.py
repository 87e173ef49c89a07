"""Every panoramic format behind one vectorised interface.

All directions are unit vectors in the mirror-ball frame of
docs/conventions.md (right-handed, +Y up, the ball photographed along −Z
from +Z). Pixel coordinates are continuous: ``x`` = column, ``y`` = row from
the top, pixel (row i, column j) has its centre at (x, y) = (j, i) and covers
[j − ½, j + ½] × [i − ½, i + ½].

Formats (``FORMATS``) and conventions (docs/conventions.md gives each formula);
each format's module owns its maps and describes them in one
:class:`~iblkit.probe.panorama.PanoramaFormat` of the table ``_TABLE`` below:

* ``mirrorball`` — eq. 6.1–6.3 of the chapter (:mod:`iblkit.probe.mirrorball`),
* ``angular`` — HDRShop light probe / angular map (:mod:`iblkit.probe.angular`),
* ``latlong`` — equirectangular, conventions ``iblkit`` (ours), ``blender``
  (Cycles), ``mitsuba`` (Mitsuba 3 ``envmap``), ``openexr`` (ImfEnvmap.h
  LatLong) and ``pbrt`` (pbrt-v4's equal-area octahedral square, which is the
  ``octahedral`` format) (:mod:`iblkit.probe.latlong`),
* ``cross`` — vertical cube cross (HDRShop) (:mod:`iblkit.probe.cube`),
* ``cube`` — OpenEXR ``envmap=cube`` (six faces stacked vertically), conventions
  ``openexr`` (ImfEnvmap exactly) and ``texel`` (:mod:`iblkit.probe.cube`),
* ``octahedral`` — pbrt-v4 equal-area square (:mod:`iblkit.probe.octahedral`).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from iblkit.errors import IblkitError
from iblkit.probe.rotation import as_rotation, rotation_matrix  # noqa: F401  (one rotation type)
from iblkit.probe.angular import ANGULAR
from iblkit.probe.cube import CROSS, CUBE
from iblkit.probe.latlong import LATLONG
from iblkit.probe.mirrorball import MIRRORBALL
from iblkit.probe.octahedral import OCTAHEDRAL
from iblkit.probe.panorama import PanoramaFormat

#: the table of formats, in the order ``FORMATS`` lists them
_TABLE: dict[str, PanoramaFormat] = {f.name: f for f in (MIRRORBALL, ANGULAR, LATLONG, CROSS, CUBE, OCTAHEDRAL)}

FORMATS = tuple(_TABLE)
LATLONG_CONVENTIONS = LATLONG.conventions
CUBE_CONVENTIONS = CUBE.conventions
CONVENTIONS = {f.name: f.conventions for f in _TABLE.values() if f.conventions}

_ALIASES = {alias: f.name for f in _TABLE.values() for alias in f.aliases}
# a convention name given as the format ("blender") means that format in that convention
_CONVENTION_NAMES = {c: f.name for f in _TABLE.values() if f.conventions_are_names
                     for c in f.conventions if c not in _TABLE}
# OpenEXR's envmap attribute → the format whose ``openexr`` convention it is
_EXR_ENVMAPS = {f.exr_envmap: f.name for f in _TABLE.values() if f.exr_envmap}
# the shapes that name one format, tried in this order; an angular or octahedral map is
# square too, so a square image is taken to be a mirror ball
_GUESSED_FROM_SHAPE = ("latlong", "cube", "cross", "mirrorball")


class Mapping(NamedTuple):
    """A format and its convention (``None`` where the format has only one)."""
    fmt: str
    convention: str | None


def _unknown(kind: str, name, choices) -> IblkitError:
    from iblkit.validate import did_you_mean
    return IblkitError(f"unknown {kind} '{name}'", hint=did_you_mean(name, choices, listing="choose one of"))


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
    if f in _CONVENTION_NAMES:
        owner = _TABLE[_CONVENTION_NAMES[f]]
        if convention not in (None, f):
            raise IblkitError(f"format '{fmt}' is the {owner.label} convention '{f}' but convention "
                              f"'{convention}' was given")
        f, convention = owner.name, f
    spec = _TABLE.get(f)
    if spec is None:
        raise _unknown("panorama format", fmt, FORMATS)
    c = None if convention is None else str(convention).strip().lower()
    if c == "iblkit" and c not in spec.conventions:
        c = None  # "iblkit's frame": every other format has one definition (or a default) in it
    if spec.conventions:
        c = c or spec.conventions[0]
        if c not in spec.conventions:
            raise _unknown(f"{spec.label} convention", convention, spec.conventions)
        if c in spec.convention_formats:
            return Mapping(spec.convention_formats[c], None)
        return Mapping(spec.name, c)
    if c is not None and c not in spec.implied:
        raise IblkitError(f"format '{f}' has no conventions, got '{convention}'",
                          hint=f"leave the convention out (only {' and '.join(CONVENTIONS)} have conventions)")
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
    layout = _TABLE[fmt].layout
    if not layout.fits(h, w):
        raise IblkitError(layout.problem.format(fmt=fmt, w=w, h=h), hint=layout.hint)
    return layout.side(h, w)


def _checked(fmt, h, w, convention):
    """(the format's record, its convention, its size parameter N) of a checked H×W image."""
    fmt, conv = resolve(fmt, convention)
    return _TABLE[fmt], conv, check_shape(fmt, h, w, conv)


def _pixels(x, y):
    return np.broadcast_arrays(np.asarray(x, np.float64), np.asarray(y, np.float64))


# --------------------------------------------------------------------------- pixel ↔ direction

def pixel_to_direction(fmt: str, x, y, h: int, w: int, convention: str | None = None):
    """Continuous pixel coordinates (x = column, y = row) → (unit directions (…, 3), valid (…)).

    ``valid`` is False where the point holds no direction (outside the ball's
    disk, the empty cells of a cross); such points get the unit vector −Z.
    """
    spec, conv, n = _checked(fmt, h, w, convention)
    x, y = _pixels(x, y)
    return spec.to_direction(x, y, h, w, n, conv)


def direction_to_pixel(fmt: str, d, h: int, w: int, convention: str | None = None):
    """Directions (…, 3) (need not be unit) → continuous pixel coordinates (x = column, y = row), each (…).

    Inverse of :func:`pixel_to_direction`; lat-long columns are wrapped into
    [−½, W − ½) (``openexr``: [0, W − 1)).
    """
    spec, conv, n = _checked(fmt, h, w, convention)
    return spec.from_direction(_unit(d), h, w, n, conv)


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
    spec, conv, n = _checked(fmt, h, w, convention)
    x, y = _pixels(x, y)
    return spec.jacobian(x, y, h, w, n, conv)


def solid_angles(fmt: str, h: int, w: int, convention: str | None = None) -> np.ndarray:
    """Solid angle (sr) of every pixel, (H, W); sums to 4π.

    Exact (closed form) for lat-long (Δφ (cos θ₀ − cos θ₁)), cube and cross
    (planar-rectangle formula), octahedral (4π/N²) and mirror ball (4 × the
    exact area of pixel ∩ disk); the angular map integrates its exact Jacobian
    over each pixel (Gauss 4×4, rim pixels 16×16; error < 1e-6 of the total).
    """
    spec, conv, n = _checked(fmt, h, w, convention)
    return spec.solid_angles(h, w, n, conv)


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
    spec = _TABLE[fmt]
    idx, wts = spec.taps(d, h, w, spec.layout.side(h, w), conv, filt)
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
    return _TABLE[fmt].sphere_pixels(n)


def default_size(src_fmt: str, src_shape, dst_fmt: str, src_convention=None, dst_convention=None):
    """Output (H, W) with about as many pixels on the sphere as the source has."""
    sf, sc = resolve(src_fmt, src_convention)
    df, dc = resolve(dst_fmt, dst_convention)
    n_src = _valid_pixels(sf, check_shape(sf, src_shape[0], src_shape[1], sc))
    return size_for(df, max(2, int(round(np.sqrt(n_src / _valid_pixels(df, 1))))), dc)


def size_for(fmt: str, n: int, convention: str | None = None):
    """(H, W) of a *fmt* image whose natural size parameter is n (lat-long height, ball side, cube face)."""
    fmt, _ = resolve(fmt, convention)
    return _TABLE[fmt].layout.size(int(n))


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
        if env in _EXR_ENVMAPS:
            m = resolve(_EXR_ENVMAPS[env], "openexr")
            check_shape(m.fmt, h, w, m.convention)
            return m
    for name in _GUESSED_FROM_SHAPE:
        if _TABLE[name].layout.fits(h, w):
            return resolve(name)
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
    if _TABLE[fmt].exr_envmap and conv == "openexr":
        meta["envmap"] = _TABLE[fmt].exr_envmap
    return meta
