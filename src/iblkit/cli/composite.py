"""``iblkit composite``: render synthetic objects into the plate with shadows (§6.2.2).

    iblkit composite --shoot DIR --out DIR [--spp N] [--mode differential|full]
                     [--albedo-iterations K] [--points points.csv | --vanishing vp.json]
                     [--downsample N] [--seed S] [--json|--quiet]
    iblkit composite scene.toml --out DIR [same options]
"""
from __future__ import annotations

from iblkit.cli import add_output_flags, report
from iblkit.errors import IblkitError


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "composite", help="composite synthetic objects into the background plate (differential rendering)",
        description="Composite synthetic objects into a background plate with shadows, reflections and "
                    "interreflection (chapter §6.2.2; Debevec 1998). Writes composite.exr/.png, albedo.exr, "
                    "irradiance.exr, object_mask.exr, albedo_out_of_range.png, composite_figure.png and "
                    "composite.json to --out.")
    p.add_argument("scene", nargs="?", help="a composite scene file (TOML/JSON) naming plate, probe, sun, "
                                            "local scene and objects")
    p.add_argument("--shoot", help="a shoot folder (shoot.json, brackets, gray sphere, plate, scene.json)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--spp", type=int, default=None, help="samples per pixel of the renders (default 256)")
    p.add_argument("--albedo-spp", type=int, default=None, help="samples per pixel of the albedo render "
                                                                "(default: --spp)")
    p.add_argument("--mode", choices=("differential", "full"), default=None,
                   help="differential (Debevec 1998, default): plate + (with − without objects); "
                        "full: the render itself on the local scene (the chapter's)")
    p.add_argument("--albedo-iterations", type=int, default=None,
                   help="extra albedo iterations re-rendering with the last albedo (interreflection)")
    p.add_argument("--points", help="CSV of x_px, y_px, X, Y, Z correspondences: solve the camera from them "
                                    "(≥ 4 with the scene's vfov_deg, ≥ 6 to solve the focal length too)")
    p.add_argument("--vanishing", help="JSON of two vanishing line pairs + one known length: solve the camera "
                                       "fSpy-style (see iblkit.composite.camera_from_vanishing_file)")
    p.add_argument("--seed", type=int, default=0, help="random seed (same seed, same result)")
    p.add_argument("--downsample", type=int, default=1, help="composite at 1/N of the plate's resolution "
                                                              "(quick previews)")
    p.add_argument("--keep-fireflies", action="store_true",
                   help="keep unconverged caustic fireflies on the local scene (the plain unbiased estimate); "
                        "by default a pixel whose two sample halves disagree by > 3× takes the dimmer half")
    p.add_argument("--max-albedo-violation", type=float, default=0.2, metavar="F",
                   help="refuse (exit 3) when more than this fraction of the local scene has albedo > 1 "
                        "(default 0.2)")
    p.add_argument("--max-depth", type=int, default=None, help="path depth (default 10 = Cycles' 8 bounces)")
    add_output_flags(p)
    p.set_defaults(func=run)


def run(args) -> int:
    import warnings
    with warnings.catch_warnings():
        # the API warns (camera solve, albedo out of range); the CLI reports them in its own lines
        warnings.simplefilter("ignore", UserWarning)
        return _run(args)


def _run(args) -> int:
    from iblkit.composite import composite_scene_file, composite_shoot
    if bool(args.scene) == bool(args.shoot):
        raise IblkitError("give either a scene file or --shoot DIR (not both, not neither)",
                          hint="iblkit composite --shoot shoot/ --out out/   or   iblkit composite scene.toml --out out/")
    if args.spp is not None and args.spp < 1:
        raise IblkitError(f"--spp must be ≥ 1, got {args.spp}")
    if args.shoot:
        res = composite_shoot(args.shoot, args.out, spp=args.spp or 256, mode=args.mode or "differential",
                              albedo_iterations=args.albedo_iterations or 0, points=args.points,
                              albedo_spp=args.albedo_spp, seed=args.seed, max_depth=args.max_depth,
                              downsample=args.downsample, vanishing=args.vanishing,
                              max_albedo_violation=args.max_albedo_violation,
                              suppress_fireflies=not args.keep_fireflies)
    else:
        res = composite_scene_file(args.scene, args.out, spp=args.spp, mode=args.mode,
                                   albedo_iterations=args.albedo_iterations, points=args.points,
                                   downsample=args.downsample, vanishing=args.vanishing,
                                   max_albedo_violation=args.max_albedo_violation,
                                   suppress_fireflies=not args.keep_fireflies)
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
