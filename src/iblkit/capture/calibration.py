"""Radiometric calibration (the chapter's §6.2.1): lens ratio, reflectance, mirror reflectivity, files.

All images in the pipeline are brought into one radiometric space, the
*plate's*, by per-channel factors:

* ``lens_ratio`` k_lens: the probe lens (e.g. 200 mm) transmits 1/k_lens of
  what the plate lens does; multiply probe images by it (chapter: 1.42, 1.40, 1.38).
* ``mirror_reflectivity`` ρ_m: the mirror ball reflects ρ_m of the environment;
  divide by it (chapter: 0.632, 0.647, 0.653).
* ``gray_reflectance`` ρ_g: the gray sphere's albedo; dividing a gray-sphere
  image by it gives the image of a white (albedo 1) sphere.

so that environment radiance in plate units = probe DN/s × k_lens / ρ_m.

Calibration file (JSON; every key optional)::

    {"format": "iblkit-calibration", "version": 1,
     "lens_ratio": [r, g, b], "mirror_reflectivity": [r, g, b],
     "gray_reflectance": [r, g, b], "scale": [r, g, b]}

``scale``, where present, is the factor applied as is; otherwise the factor for
a mirror-ball probe is lens_ratio / mirror_reflectivity (missing keys count as 1).
A ``shoot.json``'s ``calibration`` block is a valid calibration too.
"""
from __future__ import annotations

import os

import numpy as np

from iblkit.errors import IblkitError

CALIBRATION_FORMAT = "iblkit-calibration"
CALIBRATION_KEYS = ("lens_ratio", "mirror_reflectivity", "gray_reflectance", "scale")
#: reflectance of the MacBeth ColorChecker's white patch (the chapter's §6.2.1)
MACBETH_WHITE = 0.86


def _rgb(value, name: str, path=None) -> np.ndarray:
    try:
        a = np.atleast_1d(np.asarray(value, dtype=np.float64))
    except (TypeError, ValueError):
        raise IblkitError(f"{name} must be 1 or 3 positive finite numbers, got {value!r}", path=path) from None
    if a.size == 1:
        a = np.repeat(a, 3)
    if a.shape != (3,) or not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise IblkitError(f"{name} must be 1 or 3 positive finite numbers, got {value!r}", path=path)
    return a


def parse_scale(text: str) -> np.ndarray:
    """``"1.42,1.40,1.38"`` or ``"2"`` → per-channel factors (3,)."""
    try:
        vals = [float(v) for v in str(text).replace(" ", "").split(",") if v]
    except ValueError:
        raise IblkitError(f"cannot read scale {text!r}", hint="write --scale r,g,b or a single number") from None
    return _rgb(vals, "--scale")


def apply_calibration(image: np.ndarray, scale) -> np.ndarray:
    """Multiply an (H, W, C) image by per-channel factors *scale* (scalar or (C,)); returns a new float32 array.

    Never-recorded pixels stay lower bounds (a positive factor keeps them so).
    """
    img = np.asarray(image, dtype=np.float32)
    s = np.atleast_1d(np.asarray(scale, dtype=np.float64))
    if s.size == 1:
        s = np.repeat(s, img.shape[-1] if img.ndim == 3 else 1)
    if img.ndim == 3 and s.size != img.shape[2]:
        if img.shape[2] == 1:
            raise IblkitError(f"a 1-channel image takes 1 scale factor, got {s.size}")
        raise IblkitError(f"{s.size} scale factors for a {img.shape[2]}-channel image")
    if not np.all(np.isfinite(s)) or np.any(s <= 0):
        raise IblkitError(f"scale factors must be positive and finite, got {s.tolist()}")
    return img * s.astype(np.float32)


def calibration_from_dict(doc: dict, path=None) -> dict:
    """Validate a calibration mapping → {key: (3,) float64 array} for the known keys present."""
    if not isinstance(doc, dict):
        raise IblkitError("calibration must be a JSON object", path=path)
    if "format" in doc and doc["format"] != CALIBRATION_FORMAT:
        raise IblkitError(f"not an iblkit calibration file (format {doc['format']!r})", path=path)
    if "calibration" in doc and isinstance(doc["calibration"], dict):  # a shoot.json
        doc = doc["calibration"]
    out = {k: _rgb(doc[k], k, path) for k in CALIBRATION_KEYS if k in doc}
    if not out:
        raise IblkitError("calibration holds none of " + ", ".join(CALIBRATION_KEYS), path=path)
    return out


def load_calibration(path: str | os.PathLike) -> dict:
    """Read a calibration JSON file (or a shoot.json) → {key: (3,) array}."""
    from iblkit.io import read_json
    return calibration_from_dict(read_json(path, "calibration file"), path)


def save_calibration(path: str | os.PathLike, calibration: dict, merge: bool = True) -> dict:
    """Write *calibration* ({key: 3 values}) as a calibration JSON, atomically.

    With *merge* an existing file's other keys are kept (so ``calibrate lens``,
    ``mirror`` and ``reflectance`` can fill one file). Returns what was written.
    """
    from iblkit.io import write_json
    cur: dict = {}
    if merge and os.path.exists(path):
        cur = {k: v.tolist() for k, v in load_calibration(path).items()}
    for k, v in calibration.items():
        if k not in CALIBRATION_KEYS:
            raise IblkitError(f"unknown calibration key {k!r}")
        cur[k] = _rgb(v, k).tolist()
    doc = {"format": CALIBRATION_FORMAT, "version": 1, **cur}
    write_json(path, doc, indent=1)
    return doc


def calibration_scale(calibration: dict, target: str = "probe") -> np.ndarray:
    """The per-channel factor that brings an image into plate units, (3,).

    target ``"probe"`` (mirror ball): scale if given, else lens_ratio / mirror_reflectivity;
    ``"gray"`` (diffuse sphere → white sphere): lens_ratio / gray_reflectance;
    ``"lens"``: lens_ratio only. Missing keys count as 1.
    """
    one = np.ones(3)
    if target == "probe" and "scale" in calibration:
        return np.asarray(calibration["scale"], dtype=np.float64)
    lens = np.asarray(calibration.get("lens_ratio", one), dtype=np.float64)
    if target == "probe":
        return lens / np.asarray(calibration.get("mirror_reflectivity", one), dtype=np.float64)
    if target == "gray":
        return lens / np.asarray(calibration.get("gray_reflectance", one), dtype=np.float64)
    if target == "lens":
        return lens
    raise IblkitError(f"unknown calibration target {target!r} (probe, gray or lens)")


# ---------------------------------------------------------------------------
# measurements (§6.2.1)

def parse_region(text: str) -> tuple[int, int, int, int]:
    """``"x,y,w,h"`` (pixels, x = column of the left edge, y = row of the top edge) → tuple."""
    try:
        x, y, w, h = (int(float(v)) for v in str(text).split(","))
    except ValueError:
        raise IblkitError(f"cannot read region {text!r}", hint="write a region as x,y,w,h in pixels") from None
    if w <= 0 or h <= 0 or x < 0 or y < 0:
        raise IblkitError(f"region {text!r} must have x, y ≥ 0 and w, h > 0")
    return x, y, w, h


def region_mean(image: np.ndarray, region, path=None) -> np.ndarray:
    """Per-channel mean of *image* (H, W, C) over region (x, y, w, h), (C,). The region must lie inside."""
    x, y, w, h = region
    H, W = image.shape[:2]
    if x + w > W or y + h > H:
        raise IblkitError(f"region x={x},y={y},w={w},h={h} reaches outside the {W}×{H} image", path=path)
    patch = np.asarray(image[y:y + h, x:x + w], dtype=np.float64).reshape(-1, image.shape[2])
    if not np.all(np.isfinite(patch)):
        raise IblkitError("region holds NaN or infinite values", path=path)
    return patch.mean(axis=0)


def _ratio(num: np.ndarray, den: np.ndarray, what: str, path=None) -> np.ndarray:
    if np.any(den <= 0) or np.any(num <= 0):
        raise IblkitError(f"{what}: a region mean is zero or negative ({num.tolist()} / {den.tolist()})", path=path,
                          hint="choose regions on the lit target, in linear (assembled) images")
    return num / den


def lens_transmission_ratio(image_reference: np.ndarray, region_reference, image_other: np.ndarray,
                            region_other, path=None) -> np.ndarray:
    """Lens ratio k = mean(reference region) / mean(other region), per channel (§6.2.1).

    Both images show the same constant light source (e.g. a white card under
    steady light) through the reference (plate) lens and the other (probe) lens,
    in the same linear units (DN/s at the same aperture/ISO). Multiply images
    through the other lens by k to match the reference (chapter: 1.42, 1.40, 1.38).
    """
    a = region_mean(image_reference, region_reference, path)
    b = region_mean(image_other, region_other, path)
    return _ratio(a, b, "lens ratio", path)


def sample_reflectance(image: np.ndarray, region_sample, region_standard, standard_reflectance=1.0,
                       path=None) -> np.ndarray:
    """Reflectance of a painted sample = mean(sample) / mean(standard) × ρ_standard, per channel (§6.2.1).

    The sample and the standard lie side by side, equally lit, in one linear
    image. For a MacBeth chart's white patch use ρ_standard = 0.86 (:data:`MACBETH_WHITE`).
    """
    a = region_mean(image, region_sample, path)
    b = region_mean(image, region_standard, path)
    return _ratio(a, b, "reflectance", path) * _rgb(standard_reflectance, "standard reflectance")


def mirror_reflectivity(image: np.ndarray, region_direct, region_reflected, path=None) -> np.ndarray:
    """Mirror-ball reflectivity ρ = mean(reflected image of a standard) / mean(direct image), per channel.

    One linear photo shows a reflectance standard directly and in the ball,
    both regions in the flat, lit middle of the standard (§6.2.1; chapter:
    0.632, 0.647, 0.653).
    """
    a = region_mean(image, region_reflected, path)
    b = region_mean(image, region_direct, path)
    return _ratio(a, b, "mirror reflectivity", path)
