"""``iblkit demo``: the whole pipeline on a synthetic shoot made in code (or on a shoot folder)."""
from __future__ import annotations

from pathlib import Path


from iblkit.cli import add_output_flags


def register(sub) -> None:
    p = sub.add_parser("demo", help="run the pipeline end to end on a synthetic shoot (no download)",
                       description="Synthesise a sunlit shoot (mirror-ball and gray-sphere brackets through a "
                                   "simulated linear sensor, a plate and a local scene), then assemble → sun → "
                                   "composite, writing everything to --out.")
    p.add_argument("--shoot", type=Path, help="run on this shoot folder instead (layout: shared/data/README.md)")
    p.add_argument("--out", type=Path, default=Path("iblkit-demo"), help="output folder (default ./iblkit-demo)")
    p.add_argument("--spp", type=int, default=None, help="samples per pixel of the composite renders")
    p.add_argument("--seed", type=int, default=7, help="seed of the synthetic shoot and the renders")
    add_output_flags(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from iblkit.demo.pipeline import run_demo
    summary = run_demo(args.out, shoot=args.shoot, spp=args.spp, seed=args.seed,
                       say=(lambda s: None) if (args.quiet or args.json) else print)
    if args.json:
        from iblkit.io import json_dumps
        print(json_dumps(summary))
    return 0
