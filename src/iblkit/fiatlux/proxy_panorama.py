"""Which probe each proxy cell took its radiance from, as a panorama (chapter §6.2.3).

The bake blends every probe that sees a cell with weights w_k
(:mod:`iblkit.fiatlux.bake`); the cell's *dominant* probe is the one of the
largest weight, and its share w_max / Σ w says how much of the cell is that
probe alone (1 = one probe, 1/K = K probes equally). Cells no probe saw are
filled from the nearest seen cell and are reported as unseen.

:func:`coverage_latlong` shows this as the room seen from one point (by
default the mean probe position): each pixel of a lat-long map (iblkit's
convention, H × 2H) is the proxy cell its ray meets first. Written by
``iblkit lights --sources --scene`` as ``proxy_coverage.exr`` (channels
R = dominant probe index, −1 for unseen cells; G = its share; B = 1 where
unseen) and ``proxy_radiance.exr`` (the baked radiance, same view).
"""
from __future__ import annotations

import numpy as np

#: height of the coverage panoramas, pixels (width = 2 × height)
COVERAGE_HEIGHT = 128


def dominant_probe(bake) -> tuple[np.ndarray, np.ndarray]:
    """Per atlas cell: index of the probe of the largest blend weight (−1: unseen) and its share of Σ w."""
    W = np.stack([v.weight for v in bake.views]) if bake.views else np.zeros((0, len(bake.unseen)))
    tot = W.sum(axis=0)
    best = np.argmax(W, axis=0) if len(W) else np.zeros(len(bake.unseen), np.int64)
    share = np.where(tot > 0, W.max(axis=0) / np.where(tot > 0, tot, 1.0), 0.0) if len(W) else tot
    return np.where(tot > 0, best, -1).astype(np.int64), share


def coverage_latlong(bake, proxy, viewpoint=None, height: int = COVERAGE_HEIGHT) -> dict:
    """The bake seen from *viewpoint* (world, default the mean probe position) as lat-long maps.

    Returns {"coverage": (H, 2H, 3) float32 [probe index | share | unseen], "radiance": (H, 2H, 3)
    float32, "viewpoint": [x, y, z], "per_probe": [{"probe", "cells", "area_m2"}] (cells where each
    probe dominates, over the whole atlas), "unseen_cells", "unseen_area_m2"}.
    """
    from iblkit import probe
    from iblkit.fiatlux.bake import cell_of
    from iblkit.fiatlux.raycast import intersect, proxy_scene
    if viewpoint is None:
        pos = [v.origin.mean(axis=0) if v.origin is not None else None for v in bake.views]
        pos = [p for p in pos if p is not None]
        viewpoint = np.mean(pos, axis=0) if pos else proxy.vertices.mean(axis=0)
    vp = np.asarray(viewpoint, np.float64)
    d, _ = probe.directions("latlong", height, 2 * height)
    d = d.reshape(-1, 3)
    t, tri, b1, b2 = intersect(proxy_scene(proxy), np.broadcast_to(vp, d.shape), d)
    hit = tri >= 0
    cell = np.zeros(len(d), np.int64)
    cell[hit] = cell_of(bake.atlas, tri[hit], b1[hit], b2[hit])
    best, share = dominant_probe(bake)
    unseen = bake.unseen
    cov = np.zeros((len(d), 3), np.float32)
    cov[:, 0] = np.where(hit, np.where(unseen[cell], -1, best[cell]), -1)
    cov[:, 1] = np.where(hit & ~unseen[cell], share[cell], 0.0)
    cov[:, 2] = np.where(hit, unseen[cell], 1.0)
    rad = np.where(hit[:, None], bake.radiance[cell], 0.0).astype(np.float32)
    A = bake.atlas.area
    per = [{"probe": v.name, "cells": int(((best == k) & ~unseen).sum()),
            "area_m2": float(A[(best == k) & ~unseen].sum())} for k, v in enumerate(bake.views)]
    return {"coverage": cov.reshape(height, 2 * height, 3), "radiance": rad.reshape(height, 2 * height, 3),
            "viewpoint": vp.tolist(), "per_probe": per, "unseen_cells": int(unseen.sum()),
            "unseen_area_m2": float(A[unseen].sum())}
