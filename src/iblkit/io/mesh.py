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


def polygon_vector_area(P: np.ndarray) -> np.ndarray:
    """Newell's vector area of a planar polygon (K, 3): ½ Σ p_k × p_{k+1}, length = its area (m²),
    along the normal of the side from which the vertices run counter-clockwise."""
    P = np.asarray(P, np.float64)
    return 0.5 * np.cross(P, np.roll(P, -1, axis=0)).sum(axis=0)


def triangulate_polygon(P: np.ndarray) -> np.ndarray:
    """Triangles (K − 2, 3) int64 of a simple planar polygon (K, 3), convex or not, wound like it.

    Ear clipping (mapbox-earcut) in the polygon's own plane, so the triangles' areas sum to the
    polygon's area; a fan from one vertex folds back over a non-convex outline (a window traced
    from a photograph) and counts part of it twice.
    """
    import mapbox_earcut

    P = np.asarray(P, np.float64)
    n = polygon_vector_area(P)
    if not np.linalg.norm(n) > 0:
        raise ValueError("the polygon has no area")
    n = n / np.linalg.norm(n)
    u = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    xy = np.c_[P @ u, P @ np.cross(n, u)]            # counter-clockwise seen from +n
    tri = np.asarray(mapbox_earcut.triangulate_float64(xy, np.array([len(P)], np.uint32)), np.int64).reshape(-1, 3)
    # earcut returns its own winding: turn each triangle to face +n like the polygon
    a, b, c = (xy[tri[:, k]] for k in range(3))
    flip = ((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0]) < 0
    tri[flip] = tri[flip][:, [0, 2, 1]]
    return tri
