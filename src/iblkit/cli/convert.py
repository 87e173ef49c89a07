"""``iblkit convert``: any panorama format to any other, or crop a mirror ball from a photograph.

    iblkit convert probe.exr probe_ll.exr --from mirrorball --to latlong --size 1024x512
    iblkit convert grace.exr grace_blender.exr --to latlong --to-convention blender --rotate 90,0,0
    iblkit convert --crop-ball photo.exr ball.exr [--center 812.5,604 --radius 301] [--mask-out m.png]

Formats and conventions: docs/conventions.md.
"""
from __future__ import annotations

import contextlib
import os
import sys
import time
from pathlib import Path

import numpy as np

from iblkit.cli import add_output_flags, report
from iblkit.errors import IblkitError


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "convert", help="convert between panorama formats (mirror ball, angular, lat-long, cube, cross)",
        description="Convert a light probe between panorama formats with power-preserving resampling, "
                    "or (--crop-ball) locate and crop a mirror ball in an uncropped photograph. "
                    "Formats: mirrorball, angular, latlong, cross, cube, octahedral; lat-long conventions: "
                    "iblkit, blender, mitsuba, openexr, pbrt; cube conventions: openexr, texel "
                    "(docs/conventions.md).")
    p.add_argument("input", help="input image (OpenEXR, HDR, PFM, TIFF, PNG, JPEG)")
    p.add_argument("output", help="output image; the extension picks the file format")
    p.add_argument("--from", dest="src", metavar="FMT",
                   help="input format (default: from iblkit/OpenEXR envmap metadata, else the aspect ratio)")
    p.add_argument("--to", dest="dst", metavar="FMT", help="output format (required unless --crop-ball)")
    p.add_argument("--from-convention", dest="src_conv", metavar="NAME", help="input lat-long/cube convention")
    p.add_argument("--to-convention", dest="dst_conv", metavar="NAME", help="output lat-long/cube convention")
    p.add_argument("--size", metavar="WxH|N",
                   help="output size: WxH, or N = lat-long height / ball side / cube face (default: about "
                        "as many pixels on the sphere as the input)")
    rot = p.add_mutually_exclusive_group()
    rot.add_argument("--rotate", metavar="YAW,PITCH,ROLL",
                     help="rotate the environment (degrees; R = Ry(yaw)·Rx(pitch)·Rz(roll); out(R d) = in(d))")
    rot.add_argument("--matrix", metavar="M", help="rotate by a 3×3 matrix: 9 numbers, row by row, comma-separated")
    p.add_argument("--supersample", type=int, metavar="K", help="K×K sub-samples per output pixel (default: automatic)")
    p.add_argument("--filter", choices=("bilinear", "nearest"), default="bilinear", help="source lookup filter")
    p.add_argument("--half", action="store_true", help="write OpenEXR as half float")
    p.add_argument("--mask-out", metavar="PNG", help="write a mask: white = no data (outside the ball / "
                   "empty cross cells) or, with --crop-ball, also the filled hidden region")
    p.add_argument("--crop-ball", action="store_true",
                   help="input is an uncropped photograph of a mirror ball: find (or take --center/--radius), "
                        "crop, fill the hidden region around −Z")
    p.add_argument("--center", metavar="X,Y", help="ball centre in pixels (x = column, y = row; pixel centres at integers)")
    p.add_argument("--radius", type=float, metavar="R", help="ball radius in pixels")
    p.add_argument("--hidden-deg", type=float, default=20.0,
                   help="half-angle (degrees) of the cone behind the ball that is filled and masked (default 20)")
    cal = p.add_mutually_exclusive_group()
    cal.add_argument("--scale", metavar="R,G,B", help="multiply the radiance by r,g,b (a radiometric calibration)")
    cal.add_argument("--calibration", metavar="CAL.json",
                     help="calibration .json (iblkit calibrate / shoot.json): multiply by its 'scale', else by "
                          "lens_ratio / mirror_reflectivity")
    p.add_argument("--clamp-negative", action="store_true",
                   help="set negative input values to 0 (default: keep the tiny ones lossy compression leaves, "
                        "refuse a map with more than 1e-4 of its sum negative)")
    p.add_argument("--preview", metavar="PNG", help="also write an sRGB PNG preview of the output")
    p.add_argument("--exposure", type=float, metavar="EV", help="preview exposure in stops (default: automatic)")
    add_output_flags(p)
    p.set_defaults(func=run)


def _numbers(text: str, n: int, flag: str) -> list[float]:
    try:
        vals = [float(t) for t in text.replace(" ", "").split(",") if t != ""]
    except ValueError:
        raise IblkitError(f"{flag} needs {n} comma-separated numbers, got '{text}'") from None
    if len(vals) != n or not all(np.isfinite(vals)):
        raise IblkitError(f"{flag} needs {n} finite comma-separated numbers, got '{text}'")
    return vals


def _size(text: str | None):
    if text is None:
        return None
    t = text.lower().replace(" ", "")
    try:
        if "x" in t:
            w, h = (int(v) for v in t.split("x"))
            if w < 2 or h < 2:
                raise ValueError
            return (h, w)
        n = int(t)
        if n < 2:
            raise ValueError
        return n
    except ValueError:
        raise IblkitError(f"--size must be WxH or N (integers ≥ 2), got '{text}'") from None


def _check_paths(args) -> None:
    src, out = Path(args.input), Path(args.output)
    if out.exists() and src.exists() and os.path.samefile(src, out):
        raise IblkitError("output would overwrite the input", path=out, hint="choose another output name")
    from iblkit.io import SUPPORTED_WRITE
    for p in [out] + ([Path(args.mask_out)] if args.mask_out else []):
        if p.suffix.lower() not in SUPPORTED_WRITE:
            raise IblkitError(f"cannot write '{p.suffix}' files", path=p, hint="use one of " + ", ".join(SUPPORTED_WRITE))
    if args.mask_out and Path(args.mask_out).resolve() in (out.resolve(), src.resolve()):
        raise IblkitError("--mask-out must differ from the input and the output", path=args.mask_out)
    if args.preview:
        pv = Path(args.preview)
        if pv.suffix.lower() != ".png":
            raise IblkitError(f"the preview is a PNG, not '{pv.suffix}'", path=pv)
        if pv.resolve() in (out.resolve(), src.resolve()) or \
                (args.mask_out and pv.resolve() == Path(args.mask_out).resolve()):
            raise IblkitError("--preview must differ from the input, the output and the mask", path=pv)
    if args.exposure is not None and not args.preview:
        raise IblkitError("--exposure sets the preview's exposure: give --preview PNG too")
    if args.exposure is not None and not np.isfinite(args.exposure):
        raise IblkitError(f"--exposure must be a finite number of stops, got {args.exposure}")


@contextlib.contextmanager
def _about(path):
    """Name *path* in an IblkitError raised about the input's pixels."""
    try:
        yield
    except IblkitError as e:
        if e.path is None:
            raise IblkitError(e.message, path=path, hint=e.hint, exit_code=e.exit_code) from None
        raise


def run(args) -> int:
    try:
        return _run(args)
    except MemoryError:
        from iblkit.errors import IblkitError
        raise IblkitError("not enough memory for the conversion", hint="use a smaller --size or fewer/smaller "
                          "inputs, or free memory") from None


def _run(args) -> int:
    from iblkit import probe
    from iblkit.io import load_image, write_image
    t0 = time.perf_counter()
    _check_paths(args)
    size = _size(args.size)
    if args.rotate:
        rotation = probe.as_rotation(_numbers(args.rotate, 3, "--rotate"))
    elif args.matrix:
        rotation = probe.as_rotation(_numbers(args.matrix, 9, "--matrix"))
    else:
        rotation = None
    if (args.center is None) != (args.radius is None):
        raise IblkitError("--center and --radius go together", hint="give both, or neither to find the ball")
    if (args.center or args.radius) and not args.crop_ball:
        raise IblkitError("--center/--radius need --crop-ball")
    image = load_image(args.input, normalize=True)
    pixels = image.pixels
    if not image.is_float and image.bits <= 8 and not (args.quiet or args.json):
        print(f"iblkit convert: note: {args.input} is an 8-bit image, gamma-encoded in practice: it is resampled "
              "as it is (code values / 255), not as radiance; assemble an HDR first for lighting",
              file=sys.stderr)
    if not np.all(np.isfinite(pixels)):
        bad = int((~np.isfinite(pixels)).any(axis=-1).sum())
        raise IblkitError(f"image contains NaN or Inf values in {bad} pixel{'s' if bad != 1 else ''}", path=args.input,
                          hint="fix or mask those pixels first")
    # Lossy OpenEXR compression (DWAA/DWAB: the Blender/Poly Haven maps) leaves tiny negative values, ≤ 4e-6 of
    # the map's absolute sum on the shared data; they pass through untouched (the resampling is linear). More
    # than 1e-4 of it is no compression noise but a broken map: refused unless --clamp-negative.
    n_neg = int((pixels < 0).any(axis=-1).sum()) if image.is_float else 0
    clamped = 0
    if n_neg:
        rgb = pixels[..., :3] if pixels.shape[2] >= 3 else pixels
        share = float(-np.minimum(rgb, 0).sum(dtype=np.float64) / max(np.abs(rgb).sum(dtype=np.float64), 1e-300))
        if args.clamp_negative:
            pixels, clamped = np.maximum(pixels, 0.0), n_neg
        elif share > 1e-4:
            raise IblkitError(f"image holds negative values in {n_neg} pixel{'s' if n_neg != 1 else ''} "
                              f"(min {float(pixels.min()):.4g}, {share:.2%} of the absolute sum): radiance "
                              f"cannot be negative", path=args.input,
                              hint="fix the export, or pass --clamp-negative to set them to 0")
    scale = None
    if args.scale or args.calibration:
        from iblkit.capture import apply_calibration, calibration_scale, load_calibration, parse_scale
        scale = parse_scale(args.scale) if args.scale else calibration_scale(load_calibration(args.calibration))
        if pixels.shape[2] == 4:  # leave alpha alone
            scale = np.append(scale, 1.0)
        with _about(args.input):
            pixels = apply_calibration(pixels, scale if pixels.shape[2] != 1 else scale[:1])
    summary: dict = {"input": str(args.input), "output": str(args.output),
                     "scale": None if scale is None else np.asarray(scale).tolist(), "negative_pixels": n_neg,
                     "clamped_pixels": clamped}
    if args.dst is None and not args.crop_ball:
        raise IblkitError("--to FMT is required", hint="e.g. --to latlong; formats: " + ", ".join(probe.FORMATS))
    dst = probe.resolve(args.dst or "mirrorball", args.dst_conv)
    crop_mask = None
    if args.crop_ball:
        from iblkit.probe.ball import crop_ball
        circle = None
        if args.center is not None:
            cx, cy = _numbers(args.center, 2, "--center")
            circle = (cx, cy, float(args.radius))
        direct = dst.fmt == "mirrorball" and rotation is None  # crop straight to the requested size
        crop_n = None
        if direct and size is not None:
            if isinstance(size, tuple) and size[0] != size[1]:
                raise IblkitError(f"a mirror-ball image is square; got --size {args.size}")
            crop_n = size if isinstance(size, int) else size[0]
        with _about(args.input):
            pixels, crop_mask, circle = crop_ball(pixels, circle, size=crop_n, hidden_deg=args.hidden_deg)
        _, on_ball = probe.directions("mirrorball", pixels.shape[0], pixels.shape[1])
        summary["ball"] = {"center": [circle.x, circle.y], "radius": circle.radius,
                           "found": args.center is None, "hidden_deg": args.hidden_deg,
                           "hidden_pixels": int((crop_mask & on_ball).sum())}
        src = probe.Mapping("mirrorball", None)
    else:
        direct = False
        src = probe.resolve(args.src, args.src_conv) if args.src else None
        with _about(args.input):
            if src is None:
                src = probe.detect_format(image)
                if args.src_conv:
                    src = probe.resolve(src.fmt, args.src_conv)
                guessed = not (image.metadata.get("iblkit:format") or image.envmap)
                if guessed and src.fmt == "mirrorball" and not (args.quiet or args.json):
                    print(f"iblkit convert: note: {args.input} has no format metadata; a square image is taken "
                          "as a mirror ball (give --from angular for an angular map)", file=sys.stderr)
            probe.check_shape(src.fmt, pixels.shape[0], pixels.shape[1], src.convention)
    p_in = probe.integrate(pixels, src.fmt, src.convention)
    if direct:
        out, mask = pixels, crop_mask
    else:
        out = probe.resample(pixels, src.fmt, dst.fmt, size, rotation, src_convention=src.convention,
                             dst_convention=dst.convention, supersample=args.supersample, filter=args.filter)
        _, valid = probe.directions(dst.fmt, out.shape[0], out.shape[1], dst.convention)
        mask = ~valid
        if crop_mask is not None:  # carry the crop's mask through: any sub-sample on a masked texel → masked
            m = probe.resample(crop_mask.astype(np.float32), "mirrorball", dst.fmt, out.shape[:2], rotation,
                               dst_convention=dst.convention, supersample=2, filter="nearest")[..., 0] > 0
            mask = mask | m
    p_out = probe.integrate(out, dst.fmt, dst.convention)
    meta = probe.envmap_metadata(dst.fmt, dst.convention) if Path(args.output).suffix.lower() == ".exr" else None
    if Path(args.output).suffix.lower() not in (".exr", ".hdr", ".pfm") and float(out.max(initial=0)) > 1.0 \
            and not (args.quiet or args.json):
        print(f"iblkit convert: note: {args.output} is an 8/16-bit format; values above 1 are clipped "
              f"(max {float(out.max()):.3g}); write .exr to keep the dynamic range", file=sys.stderr)
    if args.half and Path(args.output).suffix.lower() == ".exr":
        from iblkit.io.images import check_half_range
        check_half_range(args.output, out)
    written = []
    try:
        write_image(args.output, out, half=args.half, metadata=meta)
        written.append(Path(args.output))
        if args.mask_out:
            write_image(args.mask_out, mask.astype(np.float32))
            written.append(Path(args.mask_out))
        if args.preview:
            from iblkit.io import write_preview
            from iblkit.io.preview import auto_exposure
            ev = args.exposure if args.exposure is not None else auto_exposure(out, mask=~mask)
            write_preview(args.preview, out, exposure=ev)
            summary["preview"], summary["preview_exposure"] = str(args.preview), ev
    except BaseException:
        for w in written:
            w.unlink(missing_ok=True)
        raise
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(p_in != 0, p_out / p_in, np.nan)
    summary.update({
        "from": src.fmt, "from_convention": src.convention, "to": dst.fmt, "to_convention": dst.convention,
        "width": int(out.shape[1]), "height": int(out.shape[0]),
        "rotation": (np.eye(3) if rotation is None else rotation).round(12).tolist(),
        "power_in": p_in.tolist(), "power_out": p_out.tolist(), "power_ratio": ratio.tolist(),
        "mask": args.mask_out, "masked_pixels": int(mask.sum()), "seconds": round(time.perf_counter() - t0, 3)})
    conv = f" ({dst.convention})" if dst.convention else ""
    sconv = f" ({src.convention})" if src.convention else ""
    line = (f"{args.input} [{src.fmt}{sconv}] → {args.output} [{dst.fmt}{conv}, {out.shape[1]}×{out.shape[0]}]; "
            f"power ratio {', '.join(f'{r:.5f}' for r in np.atleast_1d(ratio))}")
    if args.crop_ball:
        b = summary["ball"]
        line = (f"ball at ({b['center'][0]:.2f}, {b['center'][1]:.2f}) r = {b['radius']:.2f} px"
                f"{' (found)' if b['found'] else ''}; " + line)
    report(args, summary, line)
    return 0
