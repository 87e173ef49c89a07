"""Radiance RGBE (``.hdr``/``.pic``) reader and writer, written for robustness.

Greg Ward's format (Radiance ``color.c``, ``resolu.c``): a text header (the
``#?RADIANCE`` magic line is optional and may be preceded by other lines such
as ``VIEW=``), a blank line, a resolution string (``-Y H +X W`` and the seven
other orientations), then scanlines that are flat, old-style run-length or
new-style per-channel run-length encoded. A value is
``(mantissa + 0.5) · 2**(exponent − 136)`` per channel, divided by the product
of the header's ``EXPOSURE=`` lines so that the result is the original radiance.

Every malformed input raises :class:`iblkit.IblkitError`: nothing here can
loop without consuming input, and sizes are checked before allocating.
"""
from __future__ import annotations

import os
import re

import numpy as np

from iblkit.errors import IblkitError

_MAX_PIXELS = 1 << 28
_RES_RE = re.compile(rb"^([-+])([XY])\s+(\d+)\s+([-+])([XY])\s+(\d+)\s*$")


def _fail(path, what):
    raise IblkitError(f"not a valid Radiance RGBE file: {what}", path=path,
                      hint="the file is truncated or corrupt; re-export it")


def _parse_header(data: bytes, path):
    pos = 0
    meta: dict = {}
    exposure = 1.0
    fmt_ok = True
    n = len(data)
    saw_blank = False
    while pos < n:
        end = data.find(b"\n", pos)
        if end < 0:
            _fail(path, "header never ends (no blank line before the resolution string)")
        line = data[pos:end].rstrip(b"\r")
        pos = end + 1
        if not line.strip():
            saw_blank = True
            break
        if line.startswith(b"FORMAT="):
            fmt = line[7:].strip()
            fmt_ok = fmt in (b"32-bit_rle_rgbe", b"32-bit_rle_xyze")
            meta["format"] = fmt.decode("ascii", "replace")
        elif line.startswith(b"EXPOSURE="):
            try:
                e = float(line[9:].strip())
            except ValueError:
                _fail(path, f"bad EXPOSURE line {line[:40]!r}")
            if not np.isfinite(e) or e <= 0:
                _fail(path, f"bad EXPOSURE value {e}")
            exposure *= e
        elif b"=" in line and not line.startswith(b"#"):
            k, _, v = line.partition(b"=")
            meta[k.strip().decode("ascii", "replace")] = v.strip().decode("ascii", "replace")
    if not saw_blank:
        _fail(path, "no blank line after the header")
    if not fmt_ok:
        _fail(path, f"unsupported FORMAT {meta.get('format')!r}")
    end = data.find(b"\n", pos)
    if end < 0:
        _fail(path, "missing resolution string")
    m = _RES_RE.match(data[pos:end].strip())
    if not m or m.group(2) == m.group(5):
        _fail(path, f"bad resolution string {data[pos:end][:40]!r}")
    meta["exposure"] = exposure
    major = (m.group(1).decode(), m.group(2).decode(), int(m.group(3)))
    minor = (m.group(4).decode(), m.group(5).decode(), int(m.group(6)))
    return end + 1, major, minor, meta


def _decode_scanlines(data: bytes, pos: int, nlines: int, width: int, path) -> np.ndarray:
    out = np.zeros((nlines, width, 4), dtype=np.uint8)
    n = len(data)
    mv = memoryview(data)
    for y in range(nlines):
        if pos + 4 > n:
            _fail(path, f"truncated at scanline {y} of {nlines}")
        b0, b1, b2, b3 = data[pos], data[pos + 1], data[pos + 2], data[pos + 3]
        if 8 <= width <= 0x7FFF and b0 == 2 and b1 == 2 and not (b2 & 0x80):
            if (b2 << 8) | b3 != width:
                _fail(path, f"scanline {y} length {(b2 << 8) | b3} differs from width {width}")
            pos += 4
            for c in range(4):
                x = 0
                row = out[y, :, c]
                while x < width:
                    if pos >= n:
                        _fail(path, f"truncated in scanline {y}")
                    count = data[pos]
                    pos += 1
                    if count > 128:
                        count -= 128
                        if pos >= n:
                            _fail(path, f"truncated in scanline {y} of {nlines}")
                        if x + count > width:
                            _fail(path, f"run overflows scanline {y}")
                        row[x:x + count] = data[pos]
                        pos += 1
                    else:
                        if pos + count > n:
                            _fail(path, f"truncated in scanline {y} of {nlines}")
                        if count == 0 or x + count > width:
                            _fail(path, f"bad literal run in scanline {y}")
                        row[x:x + count] = np.frombuffer(mv[pos:pos + count], dtype=np.uint8)
                        pos += count
                    x += count
        else:
            # flat pixels: one vectorised copy unless the line holds old-style (1,1,1,n) repeat codes
            need = 4 * width
            if pos + need <= n:
                px = np.frombuffer(mv[pos:pos + need], dtype=np.uint8).reshape(width, 4)
                if not ((px[:, 0] == 1) & (px[:, 1] == 1) & (px[:, 2] == 1)).any():
                    out[y] = px
                    pos += need
                    continue
            x = 0
            shift = 0
            while x < width:
                if pos + 4 > n:
                    _fail(path, f"truncated in scanline {y}")
                px = data[pos:pos + 4]
                pos += 4
                if px[0] == 1 and px[1] == 1 and px[2] == 1:
                    if x == 0:
                        _fail(path, f"repeat code at the start of scanline {y}")
                    count = px[3] << shift
                    if count == 0 or x + count > width:
                        _fail(path, f"repeat run overflows scanline {y}")
                    out[y, x:x + count] = out[y, x - 1]
                    x += count
                    shift += 8
                    if shift > 24:
                        _fail(path, f"repeat count too large in scanline {y}")
                else:
                    out[y, x] = np.frombuffer(px, dtype=np.uint8)
                    x += 1
                    shift = 0
    return out


def rgbe_to_float(rgbe: np.ndarray) -> np.ndarray:
    """(…, 4) uint8 RGBE → (…, 3) float32 radiance: (m + 0.5)·2**(e − 136), 0 where e = 0."""
    e = rgbe[..., 3].astype(np.int32)
    scale = np.where(e > 0, np.ldexp(np.float32(1.0), e - 136), 0.0).astype(np.float32)
    return ((rgbe[..., :3].astype(np.float32) + 0.5) * scale[..., None]).astype(np.float32)


def float_to_rgbe(rgb: np.ndarray) -> np.ndarray:
    """(…, 3) float → (…, 4) uint8 RGBE (Radiance ``setcolr``); negatives and NaN become 0."""
    rgb = np.nan_to_num(np.maximum(np.asarray(rgb, dtype=np.float64), 0.0), nan=0.0, posinf=0.0)
    v = rgb.max(axis=-1)
    mant, expo = np.frexp(v)
    ok = v > 1e-32
    scale = np.where(ok, mant * 256.0 / np.where(ok, v, 1.0), 0.0)
    out = np.zeros(rgb.shape[:-1] + (4,), dtype=np.uint8)
    out[..., :3] = np.clip(np.floor(rgb * scale[..., None]), 0, 255).astype(np.uint8)
    out[..., 3] = np.where(ok, np.clip(expo + 128, 0, 255), 0).astype(np.uint8)
    return out


def read_rgbe(path: str | os.PathLike) -> tuple[np.ndarray, dict]:
    """Read a Radiance RGBE file → (float32 (H, W, 3) with row 0 = top, metadata)."""
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        raise IblkitError(f"cannot open: {e.strerror}", path=path) from None
    pos, major, minor, meta = _parse_header(data, path)
    n_major, n_minor = major[2], minor[2]
    if n_major <= 0 or n_minor <= 0 or n_major * n_minor > _MAX_PIXELS:
        _fail(path, f"implausible size {n_major}×{n_minor}")
    # Refuse before allocating when the data cannot hold that many scanlines: a new-RLE line needs
    # 4 + 4·2·⌈W/127⌉ bytes at least, a flat/old-RLE line 4 bytes per pixel or a repeat code per 2**8.
    rle = 8 <= n_minor <= 0x7FFF and pos + 3 < len(data) and data[pos] == 2 and data[pos + 1] == 2
    min_line = 4 + 8 * -(-n_minor // 127) if rle else 4 + 4 * max(1, (n_minor.bit_length() + 7) // 8)
    if len(data) - pos < n_major * min_line:
        _fail(path, f"truncated: {len(data) - pos} bytes cannot hold {n_major} scanlines of {n_minor} pixels")
    raw = _decode_scanlines(data, pos, n_major, n_minor, path)
    img = rgbe_to_float(raw)
    if meta["exposure"] != 1.0:
        img /= np.float32(meta["exposure"])
    # Orient into (rows top→bottom, cols left→right).
    if major[1] == "Y":
        if major[0] == "+":
            img = img[::-1]
        if minor[0] == "-":
            img = img[:, ::-1]
    else:
        # scanlines are columns: A[x][y]
        if major[0] == "-":
            img = img[::-1]
        if minor[0] == "+":
            img = img[:, ::-1]
        img = img.transpose(1, 0, 2)
    meta["orientation"] = f"{major[0]}{major[1]} {minor[0]}{minor[1]}"
    return np.ascontiguousarray(img), meta


def write_rgbe(path: str | os.PathLike, rgb: np.ndarray) -> None:
    """Write float (H, W, 3) as a standard ``-Y H +X W`` new-RLE RGBE file.

    Vectorised: each channel of each scanline is written as literal runs of
    128 bytes, except a channel that is constant over the whole scanline (a
    black backdrop, the outside of a mirror ball), written as run codes.
    """
    rgb = np.asarray(rgb, dtype=np.float32)
    h, w, _ = rgb.shape
    data = float_to_rgbe(rgb)
    head = [b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\nSOFTWARE=iblkit\n\n", f"-Y {h} +X {w}\n".encode()]
    if not 8 <= w <= 0x7FFF:
        body = data.tobytes()
    else:
        body = _rle_scanlines(data)
    with open(path, "wb") as f:
        f.write(b"".join(head))
        f.write(body)


def _rle_scanlines(data: np.ndarray) -> bytes:
    h, w, _ = data.shape
    nfull, rest = divmod(w, 128)
    # literal encoding of one channel-row: [128, 128 bytes] * nfull + [rest, rest bytes]
    lit_len = nfull * 129 + (rest + 1 if rest else 0)
    nrun, rrest = divmod(w, 127)
    parts = []
    line_head = bytes([2, 2, w >> 8, w & 0xFF])
    ch = np.ascontiguousarray(data.transpose(0, 2, 1))  # (h, 4, w)
    const = (ch == ch[:, :, :1]).all(axis=2)  # (h, 4)
    lit = np.empty((h, 4, lit_len), np.uint8)
    if nfull:
        blocks = lit[:, :, : nfull * 129].reshape(h, 4, nfull, 129)
        blocks[..., 0] = 128
        blocks[..., 1:] = ch[:, :, : nfull * 128].reshape(h, 4, nfull, 128)
    if rest:
        lit[:, :, nfull * 129] = rest
        lit[:, :, nfull * 129 + 1:] = ch[:, :, nfull * 128:]
    for y in range(h):
        parts.append(line_head)
        for c in range(4):
            if const[y, c]:
                v = int(ch[y, c, 0])
                parts.append(bytes([128 + 127, v]) * nrun + (bytes([128 + rrest, v]) if rrest else b""))
            else:
                parts.append(lit[y, c].tobytes())
    return b"".join(parts)
