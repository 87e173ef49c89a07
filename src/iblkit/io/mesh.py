"""Wavefront OBJ triangle meshes: the one reader every stage uses (objects, local scenes, proxies)."""
from __future__ import annotations

import os

import numpy as np

from iblkit.errors import IblkitError


def read_obj(path: str | os.PathLike, what: str = "mesh", hint: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) float64 and triangulated faces (F, 3) int64 of an OBJ (polygons fan-triangulated,
    negative indices relative). Errors name the file, the line and *what* the mesh is."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise IblkitError(f"{what} file not found", path=path)
    V, F = [], []
    with open(path, errors="replace") as fh:
        for lineno, line in enumerate(fh, 1):
            parts = line.split()
            if not parts or parts[0] not in ("v", "f"):
                continue
            try:
                if parts[0] == "v":
                    V.append([float(x) for x in parts[1:4]])
                    if len(V[-1]) != 3:
                        raise ValueError
                else:
                    idx = [int(tok.split("/")[0]) for tok in parts[1:]]
                    idx = [i - 1 if i > 0 else len(V) + i for i in idx]
                    F += [(idx[0], idx[k], idx[k + 1]) for k in range(1, len(idx) - 1)]
            except ValueError:
                raise IblkitError(f"line {lineno} is not a valid vertex or face: {line.strip()!r}", path=path,
                                  hint=hint) from None
    Va = np.asarray(V, np.float64).reshape(-1, 3)
    Fa = np.asarray(F, np.int64).reshape(-1, 3)
    if len(Fa) == 0:
        raise IblkitError(f"the {what} has no faces", path=path, hint=hint)
    if not np.isfinite(Va).all():
        raise IblkitError(f"the {what} has non-finite (NaN/inf) vertices", path=path)
    if Fa.min() < 0 or Fa.max() >= len(Va):
        raise IblkitError("a face refers to a vertex that does not exist", path=path)
    return Va, Fa
