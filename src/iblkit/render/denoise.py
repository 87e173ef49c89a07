"""Optional denoising of final images with Intel Open Image Denoise (OIDN).

OIDN's ``RT`` filter (a U-Net trained on path-traced images; Áfra et al., Intel Open Image
Denoise, https://www.openimagedenoise.org) takes the noisy HDR radiance and, as guides, the
first-hit albedo and normal AOVs. It comes from the ``pyoidn`` wheels on PyPI (an optional
dependency: ``pip install iblkit[denoise]``).

Denoising is never on by default and is for final images only: it is biased (it blurs
what it cannot tell from noise), so nothing that measures light — albedo recovery, the
checks against references — may see a denoised image.
"""
from __future__ import annotations

import numpy as np

from iblkit.errors import IblkitError


def _pyoidn():
    try:
        import pyoidn
    except ImportError:
        raise IblkitError("denoising needs Intel Open Image Denoise, which is not installed",
                          hint="pip install pyoidn (or iblkit[denoise])") from None
    return pyoidn


def denoise_oidn(image: np.ndarray, albedo: np.ndarray | None = None,
                 normal: np.ndarray | None = None) -> np.ndarray:
    """OIDN's RT filter on an HDR image (H, W, 3, linear radiance) → float32 (H, W, 3).

    albedo : first-hit albedo (H, W, 3) in [0, 1]; normal : first-hit normals (H, W, 3) in
    [−1, 1] (world frame is fine). Both are optional guides (give the albedo to use the
    normal). Negative or non-finite input values are an error, not silently clipped.
    """
    img = np.ascontiguousarray(image, np.float32)
    if img.ndim != 3 or img.shape[2] != 3:
        raise IblkitError(f"denoise: the image must be H×W×3, got {img.shape}")
    if not np.all(np.isfinite(img)) or img.min() < 0:
        raise IblkitError("denoise: the image has negative or non-finite values",
                          hint="denoise the radiance render, not a difference image")
    aux = {}
    if albedo is not None:
        aux["albedo"] = np.ascontiguousarray(np.clip(albedo, 0.0, 1.0), np.float32)
        if normal is not None:
            aux["normal"] = np.ascontiguousarray(np.clip(normal, -1.0, 1.0), np.float32)
    for k, v in aux.items():
        if v.shape != img.shape:
            raise IblkitError(f"denoise: the {k} AOV is {v.shape}, the image {img.shape}")
    out = _pyoidn().denoise(img, aux.get("albedo"), aux.get("normal"), hdr=True)
    return np.ascontiguousarray(out, np.float32)
