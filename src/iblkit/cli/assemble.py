"""``iblkit assemble``: HDR radiance map (and never-recorded mask) from bracketed exposures."""
from __future__ import annotations

from pathlib import Path

from iblkit.cli import _args, add_output_flags, report


def register(sub) -> None:
    p = sub.add_parser("assemble", help="merge bracketed exposures into an HDR image",
                       description="Merge bracketed exposures (16-bit linear TIFF, 8/16-bit PNG/JPEG, OpenEXR/HDR, "
                                   "camera RAW) into a float HDR image in DN per second.")
    p.add_argument("frames", nargs="+", help="the bracketed frames")
    p.add_argument("--out", "-o", required=True, help="output HDR image (.exr, .hdr or .pfm)")
    p.add_argument("--mask", help="write the never-recorded mask (saturated in every frame) here (PNG/EXR/TIFF)")
    p.add_argument("--times", help="exposure times in file order, e.g. 1/60,1/250,1/1000 (overrides EXIF), "
                                   "or @file.txt with one time per line")
    p.add_argument("--response", default="auto",
                   help="linear, noise-aware, debevec, robertson, or a response .json file. Default: linear for "
                        "RAW/16-bit/float frames, noise-aware for 8-bit. Use noise-aware for 8-bit JPEG/PNG "
                        "brackets (Debevec-Malik curve, measured code noise, inverse-variance merge: lowest "
                        "error on our synthetic stacks); debevec for the classic hat-weighted merge (same "
                        "curve) or to compare with other tools; robertson only to reproduce Robertson et al. "
                        "2003; linear for RAW, linear TIFF and float frames")
    p.add_argument("--lambda", dest="lam", type=_args.real(0, 1e6, lo_open=True), default=None,
                   help="smoothness λ of the Debevec-Malik solve, relative to the data term (default: chosen "
                        "by cross-validation across frames)")
    p.add_argument("--samples", type=_args.integer(16, 100_000),
                   help="pixels sampled for response recovery, 16 … 100000 (default: from the stack)")
    p.add_argument("--save-response", help="write the camera response used to this .json")
    p.add_argument("--plot-response", help="plot the camera response used to this .png")
    p.add_argument("--saturation", type=_args.reals((1, 3), 0, lo_open=True, scalar=True), help="clipping level in code values (one number or r,g,b); default: from the data")
    p.add_argument("--black", type=_args.reals((1, 3), 0, scalar=True), default=0.0, help="black level in code values (one number or r,g,b; default 0)")
    p.add_argument("--weights", choices=["shot", "variance"], default="shot",
                   help="linear data: shot-noise-limited weights in one pass (default), or shot + read noise "
                        "inverse variance in two passes (uses --gain, --read-noise)")
    p.add_argument("--gain", type=_args.real(0, 1e6, lo_open=True), default=1.0,
                   help="sensor gain in electrons per DN, > 0 (default 1)")
    p.add_argument("--read-noise", type=_args.real(0, 1e6), default=2.0, help="read noise in DN, ≥ 0 (default 2)")
    p.add_argument("--align", action="store_true", help="align hand-held frames first (Ward 2003 MTB)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--scale", help="multiply the result by r,g,b (a radiometric calibration)")
    g.add_argument("--calibration", help="calibration .json (iblkit calibrate / shoot.json): multiply by "
                                         "lens_ratio / mirror_reflectivity, or its 'scale'")
    p.add_argument("--half", action="store_true", help="write half-float OpenEXR")
    p.add_argument("--preview", metavar="PNG", help="also write an sRGB PNG preview (never used by the pipeline)")
    p.add_argument("--exposure", type=_args.real(-64, 64), metavar="EV",
                   help="preview exposure in stops (default: automatic, log-average of recorded pixels → 0.18)")
    add_output_flags(p)
    p.set_defaults(func=run)


def run(args) -> int:
    try:
        return _run(args)
    except MemoryError:
        from iblkit.errors import IblkitError
        raise IblkitError("not enough memory for the assembly", hint="merge smaller frames, or free memory") from None


def _run(args) -> int:
    from iblkit.capture import (assemble_hdr, calibration_scale, hdr_summary, load_calibration, parse_scale,
                                parse_times, plot_response, read_times_file, save_response, summary_line)
    from iblkit.errors import IblkitError
    from iblkit.io import write_image
    from iblkit.io.images import FLOAT_OUTPUTS, SUPPORTED_WRITE

    out = Path(args.out)
    if out.suffix.lower() not in FLOAT_OUTPUTS:
        raise IblkitError(f"the HDR output must be .exr, .hdr or .pfm, not '{out.suffix}'", path=out)
    if args.mask and Path(args.mask).suffix.lower() not in SUPPORTED_WRITE:
        raise IblkitError(f"cannot write a mask as '{Path(args.mask).suffix}'", path=args.mask,
                          hint="use .png, .tif or .exr")
    if args.plot_response and Path(args.plot_response).suffix.lower() != ".png":
        raise IblkitError(f"the response plot is a PNG, not '{Path(args.plot_response).suffix}'",
                          path=args.plot_response)
    if args.preview and Path(args.preview).suffix.lower() != ".png":
        raise IblkitError(f"the preview is a PNG, not '{Path(args.preview).suffix}'", path=args.preview)
    if args.exposure is not None and not args.preview:
        raise IblkitError("--exposure sets the preview's exposure: give --preview PNG too", path="--exposure")
    black = args.black if isinstance(args.black, list) else [args.black] * 3
    if args.saturation is not None:
        sat = args.saturation if isinstance(args.saturation, list) else [args.saturation] * 3
        if any(sv <= b for sv, b in zip(sat, black)):
            raise IblkitError(f"--saturation {args.saturation} must lie above --black {args.black}",
                              path="--saturation")
    inputs = list(args.frames) + [p for p in (args.calibration, args.times[1:] if args.times and
                                             args.times.startswith("@") else None) if p]
    if args.response not in ("auto", "linear", "debevec", "robertson"):
        inputs.append(args.response)
    _args.check_outputs(files={"--out": args.out, "--mask": args.mask, "--save-response": args.save_response,
                               "--plot-response": args.plot_response, "--preview": args.preview},
                        inputs=inputs)
    times = None
    if args.times:
        times = read_times_file(args.times[1:]) if args.times.startswith("@") else parse_times(args.times)
        if len(times) != len(args.frames):
            raise IblkitError(f"{len(times)} exposure times given for {len(args.frames)} frames", path="--times",
                              hint="give exactly one time per frame, in the order of the files")
    scale = None
    if args.scale:
        scale = parse_scale(args.scale)
    elif args.calibration:
        scale = calibration_scale(load_calibration(args.calibration), "probe")
    res = assemble_hdr(args.frames, times, response=args.response, lam=args.lam, samples=args.samples,
                       saturation=args.saturation, black=args.black, gain=args.gain,
                       read_noise=args.read_noise, weights=args.weights, align=args.align, scale=scale)
    if (args.save_response or args.plot_response) and res.response is None:
        raise IblkitError("--save-response/--plot-response need a non-linear response (--response debevec, "
                          "robertson or a file)")
    summary = hdr_summary(res)
    if args.half and out.suffix.lower() == ".exr":
        from iblkit.io.images import check_half_range
        check_half_range(out, res.radiance)
    from iblkit.io import atomic_output_set
    with atomic_output_set():  # every file or none
        write_image(out, res.radiance, half=args.half)
        if args.mask:
            write_image(args.mask, res.never_recorded.astype("float32"))
        if args.save_response:
            save_response(args.save_response, res.response)
        if args.plot_response:
            plot_response(args.plot_response, res.response)
        if args.preview:
            from iblkit.io import write_preview
            from iblkit.io.preview import auto_exposure
            ev = args.exposure if args.exposure is not None else auto_exposure(res.radiance, mask=~res.never_recorded)
            write_preview(args.preview, res.radiance, exposure=ev)
            summary["preview_exposure"] = ev
    summary.update(out=str(out), mask=args.mask, preview=args.preview, offsets=res.offsets,
                   response_params=(res.response.params if res.response is not None else None))
    report(args, summary, f"{out}: " + summary_line(summary))
    return 0
