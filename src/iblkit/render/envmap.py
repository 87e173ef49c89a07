"""The environment as Mitsuba's ``envmap`` wants it.

Mitsuba's ``envmap`` (3.9, checked numerically in ``tests/render``) looks up
a local direction v at u = atan2(v_x, −v_z)/2π, θ = acos(v_y) with column c
centred at u = (c + ½)/W but row r at θ = r·π/(H − 1) (rows on the poles), and
interpolates bilinearly. Every other lat-long convention has its rows at
θ = (r + ½)·π/H. We therefore resample the user's probe onto Mitsuba's grid
with H_m = 2H + 1 rows: they fall on every source row centre *and* every
midpoint, so Mitsuba's bilinear lookup reproduces the bilinear lookup of the
source exactly (piecewise linear in θ with the same knots) instead of blurring
it by a second interpolation. Other formats (mirror ball, angular, cube …)
are sampled at Mitsuba's texel directions by ``iblkit.probe.sample``.

The probe's rotation into the world goes to the emitter's ``to_world``.
"""
from __future__ import annotations

import math

import numpy as np

from iblkit.errors import IblkitError


def mitsuba_texel_directions(h: int, w: int) -> np.ndarray:
    """Directions (H, W, 3) of Mitsuba ``envmap`` texels in its local frame (rows on the poles)."""
    theta = np.pi * np.arange(h) / (h - 1)
    phi = 2 * np.pi * (np.arange(w) + 0.5) / w
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    return np.stack(np.broadcast_arrays(st * np.sin(phi)[None], ct, -st * np.cos(phi)[None]), axis=-1)


def to_mitsuba_bitmap(image: np.ndarray, mapping: str, convention: str | None = None,
                      resolution: int | None = None, source: str = "environment.file") -> np.ndarray:
    """Resample a probe (any supported mapping) onto Mitsuba's ``envmap`` grid, (H_m, W_m, 3).

    mapping : a lat-long convention (iblkit, blender, mitsuba, openexr), ``pbrt``, or a format
        (latlong, mirrorball, angular, cross, cube, octahedral); for a format, *convention* names
        its frame.
    """
    img = np.asarray(image, dtype=np.float32)
    if img.ndim == 2:
        img = img[..., None]
    if img.ndim != 3 or img.shape[2] not in (1, 3, 4) or min(img.shape[:2]) < 2:
        raise IblkitError(f"environment image must be H×W×3, got shape {img.shape}", path=source)
    img = np.repeat(img[..., :1], 3, axis=2) if img.shape[2] == 1 else img[..., :3]
    if not np.all(np.isfinite(img)):
        raise IblkitError("environment image has NaN or infinite pixels", path=source,
                          hint="clean the probe (iblkit's capture stage) before rendering")
    # lossy EXR codecs (DWAB) leave tiny negative texels; radiance cannot be negative
    img = np.maximum(img, 0.0)
    if mapping in ("iblkit", "blender", "mitsuba", "openexr", "pbrt"):
        fmt, conv = ("octahedral", "pbrt") if mapping == "pbrt" else ("latlong", mapping)
    else:
        fmt, conv = mapping, convention
    if fmt == "latlong" and conv in (None, "iblkit") and mapping == "latlong":
        conv = "iblkit"
    if fmt == "latlong" and conv == "mitsuba":
        return img                                   # already Mitsuba's grid
    h, w = img.shape[:2]
    if fmt == "latlong" and conv == "openexr":
        hm, wm = 2 * h - 1, w                        # rows on the poles too: centres + midpoints
    elif fmt == "latlong":
        hm, wm = 2 * h + 1, w                        # exact: see module docstring
    else:
        n = resolution or max(64, min(4096, 2 * int(math.sqrt(h * w / 2))))
        hm, wm = n + 1, 2 * n
    dirs = mitsuba_texel_directions(hm, wm)
    from iblkit import probe
    try:
        out = probe.sample(img, fmt, dirs.reshape(-1, 3), convention=conv)
    except IblkitError as e:
        raise IblkitError(f"cannot read the environment as '{mapping}': {e.message}", path=source,
                          hint=e.hint) from None
    return np.asarray(out, dtype=np.float32).reshape(hm, wm, 3)


def paint_disk(image: np.ndarray, direction, diameter_deg: float, radiance, convention="iblkit",
               supersample: int = 8) -> np.ndarray:
    """Add a uniform disk (the sun) into a lat-long map, area-weighted per texel.

    Each texel near the disk gets radiance × (fraction of its area inside the cone), from a
    supersample² grid: the map's irradiance from the disk is L·Ω to the sub-texel quadrature.
    This is the chapter's "sun painted into the map" (the benchmark's probe_complete).
    """
    from iblkit import probe
    img = np.array(image, dtype=np.float32, copy=True)
    h, w = img.shape[:2]
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    cos_a = math.cos(math.radians(diameter_deg / 2))
    x0, y0 = probe.direction_to_pixel("latlong", d[None], h, w, convention)
    sin_t = max(math.sqrt(max(1.0 - d[1] ** 2, 0.0)), 1e-3)
    hr = int(math.ceil(math.radians(diameter_deg) * h / math.pi)) + 2
    hc = min(w // 2, int(math.ceil(math.radians(diameter_deg) * w / (2 * math.pi) / sin_t)) + 2)
    rows = np.arange(max(0, int(round(y0[0])) - hr), min(h, int(round(y0[0])) + hr + 1))
    cols = np.arange(int(round(x0[0])) - hc, int(round(x0[0])) + hc + 1)
    off = (np.arange(supersample) + 0.5) / supersample - 0.5
    yy = rows[:, None, None, None] + off[None, None, :, None]
    xx = cols[None, :, None, None] + off[None, None, None, :]
    yy, xx = np.broadcast_arrays(yy, xx)
    dd, _ = probe.pixel_to_direction("latlong", xx % w, yy, h, w, convention)
    frac = np.mean(dd @ d >= cos_a, axis=(2, 3))
    rr, cc = np.meshgrid(rows, cols % w, indexing="ij")
    np.add.at(img, (rr, cc), frac[..., None] * np.asarray(radiance, np.float32))
    return img
