"""Read and write images (OpenEXR, Radiance HDR, PFM, TIFF, PNG, JPEG).

OpenImageIO does the decoding and encoding (all OpenEXR compressions incl.
PIZ and DWAB, tiled and mip-mapped files, TIFF 8/16/32-bit, PNG, JPEG, HDR,
PFM). This module adds what the pipeline needs on top:

* one error type (:class:`iblkit.IblkitError`) naming the file and the problem,
* metadata the pipeline uses (EXIF exposure, f-number, ISO; OpenEXR ``envmap``),
* integer formats returned as their *code values* when asked (``normalize=False``),
  which is what HDR assembly wants (DN, not [0, 1]),
* atomic writes: a temporary file in the same folder, renamed into place.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from iblkit.errors import IblkitError
from iblkit.io.atomic import atomic_output  # noqa: F401  (re-exported: every writer's temp + rename)

#: Camera RAW extensions, decoded by LibRaw (rawpy) linearly: see :mod:`iblkit.io.raw`.
RAW_EXTENSIONS = (".dng", ".cr2", ".cr3", ".crw", ".nef", ".nrw", ".arw", ".srf", ".sr2", ".raf", ".orf",
                  ".rw2", ".pef", ".srw", ".x3f", ".3fr", ".iiq", ".erf", ".mos", ".kdc", ".dcr", ".mrw",
                  ".raw", ".rwl")
SUPPORTED_READ = (".exr", ".hdr", ".rgbe", ".pic", ".pfm", ".tif", ".tiff", ".png", ".jpg", ".jpeg") + RAW_EXTENSIONS
SUPPORTED_WRITE = (".exr", ".hdr", ".pfm", ".tif", ".tiff", ".png", ".jpg", ".jpeg")
FLOAT_OUTPUTS = (".exr", ".hdr", ".pfm")


@dataclass
class Image:
    """An image as read from disk.

    pixels : float32 (H, W, C). Float files hold their stored values; integer
        files hold code values (0 … 2**bits − 1) unless read with ``normalize=True``.
    bits : bits per stored sample (8, 16, 32); ``is_float`` tells float from int.
    metadata : everything the file says (EXIF ``ExposureTime``, ``FNumber``,
        ``ISOSpeedRatings``, OpenEXR ``envmap`` …), as OpenImageIO names it.
    """

    pixels: np.ndarray
    path: str
    bits: int
    is_float: bool
    channel_names: tuple[str, ...] = ()
    metadata: dict = field(default_factory=dict)

    @property
    def max_code(self) -> float | None:
        """Largest code value of an integer file (255, 65535 …); None for float files."""
        return None if self.is_float else float(2 ** self.bits - 1)

    @property
    def envmap(self) -> str | None:
        """The OpenEXR ``envmap`` attribute (``"latlong"`` / ``"cube"``), if any.

        OpenImageIO reports OpenEXR's ``envmap`` as ``textureformat`` =
        ``"LatLong Environment"`` / ``"CubeFace Environment"``; the layouts are
        OpenEXR's own (``ImfEnvmap.h``; the cube is six square faces stacked
        vertically, +X, −X, +Y, −Y, +Z, −Z). Directions for each layout are
        the probe stage's business (:mod:`iblkit.probe`).
        """
        v = self.metadata.get("envmap")
        if v is not None:
            names = {0: "latlong", 1: "cube"}
            return names.get(v, str(v)) if isinstance(v, int) else str(v).lower()
        tf = str(self.metadata.get("textureformat", "")).lower()
        if tf.startswith("latlong"):
            return "latlong"
        if tf.startswith("cubeface"):
            return "cube"
        return None


def _open_input(oiio, path):
    """An OpenImageIO ImageInput for *path*, or an IblkitError saying why it cannot be opened."""
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise IblkitError(f"cannot read image: {_short(oiio.geterror()) or 'unknown format'}", path=path,
                          hint="the file may be truncated or not an image; re-export it")
    return inp


def _oiio():
    import OpenImageIO as oiio
    return oiio


def _short(err: str, lines: int = 3) -> str:
    """A decoder's error text cut to its first lines (libtiff repeats one line per failed strip)."""
    parts = [p for p in (err or "").strip().splitlines() if p.strip()]
    if len(parts) <= lines:
        return "; ".join(parts)
    return "; ".join(parts[:lines]) + f" … ({len(parts) - lines} more lines)"


def _check_readable(path: Path) -> None:
    if not path.exists():
        raise IblkitError("file not found", path=path, hint="check the path and spelling")
    if path.is_dir():
        raise IblkitError("is a folder, not an image file", path=path)
    if path.stat().st_size == 0:
        raise IblkitError("file is empty (0 bytes)", path=path, hint="the file was not written completely; re-export it")


def _check_extension(path: Path) -> str:
    ext = path.suffix.lower()
    if ext not in SUPPORTED_READ:
        raise IblkitError(f"unknown image extension '{path.suffix}'", path=path,
                          hint="supported: " + ", ".join(SUPPORTED_READ))
    return ext


@dataclass
class ImageInfo:
    """What a file's header says, without decoding pixels (see :func:`read_header`)."""

    path: str
    width: int
    height: int
    channels: int
    bits: int
    is_float: bool
    metadata: dict = field(default_factory=dict)

    @property
    def max_code(self) -> float | None:
        return None if self.is_float else float(2 ** self.bits - 1)


def read_header(path: str | os.PathLike) -> ImageInfo:
    """Size, channels, sample type and metadata of an image file, without decoding the pixels.

    Cheap enough to check a whole exposure stack before reading any frame.
    """
    path = Path(path)
    _check_readable(path)
    ext = _check_extension(path)
    if ext in RAW_EXTENSIONS:
        from iblkit.io import raw
        return raw.read_raw_header(path)
    if ext in (".hdr", ".rgbe", ".pic", ".pfm"):
        img = load_image(path)
        h, w, c = img.pixels.shape
        return ImageInfo(str(path), w, h, c, 32, True, img.metadata)
    oiio = _oiio()
    inp = _open_input(oiio, path)
    try:
        spec = inp.spec()
        is_float, bits = _sample_type(oiio, spec)
        meta = {a.name: a.value for a in spec.extra_attribs}
        return ImageInfo(str(path), spec.width, spec.height, spec.nchannels, bits, is_float, meta)
    finally:
        inp.close()


def _sample_type(oiio, spec) -> tuple[bool, int]:
    fmt = spec.format
    is_float = fmt.basetype in (oiio.FLOAT, oiio.HALF, oiio.DOUBLE)
    bits = int(spec.getattribute("oiio:BitsPerSample") or fmt.size() * 8)
    if not is_float and bits > 16 and fmt.basetype != oiio.UINT32:
        bits = fmt.size() * 8
    return is_float, bits


def load_image(path: str | os.PathLike, *, normalize: bool = False, subimage: int = 0,
               native: bool = False) -> Image:
    """Read the top level of an image file.

    Returns an :class:`Image` with float32 pixels (H, W, C). With ``normalize``
    integer code values are scaled to [0, 1]. With ``native`` integer files are
    returned as their code values in the smallest unsigned type that holds them
    (uint8 / uint16: half or a quarter of the memory of float32; HDR assembly
    streams frames this way). Camera RAW files are decoded linearly by
    :func:`iblkit.io.raw.read_raw` (16-bit code values). Raises
    :class:`IblkitError` for a missing, empty, truncated, corrupt or unsupported
    file, naming the file.
    """
    path = Path(path)
    _check_readable(path)
    ext = _check_extension(path)
    if ext in (".hdr", ".rgbe", ".pic"):
        from iblkit.io import rgbe
        pixels, meta = rgbe.read_rgbe(path)
        return Image(pixels=pixels, path=str(path), bits=32, is_float=True,
                     channel_names=("R", "G", "B"), metadata=meta)
    if ext == ".pfm":
        from iblkit.io import pfm
        pixels, meta = pfm.read_pfm(path)
        names = ("R", "G", "B") if pixels.shape[2] == 3 else ("Y",)
        return Image(pixels=pixels, path=str(path), bits=32, is_float=True, channel_names=names, metadata=meta)
    if ext in RAW_EXTENSIONS:
        from iblkit.io import raw
        pixels, meta = raw.read_raw(path)
        if not native:
            pixels = pixels.astype(np.float32)
            if normalize:
                pixels /= np.float32(65535)
        return Image(pixels=pixels, path=str(path), bits=16, is_float=False,
                     channel_names=("R", "G", "B"), metadata=meta)
    oiio = _oiio()
    inp = _open_input(oiio, path)
    try:
        if subimage:
            inp.seek_subimage(subimage, 0)
        spec = inp.spec()
        is_float, bits = _sample_type(oiio, spec)
        want = "float"
        if native and not is_float and bits <= 16:
            # Read code values directly: exact, and no float copy of the frame.
            want = "uint8" if bits <= 8 else "uint16"
        data = inp.read_image(subimage, 0, 0, spec.nchannels, want)
        if data is None:
            raise IblkitError(f"cannot decode pixels: {_short(inp.geterror() or oiio.geterror())}",
                              path=path, hint="the file is truncated or corrupt; re-export it")
        # a decoder may return pixels *and* an error: libjpeg fills a cut-off JPEG with gray rows and
        # reports "Premature end of JPEG file"; those rows are not data
        local_err = inp.geterror()
        if local_err and any(k in local_err.lower() for k in ("premature end", "truncat", "unexpected end")):
            raise IblkitError(f"cannot decode pixels: {_short(local_err)}", path=path,
                              hint="the file is truncated; re-export or copy it again")
        meta = {a.name: a.value for a in spec.extra_attribs}
        names = tuple(spec.channelnames)
    finally:
        inp.close()
    err = oiio.geterror()
    if err and "truncat" in err.lower():
        raise IblkitError(f"cannot decode pixels: {_short(err)}", path=path)
    if want != "float":
        pixels = np.asarray(data)
        if pixels.ndim == 2:
            pixels = pixels[:, :, None]
        if bits not in (8, 16):
            # e.g. 10/12-bit stored in 16: OIIO scales to the 16-bit range; undo it.
            pixels = np.rint(pixels.astype(np.float32) * np.float32((2 ** bits - 1) / (2 ** (8 * pixels.itemsize) - 1)))
            pixels = pixels.astype(np.uint16)
        return Image(pixels=pixels, path=str(path), bits=bits, is_float=False, channel_names=names, metadata=meta)
    pixels = np.asarray(data, dtype=np.float32)
    if pixels.ndim == 2:
        pixels = pixels[:, :, None]
    if not is_float and not normalize:
        pixels = pixels * np.float32(2 ** bits - 1)
        np.rint(pixels, out=pixels)
    return Image(pixels=pixels, path=str(path), bits=bits, is_float=is_float, channel_names=names, metadata=meta)


def read_image(path: str | os.PathLike, *, channels: int | None = 3, normalize: bool = True) -> np.ndarray:
    """Read an image as float32 (H, W, C).

    Float files keep their values; integer files are scaled to [0, 1] unless
    ``normalize=False``. ``channels=3`` gives RGB (gray is replicated, alpha
    dropped); ``channels=None`` keeps what the file has.
    """
    img = load_image(path, normalize=normalize)
    return _select_channels(img.pixels, channels, path)


def _select_channels(pixels: np.ndarray, channels: int | None, path) -> np.ndarray:
    if channels is None:
        return pixels
    c = pixels.shape[2]
    if channels == 3:
        if c >= 3:
            return np.ascontiguousarray(pixels[:, :, :3])
        if c in (1, 2):
            return np.repeat(pixels[:, :, :1], 3, axis=2)
    if channels == 1:
        if c == 1:
            return pixels
        return np.ascontiguousarray(pixels[:, :, :1]) if c == 2 else \
            np.ascontiguousarray(pixels[:, :, :3].mean(axis=2, keepdims=True))
    raise IblkitError(f"cannot give {channels} channels from a {c}-channel image", path=path)


HALF_MAX = 65504.0


def half_overflow(pixels: np.ndarray) -> str | None:
    """What half-float storage would destroy in *pixels*: finite values beyond ±65504 become ±Inf (or None)."""
    arr = np.asarray(pixels)
    over = np.abs(arr) > np.float32(HALF_MAX)
    over &= np.isfinite(arr)
    n = int(np.count_nonzero(over))
    if not n:
        return None
    return (f"{n} values exceed half float's largest value {HALF_MAX:g} (largest {float(np.abs(arr[over]).max()):.4g}) "
            f"and would become infinite")


def check_half_range(path, pixels: np.ndarray) -> None:
    """Raise :class:`IblkitError` naming *path* if writing *pixels* as half float would lose values."""
    msg = half_overflow(pixels)
    if msg:
        raise IblkitError(msg, path=path, hint="write full float (drop --half), or scale the image down first")


def write_image(path: str | os.PathLike, pixels: np.ndarray, *, half: bool = False,
                metadata: dict | None = None, compression: str = "zip", bits: int | None = None) -> Path:
    """Write *pixels* (H, W[, C]) atomically; the format follows the extension.

    Float formats (.exr/.hdr/.pfm) store the values as they are (``half`` for
    16-bit OpenEXR). Integer formats expect values in [0, 1] (clipped) and are
    written as 8-bit (PNG/JPEG) or 16-bit (TIFF) code values; *bits* picks
    another depth where the format has it: TIFF 8, 16 or 32 (32 = float, values
    as they are), PNG 8 or 16. ``metadata`` adds attributes (e.g.
    ``{"envmap": "latlong"}`` for OpenEXR).
    """
    path = Path(path)
    ext = path.suffix.lower()
    if ext not in SUPPORTED_WRITE:
        raise IblkitError(f"cannot write '{path.suffix}' files", path=path,
                          hint="use one of " + ", ".join(SUPPORTED_WRITE))
    arr = np.asarray(pixels, dtype=np.float32)
    if arr.ndim == 2:
        arr = arr[:, :, None]
    if arr.ndim != 3 or arr.shape[2] not in (1, 2, 3, 4):
        raise IblkitError(f"image must be (H, W) or (H, W, C≤4), got shape {arr.shape}", path=path)
    if ext == ".hdr":
        from iblkit.io import rgbe
        with atomic_output(path) as tmp:
            rgbe.write_rgbe(tmp, arr if arr.shape[2] == 3 else _select_channels(arr, 3, path))
        return path
    oiio = _oiio()
    h, w, c = arr.shape
    if ext == ".pfm":
        from iblkit.io import pfm
        with atomic_output(path) as tmp:
            pfm.write_pfm(tmp, arr if arr.shape[2] in (1, 3) else _select_channels(arr, 3, path))
        return path
    if ext == ".exr":
        fmt = oiio.HALF if half else oiio.FLOAT
        data = arr
        if half:
            msg = half_overflow(arr)
            if msg:  # callers that must not lose data check first (check_half_range); here: say it
                import warnings
                warnings.warn(f"{path}: {msg}", RuntimeWarning, stacklevel=2)
    else:
        depth = bits or (16 if ext in (".tif", ".tiff") else 8)
        allowed = {".tif": (8, 16, 32), ".tiff": (8, 16, 32), ".png": (8, 16)}.get(ext, (8,))
        if depth not in allowed:
            raise IblkitError(f"'{ext}' files cannot hold {depth}-bit samples", path=path,
                              hint="bit depths: " + ", ".join(map(str, allowed)))
        if depth == 32:
            fmt, data = oiio.FLOAT, arr
        else:
            fmt = oiio.UINT16 if depth == 16 else oiio.UINT8
            data = np.clip(np.nan_to_num(arr, nan=0.0), 0.0, 1.0)
    spec = oiio.ImageSpec(w, h, c, fmt)
    if c in (3, 4):
        spec.channelnames = ("R", "G", "B", "A")[:c]
    elif c == 1:
        spec.channelnames = ("Y",)
    if ext == ".exr":
        spec.attribute("compression", compression)
    for key, value in (metadata or {}).items():
        if key == "envmap" and ext == ".exr":
            # OpenImageIO writes OpenEXR's envmap attribute from textureformat.
            tf = {"latlong": "LatLong Environment", "cube": "CubeFace Environment"}.get(str(value).lower())
            if tf is None:
                raise IblkitError(f"envmap must be 'latlong' or 'cube', not {value!r}", path=path)
            spec.attribute("textureformat", tf)
        elif key in ("ExposureTime", "FNumber", "Exif:ExposureTime", "Exif:FNumber") and isinstance(value, int):
            spec.attribute(key, float(value))  # EXIF rationals: OpenImageIO drops an int-typed attribute
        else:
            spec.attribute(key, value)
    with atomic_output(path) as tmp:
        out = oiio.ImageOutput.create(str(tmp))
        if out is None or not out.open(str(tmp), spec):
            raise IblkitError(f"cannot write image: {oiio.geterror().strip()}", path=path)
        ok = out.write_image(np.ascontiguousarray(data))
        out.close()
        if not ok:
            raise IblkitError(f"cannot write image: {out.geterror().strip()}", path=path)
    return path
