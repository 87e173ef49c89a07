"""The proxy: a closed triangle mesh of the room, normals facing in (chapter §6.2.3).

A user's model is read (OBJ or PLY), welded by position (exporters often
store each triangle with its own vertices), and checked: every edge must be
shared by exactly two triangles that traverse it in opposite directions (a
closed, consistently oriented surface), the normals must face into the room
(signed volume < 0), and every probe must lie inside it (generalised winding
number, Jacobson et al. 2013: w(p) = Σ Ω_t(p) / 4π = −1 inside an
inward-facing closed mesh).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from iblkit.errors import IblkitError
from iblkit.io.mesh import read_obj


@dataclass
class Proxy:
    """A welded, checked proxy mesh.

    vertices : (V, 3) float64, world frame, metres.
    faces : (F, 3) int64, counter-clockwise seen from inside the room.
    path : the file it came from (for messages).
    """

    vertices: np.ndarray
    faces: np.ndarray
    path: str | None = None

    @property
    def corners(self) -> np.ndarray:
        """(F, 3, 3): the corners of each triangle."""
        return self.vertices[self.faces]

    @property
    def normals(self) -> np.ndarray:
        """(F, 3) unit normals (facing into the room)."""
        c = self.corners
        n = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    @property
    def areas(self) -> np.ndarray:
        c = self.corners
        return 0.5 * np.linalg.norm(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]), axis=1)


def read_mesh_triangles(path) -> tuple[np.ndarray, np.ndarray]:
    """An OBJ or PLY file → (vertices (V, 3), faces (F, 3)); polygons are fan-triangulated."""
    p = Path(path)
    if not p.is_file():
        raise IblkitError("proxy mesh not found", path=p)
    if p.suffix.lower() == ".obj":
        V, F = read_obj(p, what="proxy", hint="re-export the proxy as a triangle mesh")
    elif p.suffix.lower() == ".ply":
        from iblkit._mitsuba import mitsuba
        mi = mitsuba()
        try:
            m = mi.load_dict({"type": "ply", "filename": str(p)})
        except RuntimeError as e:
            raise IblkitError(f"cannot read the PLY proxy: {str(e).strip().splitlines()[-1]}", path=p) from None
        par = mi.traverse(m)
        V = np.asarray(par["vertex_positions"], np.float64).reshape(-1, 3)
        F = np.asarray(par["faces"], np.int64).reshape(-1, 3)
    else:
        raise IblkitError("the proxy must be an .obj or .ply mesh", path=p)
    if len(F) == 0:
        raise IblkitError("the proxy has no faces", path=p, hint="export the room's surfaces as triangles")
    if not np.isfinite(V).all():
        raise IblkitError("the proxy has NaN or infinite vertices", path=p)
    if F.min() < 0 or F.max() >= len(V):
        raise IblkitError("a face refers to a vertex that does not exist", path=p)
    return V, F


def weld(vertices: np.ndarray, faces: np.ndarray, tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """Merge vertices closer than *tolerance* (metres; connected components of the
    within-tolerance graph, so no grid boundary splits a pair); drop degenerate faces."""
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree
    V = np.asarray(vertices, np.float64)
    pairs = cKDTree(V).query_pairs(tolerance, output_type="ndarray")
    from scipy.sparse import coo_matrix
    g = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(V), len(V)))
    _, label = connected_components(g, directed=False)
    _, first = np.unique(label, return_index=True)
    F = label[np.asarray(faces)]
    keep = (F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2]) & (F[:, 0] != F[:, 2])
    return V[first], F[keep]


def check_closed(faces: np.ndarray, path=None) -> None:
    """Every directed edge must appear once and its reverse once: closed and consistently oriented."""
    F = np.asarray(faces)
    e = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    und = np.sort(e, axis=1)
    _, cnt = np.unique(und, axis=0, return_counts=True)
    if (cnt != 2).any():
        nb = int((cnt == 1).sum())
        raise IblkitError(f"the proxy is not closed after welding: {nb} edges belong to one triangle only"
                          + (f", {int((cnt > 2).sum())} to more than two" if (cnt > 2).any() else ""),
                          path=path, hint="model the room as a closed surface (walls, floor, ceiling meeting "
                                          "at shared edges)")
    _, cnt_dir = np.unique(e, axis=0, return_counts=True)
    if (cnt_dir != 1).any():
        raise IblkitError("the proxy's triangles are not consistently oriented (an edge is traversed twice in "
                          "the same direction)", path=path, hint="recompute normals consistently (facing in)")


def signed_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Σ det(a, b, c) / 6: positive for outward-facing normals."""
    c = np.asarray(vertices)[np.asarray(faces)]
    return float(np.einsum("ij,ij->i", c[:, 0], np.cross(c[:, 1], c[:, 2])).sum() / 6.0)


def winding_number(vertices: np.ndarray, faces: np.ndarray, points) -> np.ndarray:
    """Generalised winding number (Jacobson et al. 2013) of *points* (N, 3) → (N,).

    Ω_t = 2 atan2(a·(b×c), |a||b||c| + (a·b)|c| + (b·c)|a| + (c·a)|b|) (Van Oosterom & Strackee 1983)
    with a, b, c the corners relative to the point; w = Σ Ω_t / 4π (+1 inside an outward mesh).
    """
    P = np.atleast_2d(np.asarray(points, np.float64))
    C = np.asarray(vertices)[np.asarray(faces)][None] - P[:, None, None, :]
    a, b, c = C[:, :, 0], C[:, :, 1], C[:, :, 2]
    la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
    det = np.einsum("nfi,nfi->nf", a, np.cross(b, c))
    den = la * lb * lc + np.einsum("nfi,nfi->nf", a, b) * lc + np.einsum("nfi,nfi->nf", b, c) * la \
        + np.einsum("nfi,nfi->nf", c, a) * lb
    return (2.0 * np.arctan2(det, den)).sum(axis=1) / (4.0 * np.pi)


def read_proxy(path, *, weld_tolerance: float = 1e-4) -> Proxy:
    """Read, weld and check a proxy mesh (see the module docstring); IblkitError naming the file if bad."""
    V, F = read_mesh_triangles(path)
    V, F = weld(V, F, weld_tolerance)
    check_closed(F, path)
    vol = signed_volume(V, F)
    if vol > 0:
        raise IblkitError("the proxy's normals face out of the room", path=path,
                          hint="flip the faces (the probes look at the inside of the room)")
    if vol == 0:
        raise IblkitError("the proxy encloses no volume", path=path)
    return Proxy(V, F, str(path))


def check_inside(proxy: Proxy, points, names, source=None) -> None:
    """Every point (a probe's position) must lie inside the proxy (winding number −1)."""
    w = winding_number(proxy.vertices, proxy.faces, points)
    bad = [n for n, x in zip(names, w) if x > -0.5]
    if bad:
        raise IblkitError(f"probe {', '.join(map(str, bad))} lies outside the proxy {proxy.path}", path=source,
                          hint="check the probe's position (world frame, metres) and the proxy's placement")
