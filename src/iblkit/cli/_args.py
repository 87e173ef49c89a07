"""The one place where the command line's numbers and paths are checked.

Every numeric flag goes through :func:`integer`, :func:`real` or :func:`reals`
as its argparse ``type``: the value must be finite and in the flag's range,
and a refusal names the flag (``argument --gain: must be > 0, got '0'``).
Shared quantities have one rule in every command: :data:`SEED`,
:func:`spp`, :func:`max_depth`. Output paths are checked by
:func:`check_outputs` before any work starts (docs/cli.md).
"""
from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

from iblkit.errors import IblkitError

#: Seeds: integers 0 … 32767 in every command (the composite seeds two renders from one seed in
#: Mitsuba's 32-bit sampler seed; one rule everywhere).
MAX_SEED = 32767
#: Samples per pixel: 1 … 2**24 (the renderer's limit; the workload limit usually comes first).
MAX_SPP = 1 << 24
#: Path depth: −1 (unbounded) or 1 … 1024.
MAX_DEPTH = 1024


def _num(v) -> str:
    return str(v) if isinstance(v, int) else f"{v:g}"


def _bound_text(lo, hi, lo_open, hi_open) -> str:
    if lo is not None and hi is not None and not lo_open and not hi_open:
        return f"between {_num(lo)} and {_num(hi)}"
    parts = []
    if lo is not None:
        parts.append(f"{'greater than' if lo_open else 'at least'} {_num(lo)}")
    if hi is not None:
        parts.append(f"{'less than' if hi_open else 'at most'} {_num(hi)}")
    return " and ".join(parts) or "a finite number"


def _in_range(v: float, lo, hi, lo_open, hi_open) -> bool:
    if lo is not None and (v < lo or (lo_open and v == lo)):
        return False
    if hi is not None and (v > hi or (hi_open and v == hi)):
        return False
    return True


def integer(lo: int | None = None, hi: int | None = None, *, also: tuple = (), what: str = "an integer"):
    """argparse type: an integer in [lo, hi] (or one of *also*, e.g. −1 = unbounded)."""
    def conv(text: str) -> int:
        t = str(text).strip()
        try:
            v = int(t, 10)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None
        if v in also or _in_range(v, lo, hi, False, False):
            return v
        rule = _bound_text(lo, hi, False, False)
        extra = "".join(f" or {a}" for a in also)
        raise argparse.ArgumentTypeError(f"must be {what} {rule}{extra}, got {text!r}")
    conv.__name__ = "integer"
    return conv


def real(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False, hi_open: bool = False):
    """argparse type: a finite number in the range (NaN and ±Inf are refused)."""
    def conv(text: str) -> float:
        try:
            v = float(str(text).strip())
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
        if not _in_range(v, lo, hi, lo_open, hi_open):
            raise argparse.ArgumentTypeError(f"must be {_bound_text(lo, hi, lo_open, hi_open)}, got {text!r}")
        return v
    conv.__name__ = "number"
    return conv


def reals(counts=(1, 3), lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
          hi_open: bool = False, scalar: bool = False):
    """argparse type: comma-separated finite numbers (as many as one of *counts*), each in the range.

    Returns a list, or (with *scalar*) a bare number when one was given.
    """
    one = real(lo, hi, lo_open=lo_open, hi_open=hi_open)

    def conv(text: str):
        parts = [p for p in str(text).replace(" ", "").split(",") if p != ""]
        if len(parts) not in counts:
            want = " or ".join(str(c) for c in counts)
            raise argparse.ArgumentTypeError(f"needs {want} finite comma-separated numbers, got {text!r}")
        vals = []
        for p in parts:
            try:
                vals.append(one(p))
            except argparse.ArgumentTypeError as e:
                raise argparse.ArgumentTypeError(f"{e} (in {text!r})") from None
        return vals[0] if scalar and len(vals) == 1 else vals
    conv.__name__ = "numbers"
    return conv


def seed():
    """argparse type of every ``--seed``."""
    return integer(0, MAX_SEED)


def spp():
    """argparse type of every ``--spp`` / ``--albedo-spp``."""
    return integer(1, MAX_SPP)


def max_depth():
    """argparse type of every ``--max-depth``: −1 (unbounded) or 1 … 1024."""
    return integer(1, MAX_DEPTH, also=(-1,))


def _same(a: Path, b: Path) -> bool:
    try:
        if a.exists() and b.exists():
            return os.path.samefile(a, b)
    except OSError:
        pass
    return a.resolve() == b.resolve()


def _writable_folder(folder: Path, flag: str) -> None:
    if not folder.is_dir():
        raise IblkitError("output folder does not exist" if not folder.exists() else
                          "is a file, not a folder", path=folder,
                          hint=f"create the folder first, or fix the path given to {flag}")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise IblkitError("cannot write into the output folder: permission denied", path=folder,
                          hint=f"give {flag} a folder you can write to")


def check_outputs(files: dict | None = None, folders: dict | None = None, inputs=()) -> None:
    """Refuse, before any work, outputs that cannot be written or would overwrite an input.

    files : {flag: path} of output files (``None`` entries skipped). The file may exist
        (it is replaced atomically) but not be a folder, and its folder must exist: iblkit
        does not create folders for file outputs (a typo would create a tree).
    folders : {flag: path} of output folders. An existing one must be a folder; a missing one
        is created (only it: its parent must exist).
    inputs : paths read by the command; no output may be one of them.
    """
    files = {k: Path(v) for k, v in (files or {}).items() if v is not None}
    folders = {k: Path(v) for k, v in (folders or {}).items() if v is not None}
    ins = [Path(p) for p in inputs if p is not None]
    for flag, p in files.items():
        if p.is_dir():
            raise IblkitError("is a folder; an output file name is needed here", path=p,
                              hint=f"give {flag} a file name")
        _writable_folder(p.parent if str(p.parent) else Path("."), flag)
    for flag, p in folders.items():
        if p.exists():
            if not p.is_dir():
                raise IblkitError("exists and is not a folder", path=p, hint=f"give {flag} a folder name")
            _writable_folder(p, flag)
        else:
            parent = p.parent if str(p.parent) else Path(".")
            if not parent.is_dir():
                raise IblkitError(f"the folder above the output folder does not exist ({parent})", path=p,
                                  hint=f"{flag} creates one folder, not a tree: create {parent} first or fix "
                                       f"the path")
            _writable_folder(parent, flag)
    named = list(files.items())
    for i, (flag, p) in enumerate(named):
        for q in ins:
            if _same(p, q):
                raise IblkitError("output would overwrite an input", path=p, hint=f"give {flag} another name")
        for flag2, p2 in named[:i]:
            if _same(p, p2):
                raise IblkitError(f"{flag} and {flag2} name the same file", path=p,
                                  hint="each output needs its own name")
    for flag, p in folders.items():
        for q in ins:
            if _same(p, q):
                raise IblkitError("output folder is an input", path=p, hint=f"give {flag} a folder of its own")


def check_suffix(path, allowed, flag: str, what: str = "file") -> None:
    """Refuse an output whose extension is not one of *allowed*."""
    if path is None:
        return
    ext = Path(path).suffix.lower()
    if ext not in allowed:
        raise IblkitError(f"{flag} must be a {what} ({', '.join(allowed)}), not '{Path(path).suffix}'", path=path)


def check_shoot(folder, flag: str = "--shoot", scene_only: bool = False) -> dict:
    """Read and strictly check a shoot folder's shoot.json before any work; returns it.

    With *scene_only*, a folder with ``scene.json`` and no ``shoot.json`` (a scene-only shoot:
    the light is given, not recovered) is accepted too, and an empty dict is returned; its
    scene file is checked by the scene model when it is read.
    """
    from iblkit.capture.shoot import validate_shoot
    from iblkit.io import read_json
    folder = Path(folder)
    if not folder.is_dir():
        raise IblkitError("shoot folder not found" if not folder.exists() else "is a file, not a shoot folder",
                          path=folder, hint=f"give {flag} a shoot folder (layout: shared/data/README.md)")
    if not (folder / "shoot.json").is_file():
        if scene_only and (folder / "scene.json").is_file():
            return {}
        raise IblkitError("not a shoot folder (no shoot.json" + (" and no scene.json)" if scene_only else ")"),
                          path=folder, hint="layout: shared/data/README.md")
    return validate_shoot(read_json(folder / "shoot.json", "shoot.json"), folder / "shoot.json")
