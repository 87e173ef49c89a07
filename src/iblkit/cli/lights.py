"""``iblkit lights PROBE --out DIR``: environments to clusters of lights, concentrated sources to area lights."""
from __future__ import annotations

import argparse
import math
from pathlib import Path

from iblkit.cli import _args, _workload, add_force_flag, add_output_flags, report
from iblkit.errors import IblkitError


def _threshold(text: str):
    """``350`` (luminance, map units) or ``20x`` (times the map's mean luminance)."""
    t = text.strip().lower()
    relative = t.endswith("x")
    try:
        value = float(t[:-1] if relative else t)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number or a multiple like '20x', got {text!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive finite number (or multiple like '20x'), got {text!r}")
    return ("relative" if relative else "absolute", value)


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "lights", help="extract lights from a probe (median cut, variance, k-means, area sources)",
        description="Turn a light probe into distant lights (Debevec 2005 median cut, Viriyothai & Debevec 2009 "
                    "variance minimisation, LightGen-style k-means) and/or its concentrated sources into area "
                    "lights with a residual map (Fiat Lux, §6.2.3). Writes lights.json, lights.rad (RADIANCE), "
                    "lights_mitsuba.xml, labels.exr, labels_preview.png and residual.exr (with sources).",
        epilog="example: iblkit lights grace_latlong.exr --out grace_lights --method median-cut --count 64")
    p.add_argument("probe", nargs="?", help="the light probe (lat-long, mirror ball, cube …; see --format); "
                                           "omitted with --scene")
    p.add_argument("--scene", default=None,
                   help="with --sources or --regions: take the scene's probes with positions and its proxy, "
                        "write positional area lights (lights.json version 2; regions as {\"probe\": K, "
                        "\"polygon\": …})")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--method", choices=("median-cut", "variance", "kmeans"), default="median-cut",
                   help="how to cluster the map into lights (default: median-cut)")
    p.add_argument("--count", "-n", type=_args.integer(1), default=None,
                   help="number of lights (exactly; default 16). With --sources/--regions: also sample the "
                        "residual into this many lights")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--sources", action="store_true",
                     help="turn concentrated sources (luminance above --threshold) into area lights")
    src.add_argument("--regions", metavar="REGIONS_JSON",
                     help='sources outlined by hand: {"regions": [{"polygon": [[x, y], …]}, …]} in pixels '
                          "of the probe image as stored (x = column, y = row, pixel centres at integers; "
                          'optional "image_size": [W, H] if drawn on a resized copy)')
    p.add_argument("--threshold", type=_threshold, default=None,
                   help="source threshold: luminance in map units, or a multiple of the mean like '20x' "
                        "(default 20x)")
    p.add_argument("--fill", choices=("harmonic", "border-mean", "none"), default="harmonic",
                   help="how the source regions are filled in the residual map (default: harmonic)")
    p.add_argument("--min-pixels", type=_args.integer(1, 1 << 30), default=1,
                   help="drop thresholded sources smaller than this (≥ 1)")
    p.add_argument("--grow", type=_args.integer(0, 1024), default=0,
                   help="grow thresholded sources by this many pixels, 0 … 1024")
    p.add_argument("--format", dest="fmt", default=None,
                   help="probe format (latlong, mirrorball, angular, cube, cross, octahedral, or a lat-long "
                        "convention such as openexr, blender, mitsuba); default: detect")
    add_force_flag(p)
    add_output_flags(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from iblkit.lights import export_lights, extract_lights, load_latlong

    if getattr(args, "scene", None) is not None:
        return _run_scene(args)
    if args.probe is None:
        raise IblkitError("give a probe image (or --scene scene.json with --sources/--regions)", path="lights")

    if args.threshold is not None and not args.sources:
        raise IblkitError("--threshold only applies with --sources (not with --regions, whose outlines are the sources)",
                          path="--threshold")
    out = Path(args.out)
    probe = Path(args.probe)
    if (args.min_pixels != 1 or args.grow) and not args.sources:
        raise IblkitError("--min-pixels and --grow apply to thresholded sources: give --sources too",
                          path="--grow" if args.grow else "--min-pixels")
    _args.check_outputs(folders={"--out": out}, inputs=[probe, args.regions])
    pr = load_latlong(probe, args.fmt)
    if args.method == "kmeans":
        h, w = pr.radiance.shape[:2]
        _workload.check(_workload.kmeans_workload(h * w, args.count or 16), args)
    thr = rel = None
    if args.threshold is not None:
        kind, value = args.threshold
        thr, rel = (value, None) if kind == "absolute" else (None, value)
    ex = extract_lights(pr.radiance, method=args.method, count=args.count, sources=args.sources,
                        regions=args.regions, regions_mapping=pr.mapping, regions_shape=pr.source_shape,
                        threshold=thr, relative_threshold=rel, fill=args.fill,
                        min_pixels=args.min_pixels, grow=args.grow)
    # Everything is computed before the first file is written, and the files are written as one set.
    from iblkit.io import atomic_output_set
    with atomic_output_set() as outputs:
        outputs.make_folder(out)
        files = export_lights(out, ex.lights, source_image=probe, residual=ex.residual,
                              residual_in_json=ex.residual_in_json)
        if ex.cluster_labels is not None:
            from iblkit.lights import write_labels
            files["cluster_labels"] = str(write_labels(out / "cluster_labels.exr", ex.cluster_labels))
    n_area = int(ex.lights.illum.sum())
    summary = {"lights": len(ex.lights), "area_lights": n_area, "method": ex.lights.method,
               "probe_mapping": pr.mapping, "map_power": ex.map_power.tolist(),
               "lights_power": ex.lights.total_power.tolist(), "power_error": ex.power_error, "files": files}
    line = (f"{len(ex.lights)} lights ({ex.lights.method}"
            + (f", {n_area} area lights" if n_area else "") + f") → {files['json']}; "
            f"power matches the map to {ex.power_error:.1e}")
    report(args, summary, line)
    return 0


def _run_scene(args) -> int:
    """``--sources --scene``: positional lights from the scene's probes and proxy (chapter §6.2.3)."""
    from iblkit.fiatlux.extract import write_scene_sources
    if args.probe is not None:
        raise IblkitError("--scene takes the probes from the scene: give no probe image", path=args.probe)
    if not (args.sources or args.regions):
        raise IblkitError("--scene needs --sources (detect) or --regions REGIONS_JSON (outlines)", path="--scene")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise IblkitError("output exists and is not a folder", path=out)
    kw = {}
    if args.threshold is not None:
        if args.threshold[0] != "relative":
            raise IblkitError("with --scene give the threshold as a multiple of each probe's mean, like '4x'",
                              path="--threshold")
        kw["relative"] = args.threshold[1]
    res = write_scene_sources(args.scene, out, regions=None, min_pixels=max(args.min_pixels, 3), **kw) \
        if args.regions is None else write_scene_sources(args.scene, out, regions=args.regions)
    line = (f"{res['lights']} positional lights → {res['files']['json']}; power balance within "
            f"{100 * res['max_power_balance_error']:.2f} % (report: {res['files']['report']})")
    report(args, res, line)
    return 0
