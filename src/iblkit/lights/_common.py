"""What every light-extraction method shares: input checks, the map's
geometry, and the conversion of a label image into lights.

A *light set* (:class:`Lights`) is a partition of (part of) the sphere into
regions, one light per region. For region R of a lat-long map with pixel
radiance L_p (RGB), pixel solid angle Δω_p and pixel direction d_p:

    solid_angle  Ω_R = Σ_{p∈R} Δω_p                       (sr)
    power        P_R = Σ_{p∈R} L_p Δω_p = ∫_R L dΩ        (radiance × sr, per channel)
    radiance     L_R = P_R / Ω_R                          (mean radiance of the region)
    direction    d_R = Σ E_p d_p / ‖Σ E_p d_p‖,  E_p = Y(L_p) Δω_p

P_R is what the region adds to the irradiance of a surface facing it
(E(n) ≈ Σ_R P_R max(0, n·d_R)); it is stored as ``irradiance`` in lights.json.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from iblkit.errors import IblkitError

#: Rec. 709 / sRGB luminance weights: the energy every cut is measured in.
LUMINANCE_WEIGHTS = np.array([0.2126, 0.7152, 0.0722])


@dataclass
class Lights:
    """A set of distant lights, each standing for one region of the sphere.

    directions : (N, 3) unit vectors towards the lights (probe/world frame, +Y up).
    solid_angles : (N,) sr of each region.
    power : (N, 3) ∫ L dΩ over each region, RGB (probe radiance units × sr).
    pixels : (N,) number of map pixels in each region.
    labels : (H, W) int32 region of each pixel: light i has label ``label_ids[i]``;
        0 marks pixels that belong to no light (background of ``--sources``).
    label_ids : (N,) the label of each light in ``labels`` (1 … N by default).
    illum : (N,) bool, True for area lights of concentrated sources (RADIANCE ``illum``).
    method : name of the algorithm that made them.
    """

    directions: np.ndarray
    solid_angles: np.ndarray
    power: np.ndarray
    pixels: np.ndarray
    labels: np.ndarray
    label_ids: np.ndarray
    illum: np.ndarray
    method: str
    info: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.directions.shape[0])

    @property
    def radiance(self) -> np.ndarray:
        """(N, 3) mean radiance of each region, P / Ω."""
        om = np.where(self.solid_angles > 0, self.solid_angles, 1.0)
        return self.power / om[:, None]

    @property
    def total_power(self) -> np.ndarray:
        """(3,) Σ P over all lights."""
        return self.power.sum(axis=0)


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Rec. 709 luminance of (…, 3) linear RGB (float64)."""
    a = np.asarray(rgb, dtype=np.float64)
    # Three scaled adds: a (…, 3) @ (3,) matmul is a slow strided gemv in numpy.
    return a[..., 0] * LUMINANCE_WEIGHTS[0] + a[..., 1] * LUMINANCE_WEIGHTS[1] + a[..., 2] * LUMINANCE_WEIGHTS[2]


@lru_cache(maxsize=8)
def _geometry_cached(h: int, w: int):
    from iblkit.probe import latlong_directions, latlong_solid_angles
    d = latlong_directions(h, w)
    om = latlong_solid_angles(h, w)
    d.setflags(write=False)
    om.setflags(write=False)
    return d, om


def latlong_geometry(h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
    """Pixel directions (H, W, 3) and exact solid angles (H, W) of iblkit's lat-long map (cached, read-only)."""
    return _geometry_cached(int(h), int(w))


def check_map(radiance, *, name: str = "probe") -> np.ndarray:
    """Validate a lat-long radiance map and return it as float64 (H, W, 3).

    Raises :class:`IblkitError` for a wrong shape, NaN/Inf or negative pixels,
    or a map without any light.
    """
    a = np.asarray(radiance)
    if a.ndim == 2:
        a = a[:, :, None]
    if a.ndim != 3 or a.shape[0] < 1 or a.shape[1] < 1:
        raise IblkitError(f"expected a lat-long image (H, W[, C]), got shape {np.shape(radiance)}", path=name)
    if a.shape[2] == 1:
        a = np.repeat(a, 3, axis=2)
    elif a.shape[2] >= 3:
        a = a[:, :, :3]
    else:
        raise IblkitError(f"expected 1 or ≥3 channels, got {a.shape[2]}", path=name)
    if not np.isfinite(a).all():
        bad = ~np.isfinite(a)
        i, j = np.argwhere(bad.any(axis=2))[0]
        raise IblkitError(f"{int(bad.any(axis=2).sum())} pixels are NaN or infinite (first at row {i}, column {j})",
                          path=name, hint="repair or mask those pixels (e.g. fill from neighbours) before extracting lights")
    lo, hi = a.min(), a.max()
    if lo < 0:
        n = int((a < 0).any(axis=2).sum())
        raise IblkitError(f"{n} pixels have negative radiance (min {lo:.4g})", path=name,
                          hint="radiance cannot be negative; clamp the map at 0 or fix its black level first")
    if not hi > 0:
        raise IblkitError("the map holds no light (all pixels are zero)", path=name,
                          hint="check the exposure/calibration of the probe")
    return a.astype(np.float64, copy=False)


def check_count(count, h: int, w: int) -> int:
    """N must be an integer in [1, H·W]."""
    try:
        n = int(count)
    except (TypeError, ValueError):
        raise IblkitError(f"light count must be an integer, got {count!r}", path="--count") from None
    if n != count and not (isinstance(count, float) and float(n) == count):
        raise IblkitError(f"light count must be an integer, got {count!r}", path="--count")
    if n < 1:
        raise IblkitError(f"light count must be at least 1, got {n}", path="--count")
    if n > h * w:
        raise IblkitError(f"cannot make {n} lights from a {w}×{h} map ({h * w} pixels): each light needs a pixel",
                          path="--count", hint=f"use at most {h * w} lights or a larger map")
    return n


def energy_map(radiance: np.ndarray) -> np.ndarray:
    """E_p = Y(L_p) Δω_p, (H, W): the luminous power per pixel every cut is measured in."""
    h, w = radiance.shape[:2]
    _, om = latlong_geometry(h, w)
    return luminance(radiance) * om


def lights_from_labels(radiance: np.ndarray, labels: np.ndarray, n: int, *, method: str,
                       illum: bool = False, weights: np.ndarray | None = None,
                       label_ids: np.ndarray | None = None, info: dict | None = None) -> Lights:
    """Integrate *radiance* over the regions of *labels* (values 1 … n; 0 = none).

    ``weights`` (H, W, 3) replaces ``radiance`` as the integrand of the power
    (the source extraction integrates L − fill); directions are the centroid
    of luminous power E = Y·Δω, or of solid angle where a region holds none.
    """
    h, w = labels.shape
    d, om = latlong_geometry(h, w)
    lab = labels.ravel().astype(np.intp)   # once: bincount would convert it on every call
    integrand = (radiance if weights is None else weights).reshape(-1, 3)
    omf = om.ravel()
    m = n + 1
    power = np.stack([np.bincount(lab, integrand[:, c] * omf, minlength=m) for c in range(3)], axis=1)[1:]
    solid = np.bincount(lab, omf, minlength=m)[1:]
    pixels = np.bincount(lab, minlength=m)[1:]
    e = luminance(integrand) * omf
    df = d.reshape(-1, 3)
    cen = np.stack([np.bincount(lab, e * df[:, c], minlength=m) for c in range(3)], axis=1)[1:]
    norm = np.linalg.norm(cen, axis=1)
    # A region whose power centroid is (nearly) zero — no light, or light spread
    # over opposite directions — gets its geometric centre instead.
    dark = ~(norm > 1e-12 * max(float(np.abs(e).sum()), 1e-300))
    if dark.any():
        geo = np.stack([np.bincount(lab, omf * df[:, c], minlength=m) for c in range(3)], axis=1)[1:]
        cen[dark] = geo[dark]
        norm = np.linalg.norm(cen, axis=1)
    cen = cen / np.where(norm > 0, norm, 1.0)[:, None]
    ids = np.arange(1, n + 1) if label_ids is None else np.asarray(label_ids)
    return Lights(directions=cen, solid_angles=solid, power=power, pixels=pixels.astype(np.int64),
                  labels=labels.astype(np.int32, copy=False), label_ids=ids.astype(np.int64),
                  illum=np.full(n, bool(illum)), method=method, info=dict(info or {}))


def summed_area_table(a: np.ndarray) -> np.ndarray:
    """S (H+1, W+1, …) with S[i, j] = Σ a[:i, :j] (float64); a rectangle sum is 4 lookups."""
    s = np.zeros((a.shape[0] + 1, a.shape[1] + 1) + a.shape[2:], dtype=np.float64)
    np.cumsum(a, axis=1, out=s[1:, 1:])
    # Rows one by one: numpy's cumsum along axis 0 is several times slower.
    for i in range(2, s.shape[0]):
        s[i] += s[i - 1]
    return s


def rectangles_to_labels(rects, h: int, w: int) -> np.ndarray:
    """Label image (H, W) int32: pixels of rectangle i (y0, y1, x0, x1) get label i + 1."""
    labels = np.zeros((h, w), dtype=np.int32)
    for i, (y0, y1, x0, x1) in enumerate(rects):
        labels[y0:y1, x0:x1] = i + 1
    return labels


def lights_from_rectangles(radiance: np.ndarray, rects, *, method: str, info: dict | None = None,
                           lum: np.ndarray | None = None) -> Lights:
    """Lights of a partition of a checked lat-long map into rectangles (y0, y1, x0, x1) (label i + 1).

    The same integrals as :func:`lights_from_labels`. The rectangles' edges cut
    the map into a grid of cells; one pass of ``np.add.reduceat`` per axis sums
    (L·Δω, E·d) over every cell, and a small summed-area table over the cells
    gives every rectangle in four lookups. Solid angles are exact:
    Ω = (x1 − x0)·2π/W · (cos θ(y0) − cos θ(y1)). ``lum``: the map's luminance if already known.
    """
    h, w = radiance.shape[:2]
    _, om = latlong_geometry(h, w)
    r = np.asarray(rects, dtype=np.int64).reshape(-1, 4)
    n = r.shape[0]
    y0, y1, x0, x1 = r.T
    yb = np.unique(np.concatenate([y0, y1]))
    xb = np.unique(np.concatenate([x0, x1]))
    # Δω and θ depend on the row only, φ on the column only: sum each row over the column
    # segments first, L and Y·(sin φ, 1, cos φ); the row factors come in after.
    theta = np.pi * (np.arange(h) + 0.5) / h
    phi = 2.0 * np.pi * ((np.arange(w) + 0.5) / w - 0.5)
    y = luminance(radiance) if lum is None else lum
    q6 = np.empty((h, w, 6))
    q6[:, :, 0:3] = radiance
    np.multiply(y, np.sin(phi), out=q6[:, :, 3])
    q6[:, :, 4] = y
    np.multiply(y, np.cos(phi), out=q6[:, :, 5])
    # The last edge (H or W) closes the grid and is not a start.
    rows = np.add.reduceat(q6, xb[:-1], axis=1)                           # (H, Kx, 6)
    st, ct, omr = np.sin(theta), np.cos(theta), om[:, 0]
    rows[:, :, 0:3] *= omr[:, None, None]
    rows[:, :, 3] *= (omr * st)[:, None]          # E dx = Δω Y sin θ sin φ
    rows[:, :, 4] *= (omr * ct)[:, None]          # E dy = Δω Y cos θ
    rows[:, :, 5] *= (-omr * st)[:, None]         # E dz = −Δω Y sin θ cos φ
    cells = np.add.reduceat(rows, yb[:-1], axis=0)                        # (Ky, Kx, 6)
    e_total = float(cells[:, :, 0:3].sum(axis=(0, 1)) @ LUMINANCE_WEIGHTS)
    sat = np.zeros((cells.shape[0] + 1, cells.shape[1] + 1, 6))
    sat[1:, 1:] = cells.cumsum(axis=0).cumsum(axis=1)
    iy0, iy1 = np.searchsorted(yb, y0), np.searchsorted(yb, y1)
    ix0, ix1 = np.searchsorted(xb, x0), np.searchsorted(xb, x1)
    q = sat[iy1, ix1] - sat[iy0, ix1] - sat[iy1, ix0] + sat[iy0, ix0]      # (N, 6)
    cos_edges = np.cos(np.pi * np.arange(h + 1) / h)
    solid = (x1 - x0) * (2.0 * np.pi / w) * (cos_edges[y0] - cos_edges[y1])
    cen = q[:, 3:6].copy()
    norm = np.linalg.norm(cen, axis=1)
    dark = ~(norm > 1e-12 * max(e_total, 1e-300))
    if dark.any():
        # No light to weight by: the rectangle's geometric centre (mid-longitude, mid-colatitude).
        from iblkit.probe import latlong_direction
        cen[dark] = latlong_direction(0.5 * (x0[dark] + x1[dark]) / w, 0.5 * (y0[dark] + y1[dark]) / h)
        norm = np.linalg.norm(cen, axis=1)
    return Lights(directions=cen / norm[:, None], solid_angles=solid, power=q[:, 0:3].copy(),
                  pixels=((y1 - y0) * (x1 - x0)).astype(np.int64), labels=rectangles_to_labels(r.tolist(), h, w),
                  label_ids=np.arange(1, n + 1, dtype=np.int64), illum=np.zeros(n, dtype=bool),
                  method=method, info=dict(info or {}))


def map_power(radiance) -> np.ndarray:
    """(3,) ∫ L dΩ over the whole lat-long map (exact pixel solid angles)."""
    a = np.asarray(radiance, dtype=np.float64)[:, :, :3]
    _, om = latlong_geometry(*a.shape[:2])
    return np.einsum("hwc,hw->c", a, om)


def concatenate(*sets: Lights, method: str | None = None) -> Lights:
    """Join light sets; labels of later sets are renumbered after earlier ones.

    The label image is that of the first set with later sets' labels written
    only where the earlier ones have 0 (so source regions keep their label).
    """
    sets = [s for s in sets if s is not None]
    if len(sets) == 1:
        return sets[0]
    labels = sets[0].labels.copy()
    ids = [sets[0].label_ids]
    offset = int(sets[0].label_ids.max(initial=0))
    for s in sets[1:]:
        shifted = np.where(s.labels > 0, s.labels + offset, 0)
        labels = np.where(labels > 0, labels, shifted).astype(np.int32)
        ids.append(s.label_ids + offset)
        offset += int(s.label_ids.max(initial=0))
    info = {}
    for s in sets:
        info.update(s.info)
    return Lights(directions=np.concatenate([s.directions for s in sets]),
                  solid_angles=np.concatenate([s.solid_angles for s in sets]),
                  power=np.concatenate([s.power for s in sets]),
                  pixels=np.concatenate([s.pixels for s in sets]),
                  labels=labels, label_ids=np.concatenate(ids),
                  illum=np.concatenate([s.illum for s in sets]),
                  method=method or "+".join(s.method for s in sets), info=info)
