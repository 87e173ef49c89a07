"""Comparison of a composite with ground truth (the synthetic shoots' Cycles renders).

Definitions (used by the tests, the benchmark and ``composite_shoot``'s report):

* relative RMSE over a region: √(Σ (c − t)²) / √(Σ t²) over the region's
  pixels and channels (an energy-normalised RMSE: one number per image).
  Pixels where either estimate is not converged — the sparse caustic
  fireflies (sun light via the mirror or glass onto a diffuse surface, found
  only by rare paths), flagged by the truth's or the composite's own
  two-half noise estimate (|relnoise| > 0.1 for the 2048-spp truth, > 0.5,
  an outlier, for the composite), and the sun's
  sub-pixel glint in the mirror — are excluded and counted
  (``excluded_pixels``); "…_all" keeps them.
* shadow region: pixels outside the objects (object_mask = 0) where the truth
  differs from the plate by more than 5 % (mean over channels of |t − p| / p).
* albedo: median over fully covered ground pixels (truth alpha = 1 and our
  coverage = 1) of the per-channel relative error |ρ − ρ_t| / ρ_t.
"""
from __future__ import annotations

import numpy as np


def relative_rmse(c: np.ndarray, t: np.ndarray, mask: np.ndarray | None = None) -> float:
    """√(Σ(c − t)²) / √(Σt²) over the pixels where *mask* (H, W) is true (all if None)."""
    c = np.asarray(c, np.float64)
    t = np.asarray(t, np.float64)
    if mask is not None:
        c, t = c[mask], t[mask]
    den = np.sqrt(np.sum(t * t))
    return float(np.sqrt(np.sum((c - t) ** 2)) / den) if den > 0 else float("nan")


def shadow_region(truth: np.ndarray, plate: np.ndarray, object_mask: np.ndarray, threshold: float = 0.05):
    """Pixels off the objects where the truth differs from the plate by more than *threshold*."""
    rel = np.abs(np.asarray(truth, np.float64) - plate) / np.maximum(np.abs(plate), 1e-30)
    return (rel.mean(-1) > threshold) & (np.asarray(object_mask) <= 0)


def unconverged_truth(truth_path, relnoise_path=None, plate_max: float | None = None, *, noise_cut: float = 0.1,
                      glint_factor: float = 10.0) -> np.ndarray:
    """Full-resolution mask of truth pixels not fit to compare against, (H, W) bool.

    * |relnoise| > noise_cut in any channel: the truth's own two halves
      disagree by more than 10 % (caustic fireflies, unconverged);
    * truth > glint_factor × the plate's maximum ``plate_max``: a direct specular image of
      the sun (a sub-pixel glint in a mirror or glass object), whose value a
      renderer with independent random samples finds with a Poisson error of
      1/√(hits) (a 1 %-of-a-pixel glint gets ~3 hits at 256 spp).
    """
    from iblkit.io import load_image
    T = load_image(truth_path).pixels[..., :3]
    bad = np.zeros(T.shape[:2], bool)
    if relnoise_path is not None:
        N = load_image(relnoise_path).pixels[..., :3]
        bad |= np.abs(N).max(-1) > noise_cut
    if plate_max is not None:
        bad |= T.max(-1) > glint_factor * plate_max
    return bad


def truth_metrics(composite, albedo, coverage, plate, truth: dict, *, noise_cut: float = 0.1,
                  relnoise: np.ndarray | None = None, firefly_cut: float = 0.5) -> dict:
    """Numbers against a shoot's truth files (paths in *truth*: composite, albedo, object_mask, relnoise).

    The truth may have a higher resolution than *composite* by an integer
    factor (box-downsampled to compare; an excluded full-resolution pixel
    excludes its block). *relnoise*: the composite's own two-half noise
    estimate; its fireflies (|relnoise| > firefly_cut = 0.5: one half over 3×
    the other, e.g. a caustic sample the truth does not share) are excluded
    too and counted separately. The cut is an outlier test, not a noise
    level: ordinary noise at 64 spp stays far below it, so fewer samples do
    not buy a better score by exclusion.
    """
    from iblkit.io import load_image
    out = {}
    T = load_image(truth["composite"]).pixels[..., :3]
    f = T.shape[0] // composite.shape[0]
    # the full-resolution plate's maximum (a downsampled plate's is lower)
    plate_max = float(np.max(load_image(truth["plate"]).pixels)) if "plate" in truth else float(np.max(plate))
    bad = unconverged_truth(truth["composite"], truth.get("relnoise"), plate_max, noise_cut=noise_cut)
    if f > 1:
        T = box_downsample(T, f)
        bad = box_downsample(bad[..., None].astype(np.float32), f)[..., 0] > 0
    out["excluded_truth_pixels"] = int(bad.sum())
    if relnoise is not None:
        ours = np.abs(relnoise).max(-1) > firefly_cut
        out["excluded_composite_pixels"] = int((ours & ~bad).sum())
        bad = bad | ours
    conv = ~bad
    M = None
    if "object_mask" in truth:
        M = load_image(truth["object_mask"]).pixels[..., 0]
        if f > 1:
            M = box_downsample(M[..., None], f)[..., 0]
    out["rel_rmse_image"] = relative_rmse(composite, T, conv)
    out["rel_rmse_image_all"] = relative_rmse(composite, T)
    out["excluded_pixels"] = int(bad.sum())
    if M is not None:
        sh = shadow_region(T, plate, M)
        out["shadow_pixels"] = int(sh.sum())
        out["rel_rmse_shadow"] = relative_rmse(composite, T, sh & conv)
        out["rel_rmse_shadow_all"] = relative_rmse(composite, T, sh)
        obj = M > 0
        out["rel_rmse_objects"] = relative_rmse(composite, T, obj & conv)
        out["rel_rmse_outside_objects"] = relative_rmse(composite, T, ~obj & conv)
    if "albedo" in truth:
        A = load_image(truth["albedo"]).pixels
        if f > 1:
            A = box_downsample_albedo(A, f)
        sel = (A[..., 3] >= 0.999) & (coverage >= 1.0) & (A[..., :3] > 0).all(-1)
        if sel.any():
            rel = np.abs(albedo[sel] - A[sel][:, :3]) / A[sel][:, :3]
            out["albedo_median_rel_error"] = float(np.median(rel))
            out["albedo_p90_rel_error"] = float(np.quantile(rel, 0.9))
            out["albedo_bias"] = (np.median(albedo[sel] / A[sel][:, :3], axis=0) - 1).tolist()
            out["albedo_pixels"] = int(sel.sum())
    return out


def box_downsample(img: np.ndarray, f: int) -> np.ndarray:
    """Mean over f×f blocks: a box-filtered plate at 1/f resolution is the box mean of the full one."""
    if f <= 1:
        return np.asarray(img, np.float32)
    h, w = img.shape[0] // f * f, img.shape[1] // f * f
    a = np.asarray(img[:h, :w], np.float64)
    return a.reshape(h // f, f, w // f, f, -1).mean(axis=(1, 3)).astype(np.float32)


def box_downsample_albedo(rgba: np.ndarray, f: int) -> np.ndarray:
    """Downsample a (albedo RGB, coverage A) image: coverage-weighted albedo mean, mean coverage."""
    a = np.asarray(rgba, np.float64)
    w = a[..., 3:4]
    num = box_downsample(a[..., :3] * w, f)
    cov = box_downsample(w, f)
    return np.concatenate([np.where(cov > 0, num / np.maximum(cov, 1e-30), 0.0), cov], -1).astype(np.float32)
