"""Filling never-recorded pixels from their surroundings (P_nosun of §6.2.1)."""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy import ndimage
import scipy.sparse.linalg as spla


def harmonic_fill(image: np.ndarray, mask: np.ndarray, valid: np.ndarray | None = None) -> np.ndarray:
    """Replace the pixels of ``mask`` (H, W) in ``image`` (H, W, C) by the harmonic interpolant of the rest.

    Solves Laplace's equation ∇²f = 0 on the masked pixels (5-point stencil)
    with the surrounding unmasked pixels as Dirichlet values: the smoothest
    fill that meets the surroundings, i.e. each filled pixel is the mean of its
    four neighbours. Only ``valid`` pixels (default: all) act as neighbours, so
    the black outside a mirror ball does not leak in. A masked pixel with no
    valid neighbour path keeps its value. Returns a new float32 array.
    """
    img = np.asarray(image)
    out = img.astype(np.float32, copy=True)
    mask = np.asarray(mask, dtype=bool)
    if not mask.any():
        return out
    h, w = mask.shape
    valid = np.ones_like(mask) if valid is None else np.asarray(valid, dtype=bool)
    unknown = mask & valid
    # a masked component with no known valid neighbour has nothing to interpolate from: keep it
    lab, nlab = ndimage.label(unknown)
    known_border = ndimage.binary_dilation(valid & ~unknown) & unknown
    keep = np.zeros(nlab + 1, dtype=bool)
    keep[np.unique(lab[known_border])] = True
    keep[0] = False
    unknown = keep[lab]
    if not unknown.any():
        return out
    ids = -np.ones((h, w), dtype=np.int64)
    ys, xs = np.nonzero(unknown)
    ids[ys, xs] = np.arange(ys.size)
    n = ys.size
    rows, cols, vals = [], [], []
    rhs = np.zeros((n, out.shape[2]), dtype=np.float64)
    diag = np.zeros(n)
    for dy, dx in ((-1, 0), (1, 0), (0, -1), (0, 1)):
        yy, xx = ys + dy, xs + dx
        inb = (yy >= 0) & (yy < h) & (xx >= 0) & (xx < w)
        yy_c, xx_c = np.clip(yy, 0, h - 1), np.clip(xx, 0, w - 1)
        nb_valid = inb & valid[yy_c, xx_c]
        diag += nb_valid
        nb_unknown = nb_valid & unknown[yy_c, xx_c]
        rows.append(np.flatnonzero(nb_unknown))
        cols.append(ids[yy_c, xx_c][nb_unknown])
        vals.append(-np.ones(int(nb_unknown.sum())))
        known = nb_valid & ~unknown[yy_c, xx_c]
        rhs[known] += img[yy_c[known], xx_c[known]].astype(np.float64)
    isolated = diag == 0
    diag[isolated] = 1.0  # keeps the original value (rhs filled below)
    rhs[isolated] = img[ys[isolated], xs[isolated]]
    a = sp.csr_matrix((np.concatenate(vals + [diag]),
                       (np.concatenate(rows + [np.arange(n)]), np.concatenate(cols + [np.arange(n)]))),
                      shape=(n, n))
    sol = spla.splu(a.tocsc()).solve(rhs)
    out[ys, xs] = sol.astype(np.float32)
    return out
