"""Report sections for light with a position: incident light fields and Fiat Lux proxies.

* ILF (chapter §6.2.4): the mosaic (re-exposable) with the probe grid drawn
  over it, and a probe picker (a select, or a click on the mosaic) that shows
  the probe enlarged with its position, recorded solid angle and irradiance.
  Read with :func:`iblkit.ilf.read_ilf` from the manifest + mosaic layout.
* Fiat Lux (chapter §6.2.3): what ``iblkit lights --sources --scene`` wrote —
  the proxy's coverage by probe (``proxy_coverage.exr``: the dominant probe of
  each proxy cell, seen from the mean probe position), the unseen cells over
  the baked radiance, the per-probe agreement of the bake, and the positional
  lights of lights.json version 2 with their power.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from iblkit.report import figures as F
from iblkit.report.encode import as_rgb, data_uri, esc, overlay_mask, png_bytes

#: the mosaic is shown at most this many pixels wide (tiles are box-filtered by an integer factor)
ILF_MAX_SIDE = 1024
#: colours of probes 0, 1, 2 … in the coverage view (Okabe–Ito, distinguishable with colour blindness)
PROBE_COLOURS = [(0.90, 0.62, 0.0), (0.34, 0.71, 0.91), (0.0, 0.62, 0.45), (0.94, 0.89, 0.26),
                 (0.0, 0.45, 0.70), (0.84, 0.37, 0.0), (0.80, 0.47, 0.65), (0.6, 0.6, 0.6)]
UNSEEN_COLOUR = (1.0, 0.0, 1.0)


def is_ilf_manifest(doc) -> bool:
    """Whether a JSON document is an ILF manifest (docs/conventions.md, "Incident light field")."""
    return isinstance(doc, dict) and all(k in doc for k in ("file", "plane", "grid", "mosaic", "projection"))


def is_fiatlux_report(doc) -> bool:
    """Whether a JSON document is the sources.json that ``iblkit lights --sources --scene`` writes."""
    return isinstance(doc, dict) and all(k in doc for k in ("sources", "bake", "regions"))


def _display_tile(T: int, n: int) -> int:
    """The largest divisor of the tile size *T* whose mosaic (n tiles wide) fits :data:`ILF_MAX_SIDE`."""
    return max(t for t in range(1, T + 1) if T % t == 0 and (t * n <= ILF_MAX_SIDE or t == 1))


def ilf_probe_table(field) -> list[dict]:
    """Per probe (row-major, j then i): grid index, position (m), recorded solid angle (sr), irradiance
    onto the plane E = Σ L cos θ Ω, and the peak radiance; numbers formatted for the page."""
    pos = field.positions()
    om = field.solid_angles()
    d, inside = field.world_directions()
    T = field.tile
    if field.mask is not None:
        m = field.mask.reshape(field.n_j, T, field.n_i, T).transpose(0, 2, 1, 3) & inside
    else:
        m = np.broadcast_to(inside, (field.n_j, field.n_i, T, T))
    rec = np.einsum("jiyx,yx->ji", m.astype(np.float64), om)
    E = field.irradiance()
    peak = field.tiles().max(axis=(2, 3))
    out = []
    for j in range(field.n_j):
        for i in range(field.n_i):
            out.append({"i": i, "j": j, "label": f"({i}, {j})", "values": {
                "position (m)": F.fmt([float(v) for v in pos[j, i]]),
                "recorded solid angle (sr)": F.fmt(float(rec[j, i])),
                "irradiance onto the plane (RGB)": F.fmt([float(v) for v in E[j, i]]),
                "peak radiance (RGB)": F.fmt([float(v) for v in peak[j, i]])}})
    return out


def _grid_svg(n_i: int, n_j: int, t: int) -> str:
    w, h = n_i * t, n_j * t
    lines = [f'<line x1="{i * t}" y1="0" x2="{i * t}" y2="{h}"/>' for i in range(1, n_i)]
    lines += [f'<line x1="0" y1="{j * t}" x2="{w}" y2="{j * t}"/>' for j in range(1, n_j)]
    sw = max(w, h) / 600
    return F.svg_overlay(w, h, f'<g class="grid" stroke="#40ff80" stroke-opacity="0.6" stroke-width="{sw:.2f}">'
                               f'{"".join(lines)}</g><rect class="sel" x="0" y="0" width="{t}" height="{t}" '
                               f'fill="none" stroke="#ff2020" stroke-width="{2.5 * sw:.2f}"/>')


def ilf_section(manifest: Path, root: Path) -> str:
    """The ILF of *manifest*: the mosaic with its grid, the probe picker, the grid's numbers."""
    from iblkit.ilf import read_ilf
    field = read_ilf(manifest)
    T = field.tile
    t = _display_tile(T, max(field.n_i, field.n_j))
    shown = field.downsampled(t) if t < T else field
    mos_id = F.next_id("hdr")
    parts = [F.hdr_figure(f"ILF mosaic: {field.n_i} × {field.n_j} probes", shown.mosaic,
                          f"{esc(manifest.name)}: probe (i, j) is the tile in column i, row j (row 0 at the top)"
                          f"{f'; tiles shown box-filtered from {T} to {t} px' if t < T else ''}. Click a tile to "
                          f"pick its probe.", overlay_svg=_grid_svg(field.n_i, field.n_j, t), max_side=None,
                          fid=mos_id, cls="ilf-mosaic")]
    probes = ilf_probe_table(field)
    zoom = max(1, 256 // t)
    rows = "".join(f'<tr><td>{esc(k)}</td><td data-k="{esc(k)}"></td></tr>' for k in probes[0]["values"])
    opts = "".join(f'<option value="{k}">probe {esc(p["label"])}</option>' for k, p in enumerate(probes))
    start = (field.n_j // 2) * field.n_i + field.n_i // 2
    parts.append(
        f'<figure class="ilf-pick" data-mosaic="{mos_id}" data-ni="{field.n_i}" data-nj="{field.n_j}" '
        f'data-tile="{t}" data-start="{start}"><div class="title">probe picker</div>'
        f'<select class="probe">{opts}</select>'
        f'<canvas class="probe" width="{t * zoom}" height="{t * zoom}"></canvas>'
        f'<table class="probe-numbers"><tbody>{rows}</tbody></table>'
        f'<script type="application/json" class="probes">{json.dumps(probes)}</script>'
        f'<figcaption>The picked probe ({zoom}× enlarged, at the mosaic\'s exposure): {esc(field.projection)} '
        f'fisheye, {field.fov_deg:g}° field; recorded solid angle = Σ Ω over its pixels with data '
        f'(the full field: 2π(1 − cos(fov/2)) = {2 * math.pi * (1 - math.cos(math.radians(field.fov_deg) / 2)):.4f} '
        f'sr).</figcaption></figure>')
    E = field.irradiance() @ np.array([0.2126, 0.7152, 0.0722])
    tables = [F.table(["ILF", "value"], [
        ["manifest", str(manifest.relative_to(root)) if manifest.is_relative_to(root) else str(manifest)],
        ["grid", f"{field.n_i} × {field.n_j}"], ["spacing (m)", list(field.spacing)],
        ["plane origin", field.origin.tolist()], ["plane normal", field.normal.tolist()],
        ["tile (px)", T], ["projection", field.projection], ["field of view (°)", field.fov_deg],
        ["Σ Ω of a tile's pixels (sr)", float(field.solid_angles().sum())],
        ["irradiance luminance over the probes: min", float(E.min())],
        ["… max", float(E.max())], ["… max / min", float(E.max() / E.min()) if E.min() > 0 else math.inf],
        ["pixels with no data (mask)", int((~field.mask).sum()) if field.mask is not None else 0]])]
    sid = "ilf" if manifest.parent == root else f"ilf-{manifest.parent.name}"
    return section(sid, f"ILF: incident light field ({esc(manifest.name)})", parts, tables)


# ---------------------------------------------------------------------------
# Fiat Lux

def coverage_picture(cov: np.ndarray, names: list[str]) -> tuple[np.ndarray, str]:
    """The coverage map (R = probe index, −1 unseen; G = share; B = unseen) → display RGB and a legend.

    A pixel shows its dominant probe's colour, darker where that probe's share of the blend is small
    (share 1/K … 1 → 40 … 100 % brightness); unseen cells are magenta.
    """
    idx = np.rint(cov[..., 0]).astype(np.int64)
    share = np.clip(cov[..., 1], 0, 1)
    pal = np.array([PROBE_COLOURS[k % len(PROBE_COLOURS)] for k in range(max(len(names), 1))], np.float32)
    k = max(len(names), 1)
    b = 0.4 + 0.6 * np.clip((share - 1 / k) / max(1 - 1 / k, 1e-6), 0, 1)
    disp = pal[np.clip(idx, 0, len(pal) - 1)] * b[..., None]
    disp[(idx < 0) | (cov[..., 2] > 0.5)] = UNSEEN_COLOUR
    legend = " ".join(f'<span class="swatch" style="background: rgb({",".join(str(int(255 * c)) for c in pal[i])})">'
                      f'</span>{esc(n)}' for i, n in enumerate(names))
    legend += ' <span class="swatch" style="background: rgb(255,0,255)"></span>unseen'
    return disp, legend


def fiatlux_section(report_path: Path, root: Path) -> str:
    """What ``iblkit lights --sources --scene`` wrote into one folder (sources.json and its files)."""
    from iblkit.io import read_image, read_json, tonemap_srgb
    folder = report_path.parent
    doc = read_json(report_path, "Fiat Lux report")
    bake = doc.get("bake") or {}
    cov = doc.get("coverage") or {}
    parts, tables = [], []
    names = [s["probe"] for s in bake.get("seen_by", [])] or [r["probe"] for r in doc.get("regions", [])]
    cpath = folder / str(cov.get("file", "proxy_coverage.exr"))
    rpath = folder / str(cov.get("radiance_file", "proxy_radiance.exr"))
    vp = F.fmt(cov["viewpoint"]) if cov.get("viewpoint") else "?"
    if cpath.is_file():
        c = read_image(cpath)
        disp, legend = coverage_picture(c, names)
        parts.append(F.picture("the proxy's coverage by probe", data_uri(png_bytes(disp)),
                               f"The room seen from {esc(vp)} (lat-long, iblkit's convention): each proxy cell in the "
                               f"colour of the probe it took most of its radiance from, darker where other probes "
                               f"share the blend. {legend}"))
    if rpath.is_file():
        rad = read_image(rpath)
        parts.append(F.hdr_figure("the baked proxy", rad, f"its radiance, same view ({esc(rpath.name)})"))
        if cpath.is_file():
            unseen = read_image(cpath)[..., 2] > 0.5
            parts.append(F.picture("unseen cells (magenta) over the baked proxy", data_uri(png_bytes(
                overlay_mask(tonemap_srgb(as_rgb(rad)), unseen))), f"{bake.get('unseen_cells', '?')} of "
                f"{bake.get('cells', '?')} cells ({F.fmt(bake.get('unseen_area_m2'))} of {F.fmt(bake.get('area_m2'))} "
                f"m²) no probe saw; they took the nearest seen cell's value. {int(unseen.sum())} pixels of this "
                f"view."))
    dom = {p["probe"]: p for p in cov.get("per_probe", [])}
    tables.append(F.table(["probe", "proxy area it sees (m²)", "cells it dominates", "area it dominates (m²)"],
                          [[s["probe"], s["area_m2"], dom.get(s["probe"], {}).get("cells"),
                            dom.get(s["probe"], {}).get("area_m2")] for s in bake.get("seen_by", [])]))
    tables.append(F.table(["probes", "texels seen by both", "area (m²)", "median ratio (RGB)",
                           "median |log ratio| (agreement: ≈ 0)"],
                          [[" / ".join(a["probes"]), a["texels"], a["area_m2"], a["median_ratio"],
                            a["median_abs_log_ratio"]] for a in bake.get("agreement", [])]))
    tables.append(F.table(["bake", "value"], [[k, v] for k, v in F.flatten(bake)
                                               if not k.startswith(("seen_by", "agreement", "resolution"))]))
    lj = folder / "lights.json"
    if lj.is_file():
        tables.append(positional_lights_table(lj))
    tables.append(F.table(["source", "probes", "shape", "ray gap (m)", "power balance: max relative error"],
                          [[s["name"], ", ".join(s["probes"]), s.get("shape"), s.get("ray_gap_m"),
                            max((b["relative_error"] for b in s.get("power_balance", [])), default=None)]
                           for s in doc.get("sources", [])]))
    sid = "fiatlux" if folder == root else f"fiatlux-{folder.name}"
    return section(sid, f"Fiat Lux: the proxy and its positional lights ({esc(folder.name)})", parts, tables)


def polygon_area(P: np.ndarray) -> float:
    """Area (m²) of a planar polygon (K, 3) in 3-D: half the norm of Σ p_k × p_{k+1} (Newell)."""
    P = np.asarray(P, np.float64)
    return 0.5 * float(np.linalg.norm(np.cross(P, np.roll(P, -1, axis=0)).sum(axis=0)))


def positional_lights_table(path: Path) -> str:
    """lights.json version 2: every area / sphere light with its size and its power Φ = π L A."""
    from iblkit.io import read_json
    doc = read_json(path, "lights file")
    rows = []
    for L in doc.get("lights", []):
        rad = np.asarray(L.get("radiance", [0, 0, 0]), np.float64)
        if L.get("type") == "area":
            P = np.asarray(L["vertices"], np.float64)
            A, where = polygon_area(P), P.mean(axis=0)
            size = f"{len(P)} vertices"
        elif L.get("type") == "sphere":
            A, where = 4 * math.pi * float(L["radius"]) ** 2, np.asarray(L["center"], np.float64)
            size = f"radius {F.fmt(float(L['radius']))} m"
        else:
            continue
        rows.append([L.get("name"), L["type"], [float(v) for v in where], size, A, rad.tolist(),
                     (math.pi * A * rad).tolist(), bool(L.get("illum", True))])
    return F.table(["light", "type", "centre (m)", "size", "area (m²)", "radiance", "power Φ = π L A",
                    "illum"], rows)


def section(sid, title, parts, tables) -> str:
    return (f'<section id="{esc(sid)}"><h2>{title}</h2><div class="figs">{"".join(parts)}</div>'
            f'{"".join(tables)}</section>')
