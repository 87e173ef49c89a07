"""``iblkit demo``: the whole pipeline on a synthetic shoot made in code (or on a shoot folder)."""
from __future__ import annotations

from pathlib import Path

from iblkit.cli import _args, _workload, add_force_flag, add_output_flags
from iblkit.errors import IblkitError

#: The synthetic shoot's plate (iblkit.demo.synthetic.make_local_scene's default size).
DEMO_PLATE = (320, 180)


def register(sub) -> None:
    p = sub.add_parser("demo", help="run the pipeline end to end on a synthetic shoot (no download)",
                       description="Synthesise a sunlit shoot (mirror-ball and gray-sphere brackets through a "
                                   "simulated linear sensor, a plate and a local scene), then assemble → sun → "
                                   "composite, writing everything to --out: shoot/ (the synthetic shoot), "
                                   "probe.exr, never_recorded.png, probe_latlong.exr, probe.png, probe_latlong.png, "
                                   "sun/ (iblkit sun's files) and composite/ (iblkit composite's files). A failure "
                                   "or an interruption removes what the run wrote.")
    p.add_argument("--shoot", type=Path, help="run on this shoot folder instead (layout: shared/data/README.md)")
    p.add_argument("--out", type=Path, default=Path("iblkit-demo"),
                   help="output folder (default ./iblkit-demo; created if missing, its parent must exist)")
    p.add_argument("--spp", type=_args.spp(), default=None,
                   help="samples per pixel of the composite renders, 1 … 2^24 (default 256)")
    p.add_argument("--seed", type=_args.seed(), default=7,
                   help=f"seed of the synthetic shoot and the renders, 0 … {_args.MAX_SEED} (default 7)")
    add_force_flag(p)
    add_output_flags(p)
    p.set_defaults(func=run)


def _plate_size(shoot: Path | None):
    if shoot is None:
        return DEMO_PLATE
    import json
    from iblkit.io import read_header
    try:
        meta = json.loads((shoot / "shoot.json").read_text())
        info = read_header(shoot / meta.get("plate", "plate.exr"))
    except Exception:  # noqa: BLE001 - the pipeline names the problem itself
        return None
    return info.width, info.height


def run(args) -> int:
    from iblkit.demo.pipeline import run_demo
    from iblkit.io import atomic_output_set
    out = Path(args.out)
    if args.shoot is not None:
        _args.check_shoot(args.shoot)
        o, s = out.resolve(), args.shoot.resolve()
        if o == s or o.is_relative_to(s) or s.is_relative_to(o):
            raise IblkitError("--out and --shoot overlap: the demo's files would mix with (or overwrite) the "
                              "shoot's", path=out, hint="give --out a folder of its own, outside the shoot")
    _args.check_outputs(folders={"--out": out}, inputs=[args.shoot] if args.shoot else [])
    size = _plate_size(args.shoot)
    if size is not None:
        _workload.check(_workload.render_workload(*size, args.spp or 256, renders=3), args)
    # the demo reads back what it writes (it assembles the shoot it synthesised): files are placed at once
    # and removed again if the run fails or is interrupted
    with atomic_output_set(defer=False) as outputs:
        outputs.make_folder(out)
        summary = run_demo(out, shoot=args.shoot, spp=args.spp, seed=args.seed,
                           say=(lambda s: None) if (args.quiet or args.json) else print)
    if args.json:
        from iblkit.cli import warning_texts
        from iblkit.io import json_dumps
        summary = dict(summary, warnings=warning_texts())
        print(json_dumps(summary))
    return 0
