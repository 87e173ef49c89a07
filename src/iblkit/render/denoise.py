"""Optional denoising of final images with Intel Open Image Denoise (OIDN).

OIDN's ``RT`` filter (a U-Net trained on path-traced images; Áfra et al., Intel Open Image
Denoise, https://www.openimagedenoise.org) takes the noisy HDR radiance and, as guides, an
albedo and a normal image. Ours are the renderer's ``denoise_albedo`` / ``denoise_normal``
AOVs (:data:`GUIDE_AOVS`), which — as OIDN's documentation asks — look through perfect mirrors
and glass to the first other surface: the plain first-hit ``albedo`` / ``normal`` AOVs are flat
on a mirror sphere, and the denoiser then blurs the picture it reflects. The guides are means
of deterministic rays, noise-free up to the pixel footprint, so OIDN is told so (``cleanAux``)
and does not prefilter them.

The denoised value is taken only where the first camera hit is a surface that is neither a
perfect mirror nor glass (the ``denoise_weight`` AOV, the fraction of the pixel that is): on
render-xcheck at 64 spp OIDN *raised* the error on the mirror and glass spheres, whose noise
is the sun's and sky's light through the specular chain that no guide explains, and on the
directly seen environment, which has no lighting noise at all (bench/caustics.py measures it).

It comes from the ``pyoidn`` wheels on PyPI (an optional dependency: ``pip install
iblkit[denoise]``). Denoising is never on by default and is for final images only: it is
biased (it blurs what it cannot tell from noise), so nothing that measures light — albedo
recovery, the checks against references — may see a denoised image.
"""
from __future__ import annotations

import numpy as np

from iblkit.errors import IblkitError

#: the AOVs a render must have for :func:`denoise_render` (albedo and normal guides, weight)
GUIDE_AOVS = ("denoise_albedo", "denoise_normal", "denoise_weight")


def _pyoidn():
    try:
        import pyoidn
    except ImportError:
        raise IblkitError("denoising needs Intel Open Image Denoise, which is not installed",
                          hint="pip install pyoidn (or iblkit[denoise])") from None
    return pyoidn


def denoise_oidn(image: np.ndarray, albedo: np.ndarray | None = None,
                 normal: np.ndarray | None = None, weight: np.ndarray | None = None,
                 clean_aux: bool = True) -> np.ndarray:
    """OIDN's RT filter on an HDR image (H, W, 3, linear radiance) → float32 (H, W, 3).

    albedo : guide albedo (H, W, 3) in [0, 1]; normal : guide normals (H, W, 3) in [−1, 1]
    (world frame is fine). Both are optional (give the albedo to use the normal).
    weight : (H, W) in [0, 1], where to take the denoised value (``w D + (1 − w) image``);
    None = everywhere. clean_aux : the guides are noise-free (the ``denoise_*`` AOVs are; a
    path-traced albedo is not). Negative or non-finite input values are an error, not
    silently clipped.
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
    out = _pyoidn().denoise(img, aux.get("albedo"), aux.get("normal"), hdr=True,
                            clean_aux=bool(clean_aux and aux))
    out = np.ascontiguousarray(out, np.float32)
    if weight is not None:
        w = np.asarray(weight, np.float32)
        if w.shape != img.shape[:2]:
            raise IblkitError(f"denoise: the weight is {w.shape}, the image {img.shape[:2]}")
        w = np.clip(w, 0.0, 1.0)[..., None]
        out = np.where(w > 0, w * out + (1 - w) * img, img).astype(np.float32)
    return out


def denoise_render(image: np.ndarray, aovs: dict) -> np.ndarray:
    """:func:`denoise_oidn` of a render's *image* with its guide AOVs (:data:`GUIDE_AOVS`)."""
    missing = [k for k in GUIDE_AOVS if k not in aovs]
    if missing:
        raise IblkitError(f"denoise: the render lacks the guide AOVs {missing}",
                          hint="render with aovs including iblkit.render.denoise.GUIDE_AOVS")
    return denoise_oidn(image, aovs["denoise_albedo"], aovs["denoise_normal"], aovs["denoise_weight"])
