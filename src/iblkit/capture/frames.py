"""Bracketed frames: headers, exposure values, and the checks a stack must pass.

A *stack* is described by :class:`FrameInfo` records, read from the file
headers only (:func:`stack_info`), so that every problem with the inputs
(sizes, times, EXIF, formats) is found before a single frame is decoded. The
pixels are then read one frame at a time (:func:`read_frame_pixels`) by the
streaming merges in :mod:`iblkit.capture.merge`.

Relative exposure of frame *i* (the factor by which it scales scene radiance
into code values, up to the camera's gain):

    e_i = t_i · (N_ref / N_i)² · (S_i / S_ref)

with t the exposure time (s), N the f-number and S the ISO speed; the
reference f-number and ISO are those of the first frame, so for a stack with
a fixed aperture and ISO e_i = t_i and assembled values are DN per second.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, replace
from fractions import Fraction
from pathlib import Path

import numpy as np

from iblkit.errors import IblkitError
from iblkit.io import read_header
from iblkit.io.images import RAW_EXTENSIONS, load_image

#: Frame kinds: how code values relate to exposure.
KIND_FLOAT = "float"      # OpenEXR / HDR / PFM / float TIFF: linear values
KIND_RAW = "raw"          # camera RAW decoded linearly
KIND_INTEGER = "integer"  # 8/16-bit TIFF/PNG/JPEG: linear or not, depending on the camera


@dataclass
class FrameInfo:
    """One frame of a stack, from its header.

    exposure_time : seconds. f_number, iso : None where unknown.
    exposure : relative exposure e (see the module docstring), filled by :func:`stack_info`.
    bits : bits per sample; max_code : 2**bits − 1 (None for float frames).
    """

    path: str
    width: int
    height: int
    channels: int
    bits: int
    kind: str
    exposure_time: float | None
    f_number: float | None = None
    iso: float | None = None
    time_source: str = "exif"
    exposure: float = 0.0
    metadata: dict = field(default_factory=dict, repr=False)
    #: in-memory frames (:func:`frames_from_arrays`): the pixels themselves, else None
    data: np.ndarray | None = field(default=None, repr=False)

    @property
    def max_code(self) -> float | None:
        return None if self.kind == KIND_FLOAT else float(2 ** self.bits - 1)

    @property
    def is_linear_by_format(self) -> bool:
        """True for data that are linear by construction (RAW, float)."""
        return self.kind in (KIND_RAW, KIND_FLOAT)


def parse_time(text: str) -> float:
    """An exposure time as photographers write it: ``1/250``, ``0.004``, ``2``, ``1/60s`` → seconds."""
    s = str(text).strip().lower().removesuffix("s").strip()
    try:
        v = float(Fraction(s))
    except (ValueError, ZeroDivisionError):
        raise IblkitError(f"cannot read exposure time {text!r}",
                          hint="write times as 1/250, 0.004 or 2 (seconds)") from None
    if not math.isfinite(v) or v <= 0:
        raise IblkitError(f"exposure time {text!r} must be positive")
    return v


def parse_times(text: str | list) -> list[float]:
    """``"1/60,1/250,1/1000"`` (or a list of such strings) → list of seconds."""
    parts = text if isinstance(text, (list, tuple)) else [p for p in str(text).replace(" ", ",").split(",") if p]
    return [parse_time(p) for p in parts]


def read_times_file(path: str | os.PathLike) -> list[float]:
    """A text file with one exposure time per line (``#`` comments allowed), in file order."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as e:
        raise IblkitError(f"cannot read exposure times: {e}", path=path) from None
    out = []
    for k, line in enumerate(lines, 1):
        line = line.split("#", 1)[0].strip()
        if line:
            try:
                out.append(parse_time(line))
            except IblkitError as e:
                raise IblkitError(f"line {k}: {e.message}", path=path, hint=e.hint) from None
    return out


def _meta_number(meta: dict, *names) -> float | None:
    for n in names:
        v = meta.get(n)
        if v is None:
            continue
        if isinstance(v, (list, tuple, np.ndarray)):
            if len(v) == 0:
                continue
            v = v[0]
        try:
            f = float(Fraction(str(v))) if isinstance(v, str) else float(v)
        except (ValueError, ZeroDivisionError, TypeError):
            continue
        if math.isfinite(f) and f > 0:
            return f
    return None


def frame_info(path: str | os.PathLike, exposure_time: float | None = None) -> FrameInfo:
    """Header of one frame (size, type, EXIF exposure time / f-number / ISO).

    An explicit *exposure_time* overrides EXIF.
    """
    info = read_header(path)
    ext = Path(path).suffix.lower()
    kind = KIND_RAW if ext in RAW_EXTENSIONS else (KIND_FLOAT if info.is_float else KIND_INTEGER)
    meta = info.metadata
    t_exif = _meta_number(meta, "ExposureTime", "Exif:ExposureTime", "exif:ExposureTime")
    if exposure_time is not None:
        t, src = float(exposure_time), "given"
    else:
        t, src = t_exif, "exif"
    return FrameInfo(path=os.fspath(path), width=info.width, height=info.height, channels=info.channels,
                     bits=info.bits, kind=kind, exposure_time=t,
                     f_number=_meta_number(meta, "FNumber", "Exif:FNumber", "exif:FNumber"),
                     iso=_meta_number(meta, "Exif:ISOSpeedRatings", "Exif:PhotographicSensitivity",
                                      "ISOSpeedRatings", "exif:ISOSpeedRatings"),
                     time_source=src, metadata=meta)


def stack_info(paths, times=None, *, min_frames: int = 2) -> list[FrameInfo]:
    """Read and check the headers of a bracketed stack; returns one :class:`FrameInfo` per file, in order.

    *times*: exposure times in seconds (one per file) overriding EXIF, or None.
    Raises :class:`IblkitError` (naming the file) for: fewer than *min_frames*
    frames, a missing time (no EXIF and none given), frames of different size
    or channel count, mixed integer bit depths, and two frames with the same
    relative exposure. f-number and ISO enter the relative exposure when every
    frame has them and they differ.
    """
    paths = [os.fspath(p) for p in paths]
    if len(paths) < min_frames:
        raise IblkitError(f"HDR assembly needs at least {min_frames} frames, got {len(paths)}",
                          path=paths[0] if paths else None,
                          hint="pass every frame of the bracketed stack")
    if times is not None and len(times) != len(paths):
        raise IblkitError(f"{len(times)} exposure times given for {len(paths)} frames",
                          hint="give exactly one time per frame, in the order of the files")
    seen = {}
    for p in paths:
        key = os.path.realpath(p)
        if key in seen:
            raise IblkitError(f"the same file is given twice (also as {seen[key]})", path=p)
        seen[key] = p
    infos = [frame_info(p, None if times is None else times[k]) for k, p in enumerate(paths)]
    first = infos[0]
    for fi in infos:
        if fi.exposure_time is None:
            raise IblkitError("no exposure time: the file has no EXIF ExposureTime", path=fi.path,
                              hint="give the times with --times 1/60,1/250,... (one per frame, in file order)")
        if (fi.width, fi.height) != (first.width, first.height):
            raise IblkitError(f"frame is {fi.width}×{fi.height} but {first.path} is {first.width}×{first.height}",
                              path=fi.path, hint="all frames of a stack must have the same size (same crop)")
        if fi.channels != first.channels:
            raise IblkitError(f"frame has {fi.channels} channels but {first.path} has {first.channels}",
                              path=fi.path)
        if fi.channels not in (1, 3, 4):
            raise IblkitError(f"cannot assemble a {fi.channels}-channel image", path=fi.path,
                              hint="frames must be gray, RGB or RGBA")
        if (fi.kind == KIND_FLOAT) != (first.kind == KIND_FLOAT) or \
                (fi.kind != KIND_FLOAT and fi.bits != first.bits):
            raise IblkitError(f"frame is {_describe(fi)} but {first.path} is {_describe(first)}", path=fi.path,
                              hint="mix of bit depths: export every frame the same way")
    use_n = all(fi.f_number for fi in infos) and len({fi.f_number for fi in infos}) > 1
    use_s = all(fi.iso for fi in infos) and len({fi.iso for fi in infos}) > 1
    out = []
    for fi in infos:
        e = fi.exposure_time
        if use_n:
            e *= (first.f_number / fi.f_number) ** 2
        if use_s:
            e *= fi.iso / first.iso
        out.append(replace(fi, exposure=e))
    order = sorted(range(len(out)), key=lambda k: out[k].exposure)
    for a, b in zip(order, order[1:]):
        if out[b].exposure <= out[a].exposure * (1 + 1e-3):
            raise IblkitError(f"same exposure as {out[a].path} ({_exp_text(out[a])})", path=out[b].path,
                              hint="duplicated frame or wrong --times: each frame needs its own exposure")
    return out


def _describe(fi: FrameInfo) -> str:
    return "float" if fi.kind == KIND_FLOAT else f"{fi.bits}-bit"


def _exp_text(fi: FrameInfo) -> str:
    t = fi.exposure_time
    s = f"1/{1 / t:.4g} s" if t < 1 else f"{t:.4g} s"
    if fi.f_number:
        s += f", f/{fi.f_number:g}"
    if fi.iso:
        s += f", ISO {fi.iso:g}"
    return s


def frames_from_arrays(arrays, times, *, bits: int | None = None, names=None) -> list[FrameInfo]:
    """Describe in-memory frames (uint8 / uint16 code values or float32 linear, each (H, W[, C])) as a stack.

    The same checks as :func:`stack_info` apply; *bits* overrides the bit depth
    implied by the dtype (e.g. 12 for 12-bit data in uint16).
    """
    if len(arrays) < 2:
        raise IblkitError(f"HDR assembly needs at least 2 frames, got {len(arrays)}")
    if times is None or len(times) != len(arrays):
        raise IblkitError("in-memory frames need one exposure time each")
    out = []
    first = None
    for k, (a, t) in enumerate(zip(arrays, times)):
        a = np.asarray(a)
        if a.ndim == 2:
            a = a[:, :, None]
        name = names[k] if names else f"<frame {k}>"
        if a.dtype.kind == "f":
            kind, b = KIND_FLOAT, 32
        elif a.dtype in (np.uint8, np.uint16):
            kind, b = KIND_INTEGER, bits or a.dtype.itemsize * 8
        else:
            raise IblkitError(f"frame dtype {a.dtype} is not uint8, uint16 or float", path=name)
        fi = FrameInfo(path=name, width=a.shape[1], height=a.shape[0], channels=a.shape[2], bits=b, kind=kind,
                       exposure_time=float(t), time_source="given", exposure=float(t), data=a)
        if first is not None and (fi.width, fi.height, fi.channels) != (first.width, first.height, first.channels):
            raise IblkitError(f"frame is {fi.width}×{fi.height}×{fi.channels} but the first is "
                              f"{first.width}×{first.height}×{first.channels}", path=name)
        if not (np.isfinite(fi.exposure) and fi.exposure > 0):
            raise IblkitError(f"exposure time {t!r} must be positive", path=name)
        first = first or fi
        out.append(fi)
    ex = sorted(f.exposure for f in out)
    if any(b <= a * (1 + 1e-3) for a, b in zip(ex, ex[1:])):
        raise IblkitError("two frames have the same exposure time", hint="each frame needs its own exposure")
    return out


def read_frame_pixels(fi: FrameInfo) -> np.ndarray:
    """Decode one frame: (H, W, C) code values in their native type (uint8 / uint16), or float32.

    RGBA loses its alpha; gray stays one channel. Float frames are checked for
    NaN, ±Inf and negative values (an :class:`IblkitError` naming the file).
    """
    if fi.data is not None:
        px = fi.data
    else:
        px = load_image(fi.path, native=True).pixels
    if (px.shape[1], px.shape[0]) != (fi.width, fi.height):
        raise IblkitError(f"decoded size {px.shape[1]}×{px.shape[0]} differs from the header's "
                          f"{fi.width}×{fi.height}", path=fi.path, hint="the file is corrupt")
    if px.shape[2] == 4:
        px = px[:, :, :3]
    if px.dtype.kind == "f":
        px = np.asarray(px, dtype=np.float32)
        bad = ~np.isfinite(px)
        if bad.any():
            n = int(bad.any(axis=2).sum())
            raise IblkitError(f"{n} pixel{'s are' if n != 1 else ' is'} NaN or infinite", path=fi.path,
                              hint="float frames must hold finite linear values; fix the export")
        if (px < 0).any():
            n = int((px < 0).any(axis=2).sum())
            raise IblkitError(f"{n} pixel{'s are' if n != 1 else ' is'} negative (min {float(px.min()):.4g})",
                              path=fi.path,
                              hint="linear frames cannot hold negative radiance; clamp them at 0 first")
    return px
