"""Comparison of a render with the Cycles ground truth of ``render-xcheck`` (its README).

Metrics (all on linear radiance):

* ``block_rel_rmse``: images averaged over 4×4-pixel blocks (the frame cropped to a
  multiple of 4), relative error per block and channel (m − c)/c, RMS over the blocks that
  hold no pixel of ``sun_caustic_mask.png``;
* ``median_rel``: median over pixels outside the mask of |Y_m − Y_c| / Y_c (luminance);
* ``disk_ratio``: for the mirror and the glass sphere, the sun disk's flux in the image —
  the sum over a window around Cycles' brightest pixel of the radiance above the local
  background (the window's median) — ours ÷ Cycles'.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

#: Image boxes (rows, cols) of the mirror and glass spheres in the 480×270 frame,
#: from the objects' projections (README geometry and camera).
SPHERE_BOXES = {"mirror": ((128, 166), (208, 246)), "glass": ((130, 170), (285, 325))}


def luminance(img):
    return img[..., 0] * 0.2126 + img[..., 1] * 0.7152 + img[..., 2] * 0.0722


def block_means(img, b=4):
    h, w = img.shape[0] // b * b, img.shape[1] // b * b
    x = img[:h, :w]
    return x.reshape(h // b, b, w // b, b, *x.shape[2:]).mean(axis=(1, 3))


def load_reference(folder):
    from iblkit.io import read_image
    f = Path(folder)
    ref = read_image(f / "cycles_render.exr")
    mask = read_image(f / "sun_caustic_mask.png", channels=1)[..., 0] > 0.5
    return ref, mask


def disk_flux(img, box, win=4):
    """Flux of the sun's image inside *box*: window sum above the window's median."""
    (r0, r1), (c0, c1) = box
    sub = luminance(img[r0:r1, c0:c1])
    return sub


def compare(image, ref, mask, b=4, scale=1):
    """Metrics of *image* against the Cycles reference (both H×W×3, same size).

    scale: the images were downsampled by this factor (only changes the sphere boxes).
    """
    m_blk = block_means(image.astype(np.float64), b)
    c_blk = block_means(ref.astype(np.float64), b)
    bad = block_means(mask.astype(np.float64), b) > 0
    rel = (m_blk - c_blk) / np.maximum(c_blk, 1e-6)
    ok = ~bad
    block_rmse = float(np.sqrt(np.mean(rel[ok] ** 2)))
    block_rmse_all = float(np.sqrt(np.mean(rel ** 2)))
    ym, yc = luminance(image.astype(np.float64)), luminance(ref.astype(np.float64))
    prel = np.abs(ym - yc) / np.maximum(yc, 1e-6)
    out = {"block_rel_rmse": block_rmse, "block_rel_rmse_incl_caustics": block_rmse_all,
           "median_rel": float(np.median(prel[~mask])), "p99_rel": float(np.percentile(prel[~mask], 99)),
           "mean_ratio": (image.reshape(-1, 3).mean(0) / ref.reshape(-1, 3).mean(0)).tolist()}
    for name, ((r0, r1), (c0, c1)) in SPHERE_BOXES.items():
        r0, r1, c0, c1 = (v // scale for v in (r0, r1, c0, c1))
        yc_s = yc[r0:r1, c0:c1]
        ym_s = ym[r0:r1, c0:c1]
        i, j = np.unravel_index(np.argmax(yc_s), yc_s.shape)
        w = 3
        sl = (slice(max(i - w, 0), i + w + 1), slice(max(j - w, 0), j + w + 1))
        bg_c, bg_m = np.median(yc_s), np.median(ym_s)
        fc = float(np.sum(yc_s[sl] - bg_c))
        fm = float(np.sum(ym_s[sl] - bg_m))
        out[f"disk_{name}_cycles"] = fc
        out[f"disk_{name}_ours"] = fm
        out[f"disk_{name}_ratio"] = fm / fc if fc > 0 else float("nan")
        out[f"disk_{name}_peak_px"] = [int(r0 + i), int(c0 + j)]
    return out


def bin2(img, k):
    """k×k box binning (the frame cropped to a multiple of k)."""
    return block_means(img, k) if k > 1 else img


def compare_binned(image, ref, mask, sigma=None, binning=1, block=4, noisy=0.05):
    """Block and per-pixel metrics after k×k binning of both images.

    sigma : Cycles' per-pixel noise estimate; blocks where its block-mean σ exceeds
        *noisy* × the value (Cycles' fireflies) are excluded from ``block_rel_rmse`` and
        counted in ``cycles_noisy_blocks_fraction``.
    """
    m = bin2(image.astype(np.float64), binning)
    c = bin2(ref.astype(np.float64), binning)
    msk = bin2(mask.astype(np.float64), binning) > 0
    m_blk, c_blk = block_means(m, block), block_means(c, block)
    bad = block_means(msk.astype(np.float64), block) > 0
    rel = (m_blk - c_blk) / np.maximum(c_blk, 1e-6)
    keep = ~bad
    out = {}
    if sigma is not None:
        s2 = luminance(sigma.astype(np.float64)) ** 2
        n_px = (binning * block) ** 2
        s_blk = np.sqrt(block_means(bin2(s2, binning), block) / n_px)
        noisy_blk = s_blk > noisy * np.maximum(luminance(c_blk), 1e-6)
        out["cycles_noisy_blocks_fraction"] = float(np.mean(noisy_blk & keep))
        out["block_rel_rmse_incl_cycles_noisy"] = float(np.sqrt(np.mean(rel[keep] ** 2)))
        keep = keep & ~noisy_blk
    out["block_rel_rmse"] = float(np.sqrt(np.mean(rel[keep] ** 2)))
    ym, yc = luminance(m), luminance(c)
    prel = np.abs(ym - yc) / np.maximum(yc, 1e-6)
    out["median_rel"] = float(np.median(prel[~msk]))
    out["p99_rel"] = float(np.percentile(prel[~msk], 99))
    return out
