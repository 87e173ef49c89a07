"""The ``iblkit`` command: a thin layer that parses, calls the API, and reports.

Each subcommand lives in its own module here and exposes
``register(subparsers)``, which adds its parser and sets ``func`` to a
function ``(args) -> int``. Modules are discovered, so adding a command means
adding a file. :class:`iblkit.IblkitError` becomes a message on stderr and a
non-zero exit (never a traceback).
"""
from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from iblkit.errors import IblkitError


def add_output_flags(p: argparse.ArgumentParser) -> None:
    """The flags every long-running command shares."""
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bars or chatter")
    p.add_argument("--json", action="store_true", help="print one JSON object (implies --quiet)")


def report(args, summary: dict, line: str) -> None:
    """Print *summary* as JSON with ``--json``, else the human-readable *line*."""
    if getattr(args, "json", False):
        from iblkit.io import json_dumps
        print(json_dumps(summary))
    elif not getattr(args, "quiet", False):
        print(line)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="iblkit", description="Image-based lighting toolkit")
    from iblkit import __version__
    parser.add_argument("--version", action="version", version=f"iblkit {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        mod = importlib.import_module(f"{__name__}.{info.name}")
        if hasattr(mod, "register"):
            mod.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    from iblkit import progress
    progress.QUIET = bool(getattr(args, "quiet", False) or getattr(args, "json", False))
    try:
        return int(args.func(args) or 0)
    except IblkitError as e:
        print(f"iblkit {args.command}: error: {e}", file=sys.stderr)
        return e.exit_code
    except KeyboardInterrupt:
        print(f"iblkit {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
