"""The small parsers every input file and flag is checked with: keys, vectors, numbers, choices, paths.

Each raises :class:`iblkit.errors.IblkitError` naming the file (``src``), the key
(``where``, e.g. ``objects[2].material.ior``) and a hint; unknown keys and values
get one did-you-mean rule (:func:`did_you_mean`). Keys starting with ``_`` are
comments. Used by the scene schema, the composite's keys, shoot files, the ILF
manifest and probe lists, so that a typo reads the same everywhere.
"""
from __future__ import annotations

import difflib
import math
import os
from pathlib import Path

import numpy as np

from iblkit.errors import IblkitError

#: similarity cutoff of :func:`did_you_mean` (difflib ratio): "saturaton_dn" → "saturation_dn"
DID_YOU_MEAN_CUTOFF = 0.6


def did_you_mean(word, options, *, listing: str = "one of") -> str:
    """A hint naming the closest of *options* to *word*, else listing them all."""
    opts = sorted(str(o) for o in options)
    close = difflib.get_close_matches(str(word), opts, n=1, cutoff=DID_YOU_MEAN_CUTOFF)
    return f"did you mean '{close[0]}'?" if close else f"{listing}: {', '.join(opts)}"


def err(msg: str, where: str, src=None, hint: str | None = None) -> IblkitError:
    """An error naming the file (if any) and the key."""
    return IblkitError(f"{where}: {msg}" if where else msg, path=src, hint=hint)


def check_keys(d, allowed, where: str, src) -> None:
    """*d* must be a dict whose keys are all in *allowed* (``_``-prefixed keys are comments)."""
    if not isinstance(d, dict):
        raise err(f"must be a table/object, got {type(d).__name__}", where, src)
    for k in d:
        if isinstance(k, str) and k.startswith("_"):
            continue
        if k not in allowed:
            raise err(f"unknown key '{k}'", f"{where}.{k}" if where else str(k), src,
                      did_you_mean(k, allowed, listing="known keys"))


def vec(v, n: int, where: str, src, *, positive: bool = False, finite: bool = True) -> list[float]:
    """A length-n number list (a scalar is broadcast, for colours)."""
    if isinstance(v, (str, bytes, bool)):
        raise err(f"must be {n} numbers, got {v!r}", where, src)
    try:
        a = np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError):
        raise err(f"must be {n} numbers, got {v!r}", where, src) from None
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,):
        raise err(f"must be {n} numbers, got {list(np.ravel(a))}", where, src)
    if finite and not np.all(np.isfinite(a)):
        raise err("must be finite", where, src)
    if positive and np.any(a < 0):
        raise err("must be ≥ 0", where, src)
    return [float(x) for x in a]


def unit_vec(v, where: str, src) -> list[float]:
    """A non-zero 3-vector, normalised."""
    a = np.array(vec(v, 3, where, src))
    n = float(np.linalg.norm(a))
    if n < 1e-12:
        raise err("must not be zero", where, src)
    return (a / n).tolist()


def num(v, where: str, src, *, lo=None, hi=None, integer=False, lo_open=False):
    """A finite number (an int if *integer*) in [lo, hi] (or (lo, hi] if *lo_open*)."""
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise err(f"must be a number, got {v!r}", where, src)
    if not math.isfinite(float(v)):
        raise err("must be finite", where, src)
    if integer and float(v) != int(v):
        raise err(f"must be an integer, got {v!r}", where, src)
    x = int(v) if integer else float(v)
    if lo is not None and (x <= lo if lo_open else x < lo):
        raise err(f"must be {'>' if lo_open else '≥'} {lo}, got {x}", where, src)
    if hi is not None and x > hi:
        raise err(f"must be ≤ {hi}, got {x}", where, src)
    return x


def boolean(v, where: str, src) -> bool:
    if not isinstance(v, (bool, np.bool_)):
        raise err(f"must be true or false, got {v!r}", where, src)
    return bool(v)


def choice(v, options, where: str, src) -> str:
    if not isinstance(v, str) or v not in options:
        raise err(f"unknown value {v!r}", where, src, did_you_mean(v, options))
    return v


def text(v, where: str, src) -> str:
    if not isinstance(v, str) or not v:
        raise err(f"must be a non-empty string, got {v!r}", where, src)
    return v


def resolve(p, base: Path | None, where: str, src, *, must_exist=True, what: str = "file"):
    """A path relative to the input file's folder (arrays and dicts are passed through, for the API)."""
    if isinstance(p, (np.ndarray, dict)):
        return p
    if not isinstance(p, (str, os.PathLike)) or not str(p):
        raise err(f"must be a {what} path, got {p!r}", where, src)
    q = Path(p).expanduser()
    if not q.is_absolute() and base is not None:
        q = base / q
    if must_exist and not q.is_file():
        raise err(f"{what} not found: {q}", where, src, "paths are relative to the folder of the file that names them")
    return str(q)
