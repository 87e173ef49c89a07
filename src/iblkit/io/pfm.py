"""Portable Float Map (``.pfm``) reader and writer in numpy.

The format (Paul Debevec's HDRShop / Netpbm): ``PF`` (RGB) or ``Pf`` (gray),
``width height``, a scale whose sign gives the byte order (negative = little
endian), then float32 scanlines stored **bottom to top**. We read and write it
ourselves because OpenImageIO 3.2's reader returns the scanlines unflipped
(bottom row first) while its writer flips them, so a round trip through it
turns the image upside down.
"""
from __future__ import annotations

import os
import re

import numpy as np

from iblkit.errors import IblkitError

_HEAD = re.compile(rb"\A(P[Ff])\s+(\d+)\s+(\d+)\s+([-+0-9.eE]+)\s")
_MAX_PIXELS = 1 << 28


def read_pfm(path: str | os.PathLike) -> tuple[np.ndarray, dict]:
    """Read a PFM file → (float32 (H, W, C) with row 0 = top, C = 3 or 1, metadata)."""
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        raise IblkitError(f"cannot open: {e.strerror}", path=path) from None
    m = _HEAD.match(data[:128])
    if not m:
        raise IblkitError("not a valid PFM file: bad header", path=path,
                          hint="the file is truncated or corrupt; re-export it")
    c = 3 if m.group(1) == b"PF" else 1
    w, h = int(m.group(2)), int(m.group(3))
    try:
        scale = float(m.group(4))
    except ValueError:
        scale = 0.0
    if w <= 0 or h <= 0 or w * h > _MAX_PIXELS or scale == 0.0 or not np.isfinite(scale):
        raise IblkitError(f"not a valid PFM file: implausible header {m.group(0)[:40]!r}", path=path)
    need = w * h * c * 4
    body = data[m.end():m.end() + need]
    if len(body) < need:
        raise IblkitError(f"not a valid PFM file: truncated ({len(body)} of {need} pixel bytes)", path=path,
                          hint="the file is truncated; re-export it")
    arr = np.frombuffer(body, dtype="<f4" if scale < 0 else ">f4").reshape(h, w, c)
    return np.ascontiguousarray(arr[::-1], dtype=np.float32), {"pfm:scale": abs(scale)}


def write_pfm(path: str | os.PathLike, pixels: np.ndarray) -> None:
    """Write float (H, W, 3) or (H, W, 1) as little-endian PFM (bottom-to-top scanlines)."""
    arr = np.asarray(pixels, dtype=np.float32)
    if arr.ndim == 2:
        arr = arr[:, :, None]
    h, w, c = arr.shape
    if c not in (1, 3):
        raise IblkitError(f"PFM holds 1 or 3 channels, not {c}", path=path)
    head = f"{'PF' if c == 3 else 'Pf'}\n{w} {h}\n-1.0\n".encode()
    with open(path, "wb") as f:
        f.write(head)
        f.write(np.ascontiguousarray(arr[::-1]).astype("<f4").tobytes())
