"""The verification figure of Fig. 6.18: (a) real sphere | (b) rendered sphere | (c) difference."""
from __future__ import annotations

import os

import numpy as np


def diverging_colormap(x: np.ndarray) -> np.ndarray:
    """Blue–white–red false colour of x ∈ [−1, 1] (values beyond are clipped), (…, 3) in [0, 1]."""
    t = np.clip(np.asarray(x, dtype=np.float32), -1.0, 1.0)[..., None]
    blue = np.array([0.13, 0.40, 0.67], np.float32)
    red = np.array([0.70, 0.09, 0.17], np.float32)
    white = np.ones(3, np.float32)
    return np.where(t < 0, white + (-t) * (blue - white), white + t * (red - white))


def verification_figure(real: np.ndarray, rendered: np.ndarray, mask: np.ndarray, *,
                        span: float | None = None, rms: float | None = None) -> tuple[np.ndarray, float]:
    """Compose the figure as an sRGB image (N + caption band, 3N + N/8 + gaps, 3) and return it with the span.

    (a) and (b) are tone-mapped with one exposure (the real sphere's 99th
    percentile at 0.9), (c) is (rendered − real)/mean(real), averaged over the
    channels, in blue (render too dark) – white – red (too bright) over
    ±``span`` (default 4× the RMS, at least 2 %); a colour bar from −span (bottom)
    to +span (top) closes the strip. Outside the sphere is black.
    """
    from iblkit.io import tonemap_srgb

    m = mask.astype(bool)
    top = float(np.percentile(real[m].mean(axis=-1), 99)) if m.any() else 1.0
    ev = float(np.log2(0.9 / top)) if top > 0 else 0.0
    a = tonemap_srgb(np.where(m[..., None], real, 0.0), ev)
    b = tonemap_srgb(np.where(m[..., None], rendered, 0.0), ev)
    mean = float(real[m].mean()) if m.any() else 1.0
    rel = ((rendered - real) / mean).mean(axis=-1)
    if span is None:
        r = rms if rms is not None else (float(np.sqrt(np.mean(rel[m] ** 2))) if m.any() else 0.01)
        span = max(0.02, 4.0 * r)
    c = np.where(m[..., None], diverging_colormap(rel / span), 0.0)
    n = real.shape[0]
    gap = np.ones((n, max(2, n // 64), 3), np.float32)
    bar = diverging_colormap(np.linspace(1.0, -1.0, n))[:, None, :].repeat(max(4, n // 8), axis=1)
    strip = np.concatenate([a, gap, b, gap, c, gap, bar], axis=1).astype(np.float32)
    rms_txt = "" if rms is None else f", RMS {100 * rms:.2f} %"
    captions = [(0, "(a) real sphere"), (n + gap.shape[1], "(b) incomplete probe + sun"),
                (2 * (n + gap.shape[1]), f"(c) (b - a)/mean(a), bar +/-{100 * span:.1f} %{rms_txt}")]
    return _with_captions(strip, captions), span


def _with_captions(strip: np.ndarray, captions: list) -> np.ndarray:
    """Put a black caption band above *strip*: (x, text) pairs, white text (OpenCV's Hershey font)."""
    import cv2
    h = max(18, strip.shape[0] // 18)
    band = np.zeros((h, strip.shape[1], 3), np.uint8)
    scale = h / 44.0
    for x, text in captions:
        cv2.putText(band, text, (int(x) + 4, int(0.72 * h)), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255),
                    max(1, int(round(h / 24))), cv2.LINE_AA)
    # the strip is display-encoded already: the band's 8-bit values go in as they are
    return np.concatenate([band.astype(np.float32) / 255.0, strip], axis=0)


def write_verification_figure(path: str | os.PathLike, real: np.ndarray, rendered: np.ndarray,
                              mask: np.ndarray, *, rms: float | None = None, span: float | None = None) -> float:
    """Write :func:`verification_figure` as an 8-bit PNG (atomically); returns the colour span used."""
    from iblkit.io import write_image
    img, span = verification_figure(real, rendered, mask, span=span, rms=rms)
    write_image(path, img)
    return span
