"""(The module is not named report.py: that would shadow the helper iblkit.cli.report.) ``iblkit report DIR``: one self-contained report.html of what the stages wrote into DIR."""
from __future__ import annotations

from pathlib import Path

from iblkit.cli import add_output_flags, report


def register(sub) -> None:
    p = sub.add_parser("report", help="write a self-contained report.html of a run's outputs",
                       description="Read what the stages wrote into DIR (their JSON and images) and write one "
                                   "HTML page with every picture embedded (no server, no network): HDR images "
                                   "with an exposure control and a false-colour view, the composite with a "
                                   "before/after slider, an ILF's mosaic with a probe picker, a Fiat Lux proxy's coverage by probe, "
                                   "every measured number with its warnings.",
                       epilog="example: iblkit report iblkit-demo  (then open iblkit-demo/report.html)")
    p.add_argument("dir", type=Path, help="the output folder of a run (e.g. what iblkit demo wrote)")
    p.add_argument("--out", type=Path, default=None, help="the HTML file to write (default DIR/report.html)")
    add_output_flags(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from iblkit.errors import IblkitError
    from iblkit.report import discover, write_report
    if args.out is not None and args.out.suffix.lower() not in (".html", ".htm"):
        raise IblkitError("the report must be an .html file", path=args.out)
    found = discover(args.dir)
    if not found.stages:
        raise IblkitError("no stage outputs found (probe.exr, shoot.json, sun.json, composite.json, lights.json, "
                          "ilf.json, sources.json)",
                          path=args.dir, hint="run iblkit demo, or point at the folder a stage wrote")
    path = write_report(args.dir, args.out)
    report(args, {"report": str(path), "stages": found.stages, "bytes": path.stat().st_size},
           f"report ({', '.join(found.stages)}) → {path}")
    return 0
