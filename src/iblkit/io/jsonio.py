"""JSON for everything the pipeline writes (sun.json, lights.json, summaries …).

numpy arrays and scalars, paths and other objects become plain JSON values,
and files are written atomically like every other output.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np


def to_jsonable(o):
    """Recursively turn numpy arrays/scalars (and tuples, paths) into plain JSON values.

    NaN and ±Inf become ``null``: they are not JSON (RFC 8259), and a strict
    reader refuses a file holding them.
    """
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, dict):
        return {str(k): to_jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [to_jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return to_jsonable(o.tolist())
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return to_jsonable(o.item())
    if isinstance(o, os.PathLike):
        return os.fspath(o)
    if o is None or isinstance(o, (str, int, float, bool)):
        return o
    return str(o)


def read_json(path: str | os.PathLike, what: str = "JSON file", hint: str | None = None):
    """Parse the JSON file *path*; a missing or malformed file raises IblkitError naming *what* it is."""
    from iblkit.errors import IblkitError
    try:
        with open(path, encoding="utf-8") as f:
            return json.load(f)
    except FileNotFoundError:
        raise IblkitError(f"{what} not found", path=path, hint=hint) from None
    except IsADirectoryError:
        raise IblkitError(f"{what} expected, found a folder", path=path, hint=hint) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise IblkitError(f"not a readable {what}: {e}", path=path, hint=hint) from None


def dumps(obj, indent: int | None = None) -> str:
    """``json.dumps`` that understands numpy values."""
    return json.dumps(to_jsonable(obj), indent=indent, allow_nan=False)


def write_json(path: str | os.PathLike, obj, indent: int = 2) -> Path:
    """Write *obj* as JSON to *path* atomically (temp file + rename); return the path."""
    from iblkit.io.images import atomic_output
    path = Path(path)
    with atomic_output(path) as tmp:
        Path(tmp).write_text(dumps(obj, indent=indent) + "\n")
    return path
