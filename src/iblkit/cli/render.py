"""``iblkit render scene.json --out render.exr``: path-trace a scene file."""
from __future__ import annotations

from pathlib import Path

from iblkit.cli import _args, _workload, add_force_flag, add_output_flags, report
from iblkit.errors import IblkitError

AOV_NAMES = ("albedo", "normal", "depth", "mask")


def register(subparsers) -> None:
    p = subparsers.add_parser("render", help="path-trace a scene file (IBL + explicit sun)",
                              description="Render a TOML/JSON scene (docs/scene-format.md) with iblkit's "
                                          "Mitsuba 3 integrator to a float32 EXR. Writes --out and, with --aov, "
                                          "one EXR per AOV beside it (<stem>.albedo.exr, <stem>.normal.exr, "
                                          "<stem>.depth.exr; the mask is the alpha of the coverage), and the "
                                          "--preview PNG; all of them or none.",
                              epilog="example: iblkit render scene.toml --out render.exr --spp 256 "
                                     "--aov albedo,normal,depth,mask --preview render.png")
    p.add_argument("scene", help="scene file (.json or .toml)")
    p.add_argument("--out", "-o", required=True, help="output radiance image (.exr, .hdr or .pfm); its folder must exist")
    p.add_argument("--spp", type=_args.spp(), default=None,
                   help="samples per pixel, 1 … 2^24 (default: the scene's render.spp, else 64)")
    p.add_argument("--time", type=_args.real(0, 30 * 86400, lo_open=True), default=None, metavar="S",
                   help="time budget in seconds: progressive passes until it is spent (--spp or the scene's "
                        "render.spp, if given, caps the samples)")
    p.add_argument("--seed", type=_args.seed(), default=None,
                   help=f"random seed 0 … {_args.MAX_SEED} (same seed, same image)")
    p.add_argument("--max-depth", type=_args.max_depth(), default=None,
                   help="path vertices after the camera (Mitsuba convention: 2 = direct light only, "
                        "-1 = unbounded; Cycles max_bounces B ↔ --max-depth B+2)")
    p.add_argument("--aov", default="", help="comma-separated AOVs to write next to --out: "
                                             "albedo,normal,depth,mask")
    p.add_argument("--preview", default=None, help="also write a tone-mapped PNG preview here")
    from iblkit.render.schema.keys import CAUSTICS
    p.add_argument("--caustics", choices=CAUSTICS, default=None,
                   help="sun caustics: photon = a photon pass from the disk lights, path = plain path tracing, "
                        "off = specular after diffuse absorbs (Cycles' caustic filter); default: the scene's "
                        "render.caustics (auto: photon when there are a sun and mirror/glass objects)")
    p.add_argument("--denoise", action="store_true",
                   help="denoise the final image with Intel Open Image Denoise (albedo and normal guides through "
                        "mirrors and glass; the sun's direct light and what mirrors and glass show are kept "
                        "apart, the latter re-rendered with 16× the samples; biased, off by default; needs "
                        "pip install pyoidn)")
    p.add_argument("--tev", nargs="?", const="127.0.0.1:14158", default=None, metavar="HOST:PORT",
                   help="stream each progressive pass to the tev viewer (default 127.0.0.1:14158)")
    add_force_flag(p)
    add_output_flags(p)
    p.set_defaults(func=run)


def _aovs(text: str) -> tuple:
    aovs = tuple(a.strip() for a in text.split(",") if a.strip())
    for a in aovs:
        if a not in AOV_NAMES:
            from iblkit.validate import did_you_mean
            raise IblkitError(f"unknown AOV {a!r}", path="--aov", hint=did_you_mean(a, AOV_NAMES, listing="AOVs"))
    return aovs


def run(args) -> int:
    from iblkit.io import atomic_output_set
    from iblkit.render import load_scene, render, write_render
    out = Path(args.out)
    _args.check_suffix(out, (".exr", ".hdr", ".pfm"), "--out", "float image")
    _args.check_suffix(args.preview, (".png",), "--preview", "PNG")
    aovs = _aovs(args.aov)
    aov_files = {f"--aov {a}": out.with_name(f"{out.stem}.{a}{out.suffix}") for a in aovs if a != "mask"}
    scene = load_scene(args.scene)
    if args.caustics is not None:
        scene.spec["render"]["caustics"] = args.caustics
    _args.check_outputs(files={"--out": out, "--preview": args.preview, **aov_files},
                        inputs=[args.scene, *scene.input_files()])
    cam, r = scene.spec["camera"], scene.spec["render"]
    crop = cam.get("crop")
    h, w = (crop[2], crop[3]) if crop else (cam["height"], cam["width"])
    if args.time is None:
        spp = args.spp or r.get("spp") or 64
        _workload.check(_workload.render_workload(w, h, spp, flag="--spp" if args.spp else f"{args.scene}: "
                                                  "render.spp / camera size"), args)
    else:
        _workload.check(_workload.Workload(f"{w}×{h} px for {args.time:g} s", args.time,
                                           _workload.render_workload(w, h, 16).bytes, "--time"), args)
    if getattr(args, "caustics", None):
        scene.spec["render"]["caustics"] = args.caustics
    denoise = getattr(args, "denoise", False)
    from iblkit.render.denoise import GUIDE_AOVS, GUIDE_OUTPUTS, denoise_render
    tev = None
    if getattr(args, "tev", None):
        from iblkit.report.tev import TevClient
        tev = TevClient(args.tev)
    try:
        res = render(scene, spp=args.spp, seed=args.seed, time_budget=args.time, max_depth=args.max_depth,
                     aovs=tuple(dict.fromkeys(aovs + (GUIDE_AOVS if denoise else ()))),
                     on_pass=None if tev is None else (lambda rgb, n, k: tev.show(out.name, rgb)))
    finally:
        if tev is not None:
            tev.close()
    if denoise:
        res.image = denoise_render(scene, res)
        added = set(GUIDE_OUTPUTS) - set(aovs)          # guides asked for the denoiser only
        res.aovs = {k: v for k, v in res.aovs.items() if k not in added}
    with atomic_output_set():
        written = write_render(res, out, preview=args.preview, aovs=bool(aovs))
    h, w = res.image.shape[:2]
    summary = {"out": str(out), "files": written, "width": w, "height": h, "spp": res.spp, "seed": res.seed,
               "passes": res.passes, "seconds": round(res.seconds, 3),
               "samples_per_second": round(res.samples_per_second), "variant": res.variant,
               "mean_radiance": res.image.reshape(-1, 3).mean(axis=0).tolist(), "denoised": bool(denoise),
               "caustics": scene.spec["render"]["caustics"]}
    report(args, summary, f"wrote {out} ({w}×{h}, {res.spp} spp, {res.seconds:.1f} s, {res.variant})")
    return 0
