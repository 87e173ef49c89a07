"""Latitude-longitude (equirectangular) mapping, iblkit's own convention.

An image W×H (normally W = 2H), pixel (column j, row i from the top) has its
centre at s = (j + ½)/W, t = (i + ½)/H. With polar angle θ = π t measured
from +Y (row 0 is the zenith) and azimuth φ = 2π(s − ½):

    d = (sin θ sin φ, cos θ, −sin θ cos φ)

so the image centre looks along −Z (where a camera of the default frame
looks), s = ¾ is +X, s = ¼ is −X and the left/right edges are +Z (towards
the mirror-ball camera). Other named lat-long conventions (Blender, Mitsuba,
OpenEXR, pbrt) are defined relative to this one in :mod:`iblkit.probe.mapping`
and docs/conventions.md.
"""
from __future__ import annotations

import numpy as np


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
