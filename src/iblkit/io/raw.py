"""Camera RAW decoding (LibRaw through ``rawpy``), linear for HDR assembly.

``rawpy.postprocess`` with gamma (1, 1), no auto-brightening, no per-frame
white-point adjustment (``adjust_maximum_thr=0``), 16-bit output, the camera's
white balance, and no rotation, so code values stay proportional
to sensor exposure (up to the white-balance gains). Sensor saturation is
decided on the *undemosaiced* data (a CFA site at or above the white level):
demosaicing and the colour matrix smear clipped values, so each RGB pixel whose
3×3 CFA neighbourhood holds a clipped site is set to 65535 in every channel;
HDR assembly then gives it zero weight.

Exposure time, f-number and ISO come from LibRaw's EXIF parse and are put in
the metadata under OpenImageIO's names (``ExposureTime``, ``FNumber``,
``Exif:ISOSpeedRatings``) so that the rest of the pipeline sees one spelling.
"""
from __future__ import annotations

import os

import numpy as np

from iblkit.errors import IblkitError


def _open(path):
    try:
        import rawpy
    except ImportError:  # pragma: no cover - rawpy is a dependency
        raise IblkitError("camera RAW needs the 'rawpy' package", path=path,
                          hint="pip install rawpy, or convert the RAW file to a 16-bit linear TIFF") from None
    try:
        return rawpy, rawpy.imread(os.fspath(path))
    except Exception as e:  # LibRaw raises several types (LibRawFileUnsupportedError, IOError …)
        raise IblkitError(f"cannot decode camera RAW: {e}", path=path,
                          hint="the file is truncated, corrupt or from an unsupported camera") from None


def _metadata(raw) -> dict:
    meta: dict = {}
    other = getattr(raw, "other", None)
    if other is not None:
        shutter = getattr(other, "shutter_speed", None) or getattr(other, "shutter", None)  # rawpy ≥ / < 0.26
        if shutter and shutter > 0:
            meta["ExposureTime"] = float(shutter)
        if getattr(other, "aperture", 0) and other.aperture > 0:
            meta["FNumber"] = float(other.aperture)
        if getattr(other, "iso_speed", 0) and other.iso_speed > 0:
            meta["Exif:ISOSpeedRatings"] = float(other.iso_speed)
    meta["raw:white_level"] = int(raw.white_level)
    meta["raw:black_level"] = [int(b) for b in raw.black_level_per_channel]
    return meta


def read_raw_header(path: str | os.PathLike):
    """Size and metadata of a RAW file (as :class:`iblkit.io.images.ImageInfo`), no demosaicing."""
    from iblkit.io.images import ImageInfo
    _, raw = _open(path)
    with raw:
        s = raw.sizes
        h, w = (s.iheight, s.iwidth)
        return ImageInfo(os.fspath(path), w, h, 3, 16, False, _metadata(raw))


def read_raw(path: str | os.PathLike) -> tuple[np.ndarray, dict]:
    """Decode a RAW file linearly → (uint16 (H, W, 3) code values, metadata).

    Pixels whose demosaic footprint holds a clipped sensor site are 65535 in all
    channels (see the module docstring).
    """
    rawpy, raw = _open(path)
    with raw:
        meta = _metadata(raw)
        try:
            # adjust_maximum_thr=0: LibRaw's default (0.75) takes a frame's own data maximum as its white point
            # when it exceeds 75 % of the white level, i.e. scales each bracket differently (measured: +5.5 % on
            # a frame peaking at 95 % of white): that would break linearity *between* frames
            rgb = raw.postprocess(gamma=(1, 1), no_auto_bright=True, output_bps=16, use_camera_wb=True,
                                  user_flip=0, highlight_mode=rawpy.HighlightMode.Clip, adjust_maximum_thr=0.0)
            vis = raw.raw_image_visible
            clipped = vis >= (raw.white_level - 1) if raw.white_level > 0 else np.zeros(vis.shape, bool)
        except Exception as e:
            raise IblkitError(f"cannot decode camera RAW: {e}", path=path,
                              hint="the file is truncated or corrupt") from None
    if clipped.shape == rgb.shape[:2] and clipped.any():
        from scipy.ndimage import binary_dilation
        rgb[binary_dilation(clipped, iterations=1, structure=np.ones((3, 3), bool))] = 65535
    return np.ascontiguousarray(rgb, dtype=np.uint16), meta
