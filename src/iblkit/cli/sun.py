"""``iblkit sun``: recover the saturated sun from a diffuse gray sphere (§6.2.1)."""
from __future__ import annotations

import argparse

from iblkit.cli import _args, add_output_flags, report
from iblkit.errors import IblkitError


def _rgb(values):
    """A parsed 1-or-3 list as three numbers."""
    return values * 3 if len(values) == 1 else values


def _rotation_flag(text: str):
    """``--rotate``: a yaw, yaw,pitch,roll or 9 matrix entries (:func:`iblkit.probe.as_rotation`)."""
    from iblkit.probe import as_rotation
    try:
        return as_rotation(text)
    except IblkitError as e:
        raise IblkitError(e.message, path="--rotate", hint=e.hint) from None


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sun", help="recover the saturated sun from a diffuse gray sphere (§6.2.1)",
        description="Find the sun in an incomplete mirror-ball probe, solve its colour and intensity from "
                    "a photographed diffuse gray sphere, verify, and write sun.json, sun.rad (Table 6.7), "
                    "probe_complete.exr, probe_nosun.exr and a verification figure.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    src = p.add_argument_group("inputs (a shoot folder, or the images)")
    src.add_argument("--shoot", metavar="DIR", help="shoot folder with shoot.json: assembles and calibrates it")
    src.add_argument("--probe", metavar="HDR", help="incomplete mirror-ball probe (assembled, DN/s)")
    src.add_argument("--probe-mask", metavar="IMG",
                     help="its never-recorded pixels (nonzero = never recorded); default: find the clipped plateau")
    src.add_argument("--diffuse", metavar="HDR", help="diffuse gray sphere, same framing (assembled, DN/s)")
    src.add_argument("--diffuse-mask", metavar="IMG", help="the gray sphere's never-recorded pixels")
    src.add_argument("--reflectance", metavar="R,G,B", type=_args.reals((1, 3), 0, 1, lo_open=True),
                     help="the gray paint's reflectance, each in (0, 1]")
    src.add_argument("--mirror-reflectivity", metavar="R,G,B", default=[1.0, 1.0, 1.0],
                     type=_args.reals((1, 3), 0, 1, lo_open=True), help="the mirror ball's reflectivity, each in (0, 1]")
    src.add_argument("--lens-ratio", metavar="R,G,B", default=[1.0, 1.0, 1.0], type=_args.reals((1, 3), 0, 1e6, lo_open=True),
                     help="plate lens / probe lens transmission ratio (the probe and sphere are multiplied by it)")
    sun = p.add_argument_group("the sun")
    sun.add_argument("--sun-diameter", type=_args.real(0, 20, lo_open=True), default=None, metavar="DEG",
                     help="angular diameter in (0, 20] degrees (default: the shoot's, else 0.53)")
    sun.add_argument("--direction", metavar="X,Y,Z", type=_args.reals((3,)), help="use this sun direction (probe frame)")
    sun.add_argument("--time", metavar="ISO8601",
                     help="date and time of the shoot (solar position; UTC if no zone): the sun's direction when "
                          "none is detected or given, else a cross-check (the angle is reported)")
    sun.add_argument("--lat", type=_args.real(-90, 90), metavar="DEG", help="latitude in [−90, 90] (north positive)")
    sun.add_argument("--lon", type=_args.real(-180, 180), metavar="DEG", help="longitude in [−180, 180] (east positive)")
    sun.add_argument("--north-yaw", type=_args.real(-360, 360), default=0.0, metavar="DEG",
                     help="north in the probe frame: degrees from −Z towards +X about +Y")
    sun.add_argument("--alpha-method", choices=("wls", "region_mean"), default="wls",
                     help="which α goes into the outputs (both are reported)")
    sun.add_argument("--require-sun", action="store_true", help="fail (exit 3) when no sun is found")
    p.add_argument("--rotate", metavar="YAW|Y,P,R|9 NUMBERS",
                   help="map sun.json/sun.rad directions to a world frame (a yaw in degrees, yaw,pitch,roll, or a 3×3 matrix row by row)")
    p.add_argument("--integration-size", type=_args.integer(0, 4096), default=128, metavar="N",
                   help="probe blocks across for the exact irradiance sum, 0 … 4096 (0: every pixel)")
    p.add_argument("--no-figure", action="store_true", help="skip the verification PNG")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing; its parent must exist)")
    add_output_flags(p)
    p.set_defaults(func=run)


def _solar(args):
    given = [args.time is not None, args.lat is not None, args.lon is not None]
    if not any(given):
        return None
    if not all(given):
        raise IblkitError("the solar position needs --time, --lat and --lon together", path="--time",
                          hint="e.g. --time 2003-06-21T10:30:00+02:00 --lat 43.27 --lon -2.93 --north-yaw 15")
    import datetime
    try:
        datetime.datetime.fromisoformat(args.time.replace("Z", "+00:00"))
    except ValueError:
        raise IblkitError(f"not an ISO 8601 date and time: {args.time!r}", path="--time",
                          hint="e.g. 2003-06-21T10:30:00+02:00") from None
    return {"time": args.time, "latitude": args.lat, "longitude": args.lon, "north_yaw_deg": args.north_yaw}


def _images(args):
    """The probe and gray-sphere images (RGB, square) and their never-recorded masks (or None)."""
    import numpy as np

    from iblkit.io import load_image, read_image
    probe = load_image(args.probe).pixels
    gray = load_image(args.diffuse).pixels
    for arr, path in ((probe, args.probe), (gray, args.diffuse)):
        if arr.ndim != 3 or arr.shape[2] < 3:
            raise IblkitError(f"needs an RGB image, got {arr.shape[2] if arr.ndim == 3 else 1} channel(s)",
                              path=path)
        if arr.shape[0] != arr.shape[1]:
            raise IblkitError(f"a sphere image must be square (the sphere's inscribed circle), "
                              f"got {arr.shape[1]}×{arr.shape[0]}", path=path,
                              hint="crop to the sphere's bounding square")
    masks = []
    for path, shape in ((args.probe_mask, probe.shape[:2]), (args.diffuse_mask, gray.shape[:2])):
        if path is None:
            masks.append(None)
            continue
        m = read_image(path, channels=None, normalize=True)
        if m.shape[:2] != shape:
            raise IblkitError(f"mask is {m.shape[1]}×{m.shape[0]}, its image {shape[1]}×{shape[0]}", path=path)
        masks.append(np.any(m > 0.5, axis=-1))
    return probe, gray, masks


def run(args) -> int:
    from iblkit.sun import calibrate_sun_inputs, recover_sun, recover_sun_from_shoot, write_sun_outputs

    solar = _solar(args)
    if args.direction is not None and not any(args.direction):
        raise IblkitError("--direction must not be the zero vector", path="--direction")
    inputs = [args.shoot, args.probe, args.probe_mask, args.diffuse, args.diffuse_mask]
    _args.check_outputs(folders={"--out": args.out}, inputs=inputs)
    rotation = _rotation_flag(args.rotate) if args.rotate else None
    kw = dict(direction=args.direction,
              solar=solar, alpha_method=args.alpha_method, require_sun=args.require_sun,
              integration_size=args.integration_size or None)
    if args.sun_diameter is not None:
        kw["diameter_deg"] = args.sun_diameter
    if args.shoot:
        if args.probe or args.diffuse:
            raise IblkitError("give either --shoot or --probe/--diffuse, not both", path="--shoot")
        _args.check_shoot(args.shoot)
        res = recover_sun_from_shoot(args.shoot, **kw)
    else:
        if not args.probe or not args.diffuse:
            raise IblkitError("needs --probe and --diffuse (or --shoot DIR)", path="--probe",
                              hint="iblkit sun --probe probe.exr --diffuse gray.exr --reflectance 0.32,0.333,0.346 "
                                   "--out sun/")
        if not args.reflectance:
            raise IblkitError("needs --reflectance R,G,B of the gray paint", path="--reflectance",
                              hint="measured against a reflectance standard, e.g. 0.32,0.333,0.346")
        probe, gray, masks = _images(args)
        p, g = calibrate_sun_inputs(probe, gray, _rgb(args.mirror_reflectivity), _rgb(args.reflectance),
                                    _rgb(args.lens_ratio))
        res = recover_sun(p, masks[0], g, masks[1], **kw)
    from pathlib import Path

    from iblkit.io import atomic_output_set
    with atomic_output_set() as outputs:
        outputs.make_folder(Path(args.out))
        paths = write_sun_outputs(res, args.out, rotation=rotation, figure=not args.no_figure)
    summary = dict(res.report(), outputs=paths)
    if res.found:
        d = summary["direction"]
        line = (f"sun: direction ({d[0]:.4f}, {d[1]:.4f}, {d[2]:.4f}), {res.diameter_deg:g}°, radiance "
                f"({res.radiance[0]:.4g}, {res.radiance[1]:.4g}, {res.radiance[2]:.4g}), "
                f"alpha ({res.alpha[0]:.4g}, {res.alpha[1]:.4g}, {res.alpha[2]:.4g}); "
                f"verification RMS {100 * res.rms_error:.2f} % per pixel, {100 * res.rms_error_block:.2f} % on "
                f"4×4 means")
        if res.solar and res.solar.get("angle_to_used_direction_deg") is not None:
            line += f"; solar position {res.solar['angle_to_used_direction_deg']:.2f}° away"
        if res.truth_check:
            t = res.truth_check
            if "radiance_ratio" in t:
                line += "\n  vs truth: radiance ratio (" + ", ".join(f"{x:.4f}" for x in t["radiance_ratio"]) + ")"
            if "direction_error_deg" in t:
                line += f", direction {t['direction_error_deg']:.3f}° off"
    else:
        line = f"no sun found: {res.detection['reason'] if res.detection else res.method}; probe unchanged"
    report(args, summary, line + f"\n  → {args.out}")
    if not args.json:
        import sys
        for w in res.warnings:
            print(f"iblkit sun: warning: {w}", file=sys.stderr)
    return 0
