"""Converting a light probe: the policy behind ``iblkit convert``, as one function returning a result.

:func:`convert_probe` takes a decoded image (:class:`iblkit.io.Image`) and
decides what the command line promises:

* non-finite pixels are refused;
* negative values: the tiny ones lossy OpenEXR compression leaves (DWAA/DWAB,
  ≤ 4e-6 of the map's absolute sum on the shared data) pass through untouched,
  the resampling being linear; more than :data:`NEGATIVE_SHARE_LIMIT` of the sum
  is no compression noise but a broken map, refused unless ``clamp_negative``;
* a radiometric scale (calibration) multiplies the colour channels, never alpha;
* ``crop_ball``: the mirror ball is found (or taken from *circle*), cropped and
  its hidden region around −Z filled and masked; cropped straight to *size*
  when the output is an unrotated mirror ball, else resampled;
* the input format comes from *src*, else the file's metadata, else its aspect
  ratio (a guessed square image is a mirror ball: said in ``notes``);
* power is integrated before and after (the ratio tells what resampling kept).

Nothing is written here; the caller writes :attr:`Conversion.pixels` and
:attr:`Conversion.mask`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from iblkit.errors import IblkitError
from iblkit.probe import mapping

#: Share of the absolute sum that negative values may hold before a map is refused as broken.
NEGATIVE_SHARE_LIMIT = 1e-4


@dataclass
class Conversion:
    """The result of :func:`convert_probe`.

    pixels : float32 (H, W, C), the converted map. mask : bool (H, W), True = no data
        (outside the ball, empty cross cells, the crop's filled hidden region).
    src, dst : the :class:`iblkit.probe.Mapping` read and written. rotation : (3, 3).
    power_in, power_out : (C,) ∫ L dΩ before and after. negative_pixels, clamped_pixels : counts.
    ball : the crop's circle and hidden region (``crop_ball`` only). scale : the factor applied.
    notes : what the user should know (an 8-bit input, a guessed format).
    """

    pixels: np.ndarray
    mask: np.ndarray
    src: mapping.Mapping
    dst: mapping.Mapping
    rotation: np.ndarray
    power_in: np.ndarray
    power_out: np.ndarray
    negative_pixels: int = 0
    clamped_pixels: int = 0
    ball: dict | None = None
    scale: np.ndarray | None = None
    notes: list = field(default_factory=list)

    @property
    def power_ratio(self) -> np.ndarray:
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.power_in != 0, self.power_out / self.power_in, np.nan)


def check_finite(pixels: np.ndarray, path) -> None:
    """Refuse NaN or Inf pixels, naming how many."""
    if not np.all(np.isfinite(pixels)):
        bad = int((~np.isfinite(pixels)).any(axis=-1).sum())
        raise IblkitError(f"image contains NaN or Inf values in {bad} pixel{'s' if bad != 1 else ''}", path=path,
                          hint="fix or mask those pixels first")


def negative_values(pixels: np.ndarray, path, clamp: bool) -> tuple[np.ndarray, int, int]:
    """(pixels, negative pixel count, clamped count) under the negative-value policy (module docstring)."""
    n_neg = int((pixels < 0).any(axis=-1).sum())
    if not n_neg:
        return pixels, 0, 0
    if clamp:
        return np.maximum(pixels, 0.0), n_neg, n_neg
    rgb = pixels[..., :3] if pixels.shape[2] >= 3 else pixels
    share = float(-np.minimum(rgb, 0).sum(dtype=np.float64) / max(np.abs(rgb).sum(dtype=np.float64), 1e-300))
    if share > NEGATIVE_SHARE_LIMIT:
        raise IblkitError(f"image holds negative values in {n_neg} pixel{'s' if n_neg != 1 else ''} "
                          f"(min {float(pixels.min()):.4g}, {share:.2%} of the absolute sum): radiance "
                          f"cannot be negative", path=path,
                          hint="fix the export, or pass --clamp-negative to set them to 0")
    return pixels, n_neg, 0


def output_shape(src: mapping.Mapping, in_shape, dst: mapping.Mapping, size) -> tuple[int, int]:
    """(H, W) :func:`convert_probe` will produce for an input of *in_shape* (before any pixel is read)."""
    if size is None:
        return mapping.default_size(src.fmt, in_shape, dst.fmt, src.convention, dst.convention)
    if np.ndim(size) == 0:
        return mapping.size_for(dst.fmt, int(size), dst.convention)
    return int(size[0]), int(size[1])


def _crop(pixels, path, dst, size, rotation, circle, hidden_deg):
    from iblkit.probe.ball import crop_ball
    direct = dst.fmt == "mirrorball" and rotation is None  # crop straight to the requested size
    crop_n = None
    if direct and size is not None:
        if not np.ndim(size) == 0 and size[0] != size[1]:
            raise IblkitError(f"a mirror-ball image is square; got a size of {size[1]}×{size[0]}", path="--size")
        crop_n = int(size) if np.ndim(size) == 0 else int(size[0])
    try:
        pixels, crop_mask, c = crop_ball(pixels, circle, size=crop_n, hidden_deg=hidden_deg)
    except IblkitError as e:
        raise _about(e, path) from None
    _, on_ball = mapping.directions("mirrorball", pixels.shape[0], pixels.shape[1])
    ball = {"center": [c.x, c.y], "radius": c.radius, "found": circle is None, "hidden_deg": hidden_deg,
            "hidden_pixels": int((crop_mask & on_ball).sum())}
    return pixels, crop_mask, ball, direct


def _about(e: IblkitError, path) -> IblkitError:
    """*e*, naming *path* when it names no file."""
    if e.path is None:
        return IblkitError(e.message, path=path, hint=e.hint, exit_code=e.exit_code)
    return e


def _source_mapping(image, src, src_convention, notes):
    try:
        if src is not None:
            found = src
        else:
            found = mapping.detect_format(image)
            if src_convention:
                found = mapping.resolve(found.fmt, src_convention)
            guessed = not (image.metadata.get("iblkit:format") or image.envmap)
            if guessed and found.fmt == "mirrorball":
                notes.append(f"{image.path} has no format metadata; a square image is taken as a mirror ball "
                             "(give --from angular for an angular map)")
        mapping.check_shape(found.fmt, image.pixels.shape[0], image.pixels.shape[1], found.convention)
    except IblkitError as e:
        raise _about(e, image.path) from None
    return found


def convert_probe(image, dst: mapping.Mapping, *, src: mapping.Mapping | None = None,
                  src_convention: str | None = None, size=None, rotation=None,
                  scale=None, clamp_negative: bool = False, crop_ball: bool = False, circle=None,
                  hidden_deg: float = 20.0, supersample: int | None = None,
                  filter: str = "bilinear") -> Conversion:
    """Convert the probe *image* (an :class:`iblkit.io.Image`) to the format *dst*; see the module docstring.

    size : None (about as many pixels on the sphere as the input), N (lat-long height, ball side,
        cube face) or (H, W). src : the input's format (None: from the metadata, else the aspect
        ratio, with *src_convention*). rotation : None or a 3×3 matrix (out(R d) = in(d)). scale : None or
        per-channel factors (3,). circle : (x, y, radius) pixels for ``crop_ball`` (None: find it).
    """
    path = image.path
    pixels = image.pixels
    notes = []
    if not image.is_float and image.bits <= 8:
        notes.append(f"{path} is an 8-bit image, gamma-encoded in practice: it is resampled as it is "
                     "(code values / 255), not as radiance; assemble an HDR first for lighting")
    check_finite(pixels, path)
    clamped = n_neg = 0
    if image.is_float:
        pixels, n_neg, clamped = negative_values(pixels, path, clamp_negative)
    if scale is not None:
        from iblkit.capture import apply_calibration
        scale = np.asarray(scale, dtype=np.float64)
        factors = np.append(scale, 1.0) if pixels.shape[2] == 4 else (scale[:1] if pixels.shape[2] == 1 else scale)
        try:
            pixels = apply_calibration(pixels, factors)
        except IblkitError as e:
            raise _about(e, path) from None
    crop_mask = ball = None
    direct = False
    if crop_ball:
        pixels, crop_mask, ball, direct = _crop(pixels, path, dst, size, rotation, circle, hidden_deg)
        src = mapping.Mapping("mirrorball", None)
    else:
        src = _source_mapping(image, src, src_convention, notes)
    p_in = mapping.integrate(pixels, src.fmt, src.convention)
    if direct:
        out, mask = pixels, crop_mask
    else:
        out = mapping.resample(pixels, src.fmt, dst.fmt, size, rotation, src_convention=src.convention,
                               dst_convention=dst.convention, supersample=supersample, filter=filter)
        _, valid = mapping.directions(dst.fmt, out.shape[0], out.shape[1], dst.convention)
        mask = ~valid
        if crop_mask is not None:  # carry the crop's mask through: any sub-sample on a masked texel → masked
            m = mapping.resample(crop_mask.astype(np.float32), "mirrorball", dst.fmt, out.shape[:2], rotation,
                                 dst_convention=dst.convention, supersample=2, filter="nearest")[..., 0] > 0
            mask = mask | m
    p_out = mapping.integrate(out, dst.fmt, dst.convention)
    return Conversion(pixels=out, mask=mask, src=src, dst=dst,
                      rotation=np.eye(3) if rotation is None else np.asarray(rotation, dtype=np.float64),
                      power_in=p_in, power_out=p_out, negative_pixels=n_neg, clamped_pixels=clamped, ball=ball,
                      scale=scale, notes=notes)
