"""``iblkit export DIR --usd light.usda``: the recovered lighting, local scene and plate camera as OpenUSD."""
from __future__ import annotations

from pathlib import Path

from iblkit.cli import _args, add_output_flags, report


def register(sub) -> None:
    p = sub.add_parser("export", help="export a run's recovered lighting to OpenUSD (.usda/.usdc)",
                       description="Read what the stages wrote into DIR and write one USD stage: the sun as a "
                                   "DistantLight (intensity = radiance, so irradiance = intensity × the disk's "
                                   "solid angle), the environment without the sun as a DomeLight (lat-long, "
                                   "OpenEXR convention), extracted lights, the scene's area lights, Fiat Lux "
                                   "lights (Rect/Sphere/mesh lights), a Fiat Lux proxy as an emissive textured mesh, "
                                   "an ILF as its nearest probe's dome (with a warning), the local "
                                   "scene and objects as meshes, the plate camera. Intensities stay in the "
                                   "probe's linear units; metres, +Y up.",
                       epilog="example: iblkit export iblkit-demo --usd iblkit-demo/light.usda")
    p.add_argument("dir", type=Path, help="the output folder of a run")
    p.add_argument("--usd", type=Path, required=True, help="the USD file to write (.usda, .usdc or .usd)")
    p.add_argument("--lights", type=Path, action="append", default=None, metavar="LIGHTS_JSON",
                   help="export these lights.json files as rigs (repeatable; default: every one in DIR)")
    p.add_argument("--rotation", type=_args.real(-360, 360), default=None, metavar="YAW_DEG",
                   help="probe → world yaw about +Y in degrees (default: the probe frame is the world frame)")
    add_output_flags(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from iblkit.export import export_usd
    s = export_usd(args.dir, args.usd, rotation=args.rotation, lights=args.lights)
    rigs = "; ".join(f"{k}: {len(v)} prims" for k, v in s["rigs"].items())
    report(args, s, f"USD → {s['usd']} ({rigs}; {len(s.get('objects', []))} objects, "
                    f"{len(s.get('area_lights', []))} area lights{', plate camera' if s.get('camera') else ''})")
    return 0
