"""Optional denoising of final images with Intel Open Image Denoise (OIDN).

OIDN's ``RT`` filter (a U-Net trained on path-traced images; Áfra et al., Intel Open Image
Denoise, https://www.openimagedenoise.org) takes the noisy HDR radiance and, as guides, an
albedo and a normal image. Ours are the renderer's ``denoise_albedo`` / ``denoise_normal``
AOVs, which — as OIDN's documentation asks — look through perfect mirrors and glass to the
first other surface: the plain first-hit ``albedo`` / ``normal`` AOVs are flat on a mirror
sphere, and the denoiser then blurs the picture it reflects. The guides are means of
deterministic rays, noise-free up to the pixel footprint, so OIDN is told so (``cleanAux``).

What OIDN is given is not the whole image but the part whose noise it can tell from detail
(:func:`denoise_split`). The render splits its estimate along each path into three parts that
sum to the image, I = E + S + N:

* E, ``denoise_emission``: light reached from the camera through delta lobes only — the
  environment and emitters seen directly, in mirrors and through glass. Its only noise is the
  pixel footprint's (and the glass's Fresnel choice): sub-pixel detail that no guide explains,
  so a denoiser cannot tell it from the picture and smears it (on render-xcheck at 64 spp, OIDN
  given E raised its error 20-fold). It is kept as rendered, or re-estimated on the pixels whose
  first hit is a mirror or glass by a cheap pass with many more samples of just these rays
  (:func:`delta_emission_pass`: no lighting, no shadow rays).
* S, ``denoise_sun``: the distant disk lights' (the sun's) direct light at the first non-delta
  vertex. Next-event estimation of a 0.53° disk is noise-free except in the penumbra, and a
  denoiser would blur its sharp shadow edges, which no guide holds: kept as rendered.
* N = I − E − S: everything else (sky light, interreflection, caustics) — the sampling noise
  OIDN is for.

The denoised image is OIDN(N) + S + E. Denoising is never on by default and is for final images
only: it is biased (it blurs what it cannot tell from noise), so nothing that measures light —
albedo recovery, the checks against references — may see a denoised image. It comes from the
``pyoidn`` wheels on PyPI (an optional dependency: ``pip install iblkit[denoise]``).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from iblkit.errors import IblkitError

#: the AOVs a render must have for :func:`denoise_split` (guides, first-hit kind, the split)
GUIDE_AOVS = ("denoise_albedo", "denoise_normal", "denoise_weight", "denoise_specular", "denoise_emission")
#: what asking for GUIDE_AOVS puts into a render's aovs ("denoise_emission" brings "denoise_sun")
GUIDE_OUTPUTS = GUIDE_AOVS + ("denoise_sun",)
#: samples per pixel of the delta-emission pass, per sample of the render (at least / at most)
EMISSION_SPP_FACTOR, EMISSION_SPP_MIN, EMISSION_SPP_MAX = 16, 256, 4096
_MARGIN = 3      # pixels; Mitsuba's widest pixel filter (gaussian) reaches 2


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


def _check_guides(aovs: dict, needed=GUIDE_OUTPUTS) -> None:
    missing = [k for k in needed if k not in aovs]
    if missing:
        raise IblkitError(f"denoise: the render lacks the guide AOVs {missing}",
                          hint="render with aovs including iblkit.render.denoise.GUIDE_AOVS")


def noisy_part(image: np.ndarray, aovs: dict) -> np.ndarray:
    """N = I − E − S of a render (see the module docstring) → float64 (H, W, 3): what the denoiser
    is given. aovs : the render's, with the split (``denoise_emission``, ``denoise_sun``). Where
    float rounding makes it negative it is 0."""
    _check_guides(aovs, ("denoise_emission", "denoise_sun"))
    return np.maximum(np.asarray(image, np.float64) - np.asarray(aovs["denoise_emission"], np.float64)
                      - np.asarray(aovs["denoise_sun"], np.float64), 0.0)


def denoise_split(image: np.ndarray, aovs: dict, emission: np.ndarray | None = None) -> np.ndarray:
    """OIDN(I − E − S) + S + E of a render (see the module docstring) → float32 (H, W, 3).

    image : the render (H, W, 3); aovs : its AOVs, with :data:`GUIDE_OUTPUTS`;
    emission : a better estimate of E to put back (:func:`delta_emission_pass`), default the
    render's own ``denoise_emission``.
    """
    _check_guides(aovs)
    D = denoise_oidn(noisy_part(image, aovs).astype(np.float32), aovs["denoise_albedo"], aovs["denoise_normal"])
    E = aovs["denoise_emission"] if emission is None else emission
    return (D + np.asarray(aovs["denoise_sun"], np.float64) + np.asarray(E, np.float64)).astype(np.float32)


def specular_windows(specular: np.ndarray, merge: int = 3) -> list[tuple[int, int, int, int]]:
    """The bounding boxes (row0, col0, height, width) of the connected regions of pixels whose first
    hit is a mirror or glass (``denoise_specular`` > 0); regions at most 2·*merge* pixels apart
    share one."""
    from scipy import ndimage
    sel = np.asarray(specular) > 0
    if not sel.any():
        return []
    lab, _ = ndimage.label(ndimage.binary_dilation(sel, iterations=merge))
    return [(sl[0].start, sl[1].start, sl[0].stop - sl[0].start, sl[1].stop - sl[1].start)
            for sl in ndimage.find_objects(np.where(sel, lab, 0)) if sl is not None]


def emission_spp(spp: int) -> int:
    """Samples per pixel of the delta-emission pass for a render of *spp*: 16×, in [256, 4096]."""
    return int(min(max(EMISSION_SPP_FACTOR * int(spp), EMISSION_SPP_MIN), EMISSION_SPP_MAX))


def delta_emission_pass(scene, aovs: dict, spp: int, seed: int = 0,
                        crop=None) -> tuple[np.ndarray, np.ndarray]:
    """E re-estimated with *spp* samples per pixel where the first hit is a mirror or glass.

    Renders ``component="delta_emission"`` (render.api) in the :func:`specular_windows` of
    ``aovs["denoise_specular"]``; returns (E, where): the render's ``denoise_emission`` with those
    pixels replaced, and the (H, W) mask of the replaced ones. Elsewhere E's only noise is the
    pixel footprint over directly seen light, which is small (render-xcheck: 0.1 % of the error).
    crop : the (row0, col0, height, width) window the render was made of (render's ``crop``), if any.
    """
    from iblkit.render.api import load_scene, render
    _check_guides(aovs)
    scene = load_scene(scene)
    if scene.spec["render"].get("time_budget") is not None:
        # the pass takes its samples, whatever budget the scene gives the render itself
        scene = dataclasses.replace(scene, spec={**scene.spec, "render": {**scene.spec["render"], "time_budget": None}})
    cam = scene.spec["camera"]
    spec = np.asarray(aovs["denoise_specular"]) > 0
    E = np.array(aovs["denoise_emission"], np.float32)
    # a render of a crop window has its AOVs in that window: the passes' windows are offset by it
    R0, C0, H, W = (int(v) for v in crop) if crop is not None else (0, 0, cam["height"], cam["width"])
    if E.shape[:2] != spec.shape or spec.shape != (H, W):
        raise IblkitError(f"denoise: the AOVs are {spec.shape[1]}×{spec.shape[0]}, the scene's image {W}×{H}",
                          hint="pass the scene the render was made from")
    where = np.zeros(spec.shape, bool)
    for (r0, c0, h, w) in specular_windows(spec):
        # rendered with a margin (in the frame) wider than the pixel filter's reach: a window's edge
        # pixels would miss the samples of their outer neighbours
        fr0, fc0 = max(R0 + r0 - _MARGIN, 0), max(C0 + c0 - _MARGIN, 0)
        fr1, fc1 = min(R0 + r0 + h + _MARGIN, cam["height"]), min(C0 + c0 + w + _MARGIN, cam["width"])
        part = render(scene, spp=int(spp), seed=int(seed), aovs=(), crop=(fr0, fc0, fr1 - fr0, fc1 - fc0),
                      component="delta_emission").image
        dr, dc = R0 + r0 - fr0, C0 + c0 - fc0
        take = spec[r0:r0 + h, c0:c0 + w]
        E[r0:r0 + h, c0:c0 + w][take] = part[dr:dr + h, dc:dc + w][take]
        where[r0:r0 + h, c0:c0 + w] |= take
    return E, where


def denoise_render(scene, result, emission_samples: int | None = None, crop=None) -> np.ndarray:
    """The denoised image of *result*, a render of *scene* with :data:`GUIDE_AOVS` (of the window
    *crop*, if it was given one): :func:`denoise_split` with E from :func:`delta_emission_pass`
    (``emission_samples`` per pixel, default :func:`emission_spp` of the render's; 0 keeps the
    render's own E)."""
    _check_guides(result.aovs)
    n = emission_spp(result.spp) if emission_samples is None else int(emission_samples)
    E = None
    if n > 0:
        E, _ = delta_emission_pass(scene, result.aovs, n, seed=int(result.seed), crop=crop)
    return denoise_split(result.image, result.aovs, E)
