"""Latitude-longitude (equirectangular) mapping, iblkit's own convention.

An image W×H (normally W = 2H), pixel (column j, row i from the top) has its
centre at s = (j + ½)/W, t = (i + ½)/H. With polar angle θ = π t measured
from +Y (row 0 is the zenith) and azimuth φ = 2π(s − ½):

    d = (sin θ sin φ, cos θ, −sin θ cos φ)

so the image centre looks along −Z (where a camera of the default frame
looks), s = ¾ is +X, s = ¼ is −X and the left/right edges are +Z (towards
the mirror-ball camera). The other named lat-long conventions (Blender,
Mitsuba, OpenEXR; docs/conventions.md) are affine maps of the pixel grid onto
this one; ``pbrt`` names pbrt-v4's equal-area square, which is the
``octahedral`` format (:mod:`iblkit.probe.octahedral`).
"""
from __future__ import annotations

import numpy as np

from iblkit.probe.panorama import Layout, PanoramaFormat, grid_taps, normalised

LATLONG_CONVENTIONS = ("iblkit", "blender", "mitsuba", "openexr", "pbrt")

# lat-long conventions as affine maps onto iblkit's (s, t):
#   s_iblkit = (x + a) / (W - dw) + c,   t = (y + b) / (H - dh)
_AFFINE = {"iblkit": (0.5, 0, 0.0, 0.5, 0), "blender": (0.5, 0, 0.25, 0.5, 0),
           "mitsuba": (0.5, 0, 0.5, 0.0, 1), "openexr": (0.0, 1, 0.5, 0.0, 1)}


def latlong_direction(s, t):
    """Normalised image coordinates (s, t) ∈ [0, 1]² → unit direction, (…, 3)."""
    theta = np.pi * np.asarray(t, dtype=np.float64)
    phi = 2.0 * np.pi * (np.asarray(s, dtype=np.float64) - 0.5)
    st = np.sin(theta)
    return np.stack([st * np.sin(phi), np.cos(theta), -st * np.cos(phi)], axis=-1)


def latlong_st(d):
    """Unit direction (…, 3) → normalised image coordinates (s, t), s wrapped to [0, 1)."""
    d = np.asarray(d, dtype=np.float64)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    t = np.arccos(np.clip(d[..., 1], -1.0, 1.0)) / np.pi
    s = (np.arctan2(d[..., 0], -d[..., 2]) / (2.0 * np.pi) + 0.5) % 1.0
    return s, t


def latlong_directions(h: int, w: int) -> np.ndarray:
    """Directions of the pixel centres of an H×W lat-long image, (H, W, 3)."""
    s = (np.arange(w) + 0.5) / w
    t = (np.arange(h) + 0.5) / h
    ss, tt = np.meshgrid(s, t)
    return latlong_direction(ss, tt)


def latlong_solid_angles(h: int, w: int) -> np.ndarray:
    """Exact solid angle of each pixel, Δφ (cos θ₀ − cos θ₁), (H, W); sums to 4π."""
    edges = np.cos(np.pi * np.arange(h + 1) / h)
    band = (edges[:-1] - edges[1:]) * (2.0 * np.pi / w)
    return np.repeat(band[:, None], w, axis=1)


# --------------------------------------------------------------------------- the lat-long format in every convention

def _pixel_to_direction(x, y, h, w, n, conv):
    a, dw, c, b, dh = _AFFINE[conv]
    return latlong_direction((x + a) / (w - dw) + c, (y + b) / (h - dh)), np.ones(x.shape, bool)


def _direction_to_pixel(d, h, w, n, conv):
    """Columns wrapped into [−½, W − ½) (``openexr``: [0, W − 1))."""
    a, dw, c, b, dh = _AFFINE[conv]
    s, t = latlong_st(d)
    x = np.mod(s - c, 1.0) * (w - dw) - a
    if conv != "openexr":
        x = np.where(x >= w - 0.5, x - w, x)
    return x, t * (h - dh) - b


def _pixel_jacobian(x, y, h, w, n, conv):
    """sin θ dθ dφ per pixel²; 0 past the poles and, for ``openexr``, past the first and last column centres."""
    a, dw, c, b, dh = _AFFINE[conv]
    t = (y + b) / (h - dh)
    j = np.sin(np.pi * t) * (np.pi / (h - dh)) * (2.0 * np.pi / (w - dw))
    inside = (t >= 0.0) & (t <= 1.0)
    if conv == "openexr":
        inside &= (x >= 0.0) & (x <= w - 1)
    return np.where(inside, j, 0.0)


def _solid_angles(h, w, n, conv):
    """Exact: Δφ (cos θ₀ − cos θ₁) of each pixel clipped to the sphere (``openexr``'s edge texels
    are halves)."""
    a, dw, c, b, dh = _AFFINE[conv]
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


def _taps(d, h, w, n, conv, filt):
    """Wrap (``openexr``: clamp) in longitude, clamp at the poles."""
    def wrap(ix, iy):
        return (np.clip(ix, 0, w - 1) if conv == "openexr" else np.mod(ix, w)), np.clip(iy, 0, h - 1)
    x, y = _direction_to_pixel(normalised(d), h, w, n, conv)
    return grid_taps(x, y, w, filt, wrap)


LATLONG = PanoramaFormat(
    name="latlong",
    layout=Layout(fits=lambda h, w: w == 2 * h, side=lambda h, w: h, size=lambda n: (n, 2 * n),
                  problem="a lat-long image must be twice as wide as high, got {w}×{h} (W×H)",
                  hint="check --from / the format, or resample it to 2:1 first"),
    to_direction=_pixel_to_direction, from_direction=_direction_to_pixel, jacobian=_pixel_jacobian,
    solid_angles=_solid_angles, taps=_taps, sphere_pixels=lambda n: 2 * n * n,
    conventions=LATLONG_CONVENTIONS, convention_formats={"pbrt": "octahedral"}, conventions_are_names=True,
    aliases=("equirect", "equirectangular", "lat-long", "lat_long", "longlat"), label="lat-long",
    exr_envmap="latlong")
