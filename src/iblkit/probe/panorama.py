"""What a panorama format is: the record each format module fills in, and the tap helpers they share.

A format (docs/conventions.md) is a way of storing the sphere of directions
in an H×W image. Each format module (:mod:`~iblkit.probe.mirrorball`,
:mod:`~iblkit.probe.angular`, :mod:`~iblkit.probe.latlong`,
:mod:`~iblkit.probe.cube`, :mod:`~iblkit.probe.octahedral`) owns its maps and
describes them in one :class:`PanoramaFormat`; :mod:`iblkit.probe.mapping`
keeps the table of formats and puts the generic, checked interface on top.
A new format is one module and one entry in that table.

The per-format functions receive checked input: *h*, *w* the image size, *n*
its size parameter (``layout.side``), *conv* a convention of the format (or
``None``), pixel coordinates as broadcast float64 arrays (x = column, y = row,
pixel centres at integers) and directions as unit vectors (…, 3).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np


@dataclass(frozen=True)
class Layout:
    """How an H×W image holds a format of size parameter N (ball side, lat-long height, cube face)."""
    fits: Callable[[int, int], bool]  # (h, w) → can the image hold the format?
    side: Callable[[int, int], int]  # (h, w) → N, for an image that fits
    size: Callable[[int], tuple[int, int]]  # N → (h, w)
    problem: str  # the error when it does not fit; {fmt}, {w}, {h} are filled in
    hint: str | None = None


#: a square N×N image (mirror ball, angular map, octahedral square)
SQUARE = Layout(fits=lambda h, w: w == h, side=lambda h, w: h, size=lambda n: (n, n),
                problem="a {fmt} image must be square, got {w}×{h} (W×H)",
                hint="crop the ball first (iblkit convert --crop-ball) or check the format")


@dataclass(frozen=True)
class PanoramaFormat:
    """One panorama format: its shape, its maps both ways, its Jacobian, its solid angles and its lookup taps.

    to_direction(x, y, h, w, n, conv) → (unit directions (…, 3), valid (…)); points
        holding no direction get −Z and valid False.
    from_direction(d, h, w, n, conv) → continuous pixel coordinates (x, y), each (…).
    jacobian(x, y, h, w, n, conv) → dΩ per unit pixel area (sr / pixel²), 0 outside the domain.
    solid_angles(h, w, n, conv) → solid angle (sr) of every pixel, (H, W), summing to 4π.
    taps(d, h, w, n, conv, filter) → (flat pixel indices, weights): two lists of T arrays (…)
        for a ``"bilinear"`` or ``"nearest"`` lookup (a weight None means 1).
    sphere_pixels(n) → how many pixels of a size-n image lie on the sphere.
    conventions: the named conventions, the default first; empty where the format has one definition.
    implied: convention names that mean the one definition (accepted and dropped).
    convention_formats: conventions that are another format (lat-long ``pbrt`` is ``octahedral``).
    conventions_are_names: a convention name given as the format means this format in it.
    aliases: other names of the format.
    label: the format's name in messages about its conventions.
    exr_envmap: OpenEXR's ``envmap`` value for images in convention ``openexr``, if it has one.
    """
    name: str
    layout: Layout
    to_direction: Callable
    from_direction: Callable
    jacobian: Callable
    solid_angles: Callable
    taps: Callable
    sphere_pixels: Callable[[int], float]
    conventions: tuple[str, ...] = ()
    implied: tuple[str, ...] = ()
    convention_formats: dict = field(default_factory=dict)
    conventions_are_names: bool = False
    aliases: tuple[str, ...] = ()
    label: str = ""
    exr_envmap: str | None = None


def normalised(d):
    """Directions (…, 3) scaled to unit length (a rotated lookup direction drifts off it by rounding)."""
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def axis_taps(c, filt):
    """1-D taps along one axis at continuous coordinates *c*: (integer index arrays, weight arrays)."""
    if filt == "nearest":
        return [np.floor(c + 0.5).astype(np.intp)], [None]
    c0 = np.floor(c)
    f = c - c0
    i0 = c0.astype(np.intp)
    return [i0, i0 + 1], [1.0 - f, f]


def tap_weight(a, b):
    """Product of two tap weights, None meaning 1."""
    if a is None:
        return b
    if b is None:
        return a
    return a * b


def grid_taps(x, y, w, filt, wrap):
    """Flat indices and weights of a lookup at pixel coordinates (x, y) of a W-wide image.

    *wrap(ix, iy)* → (ix, iy) moves integer taps past the image edge onto the
    texel that holds them (wrap, clamp or fold: the format decides).
    """
    xs, wx = axis_taps(x, filt)
    ys, wy = axis_taps(y, filt)
    idx, wts = [], []
    for iy, ay in zip(ys, wy):
        for ix, ax in zip(xs, wx):
            jx, jy = wrap(ix, iy)
            idx.append(jy * w + jx)
            wts.append(tap_weight(ay, ax))
    return idx, wts


def clamp_taps(n):
    """A *wrap* for :func:`grid_taps` that clamps taps to an N×N square."""
    return lambda ix, iy: (np.clip(ix, 0, n - 1), np.clip(iy, 0, n - 1))
