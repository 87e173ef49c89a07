"""Debevec 2005, "A Median Cut Algorithm for Light Probe Sampling".

The lat-long map is cut recursively into rectangles of equal luminous power
E = Y(L)·Δω (luminance times the pixel's exact solid angle, i.e. the paper's
cos(latitude) weighting done exactly). A region is cut

* across its longer side *measured on the sphere*: the longitude extent
  Δφ·cos(latitude of its centre) against the latitude extent Δθ,
* at the column (row) where the power on either side is closest to half,
  found from a summed-area table in O(width) per cut,

and every region gives one light at its power centroid (the normalised
E-weighted mean of the pixel directions, which is the paper's "energy
centroid" measured on the sphere rather than in image coordinates).

Exactly N lights for any N ≥ 1: the paper cuts every region once per
iteration (N = 2^k). Here the region with the most power is cut next
(ties broken by creation order), which for N = 2^k gives the paper's
regions up to pixel discretisation (after k levels every region holds
≈ E/2^k, more than any child) and for other N the same tree part-way
through its next level. A one-pixel region is
never cut, so N ≤ H·W lights are always reached.
"""
from __future__ import annotations

import heapq

import numpy as np

from iblkit.lights._common import (Lights, check_count, check_map, latlong_geometry, lights_from_rectangles,
                                   luminance, summed_area_table)


def _rect_sum(s: np.ndarray, y0: int, y1: int, x0: int, x1: int):
    return s[y1, x1] - s[y0, x1] - s[y1, x0] + s[y0, x0]


def _median_split(s: np.ndarray, rect, h: int, w: int):
    """Cut *rect* (y0, y1, x0, x1) in two of equal power along its longer spherical side."""
    y0, y1, x0, x1 = rect
    ny, nx = y1 - y0, x1 - x0
    theta_c = np.pi * 0.5 * (y0 + y1) / h
    lon = nx * (2.0 * np.pi / w) * np.sin(theta_c)   # Δφ cos(latitude) = Δφ sin θ
    lat = ny * (np.pi / h)
    along_x = nx > 1 and (ny == 1 or lon >= lat)
    if along_x:
        # Power left of column x0+k for k = 0 … nx (a prefix along the row of S).
        prof = (s[y1, x0:x1 + 1] - s[y0, x0:x1 + 1]) - (s[y1, x0] - s[y0, x0])
    else:
        prof = (s[y0:y1 + 1, x1] - s[y0:y1 + 1, x0]) - (s[y0, x1] - s[y0, x0])
    n = prof.shape[0] - 1
    total = prof[-1]
    if total > 0:
        k = int(np.searchsorted(prof, 0.5 * total))
        # The cut nearest the median, keeping both halves non-empty.
        if k > 0 and abs(prof[k - 1] - 0.5 * total) <= abs(prof[min(k, n)] - 0.5 * total):
            k -= 1
        k = min(max(k, 1), n - 1)
    else:
        k = n // 2        # a dark region: halve it geometrically
    if along_x:
        return (y0, y1, x0, x0 + k), (y0, y1, x0 + k, x1)
    return (y0, y0 + k, x0, x1), (y0 + k, y1, x0, x1)


def median_cut_regions(energy_sat: np.ndarray, count: int) -> list[tuple[int, int, int, int]]:
    """The *count* rectangles (y0, y1, x0, x1) of Debevec's median cut.

    energy_sat : summed-area table (H+1, W+1) of the energy E = Y(L)·Δω of the map.
    """
    s = energy_sat
    h, w = s.shape[0] - 1, s.shape[1] - 1
    seq = 0
    heap = [(-_rect_sum(s, 0, h, 0, w), seq, (0, h, 0, w))]
    done = []
    while heap and len(heap) + len(done) < count:
        neg_e, _, rect = heapq.heappop(heap)
        y0, y1, x0, x1 = rect
        if (y1 - y0) * (x1 - x0) == 1:
            done.append(rect)     # a single pixel cannot be cut
            continue
        for child in _median_split(s, rect, h, w):
            seq += 1
            heapq.heappush(heap, (-_rect_sum(s, *child), seq, child))
    return done + [r for _, _, r in sorted(heap, key=lambda t: t[1])]


def median_cut_Debevec2005(radiance, count: int) -> Lights:
    """Sample a lat-long radiance map (H, W, 3) into exactly *count* lights by median cut.

    Parameters
    ----------
    radiance : (H, W, 3) linear radiance in iblkit's lat-long convention.
    count : number of lights N, 1 ≤ N ≤ H·W.

    Returns
    -------
    :class:`Lights`: N lights whose powers sum to the map's ∫ L dΩ.

    References
    ----------
    Debevec, P. (2005). A Median Cut Algorithm for Light Probe Sampling.
    SIGGRAPH 2005 Posters / ICT technical report.
    """
    a = check_map(radiance)
    h, w = a.shape[:2]
    n = check_count(count, h, w)
    _, om = latlong_geometry(h, w)
    lum = luminance(a)
    rects = median_cut_regions(summed_area_table(lum * om), n)
    return lights_from_rectangles(a, rects, method="median-cut", info={"regions": rects}, lum=lum)
