"""The ``iblkit`` command: a thin layer that parses, calls the API, and reports.

Each subcommand lives in its own module here and exposes
``register(subparsers)``, which adds its parser and sets ``func`` to a
function ``(args) -> int``. Modules are discovered, so adding a command means
adding a file. :class:`iblkit.IblkitError` becomes a message on stderr (with
``--json``: one JSON object on stdout) and a non-zero exit, never a traceback.
Exit codes and the JSON error object: docs/cli.md.
"""
from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import signal
import sys
import warnings

from iblkit.errors import EXIT_BAD_INPUT, EXIT_INTERRUPTED, IblkitError

#: The live list of warnings caught while the current command runs (see :func:`report`); whether this is
#: the ``iblkit`` program (:func:`entry`), which ends the process itself on a signal.
_state: dict = {"caught": [], "program": False}


class UsageError(Exception):
    """A command line argparse refuses; becomes an IblkitError naming the flag."""

    def __init__(self, parser: argparse.ArgumentParser, message: str):
        self.parser = parser
        self.message = message
        super().__init__(message)

    def as_error(self) -> IblkitError:
        flag = None
        msg = self.message
        if msg.startswith("argument "):
            head, _, rest = msg[len("argument "):].partition(": ")
            flag, msg = head.split("/")[0], rest
        elif "arguments are required:" in msg:
            flag = msg.split(":", 1)[1].strip().split(",")[0].split("/")[0] or None
        return IblkitError(msg, path=flag, hint=f"see `{self.parser.prog} --help`")


class Parser(argparse.ArgumentParser):
    """argparse, raising :class:`UsageError` instead of exiting (so ``--json`` can report it)."""

    def error(self, message):  # noqa: D401 - argparse's hook
        raise UsageError(self, message)


def add_output_flags(p: argparse.ArgumentParser) -> None:
    """The flags every long-running command shares."""
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bars or chatter")
    p.add_argument("--json", action="store_true", help="print one JSON object (implies --quiet); on failure "
                   '{"error": {"file", "message", "hint", "exit_code"}} (docs/cli.md)')


def add_force_flag(p: argparse.ArgumentParser) -> None:
    """``--force``: run past the workload limit (docs/cli.md)."""
    p.add_argument("--force", action="store_true",
                   help="run even when the estimate is over the workload limit (1 hour, or 75 %% of memory)")


def warning_texts() -> list[str]:
    """The warnings caught so far while this command runs, as text (in order, without repeats)."""
    out = []
    for w in _state["caught"]:
        text = str(w.message)
        if text not in out:
            out.append(text)
    return out


def report(args, summary: dict, line: str) -> None:
    """Print *summary* as JSON with ``--json``, else the human-readable *line*.

    The JSON object carries ``warnings``: the summary's own and every warning
    raised while the command ran.
    """
    if getattr(args, "json", False):
        from iblkit.io import json_dumps
        own = [str(w) for w in (summary.get("warnings") or [])]
        summary = dict(summary, warnings=own + [w for w in warning_texts() if w not in own])
        print(json_dumps(summary))
    elif not getattr(args, "quiet", False):
        print(line)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="iblkit", description="Image-based lighting toolkit",
                    epilog="exit codes: 0 done, 2 bad input, 3 a result that would be wrong, 130 interrupted "
                           "(docs/cli.md)")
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


def _fail(err: IblkitError, command: str | None, as_json: bool) -> int:
    if as_json:
        from iblkit.io import json_dumps
        print(json_dumps({"error": err.to_dict(), "warnings": warning_texts()}))
    else:
        _print_warnings(command)
        print(f"iblkit{' ' + command if command else ''}: error: {err}", file=sys.stderr)
    return err.exit_code


def _print_warnings(command) -> None:
    for text in warning_texts():
        print(f"iblkit {command}: warning: {text}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    as_json = "--json" in argv
    _state["caught"] = []
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except UsageError as e:
        command = next((a for a in argv if not a.startswith("-")), None)
        if not as_json:
            e.parser.print_usage(sys.stderr)
        return _fail(e.as_error(), command if command in _commands(parser) else None, as_json)
    if not getattr(args, "command", None):
        parser.print_help()
        return EXIT_BAD_INPUT
    from iblkit import progress
    from iblkit.io.atomic import Terminated, termination_as_interrupt
    progress.QUIET = bool(getattr(args, "quiet", False) or getattr(args, "json", False))
    as_json = bool(getattr(args, "json", False))
    def stop(signum):  # the program: report, then end at once (see termination_as_interrupt)
        code = EXIT_INTERRUPTED if signum == signal.SIGINT else 128 + signum
        _fail(IblkitError(f"interrupted ({signal.Signals(signum).name}); nothing was written", exit_code=code),
              args.command, as_json)
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)

    on_signal = stop if _state["program"] else None
    with warnings.catch_warnings(record=True) as caught, termination_as_interrupt(on_signal):
        warnings.simplefilter("default")
        for cat in (DeprecationWarning, PendingDeprecationWarning, ResourceWarning, ImportWarning):
            warnings.simplefilter("ignore", cat)
        _state["caught"] = caught
        try:
            rc = int(args.func(args) or 0)
        except IblkitError as e:
            return _fail(e, args.command, as_json)
        except MemoryError:
            return _fail(IblkitError("not enough memory", hint="use smaller inputs or sizes, or free memory"),
                         args.command, as_json)
        except OSError as e:
            # a file system refusal the stage did not name itself (full disk, permissions, a vanished file)
            return _fail(IblkitError(e.strerror or str(e), path=e.filename), args.command, as_json)
        except Terminated as e:
            return _fail(IblkitError(f"interrupted ({e}); nothing was written", exit_code=128 + e.signum),
                         args.command, as_json)
        except KeyboardInterrupt:
            return _fail(IblkitError("interrupted; nothing was written", exit_code=EXIT_INTERRUPTED),
                         args.command, as_json)
    if not as_json:
        _print_warnings(args.command)
    return rc


def entry() -> None:
    """The ``iblkit`` program: :func:`main`, then exit with its status.

    On SIGINT/SIGTERM/SIGHUP the program removes the outputs it has begun, reports, and ends at
    once (exit 130 / 143 / 129) rather than unwinding: see :func:`iblkit.io.termination_as_interrupt`.
    """
    _state["program"] = True
    sys.exit(main())


def _commands(parser) -> set:
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            return set(a.choices)
    return set()


if __name__ == "__main__":  # pragma: no cover
    entry()
