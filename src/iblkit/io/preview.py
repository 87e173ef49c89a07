"""Tone-mapped previews (sRGB PNG). Never used inside the pipeline."""
from __future__ import annotations

import os

import numpy as np


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 sRGB transfer function of linear values in [0, 1]."""
    x = np.clip(linear, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def auto_exposure(pixels: np.ndarray, key: float = 0.18, mask: np.ndarray | None = None) -> float:
    """Exposure in stops that maps the log-average luminance to *key* (Reinhard's key value)."""
    rgb = pixels[..., :3] if pixels.shape[-1] >= 3 else np.repeat(pixels[..., :1], 3, axis=-1)
    lum = 0.2126 * rgb[..., 0] + 0.7152 * rgb[..., 1] + 0.0722 * rgb[..., 2]
    sel = lum[mask] if mask is not None else lum.ravel()
    sel = sel[np.isfinite(sel) & (sel > 0)]
    if sel.size == 0:
        return 0.0
    log_avg = float(np.exp(np.mean(np.log(sel + 1e-12))))
    return float(np.log2(key / log_avg))


def tonemap_srgb(pixels: np.ndarray, exposure: float | None = None) -> np.ndarray:
    """Linear radiance → display sRGB in [0, 1]: scale by 2**exposure (automatic if None), clip, encode."""
    arr = np.nan_to_num(np.asarray(pixels, dtype=np.float32), nan=0.0, posinf=0.0, neginf=0.0)
    if arr.ndim == 2:
        arr = arr[:, :, None]
    if arr.shape[2] == 1:
        arr = np.repeat(arr, 3, axis=2)
    arr = arr[:, :, :3]
    ev = auto_exposure(arr) if exposure is None else exposure
    return srgb_encode(arr * np.float32(2.0 ** ev)).astype(np.float32)


def write_preview(path: str | os.PathLike, pixels: np.ndarray, exposure: float | None = None):
    """Write an exposure-adjusted sRGB 8-bit PNG preview of linear *pixels*."""
    from iblkit.io.images import write_image
    return write_image(path, tonemap_srgb(pixels, exposure))
