"""Viriyothai & Debevec 2009, "Variance Minimization Light Probe Sampling".

Like median cut, the lat-long map is cut recursively into rectangles, but
each cut is the one (over every column and every row of the region) that
minimises the summed variance of the two halves. The variance of a region
is measured on the sphere, weighted by luminous power E_p = Y(L_p)·Δω_p:

    V(R) = Σ_{p∈R} E_p ‖d_p − d̄_R‖² = Σ E_p − ‖Σ E_p d_p‖² / Σ E_p,
    d̄_R = Σ E_p d_p / Σ E_p,

(‖d_p‖ = 1), so four summed-area tables (E, E·dx, E·dy, E·dz) give V of
any rectangle in O(1) and all cuts of a region in O(width + height).
V is the energy-weighted squared chord distance of the region's light to
the point light that replaces it, i.e. the error a distant light makes.

Exactly N lights for any N: the next region cut is the one whose best cut
lowers the total variance the most (greedy minimisation of Σ V, ties by
creation order); regions without light are cut (in the middle of their
longer side) only when nothing else is left.
"""
from __future__ import annotations

import heapq

import numpy as np

from iblkit.lights._common import (Lights, check_count, check_map, energy_map, latlong_geometry,
                                   lights_from_rectangles, summed_area_table)


def _variance(q: np.ndarray) -> np.ndarray:
    """V from moments q[..., 0] = Σ E, q[..., 1:4] = Σ E d."""
    e = q[..., 0]
    m2 = np.einsum("...i,...i->...", q[..., 1:], q[..., 1:])
    v = e - m2 / np.where(e > 0, e, 1.0)
    return np.where(e > 0, np.maximum(v, 0.0), 0.0)


def _best_cut(s: np.ndarray, rect, h: int, w: int):
    """(variance reduction, child A, child B) of the best cut of *rect*; None for one pixel."""
    y0, y1, x0, x1 = rect
    ny, nx = y1 - y0, x1 - x0
    if ny * nx == 1:
        return None
    whole = s[y1, x1] - s[y0, x1] - s[y1, x0] + s[y0, x0]
    v_whole = float(_variance(whole))
    best = (np.inf, None)
    if whole[0] <= 0:
        # No light to cut by: halve the longer spherical side so N stays exact.
        lon = nx * (2 * np.pi / w) * np.sin(np.pi * 0.5 * (y0 + y1) / h)
        if nx > 1 and (ny == 1 or lon >= ny * np.pi / h):
            k = nx // 2
            return 0.0, (y0, y1, x0, x0 + k), (y0, y1, x0 + k, x1)
        k = ny // 2
        return 0.0, (y0, y0 + k, x0, x1), (y0 + k, y1, x0, x1)
    if nx > 1:
        prof = (s[y1, x0:x1 + 1] - s[y0, x0:x1 + 1]) - (s[y1, x0] - s[y0, x0])
        left = prof[1:nx]
        tot = _variance(left) + _variance(prof[nx] - left)
        k = int(np.argmin(tot))
        if tot[k] < best[0]:
            best = (tot[k], ((y0, y1, x0, x0 + k + 1), (y0, y1, x0 + k + 1, x1)))
    if ny > 1:
        prof = (s[y0:y1 + 1, x1] - s[y0:y1 + 1, x0]) - (s[y0, x1] - s[y0, x0])
        top = prof[1:ny]
        tot = _variance(top) + _variance(prof[ny] - top)
        k = int(np.argmin(tot))
        if tot[k] < best[0]:
            best = (tot[k], ((y0, y0 + k + 1, x0, x1), (y0 + k + 1, y1, x0, x1)))
    return max(v_whole - float(best[0]), 0.0), best[1][0], best[1][1]


def moment_table(radiance: np.ndarray) -> np.ndarray:
    """Summed-area table (H+1, W+1, 4) of E, E·dx, E·dy, E·dz of a checked lat-long map."""
    h, w = radiance.shape[:2]
    d, _ = latlong_geometry(h, w)
    e = energy_map(radiance)
    return summed_area_table(np.concatenate([e[..., None], e[..., None] * d], axis=2))


def variance_minimization_regions(moments_sat: np.ndarray, count: int) -> list[tuple[int, int, int, int]]:
    """The *count* rectangles (y0, y1, x0, x1) of the variance-minimising cut.

    moments_sat : the table of :func:`moment_table`, (H+1, W+1, 4).
    """
    s = moments_sat
    h, w = s.shape[0] - 1, s.shape[1] - 1
    seq = 0
    heap, done = [], []

    def push(rect):
        nonlocal seq
        cut = _best_cut(s, rect, h, w)
        seq += 1
        if cut is None:
            done.append((seq, rect))
        else:
            # Lit regions first (by variance saved), dark ones only when nothing else is left.
            lit = (s[rect[1], rect[3], 0] - s[rect[0], rect[3], 0] - s[rect[1], rect[2], 0]
                   + s[rect[0], rect[2], 0]) > 0
            heapq.heappush(heap, (0 if lit else 1, -cut[0], seq, rect, cut[1], cut[2]))

    push((0, h, 0, w))
    while heap and len(heap) + len(done) < count:
        _, _, _, _, a, b = heapq.heappop(heap)
        push(a)
        push(b)
    items = done + [(t[2], t[3]) for t in heap]
    return [r for _, r in sorted(items)]


def variance_minimization_Viriyothai2009(radiance, count: int) -> Lights:
    """Sample a lat-long radiance map (H, W, 3) into exactly *count* lights by variance minimisation.

    Parameters
    ----------
    radiance : (H, W, 3) linear radiance in iblkit's lat-long convention.
    count : number of lights N, 1 ≤ N ≤ H·W.

    Returns
    -------
    :class:`Lights`: N lights whose powers sum to the map's ∫ L dΩ.

    References
    ----------
    Viriyothai, K., & Debevec, P. (2009). Variance minimization light probe
    sampling. SIGGRAPH '09 Posters. doi:10.1145/1599301.1599393
    """
    a = check_map(radiance)
    h, w = a.shape[:2]
    n = check_count(count, h, w)
    rects = variance_minimization_regions(moment_table(a), n)
    return lights_from_rectangles(a, rects, method="variance", info={"regions": rects})
