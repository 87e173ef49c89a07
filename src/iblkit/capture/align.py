"""Translational alignment of hand-held brackets: Ward 2003, median threshold bitmaps (MTB).

Ward, "Fast, robust image registration for compositing high dynamic range
photographs from hand-held exposures", JGT 8(2), 2003. Each frame is reduced
to a gray image, thresholded at its median (a bitmap that is nearly the same
for every exposure, unlike edges or intensities; another shared percentile for
mostly black or clipped frames, as the paper suggests), with an exclusion bitmap
masking pixels within ±*exclusion* gray levels of the median (noise). Offsets
are found coarse to fine on an image pyramid: at each level the current
offset (doubled) is refined by the one of the 9 neighbouring shifts that
minimises the number of differing, non-excluded bits.
"""
from __future__ import annotations

import numpy as np

from iblkit.capture.frames import FrameInfo, read_frame_pixels
from iblkit.progress import progress


def ward2003_gray(px: np.ndarray, max_code: float | None, encode: bool | None = None) -> np.ndarray:
    """Ward's gray image (54 R + 183 G + 19 B)/256, scaled to 0 … 255, float32 (H, W).

    Ward works on 8-bit camera images, gamma-encoded. Linear data (16-bit, RAW, float: *encode* None
    means "more than 8 bits") are gamma-encoded (x^(1/2.2)) first, so that the ±*exclusion* gray levels
    around the threshold mean the same relative noise band as for a camera JPEG; otherwise a short linear
    exposure lies within a few levels of black and its bitmaps are all excluded. Bitmaps depend only on
    the ranks of the pixels, which a monotonic encoding keeps.
    """
    a = px.astype(np.float32)
    g = a[:, :, 0] if a.shape[2] == 1 else (54 * a[:, :, 0] + 183 * a[:, :, 1] + 19 * a[:, :, 2]) / 256
    top = max_code if max_code else float(np.percentile(g, 99.9) or 1.0)
    if encode is None:
        encode = max_code is None or max_code > 255
    if encode:
        return np.power(np.clip(g * np.float32(1.0 / top), 0, 1), np.float32(1 / 2.2)) * np.float32(255.0)
    return g * np.float32(255.0 / top)


def _bitmaps(gray: np.ndarray, exclusion: float, above: float = 0.5):
    """Threshold bitmap (the brightest *above* fraction of pixels: 0.5 = Ward's median) and exclusion bitmap."""
    t = np.median(gray) if above == 0.5 else np.quantile(gray, 1.0 - above)
    return gray > t, np.abs(gray - t) > exclusion


def _threshold_fraction(reference: np.ndarray, image: np.ndarray, exclusion: float) -> float:
    """Fraction of pixels to put above the threshold, the same for both images (their ranks agree).

    Ward's median (0.5) unless one image is mostly black or mostly clipped: then the median sits in the
    pile of black (or white) pixels and its bitmap is noise. Ward (2003, §2.2) suggests another percentile
    for such frames; here the threshold moves into the pixels clearly off the pile: half of the fraction
    of pixels more than 2·*exclusion* above the darkest percentile (below the brightest) of either image.
    """
    dark, bright = 0.5, 0.5
    for g in (reference, image):
        lo, hi = np.percentile(g, [1.0, 99.0])
        dark = min(dark, 0.5 * float(np.mean(g > lo + 2 * exclusion)))
        bright = max(bright, 1.0 - 0.5 * float(np.mean(g < hi - 2 * exclusion)))
    if dark < 0.5:
        return dark
    return bright


def _shift_bits(b: np.ndarray, dy: int, dx: int) -> np.ndarray:
    out = np.zeros_like(b)
    h, w = b.shape
    ys, yd = (slice(0, h - dy), slice(dy, h)) if dy >= 0 else (slice(-dy, h), slice(0, h + dy))
    xs, xd = (slice(0, w - dx), slice(dx, w)) if dx >= 0 else (slice(-dx, w), slice(0, w + dx))
    out[yd, xd] = b[ys, xs]
    return out


def _pyramid(gray: np.ndarray, levels: int):
    pyr = [gray]
    for _ in range(levels):
        g = pyr[-1]
        h, w = (g.shape[0] // 2) * 2, (g.shape[1] // 2) * 2
        if h < 8 or w < 8:
            break
        g = g[:h, :w]
        pyr.append(0.25 * (g[0::2, 0::2] + g[1::2, 0::2] + g[0::2, 1::2] + g[1::2, 1::2]))
    return pyr


def _informative(gray: np.ndarray, exclusion: float, above: float = 0.5, min_fraction: float = 0.002) -> bool:
    """A bitmap can only align if enough pixels lie clearly on each side of its threshold.

    In a black (or white) frame nothing lies clearly off the pile of clipped pixels, the exclusion
    bitmap masks almost everything, and every shift would score ~0 errors.
    """
    t = np.median(gray) if above == 0.5 else np.quantile(gray, 1.0 - above)
    n_above = np.count_nonzero(gray > t + exclusion)
    n_below = np.count_nonzero(gray < t - exclusion)
    return min(n_above, n_below) >= min_fraction * gray.size


def ward2003_offset(reference: np.ndarray, image: np.ndarray, max_bits: int = 6,
                    exclusion: float = 4.0) -> tuple[int, int]:
    """Offset (dy, dx) in pixels that moves *image* onto *reference* (both gray (H, W), 0 … 255).

    Searches shifts up to ±(2**max_bits − 1) pixels (Ward's ``GetExpShift``). The threshold is the
    median, or another percentile shared by both images where one is mostly black or clipped
    (:func:`_threshold_fraction`). Returns (0, 0) when either image is too dark or too bright to tell
    (fewer than 0.2 % of its pixels clearly above and below the threshold).
    """
    q = _threshold_fraction(reference, image, exclusion)
    if not (_informative(reference, exclusion, q) and _informative(image, exclusion, q)):
        return 0, 0
    # each pyramid level has ¼ of the pixels: stop while the minority side of the threshold still holds
    # ≥ 16 pixels at the coarsest level (a few bright windows in a dark frame vanish in a 12×8 image)
    minority = min(q, 1.0 - q) * reference.size
    max_bits = max(1, min(max_bits, int(np.log(max(minority, 1.0) / 16.0) / np.log(4.0))))
    pr, pi = _pyramid(reference, max_bits), _pyramid(image, max_bits)
    n = min(len(pr), len(pi))
    dy = dx = 0
    for lev in range(n - 1, -1, -1):
        tb1, eb1 = _bitmaps(pr[lev], exclusion, q)
        tb2, eb2 = _bitmaps(pi[lev], exclusion, q)
        dy, dx = 2 * dy, 2 * dx
        best, best_err = (dy, dx), None
        for sy in (-1, 0, 1):
            for sx in (-1, 0, 1):
                ty, tx = dy + sy, dx + sx
                diff = (tb1 ^ _shift_bits(tb2, ty, tx)) & eb1 & _shift_bits(eb2, ty, tx)
                err = int(np.count_nonzero(diff))
                if best_err is None or err < best_err:
                    best, best_err = (ty, tx), err
        dy, dx = best
    return dy, dx


def ward2003_align_stack(infos: list[FrameInfo], max_bits: int = 6, exclusion: float = 4.0) -> list:
    """Offsets [(dy, dx)] of every frame onto the middle exposure (one pass over the frames).

    Frames are ordered by exposure and each aligned to its neighbour towards the
    middle (neighbouring exposures share the most bits), offsets chained.
    """
    order = list(np.argsort([fi.exposure for fi in infos]))
    grays = {}
    for k in progress(order, total=len(order), desc="aligning"):
        fi = infos[k]
        # kept as 8-bit: 1/12 of a float RGB image per frame
        grays[k] = np.clip(ward2003_gray(read_frame_pixels(fi), fi.max_code), 0, 255).astype(np.uint8)
    mid = len(order) // 2
    offsets = {order[mid]: (0, 0)}
    for pos in list(range(mid - 1, -1, -1)) + list(range(mid + 1, len(order))):
        k = order[pos]
        nb = order[pos + 1] if pos < mid else order[pos - 1]
        dy, dx = ward2003_offset(grays[nb].astype(np.float32), grays[k].astype(np.float32), max_bits, exclusion)
        oy, ox = offsets[nb]
        offsets[k] = (oy + dy, ox + dx)
    return [offsets[k] for k in range(len(infos))]
