"""Translational alignment of hand-held brackets: Ward 2003, median threshold bitmaps (MTB).

Ward, "Fast, robust image registration for compositing high dynamic range
photographs from hand-held exposures", JGT 8(2), 2003. Each frame is reduced
to a gray image, thresholded at its median (a bitmap that is nearly the same
for every exposure, unlike edges or intensities), with an exclusion bitmap
masking pixels within ±*exclusion* gray levels of the median (noise). Offsets
are found coarse to fine on an image pyramid: at each level the current
offset (doubled) is refined by the one of the 9 neighbouring shifts that
minimises the number of differing, non-excluded bits.
"""
from __future__ import annotations

import numpy as np

from iblkit.capture.frames import FrameInfo, read_frame_pixels
from iblkit.progress import progress


def ward2003_gray(px: np.ndarray, max_code: float | None) -> np.ndarray:
    """Ward's gray image (54 R + 183 G + 19 B)/256, scaled to 0 … 255, float32 (H, W)."""
    a = px.astype(np.float32)
    g = a[:, :, 0] if a.shape[2] == 1 else (54 * a[:, :, 0] + 183 * a[:, :, 1] + 19 * a[:, :, 2]) / 256
    top = max_code if max_code else float(np.percentile(g, 99.9) or 1.0)
    return g * np.float32(255.0 / top)


def _bitmaps(gray: np.ndarray, exclusion: float):
    med = np.median(gray)
    return gray > med, np.abs(gray - med) > exclusion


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


def _informative(gray: np.ndarray, exclusion: float, min_fraction: float = 0.05) -> bool:
    """A bitmap can only align if enough pixels lie clearly on each side of the median.

    In a nearly black (or white) frame the median sits at the clipping level, the
    exclusion bitmap masks almost everything, and every shift would score ~0 errors.
    """
    med = np.median(gray)
    above = np.count_nonzero(gray > med + exclusion)
    below = np.count_nonzero(gray < med - exclusion)
    return min(above, below) >= min_fraction * gray.size


def ward2003_offset(reference: np.ndarray, image: np.ndarray, max_bits: int = 6,
                    exclusion: float = 4.0) -> tuple[int, int]:
    """Offset (dy, dx) in pixels that moves *image* onto *reference* (both gray (H, W), 0 … 255).

    Searches shifts up to ±(2**max_bits − 1) pixels (Ward's ``GetExpShift``). Returns (0, 0) when
    either image is too dark or too bright to tell (fewer than 5 % of its pixels clearly above and
    below its median).
    """
    if not (_informative(reference, exclusion) and _informative(image, exclusion)):
        return 0, 0
    pr, pi = _pyramid(reference, max_bits), _pyramid(image, max_bits)
    n = min(len(pr), len(pi))
    dy = dx = 0
    for lev in range(n - 1, -1, -1):
        tb1, eb1 = _bitmaps(pr[lev], exclusion)
        tb2, eb2 = _bitmaps(pi[lev], exclusion)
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
