"""Concentrated sources as area lights (§6.2.3, Fiat Lux).

In Fiat Lux the windows and lamps of St. Peter's were outlined by hand, and
each outline became an area light of the outline's average radiance; the
rest of the lighting stayed image-based. Here a source region comes either

* from a threshold on luminance and connected components
  (:func:`threshold_regions`; 8-connected, wrapping around in longitude and
  across the poles, as the sphere does), or
* from polygons in image coordinates, the "clicked outlines"
  (:func:`polygon_regions`, :func:`read_regions_json`).

:func:`extract_sources` then fills each region of the map from its
surroundings (:func:`fill_regions`: a harmonic membrane on the sphere, or the
mean of the region's border) and gives the light what the fill left out:

    residual R_p = min(F_p, L_p) on a region, L_p elsewhere,
    light power P_k = Σ_{p∈R_k} (L_p − R_p) Δω_p,

so that ∫ R dΩ + Σ_k P_k = ∫ L dΩ exactly, with non-negative lights. The
light's direction is the power centroid of L − R over the region and its
radiance P_k / Ω_k (the region's mean radiance above the fill).
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from iblkit.errors import IblkitError
from iblkit.lights._common import Lights, check_map, latlong_geometry, lights_from_labels, luminance

#: Default threshold: this many times the map's mean luminance (over the sphere).
DEFAULT_RELATIVE_THRESHOLD = 20.0


def mean_luminance(radiance) -> float:
    """Solid-angle-weighted mean luminance of a lat-long map, (1/4π) ∫ Y dΩ."""
    a = np.asarray(radiance, dtype=np.float64)
    _, om = latlong_geometry(*a.shape[:2])
    return float(np.sum(luminance(a[:, :, :3]) * om) / om.sum())


def _relabel_by_power(labels: np.ndarray, radiance: np.ndarray, n: int) -> np.ndarray:
    """Renumber labels 1 … n by decreasing luminous power (deterministic order)."""
    if n == 0:
        return labels
    _, om = latlong_geometry(*labels.shape)
    e = np.bincount(labels.ravel(), (luminance(radiance) * om).ravel(), minlength=n + 1)[1:]
    order = np.argsort(-e, kind="stable")
    lut = np.zeros(n + 1, dtype=np.int32)
    lut[order + 1] = np.arange(1, n + 1, dtype=np.int32)
    return lut[labels]


def spherical_components(mask: np.ndarray) -> tuple[np.ndarray, int]:
    """Connected components (H, W) int32 (0 = background, 1 … n) of a lat-long *mask*.

    8-connected in the image, plus the sphere's own neighbours: column 0
    touches column W−1 (longitude wraps), and in the first/last row column j
    touches column j + W/2 (the pixels meet at the pole).
    """
    from scipy import ndimage
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    mask = np.asarray(mask, dtype=bool)
    h, w = mask.shape
    lab, n = ndimage.label(mask, structure=np.ones((3, 3), dtype=int))
    if n == 0:
        return lab.astype(np.int32), 0
    pairs = []
    # Seam: (i, W−1) touches (i−1 … i+1, 0).
    for di in (-1, 0, 1):
        i = np.arange(max(0, -di), min(h, h - di))
        pairs.append((lab[i, w - 1], lab[i + di, 0]))
    if w % 2 == 0 and w > 1:
        for row in (0, h - 1):
            pairs.append((lab[row], np.roll(lab[row], w // 2)))
    src, dst = [], []
    for a, b in pairs:
        m = (a > 0) & (b > 0)
        src.append(a[m])
        dst.append(b[m])
    src = np.concatenate(src)
    dst = np.concatenate(dst)
    g = coo_matrix((np.ones(src.size), (src, dst)), shape=(n + 1, n + 1))
    _, comp = connected_components(g, directed=False)
    # Component ids of the labels 1 … n, renumbered compactly in order of first appearance.
    cid = comp[1:]
    _, first, inv = np.unique(cid, return_index=True, return_inverse=True)
    rank = np.argsort(np.argsort(first))
    lut = np.zeros(n + 1, dtype=np.int32)
    lut[1:] = rank[inv] + 1
    out = lut[lab]
    return out.astype(np.int32), int(rank.size)


def threshold_regions(radiance, threshold: float | None = None, *, relative: float = DEFAULT_RELATIVE_THRESHOLD,
                      min_pixels: int = 1, grow: int = 0) -> np.ndarray:
    """Source regions where luminance exceeds a threshold, as labels (H, W) int32.

    Parameters
    ----------
    radiance : (H, W, 3) lat-long radiance.
    threshold : luminance threshold in the map's units; None: *relative* × the
        map's mean luminance (:func:`mean_luminance`).
    min_pixels : components with fewer pixels are dropped (noise).
    grow : dilate each region by this many pixels (to take in its glow).

    Returns labels 1 … K ordered by decreasing luminous power, 0 elsewhere.
    """
    a = check_map(radiance)
    if threshold is None:
        threshold = relative * mean_luminance(a)
    threshold = float(threshold)
    if not np.isfinite(threshold) or threshold < 0:
        raise IblkitError(f"threshold must be a non-negative number, got {threshold}", path="--threshold")
    y = luminance(a)
    mask = y > threshold
    if grow > 0:
        from scipy import ndimage
        # Dilation on the cylinder: pad with wrapped columns, then crop.
        pad = np.concatenate([mask[:, -grow:], mask, mask[:, :grow]], axis=1)
        pad = ndimage.binary_dilation(pad, structure=np.ones((3, 3), bool), iterations=int(grow))
        mask = pad[:, grow:grow + mask.shape[1]]
    lab, n = spherical_components(mask)
    if min_pixels > 1 and n:
        size = np.bincount(lab.ravel(), minlength=n + 1)
        keep = size >= min_pixels
        keep[0] = False
        lut = np.zeros(n + 1, dtype=np.int32)
        lut[keep] = np.arange(1, int(keep.sum()) + 1)
        lab, n = lut[lab], int(keep.sum())
    return _relabel_by_power(lab, a, n)


def polygon_regions(shape, polygons, *, name: str = "regions") -> np.ndarray:
    """Rasterise polygons in image coordinates into labels (H, W) int32 (polygon k → k + 1).

    Coordinates are the project's continuous pixel coordinates
    (docs/conventions.md): x = column, y = row, pixel (row i, column j) has
    its centre at (x, y) = (j, i) and covers [j − ½, j + ½] × [i − ½, i + ½].
    A pixel belongs to the first polygon that contains its centre. Every
    vertex must lie inside the image (−½ ≤ x ≤ W − ½, −½ ≤ y ≤ H − ½) and
    every polygon must cover a pixel centre, else :class:`IblkitError`.
    """
    from matplotlib.path import Path as MplPath
    h, w = int(shape[0]), int(shape[1])
    labels = np.zeros((h, w), dtype=np.int32)
    if len(polygons) == 0:
        raise IblkitError("no regions given", path=name, hint='give {"regions": [{"polygon": [[x, y], …]}, …]}')
    for k, poly in enumerate(polygons):
        p = np.asarray(poly, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 3:
            raise IblkitError(f"region {k}: a polygon needs at least 3 [x, y] vertices, got shape {p.shape}", path=name)
        if not np.all(np.isfinite(p)):
            raise IblkitError(f"region {k}: vertex coordinates must be finite numbers", path=name)
        outside = (p[:, 0] < -0.5) | (p[:, 0] > w - 0.5) | (p[:, 1] < -0.5) | (p[:, 1] > h - 0.5)
        if outside.any():
            v = p[np.argmax(outside)]
            raise IblkitError(f"region {k}: vertex ({v[0]:g}, {v[1]:g}) lies outside the {w}×{h} image",
                              path=name, hint="coordinates are pixels, x = column and y = row with pixel centres at "
                                              f"integers: −0.5 ≤ x ≤ {w - 0.5:g}, −0.5 ≤ y ≤ {h - 0.5:g}")
        j0, j1 = max(int(np.ceil(p[:, 0].min())), 0), min(int(np.floor(p[:, 0].max())) + 1, w)
        i0, i1 = max(int(np.ceil(p[:, 1].min())), 0), min(int(np.floor(p[:, 1].max())) + 1, h)
        jj, ii = np.meshgrid(np.arange(j0, j1), np.arange(i0, i1))
        centres = np.stack([jj.ravel(), ii.ravel()], axis=1).astype(np.float64)
        inside = MplPath(p).contains_points(centres).reshape(ii.shape) if centres.size else np.zeros(ii.shape, bool)
        sub = labels[i0:i1, j0:j1]
        free = inside & (sub == 0)
        if not free.any():
            raise IblkitError(f"region {k}: the polygon covers no pixel centre (or only pixels of earlier regions)",
                              path=name, hint="draw the outline around at least one pixel")
        sub[free] = k + 1
    return labels


def read_regions_json(path, shape) -> np.ndarray:
    """Read "clicked outlines" from a JSON file and rasterise them (:func:`polygon_regions`).

    Accepted forms: ``{"regions": [{"polygon": [[x, y], …], "name": …}, …],
    "image_size": [W, H]}`` (``image_size`` optional: coordinates drawn on an
    image of another size are scaled to the map, pixel centres onto pixel
    centres), ``{"regions": [[[x, y], …], …]}`` or a bare list of polygons.
    Coordinates as in :func:`polygon_regions` (pixel centres at integers).
    """
    path = Path(path)
    from iblkit.io import read_json
    doc = read_json(path, "regions file")
    regions = doc.get("regions") if isinstance(doc, dict) else doc
    if not isinstance(regions, list):
        raise IblkitError('expected a list of regions under "regions"', path=path)
    polys = []
    for k, r in enumerate(regions):
        p = r.get("polygon") if isinstance(r, dict) else r
        if p is None:
            raise IblkitError(f'region {k} has no "polygon"', path=path)
        try:
            polys.append(np.asarray(p, dtype=np.float64))
        except (TypeError, ValueError):
            raise IblkitError(f"region {k}: polygon must be a list of [x, y] numbers", path=path) from None
    h, w = int(shape[0]), int(shape[1])
    size = doc.get("image_size") if isinstance(doc, dict) else None
    if size is not None:
        try:
            sw, sh = float(size[0]), float(size[1])
        except (TypeError, ValueError, IndexError):
            raise IblkitError('"image_size" must be [width, height]', path=path) from None
        if sw <= 0 or sh <= 0:
            raise IblkitError('"image_size" must be positive', path=path)
        scale = np.array([w / sw, h / sh])
        polys = [(p + 0.5) * scale - 0.5 if p.ndim == 2 and p.shape[-1] == 2 else p for p in polys]
    return polygon_regions((h, w), polys, name=os.fspath(path))


def _harmonic_fill(radiance: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Solve the Laplace–Beltrami equation on the sphere inside *mask*, with the map as boundary values."""
    from scipy.sparse import csc_matrix
    from scipy.sparse.linalg import splu

    h, w = mask.shape
    theta = np.pi * (np.arange(h) + 0.5) / h
    dth, dph = np.pi / h, 2 * np.pi / w
    # sinθ Δθ² × Laplace–Beltrami: vertical weights sin θ_{i±½}, horizontal Δθ²/(sin θ_i Δφ²).
    w_up = np.sin(np.pi * np.arange(h) / h)
    w_dn = np.sin(np.pi * (np.arange(h) + 1) / h)
    w_lr = dth ** 2 / (np.sin(theta) * dph ** 2)
    ii, jj = np.nonzero(mask)
    n = ii.size
    idx = -np.ones((h, w), dtype=np.int64)
    idx[ii, jj] = np.arange(n)
    rows, cols, vals = [], [], []
    diag = np.zeros(n)
    rhs = np.zeros((n, 3))
    nbrs = [((ii - 1), jj, w_up[ii]), ((ii + 1), jj, w_dn[ii]),
            (ii, (jj - 1) % w, w_lr[ii]), (ii, (jj + 1) % w, w_lr[ii])]
    for ni, nj, wt in nbrs:
        ok = (ni >= 0) & (ni < h) & (wt > 0)
        ni_c = np.clip(ni, 0, h - 1)
        q = idx[ni_c, nj]
        diag += np.where(ok, wt, 0.0)
        unk = ok & (q >= 0)
        rows.append(np.arange(n)[unk])
        cols.append(q[unk])
        vals.append(-wt[unk])
        kn = ok & (q < 0)
        rhs[kn] += wt[kn, None] * radiance[ni_c[kn], nj[kn]]
    rows.append(np.arange(n))
    cols.append(np.arange(n))
    vals.append(diag)
    a = csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
    try:
        sol = splu(a).solve(rhs)
    except RuntimeError:
        raise IblkitError("cannot fill the source regions: they enclose parts of the map without any border",
                          hint="use smaller regions or --fill border-mean") from None
    out = radiance.copy()
    out[ii, jj] = sol
    return out


def _border_mean_fill(radiance: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """Fill each region with the solid-angle-weighted mean of the pixels just outside it."""
    from scipy import ndimage
    h, w = labels.shape
    _, om = latlong_geometry(h, w)
    out = radiance.copy()
    n = int(labels.max())
    # The ring: background pixels 8-adjacent to the region (longitude wraps).
    pad = np.concatenate([labels[:, -1:], labels, labels[:, :1]], axis=1)
    grown = ndimage.grey_dilation(pad, size=(3, 3))[:, 1:-1]
    ring = (labels == 0) & (grown > 0)
    ring_lab = np.where(ring, grown, 0).ravel()
    s = np.stack([np.bincount(ring_lab, (radiance[:, :, c] * om).ravel(), minlength=n + 1) for c in range(3)], 1)
    o = np.bincount(ring_lab, om.ravel(), minlength=n + 1)
    mean = s / np.where(o > 0, o, 1.0)[:, None]
    m = labels > 0
    out[m] = mean[labels[m]]
    return out


def fill_regions(radiance, labels, method: str = "harmonic") -> np.ndarray:
    """The map with every labelled region (labels > 0) filled from its surroundings, (H, W, 3) float64.

    method : "harmonic" (smooth membrane: the Laplace–Beltrami equation on
        the sphere with the surrounding pixels as boundary values; seamless,
        within the range of the border) | "border-mean" (each region its
        border's mean) | "none" (zero: the lights carry all of the region).
    """
    a = np.asarray(radiance, dtype=np.float64)
    labels = np.asarray(labels)
    mask = labels > 0
    if not mask.any():
        return a.copy()
    if mask.all():
        raise IblkitError("the source regions cover the whole map: nothing is left to fill them from",
                          hint="raise --threshold or draw smaller regions")
    if method == "harmonic":
        return _harmonic_fill(a, mask)
    if method == "border-mean":
        return _border_mean_fill(a, labels)
    if method == "none":
        out = a.copy()
        out[mask] = 0.0
        return out
    raise IblkitError(f"unknown fill method {method!r}", path="--fill", hint="use harmonic, border-mean or none")


def extract_sources(radiance, labels, *, fill: str = "harmonic") -> tuple[Lights, np.ndarray]:
    """Area lights of the labelled source regions and the residual map (Fiat Lux, §6.2.3).

    Parameters
    ----------
    radiance : (H, W, 3) lat-long radiance.
    labels : (H, W) int, regions 1 … K (0 = not a source), e.g. from
        :func:`threshold_regions` or :func:`polygon_regions`.
    fill : how the residual is filled inside the regions (:func:`fill_regions`).

    Returns
    -------
    (lights, residual): K lights with ``illum`` True, and the residual map
    (H, W, 3) float64 with ``map_power(residual) + lights.total_power ==
    map_power(radiance)`` (to rounding).
    """
    a = check_map(radiance)
    labels = np.asarray(labels)
    if labels.shape != a.shape[:2]:
        raise IblkitError(f"region labels are {labels.shape[1]}×{labels.shape[0]}, the map is "
                          f"{a.shape[1]}×{a.shape[0]}", path="regions")
    labels = labels.astype(np.int32)
    present = np.unique(labels[labels > 0])
    k = int(labels.max(initial=0))
    if present.size == 0:
        raise IblkitError("no source regions were found", path="--sources",
                          hint="lower --threshold, or outline the sources with --regions")
    if present.size != k:
        # Compact the numbering so that lights are 1 … K.
        lut = np.zeros(k + 1, dtype=np.int32)
        lut[present] = np.arange(1, present.size + 1)
        labels = lut[labels]
        k = int(present.size)
    filled = fill_regions(a, labels, fill)
    m = labels > 0
    residual = a.copy()
    residual[m] = np.minimum(filled[m], a[m])
    lights = lights_from_labels(a, labels, k, method="sources", illum=True, weights=a - residual,
                                info={"fill": fill})
    return lights, residual
