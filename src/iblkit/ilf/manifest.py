"""Read and write an incident light field as a manifest (``ilf.json``) + one mosaic image.

The layout (docs/conventions.md, "Incident light field") is iblkit's; the
``ilf-dev`` shoot in the shared data is written in it. Every number is read
from the manifest: grid size, spacing, tile size, the plane, the projection.
"""
from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

from iblkit.errors import IblkitError
from iblkit.ilf.field import IncidentLightField, check_field

PROJECTION_NAMES = {"equidistant fisheye": "equidistant", "equidistant": "equidistant",
                    "equisolid fisheye": "equisolid", "equisolid": "equisolid",
                    "equal-area fisheye": "equisolid"}
_TYPE_OF = {"equidistant": "equidistant fisheye", "equisolid": "equisolid fisheye"}


def _get(doc, path, src, kind=None):
    cur = doc
    for k in path.split("."):
        if not isinstance(cur, dict) or k not in cur:
            raise IblkitError(f"missing '{path}'", path=src, hint="see docs/conventions.md, 'Incident light field'")
        cur = cur[k]
    if kind == "vec3":
        try:
            a = np.asarray(cur, np.float64)
        except (TypeError, ValueError):
            a = np.zeros(0)
        if a.shape != (3,) or not np.all(np.isfinite(a)):
            raise IblkitError(f"'{path}' must be 3 numbers, got {cur!r}", path=src)
        return a
    if kind == "int":
        if isinstance(cur, bool) or not isinstance(cur, (int, float)) or int(cur) != cur or cur < 1:
            raise IblkitError(f"'{path}' must be a positive integer, got {cur!r}", path=src)
        return int(cur)
    if kind == "num":
        if isinstance(cur, bool) or not isinstance(cur, (int, float)) or not np.isfinite(cur):
            raise IblkitError(f"'{path}' must be a number, got {cur!r}", path=src)
        return float(cur)
    return cur


def read_manifest(path: str | os.PathLike) -> dict:
    """The manifest's geometry as plain values (no pixels read); raises IblkitError naming the file."""
    from iblkit.io import read_json
    src = str(path)
    doc = read_json(src, "ILF manifest")
    if not isinstance(doc, dict):
        raise IblkitError("an ILF manifest must be a JSON object", path=src)
    g = {"file": _get(doc, "file", src),
         "origin": _get(doc, "plane.origin", src, "vec3"), "normal": _get(doc, "plane.normal", src, "vec3"),
         "axis_i": _get(doc, "plane.axis_i", src, "vec3"), "axis_j": _get(doc, "plane.axis_j", src, "vec3"),
         "n_i": _get(doc, "grid.n_i", src, "int"), "n_j": _get(doc, "grid.n_j", src, "int"),
         "tile": _get(doc, "mosaic.tile_size_px", src, "int")}
    grid = doc["grid"]
    if "spacing_m" in grid:
        s = _get(doc, "grid.spacing_m", src, "num")
        g["spacing"] = (s, s)
    else:
        g["spacing"] = (_get(doc, "grid.spacing_i_m", src, "num"), _get(doc, "grid.spacing_j_m", src, "num"))
    ptype = _get(doc, "projection.type", src)
    if ptype not in PROJECTION_NAMES:
        raise IblkitError(f"projection.type '{ptype}' is not known", path=src,
                          hint="use " + ", ".join(sorted(set(_TYPE_OF.values()))))
    g["projection"] = PROJECTION_NAMES[ptype]
    g["fov_deg"] = _get(doc, "projection.fov_deg", src, "num") if "fov_deg" in doc["projection"] else 180.0
    for k, default in (("optical_axis", g["normal"]), ("image_right", g["axis_i"]), ("image_up", -g["axis_j"])):
        g[k] = _get(doc, f"projection.{k}", src, "vec3") if k in doc["projection"] else default
    mos = doc.get("mosaic", {})
    for k, n in (("width_px", g["n_i"]), ("height_px", g["n_j"])):
        if k in mos and _get(doc, f"mosaic.{k}", src, "int") != n * g["tile"]:
            raise IblkitError(f"mosaic.{k} = {mos[k]} but the grid × tile size gives {n} × {g['tile']} = "
                              f"{n * g['tile']}", path=src, hint="the manifest contradicts itself")
    g["mask_file"] = doc.get("mask_file")
    g["doc"] = doc
    return g


def read_ilf(path: str | os.PathLike) -> IncidentLightField:
    """Read ``ilf.json`` and its mosaic into an :class:`IncidentLightField` (float32 RGB mosaic).

    Raises :class:`IblkitError` naming the file for a grid × tile size that does not match the
    mosaic, non-orthonormal axes, NaN/Inf or negative radiance, or a missing file.
    """
    from iblkit.io import read_image
    src = str(path)
    g = read_manifest(src)
    mpath = Path(src).parent / str(g["file"])
    mosaic = read_image(mpath, channels=3, normalize=False)
    T = g["tile"]
    want = (g["n_j"] * T, g["n_i"] * T)
    if mosaic.shape[:2] != want:
        raise IblkitError(f"mosaic {mpath.name} is {mosaic.shape[1]} × {mosaic.shape[0]} px but the grid "
                          f"{g['n_i']} × {g['n_j']} of {T} px tiles needs {want[1]} × {want[0]}", path=src,
                          hint="fix grid.n_i/n_j or mosaic.tile_size_px, or point 'file' at the right mosaic")
    mask = None
    if g["mask_file"]:
        mk = read_image(Path(src).parent / str(g["mask_file"]), channels=None, normalize=True)
        if mk.shape[:2] != want:
            raise IblkitError(f"mask {g['mask_file']} is {mk.shape[1]} × {mk.shape[0]} px, the mosaic "
                              f"{want[1]} × {want[0]}", path=src)
        mask = mk[..., 0] > 0.5
    f = IncidentLightField(origin=g["origin"], axis_i=g["axis_i"], axis_j=g["axis_j"], normal=g["normal"],
                           n_i=g["n_i"], n_j=g["n_j"], spacing=g["spacing"], mosaic=np.ascontiguousarray(mosaic),
                           projection=g["projection"], fov_deg=g["fov_deg"], optical_axis=g["optical_axis"],
                           image_right=g["image_right"], image_up=g["image_up"], mask=mask,
                           meta={k: v for k, v in g["doc"].items() if k in ("value", "pixel_filter", "capture")})
    try:
        check_field(f, src)
    except IblkitError as e:
        where = mpath if "radiance" in e.message else src
        raise IblkitError(e.message, path=where, hint=e.hint) from None
    return f


def manifest_dict(f: IncidentLightField, mosaic_name: str, mask_name: str | None = None) -> dict:
    """The manifest of *f* (the ilf-dev layout: docs/conventions.md)."""
    T = f.tile
    s_i, s_j = f.spacing
    grid = {"n_i": f.n_i, "n_j": f.n_j}
    if abs(s_i - s_j) <= 1e-12 * max(s_i, s_j):
        grid["spacing_m"] = s_i
    else:
        grid["spacing_i_m"], grid["spacing_j_m"] = s_i, s_j
    pos = f.positions()
    grid.update({"probe_position": "p(i,j) = origin + (i - (n_i-1)/2)*spacing_i*axis_i + "
                                   "(j - (n_j-1)/2)*spacing_j*axis_j",
                 "first_probe": pos[0, 0].tolist(), "last_probe": pos[-1, -1].tolist()})
    doc = {"file": mosaic_name,
           "plane": {"origin": f.origin.tolist(), "normal": f.normal.tolist(), "axis_i": f.axis_i.tolist(),
                     "axis_j": f.axis_j.tolist()},
           "grid": grid,
           "mosaic": {"tile_size_px": T, "width_px": f.n_i * T, "height_px": f.n_j * T,
                      "tile_of_probe": "probe (i,j) occupies columns [i*tile, (i+1)*tile), rows [j*tile, "
                                       "(j+1)*tile); row 0 = top"},
           "projection": {"type": _TYPE_OF[f.projection], "fov_deg": f.fov_deg,
                          "optical_axis": f.optical_axis.tolist(), "image_right": f.image_right.tolist(),
                          "image_up": f.image_up.tolist(),
                          "pixel_to_uv": "u = 2*(col+0.5)/tile - 1, v = 1 - 2*(row+0.5)/tile",
                          "uv_to_direction": "docs/conventions.md, 'Fisheye hemispheres'"},
           "value": "incident radiance (linear, float32) arriving at the probe point from direction d, "
                    "i.e. radiance travelling along -d"}
    if mask_name:
        doc["mask_file"] = mask_name
    doc.update({k: v for k, v in f.meta.items() if k in ("pixel_filter", "capture")})
    return doc


def write_ilf(f: IncidentLightField, path: str | os.PathLike, mosaic_name: str | None = None) -> Path:
    """Write *f* as ``path`` (manifest) + a float32 OpenEXR mosaic beside it (atomically, mosaic first)."""
    from iblkit.io import write_image, write_json
    check_field(f, path)
    path = Path(path)
    mosaic_name = mosaic_name or f"{path.stem}_mosaic.exr"
    write_image(path.parent / mosaic_name, f.mosaic.astype(np.float32))
    mask_name = None
    if f.mask is not None:
        mask_name = f"{path.stem}_mask.png"
        write_image(path.parent / mask_name, f.mask.astype(np.float32))
    write_json(path, manifest_dict(f, mosaic_name, mask_name))
    return path


def write_probe_folder(f: IncidentLightField, folder: str | os.PathLike) -> Path:
    """Write every probe as its own OpenEXR plus ``positions.csv`` (``file,x,y,z``), the capture input layout."""
    from iblkit.io import atomic_output, write_image
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    pos = f.positions()
    rows = []
    for j in range(f.n_j):
        for i in range(f.n_i):
            name = f"probe_i{i:03d}_j{j:03d}.exr"
            write_image(folder / name, np.ascontiguousarray(f.probe(i, j)))
            rows.append((name, *pos[j, i]))
    out = folder / "positions.csv"
    with atomic_output(out) as tmp:
        with open(tmp, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["file", "x", "y", "z"])
            for r in rows:
                w.writerow([r[0]] + [f"{x:.9g}" for x in r[1:]])
    return out
