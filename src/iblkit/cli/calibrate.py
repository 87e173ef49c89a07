"""``iblkit calibrate lens|reflectance|mirror``: per-channel radiometric factors (chapter §6.2.1)."""
from __future__ import annotations

from iblkit.cli import _args, add_output_flags, report


def register(sub) -> None:
    p = sub.add_parser("calibrate", help="measure lens ratio, reflectance or mirror reflectivity (§6.2.1)",
                       description="Per-channel radiometric calibration from linear (assembled) images. Regions are "
                                   "x,y,w,h in pixels (x = left column, y = top row).")
    p.epilog = ("example: iblkit calibrate mirror photo.exr --direct 120,80,40,40 --reflected 610,420,12,12 "
                "--write cal.json")
    kinds = p.add_subparsers(dest="kind", metavar="KIND", required=True)

    lens = kinds.add_parser("lens", help="transmission ratio of two lenses from two images of one constant source")
    lens.add_argument("reference", help="image through the reference (plate) lens")
    lens.add_argument("other", help="image through the other (probe) lens")
    lens.add_argument("--region", required=True, help="region of the source in the reference image")
    lens.add_argument("--other-region", help="region in the other image (default: --region)")

    refl = kinds.add_parser("reflectance", help="reflectance of a painted sample against a standard in one image")
    refl.add_argument("image")
    refl.add_argument("--sample", required=True, help="region of the sample")
    refl.add_argument("--standard", required=True, help="region of the reflectance standard")
    g = refl.add_mutually_exclusive_group()
    g.add_argument("--standard-reflectance", default=[1.0], type=_args.reals((1, 3), 0, 1, lo_open=True),
                   help="the standard's reflectance, in (0, 1] (1 or r,g,b; default 1)")
    g.add_argument("--macbeth-white", action="store_true", help="the standard is a MacBeth white patch (× 0.86)")
    refl.add_argument("--key", default="gray_reflectance", choices=("gray_reflectance",),
                      help="calibration key to write with --write (default gray_reflectance)")

    mir = kinds.add_parser("mirror", help="mirror-ball reflectivity from the direct and reflected image of a standard")
    mir.add_argument("image")
    mir.add_argument("--direct", required=True, help="region of the standard seen directly")
    mir.add_argument("--reflected", required=True, help="region of its reflection in the ball")

    for q in (lens, refl, mir):
        q.add_argument("--write", metavar="CAL.json",
                       help="add the result to this calibration file (created if absent; other keys kept)")
        add_output_flags(q)
        q.set_defaults(func=run)


def _linear_image(path):
    """The image as linear float (H, W, 3); 8-bit files are refused: camera JPEG/PNG are gamma-encoded."""
    from iblkit.errors import IblkitError
    from iblkit.io import load_image
    img = load_image(path, normalize=False)
    if not img.is_float and img.bits <= 8:
        raise IblkitError("8-bit image: its code values are gamma-encoded, not proportional to light", path=path,
                          hint="calibrate on linear images: assembled HDR (iblkit assemble), RAW or 16-bit linear TIFF")
    px = img.pixels
    return px[:, :, :3] if px.shape[2] >= 3 else px[:, :, :1].repeat(3, axis=2)


def run(args) -> int:
    from iblkit.capture import (MACBETH_WHITE, lens_transmission_ratio, mirror_reflectivity, parse_region,
                                parse_scale, sample_reflectance, save_calibration)

    from iblkit.errors import EXIT_WRONG_RESULT, IblkitError
    images = [getattr(args, k) for k in ("reference", "other", "image") if getattr(args, k, None)]
    _args.check_outputs(files={"--write": args.write}, inputs=images)
    _args.check_suffix(args.write, (".json",), "--write", "calibration file")
    if args.kind == "lens":
        a = _linear_image(args.reference)
        b = _linear_image(args.other)
        r = parse_region(args.region)
        value = lens_transmission_ratio(a, r, b, parse_region(args.other_region) if args.other_region else r,
                                        path=args.other)
        key, label = "lens_ratio", "lens ratio"
    elif args.kind == "reflectance":
        img = _linear_image(args.image)
        std = MACBETH_WHITE if args.macbeth_white else parse_scale(",".join(map(str, args.standard_reflectance)))
        value = sample_reflectance(img, parse_region(args.sample), parse_region(args.standard), std, path=args.image)
        key, label = args.key, "reflectance"
    else:
        img = _linear_image(args.image)
        value = mirror_reflectivity(img, parse_region(args.direct), parse_region(args.reflected), path=args.image)
        key, label = "mirror_reflectivity", "mirror reflectivity"
    # A reflectance or a mirror's reflectivity above 1 is no measurement but a mistake (regions swapped, the
    # standard clipped, the sample in brighter light): refused, not written.
    if args.kind != "lens" and float(max(value)) > 1.02:
        first, second = ("--sample", "--standard") if args.kind == "reflectance" else ("--reflected", "--direct")
        raise IblkitError(f"the {label} comes out above 1 ({', '.join(f'{float(v):.3g}' for v in value)}): "
                          "no surface reflects more light than it receives", path=args.image,
                          hint=f"check that {first} and {second} are not swapped, that the standard is not "
                               "clipped, and that both are equally lit", exit_code=EXIT_WRONG_RESULT)
    if args.write:
        save_calibration(args.write, {key: value})
    vals = [round(float(v), 6) for v in value]
    line = f"{label}: " + ", ".join(f"{v:.4f}" for v in vals) + (f"  (written to {args.write})" if args.write else "")
    report(args, {"kind": args.kind, "key": key, "value": vals, "file": args.write}, line)
    return 0
