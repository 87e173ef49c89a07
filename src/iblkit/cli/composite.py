"""``iblkit composite``: render synthetic objects into the plate with shadows (§6.2.2).

    iblkit composite --shoot DIR --out DIR [--spp N] [--mode differential|full]
                     [--albedo-iterations K] [--points points.csv | --vanishing vp.json]
                     [--downsample N] [--seed S] [--json|--quiet]
    iblkit composite scene.toml --out DIR [same options]
"""
from __future__ import annotations

from pathlib import Path

from iblkit.cli import _args, _workload, add_force_flag, add_output_flags, report
from iblkit.errors import IblkitError


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "composite", help="composite synthetic objects into the background plate (differential rendering)",
        description="Composite synthetic objects into a background plate with shadows, reflections and "
                    "interreflection (chapter §6.2.2; Debevec 1998). Writes to --out (created if missing; its "
                    "parent must exist), all of them or none: composite.exr, composite.png, albedo.exr, "
                    "irradiance.exr, object_mask.exr, albedo_out_of_range.png, composite_relnoise.exr, "
                    "render_with_objects.exr, render_without_objects.exr, composite_figure.png, composite.json.")
    p.add_argument("scene", nargs="?", help="a composite scene file (TOML/JSON) naming plate, probe, sun, "
                                            "local scene and objects")
    p.add_argument("--shoot", help="a shoot folder (shoot.json, brackets, gray sphere, plate, scene.json)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--spp", type=_args.spp(), default=None,
                   help="samples per pixel of the renders, 1 … 2^24 (default 256)")
    p.add_argument("--albedo-spp", type=_args.spp(), default=None,
                   help="samples per pixel of the albedo render (default: --spp)")
    p.add_argument("--mode", choices=("differential", "full"), default=None,
                   help="differential (Debevec 1998, default): plate + (with − without objects); "
                        "full: the render itself on the local scene (the chapter's)")
    p.add_argument("--albedo-iterations", type=_args.integer(0, 16), default=None,
                   help="extra albedo iterations re-rendering with the last albedo (interreflection), 0 … 16")
    p.add_argument("--points", help="CSV of x_px, y_px, X, Y, Z correspondences: solve the camera from them "
                                    "(≥ 4 with the scene's vfov_deg, ≥ 6 to solve the focal length too)")
    p.add_argument("--vanishing", help="JSON of two vanishing line pairs + one known length: solve the camera "
                                       "fSpy-style (see iblkit.composite.camera_from_vanishing_file)")
    p.add_argument("--seed", type=_args.seed(), default=None,
                   help=f"random seed 0 … {_args.MAX_SEED} (same seed, same result; default 0)")
    p.add_argument("--downsample", type=_args.integer(1, 64), default=1,
                   help="composite at 1/N of the plate's resolution (quick previews), 1 … 64")
    p.add_argument("--keep-fireflies", action="store_true",
                   help="never apply the dimmer-half rule (the plain unbiased estimate; the default whenever "
                        "the caustic pass is on)")
    p.add_argument("--take-dimmer-half", action="store_true",
                   help="where a local-scene pixel's two sample halves differ by > 3×, take the dimmer half "
                        "(biased: removes caustics found by rare paths; default only without the caustic pass)")
    p.add_argument("--caustics", choices=("auto", "photon", "path", "off"), default=None,
                   help="sun caustics of the objects: photon = the caustic pass, path = plain path tracing, off = "
                        "Cycles' caustic filter (default: the scene's render.caustics, auto)")
    p.add_argument("--denoise", action="store_true",
                   help="denoise the objects' effect with Intel Open Image Denoise (pixels the objects do not "
                        "affect keep the plate exactly; off by default; needs pip install pyoidn)")
    p.add_argument("--max-albedo-violation", type=_args.real(0, 1), default=0.2, metavar="F",
                   help="refuse (exit 3) when more than this fraction (0 … 1) of the local scene has albedo > 1 "
                        "(default 0.2)")
    p.add_argument("--max-depth", type=_args.max_depth(), default=None,
                   help="path depth: −1 (unbounded) or 1 … 1024 (default 10 = Cycles' 8 bounces)")
    add_force_flag(p)
    add_output_flags(p)
    p.set_defaults(func=run)


def run(args) -> int:
    import warnings
    with warnings.catch_warnings():
        # the API warns (camera solve, albedo out of range); the CLI reports them in its own lines
        warnings.simplefilter("ignore", UserWarning)
        return _run(args)


def _plate_size(args):
    """(width, height) of the plate the run will composite, or None when it cannot be told yet
    (the composite then names the problem itself)."""
    import json
    from iblkit.io import read_header
    try:
        if args.shoot:
            meta = json.loads((Path(args.shoot) / "shoot.json").read_text())
            plate = Path(args.shoot) / meta.get("plate", "plate.exr")
        else:
            from iblkit.render.schema import read_scene_file
            plate = Path(args.scene).parent / read_scene_file(args.scene)["plate"]
        info = read_header(plate)
    except Exception:  # noqa: BLE001 - any problem is reported by the composite with its own message
        return None
    return info.width, info.height


def _check_workload(args) -> None:
    size = _plate_size(args)
    if size is None:
        return
    w, h = size
    f = args.downsample or 1
    spp = args.spp or 256
    albedo = (args.albedo_spp or spp) * (1 + (args.albedo_iterations or 0))
    _workload.check(_workload.render_workload(max(w // f, 1), max(h // f, 1), spp, renders=2 + albedo / spp,
                                              flag="--spp"), args)


def _run(args) -> int:
    from iblkit.composite import composite_scene_file, composite_shoot
    from iblkit.io import atomic_output_set
    if bool(args.scene) == bool(args.shoot):
        raise IblkitError("give either a scene file or --shoot DIR (not both, not neither)",
                          hint="iblkit composite --shoot shoot/ --out out/   or   iblkit composite scene.toml --out out/")
    if args.shoot and not ((Path(args.shoot) / "scene.json").is_file()
                           and not (Path(args.shoot) / "shoot.json").exists()):
        _args.check_shoot(args.shoot)     # a scene-only shoot (scene.json, the light given) has no shoot.json
    inputs = [p for p in (args.scene, args.shoot, args.points, args.vanishing) if p]
    _args.check_outputs(folders={"--out": args.out}, inputs=inputs)
    if args.shoot and Path(args.out).resolve().is_relative_to(Path(args.shoot).resolve()):
        raise IblkitError("the output folder is inside the shoot folder", path=args.out,
                          hint="give --out a folder of its own, outside the shoot")
    _check_workload(args)
    with atomic_output_set() as outputs:
        outputs.make_folder(Path(args.out))
        if args.shoot:
            res = composite_shoot(args.shoot, args.out, spp=args.spp or 256, mode=args.mode or "differential",
                                  albedo_iterations=args.albedo_iterations or 0, points=args.points,
                                  albedo_spp=args.albedo_spp, seed=args.seed or 0, max_depth=args.max_depth,
                                  downsample=args.downsample, vanishing=args.vanishing,
                                  max_albedo_violation=args.max_albedo_violation,
                                  take_dimmer_half=_dimmer_half(args), denoise=args.denoise,
                                  caustics=args.caustics)
        else:
            overrides = {k: v for k, v in (("seed", args.seed), ("max_depth", args.max_depth),
                                           ("albedo_spp", args.albedo_spp)) if v is not None}
            res = composite_scene_file(args.scene, args.out, spp=args.spp, mode=args.mode,
                                       albedo_iterations=args.albedo_iterations, points=args.points,
                                       downsample=args.downsample, vanishing=args.vanishing,
                                       max_albedo_violation=args.max_albedo_violation,
                                       take_dimmer_half=_dimmer_half(args), denoise=args.denoise,
                                       caustics=args.caustics, **overrides)
    s = res.summary()
    a = res.albedo_range
    line = (f"composite ({res.mode}, {res.spp} spp) → {res.outputs.get('composite')}\n"
            f"  albedo: median {[round(float(x), 3) for x in a.median]}, outside [0, 1]: {a.count_above} above, "
            f"{a.count_below} below of {a.covered} local pixels\n"
            f"  figure: {res.outputs.get('figure')}  ({res.stats['timings']['total_s']:.1f} s)")
    if res.camera_solve is not None:
        cs = res.camera_solve
        line += (f"\n  camera solved ({cs.method}): RMS reprojection {cs.reprojection_rms_px:.3f} px, "
                 f"σ rotation {cs.sigma_rotation_deg:.3f}°, vfov {cs.camera.vfov_deg:.3f}°")
    t = res.stats.get("truth")
    if t:
        line += (f"\n  vs truth: composite rel. RMSE {100 * t['rel_rmse_image']:.2f} % (shadows "
                 f"{100 * t.get('rel_rmse_shadow', float('nan')):.2f} %), albedo median error "
                 f"{100 * t.get('albedo_median_rel_error', float('nan')):.2f} %")
    report(args, s, line)
    if not args.json:
        # warnings are not chatter: they go to stderr even with --quiet (--json carries them)
        import sys
        for w in res.warnings:
            print(f"iblkit composite: warning: {w}", file=sys.stderr)
    return 0


def _dimmer_half(args):
    """--take-dimmer-half → True, --keep-fireflies → False, neither → the pipeline's default."""
    if args.take_dimmer_half and args.keep_fireflies:
        raise IblkitError("--take-dimmer-half and --keep-fireflies contradict each other", hint="give one")
    return True if args.take_dimmer_half else (False if args.keep_fireflies else None)
