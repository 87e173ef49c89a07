"""Re-render a probe from its position: the baked proxy without the sources plus the area lights (§6.2.3).

The check that the light model keeps what the probes saw: each probe pixel's rays (leaving the ball's
surface, :func:`iblkit.fiatlux.coverage.subrays`) meet either a light (its radiance, as the renderer
draws it: an opaque shape) or the proxy (the bake's ``lighting``, the radiance non-camera rays get).
The result is compared block by block with the probe image, against the image's own noise.
"""
from __future__ import annotations

import numpy as np


def rerender_probe(p: dict, size: int, bake, proxy_sc, lights, ss: int = 8) -> np.ndarray:
    """Probe *p* re-rendered at *size* × *size* (mirror ball), ss² rays per pixel → (size, size, 3)."""
    from iblkit.fiatlux.bake import cell_of
    from iblkit.fiatlux.coverage import hit_light, subrays
    from iblkit.fiatlux.raycast import intersect
    ii, jj = np.mgrid[0:size, 0:size]
    r = subrays(p, size, ii.ravel(), jj.ravel(), ss)
    t, tri, b1, b2 = intersect(proxy_sc, r["S"], r["D"])
    ok = r["ok"] & (tri >= 0)
    L = np.zeros((len(t), 3))
    cell = cell_of(bake.atlas, np.maximum(tri, 0), b1, b2)
    L[ok] = bake.lighting[cell[ok]]
    nearest = np.where(ok, t, np.inf)
    for light in lights:
        hit, tl, _ = hit_light(light, r["S"], r["D"])
        hit &= r["ok"] & (tl < nearest)
        L[hit] = light["radiance"]
        nearest = np.where(hit, tl, nearest)
    return np.stack([np.bincount(r["pixel"], L[:, c], minlength=size * size) for c in range(3)], 1) \
        .reshape(size, size, 3) / (ss * ss)


def pixel_noise(image: np.ndarray) -> float:
    """Relative noise of one pixel of a rendered probe: the robust spread (MAD × 1.4826) of each pixel's
    luminance against the mean of its four neighbours, relative to it, divided by √(1 + 1/4) (the
    neighbours' own noise); smooth shading and texture add little at this scale."""
    Y = np.asarray(image)[..., :3] @ np.array([0.2126, 0.7152, 0.0722])
    c = Y[1:-1, 1:-1]
    lap = c - 0.25 * (Y[:-2, 1:-1] + Y[2:, 1:-1] + Y[1:-1, :-2] + Y[1:-1, 2:])
    ok = c > 0
    return float(np.median(np.abs(lap[ok] / c[ok])) * 1.4826 / np.sqrt(1.25))


def compare_with_probe(p: dict, image: np.ndarray, bake, proxy_sc, lights, size: int = 64,
                       well_r2: float = 0.985) -> dict:
    """Block means of the probe (b × b pixels, b = N / size) against :func:`rerender_probe`, over the
    blocks wholly inside the well-sampled field (u² + v² ≤ *well_r2*).

    Returns ``z`` (per block: relative residual / the block's relative noise σ_px / b), ``median_abs_z``,
    ``fraction_over_3`` (blocks beyond 3 σ), ``total_ratio`` (3,) (Σ model / Σ image), ``noise_block``.
    """
    n = image.shape[0]
    b = n // size
    model = rerender_probe(p, size, bake, proxy_sc, lights)
    obs = np.asarray(image, np.float64)[: size * b, : size * b, :3].reshape(size, b, size, b, 3).mean((1, 3))
    ii, jj = np.mgrid[0:size, 0:size]
    u, v = (jj + 0.5) * 2 / size - 1, 1 - (ii + 0.5) * 2 / size
    well = (np.abs(u) + 1 / size) ** 2 + (np.abs(v) + 1 / size) ** 2 <= well_r2
    w = np.array([0.2126, 0.7152, 0.0722])
    Ym, Yo = model @ w, obs @ w
    sigma = pixel_noise(image) / b
    z = (Ym - Yo) / np.maximum(Yo, 1e-12) / sigma
    zw = np.abs(z[well])
    return {"z": np.where(well, z, 0.0), "median_abs_z": float(np.median(zw)), "fraction_over_3": float((zw > 3).mean()),
            "total_ratio": (model[well].sum(0) / obs[well].sum(0)).tolist(), "noise_block": sigma,
            "blocks": int(well.sum())}
