"""``iblkit render scene.json --out render.exr``: path-trace a scene file."""
from __future__ import annotations

import argparse

from iblkit.cli import add_output_flags, report
from iblkit.errors import IblkitError


def _int(name):
    def conv(s):
        try:
            return int(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer, got {s!r}") from None
    return conv


def register(subparsers) -> None:
    p = subparsers.add_parser("render", help="path-trace a scene file (IBL + explicit sun)",
                              description="Render a TOML/JSON scene (docs/scene-format.md) with iblkit's "
                                          "Mitsuba 3 integrator to a float32 EXR.",
                              epilog="example: iblkit render scene.toml --out render.exr --spp 256 "
                                     "--aov albedo,normal,depth,mask --preview render.png")
    p.add_argument("scene", help="scene file (.json or .toml)")
    p.add_argument("--out", "-o", required=True, help="output radiance image (.exr)")
    p.add_argument("--spp", type=_int("--spp"), default=None, help="samples per pixel (default: the scene's render.spp, else 64)")
    p.add_argument("--time", type=float, default=None, metavar="S",
                   help="time budget in seconds: progressive passes until it is spent (--spp or the scene's "
                        "render.spp, if given, caps the samples)")
    p.add_argument("--seed", type=_int("--seed"), default=None, help="random seed (same seed, same image)")
    p.add_argument("--max-depth", type=_int("--max-depth"), default=None,
                   help="path vertices after the camera (Mitsuba convention: 2 = direct light only, "
                        "-1 = unbounded; Cycles max_bounces B ↔ --max-depth B+2)")
    p.add_argument("--aov", default="", help="comma-separated AOVs to write next to --out: "
                                             "albedo,normal,depth,mask")
    p.add_argument("--preview", default=None, help="also write a tone-mapped PNG preview here")
    p.add_argument("--caustics", choices=("auto", "photon", "path", "off"), default=None,
                   help="sun caustics: photon = a photon pass from the disk lights, path = plain path tracing, "
                        "off = specular after diffuse absorbs (Cycles' caustic filter); default: the scene's "
                        "render.caustics (auto: photon when there are a sun and mirror/glass objects)")
    p.add_argument("--denoise", action="store_true",
                   help="denoise the final image with Intel Open Image Denoise (albedo and normal AOVs as guides; "
                        "biased, off by default; needs pip install pyoidn)")
    add_output_flags(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from pathlib import Path

    from iblkit.render import load_scene, render, write_render
    out = Path(args.out)
    if out.suffix.lower() not in (".exr", ".hdr", ".pfm"):
        raise IblkitError("--out must be a float image (.exr, .hdr or .pfm)", path=out)
    aovs = tuple(a.strip() for a in args.aov.split(",") if a.strip())
    scene = load_scene(args.scene)
    inputs = set(scene.input_files())
    for target in (out, args.preview):
        if target is not None and str(Path(target).resolve()) in inputs:
            raise IblkitError("refusing to overwrite an input of the scene", path=target,
                              hint="write the render somewhere else")
    if getattr(args, "caustics", None):
        scene.spec["render"]["caustics"] = args.caustics
    denoise = getattr(args, "denoise", False)
    res = render(scene, spp=args.spp, seed=args.seed, time_budget=args.time, max_depth=args.max_depth,
                 aovs=tuple(dict.fromkeys(aovs + (("albedo", "normal") if denoise else ()))))
    if denoise:
        from iblkit.render.denoise import denoise_oidn
        res.image = denoise_oidn(res.image, res.aovs["albedo"], res.aovs["normal"])
        added = {"albedo", "normal"} - set(aovs)          # guides asked for the denoiser only
        res.aovs = {k: v for k, v in res.aovs.items() if k not in added}
    written = write_render(res, out, preview=args.preview, aovs=bool(aovs))
    h, w = res.image.shape[:2]
    summary = {"out": str(out), "files": written, "width": w, "height": h, "spp": res.spp, "seed": res.seed,
               "passes": res.passes, "seconds": round(res.seconds, 3),
               "samples_per_second": round(res.samples_per_second), "variant": res.variant,
               "mean_radiance": res.image.reshape(-1, 3).mean(axis=0).tolist(), "denoised": bool(denoise),
               "caustics": scene.spec["render"]["caustics"]}
    report(args, summary, f"wrote {out} ({w}×{h}, {res.spp} spp, {res.seconds:.1f} s, {res.variant})")
    return 0
