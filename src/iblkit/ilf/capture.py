"""Build an incident light field from what a user has (docs/ilf.md).

* :func:`assemble_from_positions` — a folder of HDR probe images with a CSV of positions
  (``file,x,y,z``; the chapter's camera on a translation stage, Fig. 6.26b); rows that share a
  position and carry ``exposure_s`` are a bracket, merged with :func:`iblkit.capture.assemble_hdr`.
* :func:`grid_from_positions` — finds and checks the regular grid on a plane the positions form.
* :mod:`iblkit.ilf.spheres` — one HDR photograph of an array of mirrored spheres (Fig. 6.26a).
"""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from iblkit.errors import IblkitError
from iblkit.ilf.field import IncidentLightField, check_field

#: projections a folder's probe images may be in
INPUT_PROJECTIONS = ("equidistant", "equisolid", "mirrorball", "latlong", "angular")


def grid_from_positions(positions, src=None, *, tol: float = 0.02, up=(0.0, 1.0, 0.0)) -> dict:
    """The regular grid on a plane that *positions* (N, 3) form, or a clear error.

    The plane is the least-squares fit (SVD); its normal is the one on the side of *up*. The first
    axis is the direction to a point's nearest neighbour, the second the normal × first axis flipped
    so both point along increasing coordinates. Along each axis the in-plane coordinates must fall
    into evenly spaced columns (each within *tol* × spacing of its column, spacings equal within *tol*),
    and every (i, j) of the n_i × n_j grid must be taken exactly once.

    Returns {origin, axis_i, axis_j, normal, n_i, n_j, spacing (s_i, s_j), index (N, 2) = (i, j)}.
    """
    P = np.asarray(positions, np.float64)
    if P.ndim != 2 or P.shape[1] != 3 or len(P) < 1 or not np.all(np.isfinite(P)):
        raise IblkitError("positions must be finite x, y, z triples", path=src)
    n = len(P)
    if n == 1:
        raise IblkitError("one position is not a grid of probes", path=src,
                          hint="a single probe is a distant map: use it as environment.file")
    c = P.mean(axis=0)
    _, sv, vt = np.linalg.svd(P - c)
    normal = vt[2]
    if normal @ np.asarray(up, float) < 0:
        normal = -normal
    dist = np.linalg.norm(P[:, None, :] - P[None, :, :], axis=2)
    np.fill_diagonal(dist, np.inf)
    nn = dist.min(axis=1)
    s0 = float(np.median(nn))
    if nn.min() <= 1e-9 * max(s0, 1e-12):
        k = int(np.argmin(nn))
        raise IblkitError(f"two probes share a position ({np.round(P[k], 6).tolist()})", path=src,
                          hint="each position must appear once (a bracket: rows with exposure_s)")
    off = np.abs((P - c) @ normal)
    if off.max() > tol * s0 and sv[2] > 0:
        k = int(np.argmax(off))
        raise IblkitError(f"positions are not on a plane: position {k + 1} lies {off[k]:.4g} m off the best-fit "
                          f"plane (spacing {s0:.4g} m)", path=src, hint="all probe positions must lie on one plane")
    k0 = int(np.argmin(nn))
    a = P[int(np.argmin(dist[k0]))] - P[k0]
    a -= (a @ normal) * normal
    a /= np.linalg.norm(a)
    # the in-plane axis closest to the world's first axes keeps i, j in a predictable order
    b = np.cross(normal, a)
    if abs(b @ [1, 0, 0]) > abs(a @ [1, 0, 0]):
        a, b = b, a
    if a @ [1, 0, 0] + 1e-9 * (a @ [0, 0, 1]) < 0:
        a = -a
    b = np.cross(normal, a)
    if b @ [0, 0, 1] + 1e-9 * (b @ [0, 1, 0]) < 0:
        b = -b
    idx, counts, spacing, centre = [], [], [], []
    for axis, name in ((a, "first"), (b, "second")):
        x = (P - c) @ axis
        cols, step = _columns(x, s0, tol, src, name)
        idx.append(cols)
        counts.append(int(cols.max()) + 1)
        spacing.append(step)
        centre.append(float(x.min()) + step * (counts[-1] - 1) / 2.0)
    ij = np.stack(idx, axis=1)
    if counts[0] * counts[1] != n or len({tuple(r) for r in ij}) != n:
        raise IblkitError(f"the {n} positions do not fill a {counts[0]} × {counts[1]} grid (missing or doubled "
                          "positions)", path=src, hint="capture every grid position exactly once")
    origin = c + centre[0] * a + centre[1] * b
    return {"origin": origin, "axis_i": a, "axis_j": b, "normal": normal, "n_i": counts[0], "n_j": counts[1],
            "spacing": tuple(spacing), "index": ij}


def _columns(x, s0, tol, src, name):
    """Evenly spaced columns of the 1-D coordinates x: (index per point, spacing)."""
    order = np.sort(x)
    gaps = np.diff(order)
    breaks = gaps > 0.5 * s0
    levels = np.split(order, np.flatnonzero(breaks) + 1)
    means = np.array([lv.mean() for lv in levels])
    if len(means) == 1:
        step = s0
    else:
        d = np.diff(means)
        step = float(np.mean(d))
        if np.max(np.abs(d - step)) > tol * step * 5 + 1e-12:
            raise IblkitError(f"positions along the {name} grid axis are not evenly spaced (steps "
                              f"{np.round(d, 6).tolist()[:6]} m)", path=src,
                              hint="positions must form a regular grid on a plane")
    cols = np.rint((x - means[0]) / step).astype(int)
    if np.max(np.abs(x - (means[0] + cols * step))) > tol * step * 5 + 1e-12:
        raise IblkitError(f"positions along the {name} grid axis are off the grid by more than "
                          f"{tol * 5:.0%} of a spacing", path=src, hint="positions must form a regular grid on a plane")
    return cols, step


def read_positions_csv(path) -> list[dict]:
    """Rows of a positions CSV: ``file,x,y,z`` (+ optional ``exposure_s``); paths relative to the CSV."""
    src = str(path)
    try:
        with open(src, newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
    except FileNotFoundError:
        raise IblkitError("positions CSV not found", path=src) from None
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise IblkitError(f"not a readable CSV: {e}", path=src) from None
    if not rows:
        raise IblkitError("no rows", path=src, hint="columns: file,x,y,z (one row per image)")
    need = {"file", "x", "y", "z"}
    missing = need - set(rows[0].keys() or ())
    if missing:
        raise IblkitError(f"missing column(s) {', '.join(sorted(missing))}", path=src,
                          hint="columns: file,x,y,z (world frame, metres), optional exposure_s")
    out = []
    for k, r in enumerate(rows, start=2):
        try:
            xyz = [float(r[c]) for c in ("x", "y", "z")]
            t = float(r["exposure_s"]) if r.get("exposure_s") not in (None, "") else None
        except (TypeError, ValueError):
            raise IblkitError(f"line {k}: x, y, z (and exposure_s) must be numbers", path=src) from None
        if not r["file"]:
            raise IblkitError(f"line {k}: empty file name", path=src)
        out.append({"file": str(Path(src).parent / r["file"]), "position": xyz, "exposure_s": t, "line": k})
    return out


def assemble_from_positions(csv_path, projection: str = "equidistant", *, fov_deg: float = 180.0,
                            image_right=(1.0, 0.0, 0.0), image_up=(0.0, 0.0, -1.0), tile: int | None = None,
                            convention: str | None = None, up=(0.0, 1.0, 0.0), progress=None) -> IncidentLightField:
    """An ILF from a folder of probe images and a CSV of their positions (see the module docstring).

    projection : ``equidistant`` / ``equisolid`` fisheye (optical axis = the grid plane's normal,
        image right/up given in the world frame, as in the manifest) — stored as they are; or
        ``mirrorball`` / ``angular`` / ``latlong`` environment maps in iblkit's world-frame conventions
        (docs/conventions.md), resampled (bilinear) onto equidistant fisheye tiles of *tile* px.
    Rows sharing a position with ``exposure_s`` set are one bracket (:func:`iblkit.capture.assemble_hdr`).
    """
    from iblkit.io import read_image
    src = str(csv_path)
    if projection not in INPUT_PROJECTIONS:
        raise IblkitError(f"unknown probe projection '{projection}'", hint="use " + ", ".join(INPUT_PROJECTIONS))
    rows = read_positions_csv(src)
    groups: dict[tuple, list] = {}
    for r in rows:
        groups.setdefault(tuple(np.round(r["position"], 9)), []).append(r)
    keys = list(groups)
    g = grid_from_positions(np.array(keys), src, up=up)
    normal = g["normal"]
    right, upv = np.asarray(image_right, float), np.asarray(image_up, float)
    fish = projection in ("equidistant", "equisolid")
    images = []
    for n, key in enumerate(keys):
        grp = groups[key]
        if len(grp) > 1:
            images.append(_bracket(grp, src))
        else:
            images.append(read_image(grp[0]["file"], channels=3, normalize=False))
        if progress:
            progress(n + 1, len(keys))
    shapes = {im.shape for im in images}
    if len(shapes) != 1:
        raise IblkitError(f"probe images differ in size: {sorted(shapes)[:3]}", path=src,
                          hint="every probe image must have the same size")
    h, w, _ = images[0].shape
    if fish and h != w:
        raise IblkitError(f"fisheye probe images must be square, got {w} × {h}", path=src)
    T = h if fish else int(tile or max(16, min(h, w) // 2))
    mosaic = np.zeros((g["n_j"] * T, g["n_i"] * T, 3), np.float32)
    if not fish:
        from iblkit import probe
        from iblkit.probe.fisheye import fisheye_directions
        d_loc, inside = fisheye_directions(T, "equidistant", fov_deg)
        frame = np.stack([right, upv, normal], axis=1)
        d_world = d_loc @ frame.T
    for (i, j), im in zip(g["index"], images):
        if fish:
            tile_img = im
        else:
            tile_img = np.zeros((T, T, 3), np.float32)
            tile_img[inside] = probe.sample(im, projection, d_world[inside], convention)
        mosaic[j * T:(j + 1) * T, i * T:(i + 1) * T] = tile_img
    f = IncidentLightField(origin=g["origin"], axis_i=g["axis_i"], axis_j=g["axis_j"], normal=normal,
                           n_i=g["n_i"], n_j=g["n_j"], spacing=g["spacing"], mosaic=mosaic,
                           projection=projection if fish else "equidistant", fov_deg=fov_deg,
                           optical_axis=normal, image_right=right, image_up=upv)
    check_field(f, src)
    return f


def _bracket(rows, src):
    from iblkit.capture import assemble_hdr
    times = [r["exposure_s"] for r in rows]
    if any(t is None for t in times):
        raise IblkitError(f"lines {', '.join(str(r['line']) for r in rows)} share a position but not all give "
                          "exposure_s", path=src, hint="a bracket needs an exposure time per frame (exposure_s)")
    res = assemble_hdr([r["file"] for r in rows], times)
    return np.asarray(res.radiance[..., :3], np.float32)
