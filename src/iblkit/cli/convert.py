"""``iblkit convert``: any panorama format to any other, or crop a mirror ball from a photograph.

    iblkit convert probe.exr probe_ll.exr --from mirrorball --to latlong --size 1024x512
    iblkit convert grace.exr grace_blender.exr --to latlong --to-convention blender --rotate 90,0,0
    iblkit convert --crop-ball photo.exr ball.exr [--center 812.5,604 --radius 301] [--mask-out m.png]

Formats and conventions: docs/conventions.md.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from iblkit.cli import _args, _workload, add_force_flag, add_output_flags, report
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
    p.add_argument("output", help="output image; the extension picks the file format (its folder must exist). "
                                  "The output, --mask-out and --preview are written together, or none of them")
    p.add_argument("--from", dest="src", metavar="FMT",
                   help="input format (default: from iblkit/OpenEXR envmap metadata, else the aspect ratio)")
    p.add_argument("--to", dest="dst", metavar="FMT", help="output format (required unless --crop-ball)")
    p.add_argument("--from-convention", dest="src_conv", metavar="NAME", help="input lat-long/cube convention")
    p.add_argument("--to-convention", dest="dst_conv", metavar="NAME", help="output lat-long/cube convention")
    p.add_argument("--size", metavar="WxH|N",
                   help="output size: WxH, or N = lat-long height / ball side / cube face (default: about "
                        "as many pixels on the sphere as the input)")
    rot = p.add_mutually_exclusive_group()
    rot.add_argument("--rotate", metavar="YAW,PITCH,ROLL", type=_args.reals((3,)),
                     help="rotate the environment (degrees; R = Ry(yaw)·Rx(pitch)·Rz(roll); out(R d) = in(d))")
    rot.add_argument("--matrix", metavar="M", type=_args.reals((9,)), help="rotate by a 3×3 matrix: 9 numbers, row by row, comma-separated")
    p.add_argument("--supersample", type=_args.integer(1, 64), metavar="K",
                   help="K×K sub-samples per output pixel, 1 … 64 (default: automatic)")
    p.add_argument("--filter", choices=("bilinear", "nearest"), default="bilinear", help="source lookup filter")
    p.add_argument("--half", action="store_true", help="write OpenEXR as half float")
    p.add_argument("--mask-out", metavar="PNG", help="write a mask: white = no data (outside the ball / "
                   "empty cross cells) or, with --crop-ball, also the filled hidden region")
    p.add_argument("--crop-ball", action="store_true",
                   help="input is an uncropped photograph of a mirror ball: find (or take --center/--radius), "
                        "crop, fill the hidden region around −Z")
    p.add_argument("--center", metavar="X,Y", type=_args.reals((2,)), help="ball centre in pixels (x = column, y = row; pixel centres at integers)")
    p.add_argument("--radius", type=_args.real(0, lo_open=True), metavar="R", help="ball radius in pixels")
    p.add_argument("--hidden-deg", type=_args.real(0, 90, hi_open=True), default=20.0,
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
    p.add_argument("--exposure", type=_args.real(-64, 64), metavar="EV",
                   help="preview exposure in stops (default: automatic)")
    add_force_flag(p)
    add_output_flags(p)
    p.set_defaults(func=run)


def _size(text: str | None):
    if text is None:
        return None
    t = text.lower().replace(" ", "")
    try:
        if "x" in t:
            w, h = (int(v) for v in t.split("x"))
            if not (2 <= w <= 1 << 17 and 2 <= h <= 1 << 17):
                raise ValueError
            return (h, w)
        n = int(t)
        if not 2 <= n <= 1 << 17:
            raise ValueError
        return n
    except ValueError:
        raise IblkitError(f"--size must be WxH or N (integers 2 … 131072), got '{text}'", path="--size") from None


def _check_paths(args) -> None:
    from iblkit.io import SUPPORTED_WRITE
    for flag, p in (("output", args.output), ("--mask-out", args.mask_out)):
        _args.check_suffix(p, SUPPORTED_WRITE, flag, "an image")
    _args.check_suffix(args.preview, (".png",), "--preview", "PNG")
    _args.check_outputs(files={"output": args.output, "--mask-out": args.mask_out, "--preview": args.preview},
                        inputs=[args.input, args.calibration])
    if args.exposure is not None and not args.preview:
        raise IblkitError("--exposure sets the preview's exposure: give --preview PNG too", path="--exposure")
    if (args.center is None) != (args.radius is None):
        raise IblkitError("--center and --radius go together", path="--center" if args.center is None else "--radius",
                          hint="give both, or neither to find the ball")
    if (args.center or args.radius) and not args.crop_ball:
        raise IblkitError("--center/--radius need --crop-ball", path="--center")


def run(args) -> int:
    try:
        return _run(args)
    except MemoryError:
        raise IblkitError("not enough memory for the conversion", hint="use a smaller --size or fewer/smaller "
                          "inputs, or free memory") from None


def _check_workload(args, dst, size) -> None:
    """The estimate from the header alone: the output's pixels (about the input's without --size)."""
    from iblkit.io import read_header
    from iblkit.probe.convert import output_shape
    info = read_header(args.input)
    h, w = output_shape(dst, None, dst, size) if size is not None else (info.height, info.width)
    wl = _workload.resample_workload(float(h) * w, info.channels, args.supersample)
    wl.bytes += info.width * info.height * info.channels * 4.0 * 3  # decoded, and a float64 copy
    _workload.check(wl, args)


def _run(args) -> int:
    from iblkit import probe
    from iblkit.io import atomic_output_set, load_image, write_image
    from iblkit.probe.convert import convert_probe
    t0 = time.perf_counter()
    _check_paths(args)
    size = _size(args.size)
    rotation = None
    if args.rotate:
        rotation = probe.as_rotation(args.rotate)
    elif args.matrix:
        rotation = probe.as_rotation(args.matrix)
    if args.dst is None and not args.crop_ball:
        raise IblkitError("--to FMT is required", path="--to",
                          hint="e.g. --to latlong; formats: " + ", ".join(probe.FORMATS))
    dst = probe.resolve(args.dst or "mirrorball", args.dst_conv)
    src = probe.resolve(args.src, args.src_conv) if args.src and not args.crop_ball else None
    scale = None
    if args.scale or args.calibration:
        from iblkit.capture import calibration_scale, load_calibration, parse_scale
        scale = parse_scale(args.scale) if args.scale else calibration_scale(load_calibration(args.calibration))
    _check_workload(args, dst, size)
    image = load_image(args.input, normalize=True)
    circle = None
    if args.center is not None:
        circle = (args.center[0], args.center[1], float(args.radius))
    conv = convert_probe(image, dst, src=src, src_convention=None if args.src else args.src_conv, size=size,
                         rotation=rotation, scale=scale, clamp_negative=args.clamp_negative,
                         crop_ball=args.crop_ball, circle=circle, hidden_deg=args.hidden_deg,
                         supersample=args.supersample, filter=args.filter)
    out, mask, src = conv.pixels, conv.mask, conv.src
    quiet = args.quiet or args.json
    notes = list(conv.notes)
    ext = Path(args.output).suffix.lower()
    meta = probe.envmap_metadata(dst.fmt, dst.convention) if ext == ".exr" else None
    if ext not in (".exr", ".hdr", ".pfm") and float(out.max(initial=0)) > 1.0:
        notes.append(f"{args.output} is an 8/16-bit format; values above 1 are clipped "
                     f"(max {float(out.max()):.3g}); write .exr to keep the dynamic range")
    if not quiet:
        for n in notes:
            print(f"iblkit convert: note: {n}", file=sys.stderr)
    if args.half and ext == ".exr":
        from iblkit.io.images import check_half_range
        check_half_range(args.output, out)
    summary: dict = {"input": str(args.input), "output": str(args.output),
                     "scale": None if conv.scale is None else np.asarray(conv.scale).tolist(),
                     "negative_pixels": conv.negative_pixels, "clamped_pixels": conv.clamped_pixels,
                     "notes": notes}
    if conv.ball is not None:
        summary["ball"] = conv.ball
    with atomic_output_set():  # the output, its mask and its preview: all or none
        write_image(args.output, out, half=args.half, metadata=meta)
        if args.mask_out:
            write_image(args.mask_out, mask.astype(np.float32))
        if args.preview:
            from iblkit.io import write_preview
            from iblkit.io.preview import auto_exposure
            ev = args.exposure if args.exposure is not None else auto_exposure(out, mask=~mask)
            write_preview(args.preview, out, exposure=ev)
            summary["preview"], summary["preview_exposure"] = str(args.preview), ev
    ratio = conv.power_ratio
    summary.update({
        "from": src.fmt, "from_convention": src.convention, "to": dst.fmt, "to_convention": dst.convention,
        "width": int(out.shape[1]), "height": int(out.shape[0]),
        "rotation": conv.rotation.round(12).tolist(),
        "power_in": conv.power_in.tolist(), "power_out": conv.power_out.tolist(), "power_ratio": ratio.tolist(),
        "mask": args.mask_out, "masked_pixels": int(mask.sum()), "seconds": round(time.perf_counter() - t0, 3)})
    c = f" ({dst.convention})" if dst.convention else ""
    sc = f" ({src.convention})" if src.convention else ""
    line = (f"{args.input} [{src.fmt}{sc}] → {args.output} [{dst.fmt}{c}, {out.shape[1]}×{out.shape[0]}]; "
            f"power ratio {', '.join(f'{r:.5f}' for r in np.atleast_1d(ratio))}")
    if conv.ball is not None:
        b = conv.ball
        line = (f"ball at ({b['center'][0]:.2f}, {b['center'][1]:.2f}) r = {b['radius']:.2f} px"
                f"{' (found)' if b['found'] else ''}; " + line)
    report(args, summary, line)
    return 0
