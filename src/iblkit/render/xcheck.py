"""Comparison of a render with the Cycles ground truth of ``render-xcheck`` (its README).

Metrics (:func:`compare_binned`, all on linear radiance, after optional k×k binning):

* ``block_rel_rmse``: images averaged over 4×4-pixel blocks (the frame cropped to a
  multiple of 4), relative error per block and channel (m − c)/c, RMS over the blocks that
  hold no pixel of ``sun_caustic_mask.png`` and are not dominated by either renderer's noise
  (``block_rel_rmse_all`` keeps the noisy ones);
* ``median_rel`` / ``p99_rel``: median / 99th percentile over pixels outside the mask of
  |Y_m − Y_c| / Y_c (luminance);
* ``caustic_mask_sum_ratio``, ``noisy_blocks_sum_ratio``: what is left out above, compared
  statistically (summed radiance, ours ÷ Cycles').

:func:`sphere_sun_pixel` is an independent (numpy, no Mitsuba) estimate of the sun disk
seen in the mirror and glass spheres.
"""
from __future__ import annotations

import numpy as np


def luminance(img):
    """Rec. 709 luminance of an RGB image (…, 3) → (…)."""
    return img[..., 0] * 0.2126 + img[..., 1] * 0.7152 + img[..., 2] * 0.0722


def block_means(img, b=4):
    """Means over b×b-pixel blocks (the frame cropped to a multiple of b), (H//b, W//b[, C])."""
    h, w = img.shape[0] // b * b, img.shape[1] // b * b
    x = img[:h, :w]
    return x.reshape(h // b, b, w // b, b, *x.shape[2:]).mean(axis=(1, 3))


def bin2(img, k):
    """k×k box binning (the frame cropped to a multiple of k)."""
    return block_means(img, k) if k > 1 else img


def compare_binned(image, ref, mask, sigma=None, binning=1, block=4, noisy=0.05, ours_sigma=None):
    """Block and per-pixel metrics after k×k binning of both images.

    sigma, ours_sigma : per-pixel noise estimates of Cycles' render and of ours (|A − B|/2
        of two independent halves). Blocks where either block-mean σ exceeds *noisy* × the
        value — fireflies, i.e. sun caustics through the mirror/glass found by chance, which
        no finite sample count of the *other* renderer matches — are left out of
        ``block_rel_rmse`` and counted in ``noisy_blocks_fraction`` (Cycles' alone:
        ``cycles_noisy_blocks_fraction``); ``block_rel_rmse_all`` keeps them.
    """
    m = bin2(image.astype(np.float64), binning)
    c = bin2(ref.astype(np.float64), binning)
    msk = bin2(mask.astype(np.float64), binning) > 0
    m_blk, c_blk = block_means(m, block), block_means(c, block)
    bad = block_means(msk.astype(np.float64), block) > 0
    rel = (m_blk - c_blk) / np.maximum(c_blk, 1e-6)
    keep = ~bad
    out = {"block_rel_rmse_all": float(np.sqrt(np.mean(rel[keep] ** 2)))}
    n_px = (binning * block) ** 2

    def noisy_blocks(sig, val_blk):
        s2 = luminance(sig.astype(np.float64)) ** 2
        s_blk = np.sqrt(block_means(bin2(s2, binning), block) / n_px)
        return s_blk > noisy * np.maximum(luminance(val_blk), 1e-6)

    drop = np.zeros_like(keep)
    if sigma is not None:
        nc = noisy_blocks(sigma, c_blk)
        out["cycles_noisy_blocks_fraction"] = float(np.mean(nc & keep))
        drop |= nc
    if ours_sigma is not None:
        no = noisy_blocks(ours_sigma, m_blk)
        out["ours_noisy_blocks_fraction"] = float(np.mean(no & keep))
        drop |= no
    out["noisy_blocks_fraction"] = float(np.mean(drop & keep))
    keep = keep & ~drop
    out["block_rel_rmse"] = float(np.sqrt(np.mean(rel[keep] ** 2)))
    # the dropped blocks, statistically: their summed radiance, ours / Cycles
    dk = drop & ~bad
    out["noisy_blocks_sum_ratio"] = float(luminance(m_blk)[dk].sum() / max(luminance(c_blk)[dk].sum(), 1e-12)) \
        if dk.any() else 1.0
    ym, yc = luminance(m), luminance(c)
    # inside the caustic mask only statistically: the summed radiance, ours / Cycles
    out["caustic_mask_sum_ratio"] = float(ym[msk].sum() / max(yc[msk].sum(), 1e-12)) if msk.any() else 1.0
    prel = np.abs(ym - yc) / np.maximum(yc, 1e-6)
    out["median_rel"] = float(np.median(prel[~msk]))
    out["p99_rel"] = float(np.percentile(prel[~msk], 99))
    return out


def render_halves(scene, spp, seeds=(11, 12), **kw):
    """Two independent renders of spp/2 each → (mean image, per-pixel σ of the mean = |A − B|/2)."""
    from iblkit.render import render
    a = render(scene, spp=max(spp // 2, 1), seed=seeds[0], aovs=(), **kw).image.astype(np.float64)
    b = render(scene, spp=max(spp // 2, 1), seed=seeds[1], aovs=(), **kw).image.astype(np.float64)
    return ((a + b) / 2).astype(np.float32), (np.abs(a - b) / 2).astype(np.float32)


def _fresnel_dielectric(cos_i, eta):
    """Unpolarised Fresnel reflectance, light going from index 1 into η (or out of it if η < 1)."""
    cos_i = np.abs(cos_i)
    sin_t2 = (1 - cos_i ** 2) / eta ** 2
    tir = sin_t2 >= 1
    cos_t = np.sqrt(np.maximum(1 - sin_t2, 0))
    rs = (cos_i - eta * cos_t) / (cos_i + eta * cos_t)
    rp = (eta * cos_i - cos_t) / (eta * cos_i + cos_t)
    return np.where(tir, 1.0, 0.5 * (rs ** 2 + rp ** 2)), cos_t, tir


def pinhole_directions(cam: dict, xs, ys) -> np.ndarray:
    """Unit directions (..., 3) of a pinhole camera's rays through film points (xs, ys) in pixels
    (x right, y down, pixel centres at +0.5), in numpy, no Mitsuba: the camera of the independent
    references. cam: position, look_at, up, vfov_deg, width, height (a scene file's camera)."""
    pos = np.asarray(cam["position"], float)
    f = np.asarray(cam["look_at"], float) - pos
    f /= np.linalg.norm(f)
    r = np.cross(f, cam["up"])
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    t = np.tan(np.radians(cam["vfov_deg"] / 2))
    W, H = cam["width"], cam["height"]
    xs, ys = np.asarray(xs, float), np.asarray(ys, float)
    d = f + ((2 * xs / W - 1) * t * W / H)[..., None] * r + ((1 - 2 * ys / H) * t)[..., None] * u
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def sphere_sun_pixel(pixel, center, radius, sun_dir, diameter_deg, radiance, kind="mirror",
                     reflectivity=0.9, ior=1.5, n=1 << 22, max_events=8, camera=None, seed=0):
    """Independent estimate of the sun disk's radiance in one pixel, seen in an *analytic* sphere.

    A numpy ray tracer, no Mitsuba: n stratified-random rays over the pixel (pinhole camera of
    the render-xcheck README, box filter), the sphere's specular tree followed deterministically
    (mirror: reflect × reflectivity; glass: Fresnel split into reflected and refracted branches,
    up to *max_events* interface events), every branch leaving the sphere inside the sun's cone
    adds its weight × radiance. Other objects are not traced (the escaping rays point to the sky).
    The mesh spheres of the scene have interpolated normals, so expect agreement to a few %.
    """
    cam = camera or {"position": (0, 1.3, 4.2), "look_at": (0, 0.35, 0), "up": (0, 1, 0), "vfov_deg": 40.0,
                     "width": 480, "height": 270}
    pos = np.asarray(cam["position"], float)
    rng = np.random.default_rng(seed)
    row, col = pixel
    d = pinhole_directions(cam, col + rng.random(n), row + rng.random(n))
    s = np.asarray(sun_dir, float) / np.linalg.norm(sun_dir)
    two_omc = 2 * 2 * np.sin(np.radians(diameter_deg / 4)) ** 2
    c = np.asarray(center, float)
    # first hit (from outside)
    oc = pos - c
    b = d @ oc
    disc = b * b - (oc @ oc - radius ** 2)
    hit = disc > 0
    d, b, disc = d[hit], b[hit], disc[hit]
    p = pos + d * (-b - np.sqrt(disc))[:, None]
    total = 0.0
    # branches: (points, directions, weights, inside?)
    stack = [(p, d, np.ones(len(d)), False)]
    events = 0
    while stack and events < max_events:
        nxt = []
        for p, d, w, inside in stack:
            nrm = (p - c) / radius
            cos_i = np.einsum("ij,ij->i", d, nrm)
            if kind == "mirror":
                refl = d - 2 * cos_i[:, None] * nrm
                wr = w * reflectivity
                nxt.append((p, refl, wr, False, True))
                continue
            eta = 1 / ior if inside else ior
            Fr, cos_t, tir = _fresnel_dielectric(cos_i, eta)
            refl = d - 2 * cos_i[:, None] * nrm
            nxt.append((p, refl, w * Fr, inside, not inside))
            # refraction: n_out facing the incoming side
            nn = np.where((cos_i < 0)[:, None], nrm, -nrm)
            ci = np.abs(cos_i)
            tdir = d / eta + (ci / eta - cos_t)[:, None] * nn
            ok = ~tir
            if ok.any():
                nxt.append((p[ok], tdir[ok] / np.linalg.norm(tdir[ok], axis=1, keepdims=True),
                            (w * (1 - Fr))[ok], not inside, inside))
        stack = []
        events += 1
        for p, d, w, inside, leaving in nxt:
            if leaving:   # the branch goes out to the sky: does it land in the sun's cone?
                inc = np.einsum("ij,ij->i", d - s, d - s) <= two_omc
                total += w[inc].sum()
            else:         # travels inside: the next intersection with the sphere from within
                oc = p - c
                bb = np.einsum("ij,ij->i", d, oc)
                cc = np.einsum("ij,ij->i", oc, oc) - radius ** 2
                tt = -bb + np.sqrt(np.maximum(bb * bb - cc, 0))
                stack.append((p + d * tt[:, None], d, w, True))
    return np.asarray(radiance, float) * total / n
