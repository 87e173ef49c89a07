"""Power-weighted k-means of the map's directions (Cohen & Debevec 2001, LightGen).

LightGen clusters the bright parts of a light probe into N lights. Here
every pixel is a point d_p on the unit sphere with weight E_p = Y(L_p)·Δω_p
and Lloyd's algorithm minimises

    J = Σ_p E_p ‖d_p − c_{k(p)}‖²   (k(p): the nearest centre, i.e. max d_p·c),

with c_k the normalised E-weighted mean of its cluster (the spherical
k-means update). It starts from the median-cut lights (Debevec 2005) and
has no randomness: a cluster left without power is re-seeded at the pixel
that its centre serves worst (largest E_p ‖d_p − c‖²), so a fixed input
always gives the same lights. The regions are the (spherical) Voronoi cells
of the centres over all pixels, dark ones included.
"""
from __future__ import annotations

import numpy as np

from iblkit.lights._common import Lights, check_count, check_map, energy_map, latlong_geometry, lights_from_labels
from iblkit.lights.median_cut import median_cut_Debevec2005


def _nearest(points: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Index of the nearest centre (max dot product) of each unit point."""
    from scipy.spatial import cKDTree
    # Euclidean nearest on the unit sphere is the largest dot product.
    return cKDTree(centres).query(points, k=1, workers=-1)[1]


def _lloyd(pts, e, centres, iterations, tolerance, history):
    """Weighted spherical Lloyd iterations from *centres*; returns the new centres, appends J to *history*."""
    n = centres.shape[0]
    it = 0
    level = []
    for it in range(1, iterations + 1):
        k = _nearest(pts, centres)
        sums = np.stack([np.bincount(k, e * pts[:, c], minlength=n) for c in range(3)], axis=1)
        wsum = np.bincount(k, e, minlength=n)
        dist = e * np.sum((pts - centres[k]) ** 2, axis=1)
        j = float(dist.sum())
        level.append(j)
        history.append(j)
        norm = np.linalg.norm(sums, axis=1)
        ok = (norm > 0) & (wsum > 0)
        new = centres.copy()
        new[ok] = sums[ok] / norm[ok, None]
        empty = np.flatnonzero(~ok)
        if empty.size:
            # Re-seed starved clusters where the current centres serve worst (deterministic).
            order = np.argsort(-dist, kind="stable")
            picks, seen = [], set()
            for p in order:
                key = tuple(np.round(pts[p], 12))
                if key not in seen:
                    seen.add(key)
                    picks.append(p)
                if len(picks) == empty.size:
                    break
            new[empty[:len(picks)]] = pts[picks]
        centres = new
        if empty.size == 0 and len(level) > 1 and level[-2] - j <= tolerance * level[-2]:
            break
    return centres, it


def _coarsen(pts, e, h, w):
    """2×2 blocks of an (H·W, 3) point grid: summed weight, weight-averaged (normalised) direction."""
    e4 = e.reshape(h // 2, 2, w // 2, 2).sum(axis=(1, 3)).ravel()
    s = (pts * e[:, None]).reshape(h // 2, 2, w // 2, 2, 3).sum(axis=(1, 3)).reshape(-1, 3)
    g = pts.reshape(h // 2, 2, w // 2, 2, 3).sum(axis=(1, 3)).reshape(-1, 3)
    s = np.where((e4 > 0)[:, None], s, g)
    return s / np.linalg.norm(s, axis=1, keepdims=True), e4


def kmeans_Cohen2001(radiance, count: int, *, iterations: int = 30, tolerance: float = 1e-4,
                     refine: int = 3, coarse_points: int = 1 << 16) -> Lights:
    """Sample a lat-long radiance map (H, W, 3) into exactly *count* lights by weighted k-means.

    Parameters
    ----------
    radiance : (H, W, 3) linear radiance in iblkit's lat-long convention.
    count : number of lights N, 1 ≤ N ≤ H·W.
    iterations : at most this many Lloyd iterations (on the coarse level, see below).
    tolerance : stop when J falls by less than this fraction in an iteration.
    refine, coarse_points : a map of more than *coarse_points* pixels is first
        clustered on 2×2-block aggregates (repeatedly halved; each block one point
        at its power centroid, weighted by its power), then *refine* iterations run
        on each finer level up to the full map: about the same optimum at a
        fraction of the cost.

    Returns
    -------
    :class:`Lights`: N lights whose powers sum to the map's ∫ L dΩ;
    ``info`` holds the iterations run per level and J per iteration.

    References
    ----------
    Cohen, J. M., & Debevec, P. (2001). The LightGen HDRShop plugin.
    Lloyd, S. (1982). Least squares quantization in PCM.
    """
    a = check_map(radiance)
    h, w = a.shape[:2]
    n = check_count(count, h, w)
    d, _ = latlong_geometry(h, w)
    pts_all = d.reshape(-1, 3)
    e_all = energy_map(a).ravel()
    centres = median_cut_Debevec2005(a, n).directions.copy()
    # Coarse levels while the map is large, even-sided, and keeps ≥ 4 points per cluster.
    levels = [(pts_all, e_all, h, w)]
    while (levels[-1][2] * levels[-1][3] > coarse_points and levels[-1][2] % 2 == 0 and levels[-1][3] % 2 == 0
           and levels[-1][2] * levels[-1][3] >= 16 * n):
        p, e, hh, ww = levels[-1]
        levels.append((*_coarsen(p, e, hh, ww), hh // 2, ww // 2))
    history, its = [], []
    for depth, (p, e, _, _) in enumerate(reversed(levels)):
        lit = e > 0
        # Converge on the coarsest level; each finer one only refines.
        centres, it = _lloyd(p[lit], e[lit], centres, iterations if depth == 0 else refine, tolerance, history)
        its.append(it)
    lab = _nearest(pts_all, centres)
    counts = np.bincount(lab, minlength=n)
    for k in np.flatnonzero(counts == 0):
        # A centre that serves no pixel (possible when N approaches the pixel count) takes the
        # nearest pixel of a cluster that can spare one, so that there are N non-empty regions.
        for p in np.argsort(-(pts_all @ centres[k]), kind="stable"):
            if counts[lab[p]] > 1:
                counts[lab[p]] -= 1
                lab[p] = k
                counts[k] = 1
                break
    labels = (lab + 1).astype(np.int32).reshape(h, w)
    return lights_from_labels(a, labels, n, method="kmeans",
                              info={"iterations": its, "objective": history})
