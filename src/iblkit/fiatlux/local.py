"""The local scene inside the proxy: a composite's ground patch stops at the room's walls.

A ground plane's default patch is a disk around the objects; indoors it can
reach through a wall, where the plate shows the wall, not the floor (its
recovered albedo would be the wall's light over the floor's irradiance).
Cells whose centre lies outside the proxy (generalised winding number,
:func:`iblkit.fiatlux.proxy.winding_number`) are dropped.
"""
from __future__ import annotations

import numpy as np


def inside_proxy(proxy, points, chunk: int = 4096) -> np.ndarray:
    """(N,) the points lie inside the (inward-facing) proxy."""
    from iblkit.fiatlux.proxy import winding_number
    P = np.asarray(points, np.float64)
    out = np.zeros(len(P), bool)
    for s in range(0, len(P), chunk):
        out[s:s + chunk] = winding_number(proxy.vertices, proxy.faces, P[s:s + chunk]) < -0.5
    return out


def clip_to_proxy(meshes: list, proxy_path, offset: float = 0.01) -> list:
    """Drop the faces (and cells) of planar local surfaces whose centre lies outside the proxy.

    The centre is tested *offset* metres along the surface normal, so a floor that coincides with
    the proxy's floor counts as inside.
    """
    from dataclasses import replace
    from iblkit.fiatlux.proxy import read_proxy
    proxy = read_proxy(proxy_path)
    out = []
    for m in meshes:
        if m.face_cell is None or len(m.faces) == 0:
            out.append(m)
            continue
        F = np.asarray(m.faces)
        c = m.vertices[F].mean(axis=1) + offset * m.normals[F].mean(axis=1)
        keep = inside_proxy(proxy, c)
        cover = m.pixel_cover
        if cover is not None:
            cover = np.zeros_like(cover)
            kept_cells = np.unique(m.face_cell[keep])
            full = np.zeros(len(m.cell_rc), bool)
            full[kept_cells] = True
            # a cell stays covered only when all its faces stay
            dropped = np.unique(m.face_cell[~keep])
            full[dropped] = False
            rc = m.cell_rc[full]
            cover[rc[:, 0], rc[:, 1]] = m.pixel_cover[rc[:, 0], rc[:, 1]]
        out.append(replace(m, faces=F[keep], face_cell=m.face_cell[keep], pixel_cover=cover))
    return out
