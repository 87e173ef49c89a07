"""One section of the report per stage whose outputs are in the folder.

Each ``*_section(found)`` reads only what the stage wrote (its JSON and
images, as documented by the stage) and returns HTML. :func:`discover` finds
those outputs: every stage names its files, so the folder layout is free.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from iblkit.report import figures as F
from iblkit.report.positional import is_fiatlux_report, is_ilf_manifest
from iblkit.report.encode import as_rgb, esc, fit_size, luminance, overlay_mask, png_bytes, data_uri

_SKIP_DIRS = {".git", "__pycache__", "node_modules"}


@dataclass
class Found:
    """What :func:`discover` found in a folder (paths are absolute)."""

    root: Path
    probe: Path | None = None               # capture: the assembled HDR probe (mirror ball)
    never_recorded: Path | None = None      # capture: the never-recorded mask beside it
    shoot: Path | None = None               # the shoot folder (shoot.json)
    responses: list[Path] = field(default_factory=list)
    sun: Path | None = None                 # folder of sun.json
    composite: Path | None = None           # folder of composite.json
    lights: list[Path] = field(default_factory=list)   # lights.json files
    positional_lights: list[Path] = field(default_factory=list)  # lights.json version 2 (Fiat Lux)
    ilf: list[Path] = field(default_factory=list)      # ILF manifests (ilf.json)
    fiatlux: list[Path] = field(default_factory=list)  # Fiat Lux reports (sources.json)
    json_files: list[Path] = field(default_factory=list)

    @property
    def stages(self) -> list[str]:
        s = [("capture", self.probe is not None or self.shoot is not None), ("sun", self.sun is not None),
             ("composite", self.composite is not None), ("lights", bool(self.lights or self.positional_lights)),
             ("ilf", bool(self.ilf)),
             ("fiat lux", bool(self.fiatlux))]
        return [k for k, v in s if v]


def _read(path: Path):
    from iblkit.io import read_json
    return read_json(path, "stage output")


def discover(root) -> Found:
    """Find every stage's outputs under *root* (recursively; hidden and cache folders skipped)."""
    from iblkit.errors import IblkitError
    root = Path(root).resolve()
    if not root.is_dir():
        raise IblkitError("not a folder", path=root, hint="give the output folder of a run (e.g. iblkit-demo)")
    f = Found(root)
    files = sorted(p for p in root.rglob("*.json")
                   if not any(part in _SKIP_DIRS or part.startswith(".") for part in p.relative_to(root).parts))
    for p in files:
        f.json_files.append(p)
        name = p.name
        if name == "sun.json" and f.sun is None:
            f.sun = p.parent
        elif name == "composite.json" and f.composite is None:
            f.composite = p.parent
        elif name == "shoot.json" and f.shoot is None:
            f.shoot = p.parent
        elif p.stat().st_size < 4_000_000:
            try:
                doc = json.loads(p.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                continue
            if isinstance(doc, dict) and doc.get("format") == "iblkit-lights/1":
                f.lights.append(p)
            elif isinstance(doc, dict) and doc.get("format") == "iblkit-lights/2":
                f.positional_lights.append(p)
            elif isinstance(doc, dict) and doc.get("format") == "iblkit-response":
                f.responses.append(p)
            elif is_ilf_manifest(doc):
                f.ilf.append(p)
            elif is_fiatlux_report(doc):
                f.fiatlux.append(p)
    if f.shoot is None:
        f.shoot = _shoot_from_records(f.json_files)
    m = _scene_ilf(f.shoot)
    if m is not None and m not in f.ilf:
        f.ilf.append(m)
    for cand in (root / "probe.exr", root / "capture" / "probe.exr"):
        if cand.is_file():
            f.probe = cand
            nr = cand.parent / "never_recorded.png"
            f.never_recorded = nr if nr.is_file() else None
            break
    return f


def _scene_ilf(shoot: Path | None) -> Path | None:
    """The ILF manifest a shoot's scene lights itself with (``"environment": {"ilf": …}``), or None."""
    if shoot is None:
        return None
    try:
        sj = shoot / "shoot.json"
        meta = json.loads(sj.read_text(encoding="utf-8")) if sj.is_file() else {}
        scene = json.loads((shoot / str(meta.get("scene", "scene.json"))).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    env = scene.get("environment") if isinstance(scene, dict) else None
    m = env.get("ilf") if isinstance(env, dict) else None
    if isinstance(m, str) and (shoot / m).is_file():
        return (shoot / m).resolve()
    return None


def _shoot_from_records(files: list[Path]) -> Path | None:
    """A shoot outside the folder, named by a run record's ``"shoot"`` (demo.json)."""
    for p in files:
        if p.stat().st_size > 1_000_000:
            continue
        try:
            doc = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        s = doc.get("shoot") if isinstance(doc, dict) else None
        if isinstance(s, str):
            for cand in (Path(s).resolve(), (p.parent / s).resolve()):
                if (cand / "shoot.json").is_file():
                    return cand
    return None


def _read_image(path):
    from iblkit.io import read_image
    return read_image(path)


# ---------------------------------------------------------------------------
# capture

def _bracket_strip(shoot: Path) -> tuple[str, list[list]]:
    """The probe brackets as a strip, each with its weight map (w ∝ exposure, tapered at black and clip)."""
    from iblkit.capture import weight_linear_noise
    from iblkit.io.images import load_image
    meta = _read(shoot / "shoot.json")
    exps = {k: float(v) for k, v in (meta.get("exposures") or {}).items()}
    sat = float(meta.get("saturation_dn", 65535)) - float(meta.get("black_level_dn", 0))
    black = float(meta.get("black_level_dn", 0))
    frames = sorted(((k, t) for k, t in exps.items() if k.startswith("probe") and (shoot / k).is_file()),
                    key=lambda kt: -kt[1])
    if not frames:
        return "", []
    e_max = frames[0][1]
    pics, rows, weights = [], [], []
    for name, t in frames:
        y = load_image(shoot / name, normalize=False).pixels[..., :3].astype(np.float64) - black
        w = weight_linear_noise(y, t, e_max, sat).max(axis=-1)
        weights.append(w)
        disp = np.clip(y / sat, 0, 1)
        from iblkit.io.preview import srgb_encode
        pics.append((name, t, srgb_encode(fit_size(disp.astype(np.float32), 160)), fit_size(w.astype(np.float32), 160),
                     float((y >= sat * 0.999).any(axis=-1).mean())))
    total = np.sum(weights, axis=0)
    w_top = max(max(float(w.max()) for w in weights), 1e-30)
    cells = []
    for (name, t, disp, wmap, clipped), w in zip(pics, weights):
        share = float(w.sum() / max(total.sum(), 1e-30))
        rows.append([name, t, round(1.0 / t, 2), clipped, float((w > 0).mean()), share])
        cells.append(f'<div class="frame"><img src="{data_uri(png_bytes(disp))}" alt="{esc(name)}">'
                     f'<img src="{data_uri(png_bytes(wmap / w_top))}" alt="weights of {esc(name)}">'
                     f'<div>{esc(name)}<br>{t:.4g} s · weight share {100 * share:.1f} %</div></div>')
    html = (f'<figure class="strip"><div class="title">probe brackets (linear DN, no gamma) and their merge '
            f'weights</div><div class="frames">{"".join(cells)}</div><figcaption>Top: the bracket as recorded '
            f'(DN / saturation, sRGB-encoded for display). Bottom: its per-pixel merge weight (∝ exposure, '
            f'tapered to 0 at black and at saturation; white = the largest of all frames).</figcaption></figure>')
    return html, rows


def _response_plot(path: Path) -> str:
    import tempfile
    from iblkit.capture import load_response, plot_response
    with tempfile.TemporaryDirectory() as td:
        png = Path(td) / "response.png"
        plot_response(png, load_response(path), title=path.name)
        return F.picture(f"recovered response curves ({path.name})", data_uri(png.read_bytes()))


def capture_section(f: Found) -> str:
    parts, tables = [], []
    if f.shoot is not None:
        strip, rows = _bracket_strip(f.shoot)
        if strip:
            parts.append(strip)
            tables.append(F.table(["frame", "exposure (s)", "1/t", "clipped fraction", "pixels with weight > 0",
                                   "share of the merge's weight"], rows))
    for r in f.responses:
        parts.append(_response_plot(r))
    if f.probe is not None:
        probe = _read_image(f.probe)
        parts.append(F.hdr_figure("HDR probe (plate units)", probe, f"{esc(f.probe.name)}, mirror ball, "
                                  f"{probe.shape[1]}×{probe.shape[0]}"))
        if f.never_recorded is not None:
            mask = _read_image(f.never_recorded)[..., 0] > 0.5
            from iblkit.io import tonemap_srgb
            disp = overlay_mask(tonemap_srgb(as_rgb(probe)), mask)
            parts.append(F.picture("never-recorded pixels (magenta) over the probe",
                                   data_uri(png_bytes(disp)), f"{int(mask.sum())} pixels saturated in every bracket"))
        else:
            mask = np.zeros(probe.shape[:2], bool)
        lum = luminance(probe)
        ok = (lum > 0) & ~mask
        if ok.any():
            lo, hi = float(lum[ok].min()), float(lum[ok].max())
            p_lo, p_hi = (float(v) for v in np.percentile(lum[ok], [0.1, 99.9]))
            tables.append(F.table(["dynamic range", "min", "max", "stops"], [
                ["recorded pixels, full", lo, hi, math.log2(hi / lo)],
                ["recorded pixels, 0.1–99.9 %", p_lo, p_hi, math.log2(p_hi / p_lo)]]))
    return _section("capture", "Capture: brackets → HDR probe", parts, tables)


# ---------------------------------------------------------------------------
# sun

def _sun_zoom(probe: np.ndarray, mask: np.ndarray | None, sun: dict, zoom: int = 12, half: int = 8) -> str | None:
    """The probe around the sun, magnified, with the never-recorded region and the fitted disk's outline."""
    from iblkit.io import tonemap_srgb
    from iblkit.probe import direction_to_pixel
    d = np.asarray(sun["direction"], dtype=np.float64)
    h, w = probe.shape[:2]
    x0, y0 = direction_to_pixel("mirrorball", d, h, w)
    cx, cy = int(round(float(x0))), int(round(float(y0)))
    r0, r1, c0, c1 = max(cy - half, 0), min(cy + half + 1, h), max(cx - half, 0), min(cx + half + 1, w)
    crop = as_rgb(probe[r0:r1, c0:c1])
    disp = tonemap_srgb(crop, exposure=float(np.log2(0.5 / max(float(np.median(luminance(crop))), 1e-30))))
    if mask is not None:
        disp = overlay_mask(disp, mask[r0:r1, c0:c1], colour=(1.0, 0.0, 0.0), alpha=0.5)
    big = np.repeat(np.repeat(disp, zoom, 0), zoom, 1)
    # the disk's rim: directions at half the diameter from the centre, projected into the ball
    a = math.radians(float(sun.get("diameter_deg", 0.53)) / 2)
    t = np.abs(d).argmin()
    e1 = np.cross(d, np.eye(3)[t])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(d, e1)
    phi = np.linspace(0, 2 * np.pi, 73)
    rim = math.cos(a) * d + math.sin(a) * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)
    xs, ys = direction_to_pixel("mirrorball", rim, h, w)
    pts = " ".join(f"{(x - c0 + 0.5) * zoom:.2f},{(y - r0 + 0.5) * zoom:.2f}" for x, y in zip(xs, ys))
    ch, cw = big.shape[:2]
    svg = F.svg_overlay(cw, ch, f'<polyline points="{pts}" fill="none" stroke="#00ff40" stroke-width="2"/>'
                                f'<circle cx="{(float(x0) - c0 + 0.5) * zoom:.2f}" cy="{(float(y0) - r0 + 0.5) * zoom:.2f}" '
                                f'r="1.5" fill="#00ff40"/>')
    return F.picture("the sun in the probe: detected region and fitted disk", data_uri(png_bytes(big)),
                     f"{zoom}× magnified; red: pixels never recorded (saturated in every bracket); green: the rim "
                     f"of the fitted {float(sun.get('diameter_deg', 0.53)):.2f}° disk at the recovered direction.", svg)


def sun_section(f: Found) -> str:
    folder = f.sun
    sun = _read(folder / "sun.json")
    parts, tables = [], []
    rows = [[k, v] for k, v in F.flatten(sun) if k != "method"]
    if "radiance" in sun and "diameter_deg" in sun:
        om = 2 * math.pi * (1 - math.cos(math.radians(float(sun["diameter_deg"]) / 2)))
        rows.append(["irradiance normal to the sun = radiance × disk solid angle",
                     [float(v) * om for v in sun["radiance"]]])
        rows.append(["disk solid angle (sr)", om])
    tables.append(F.table(["sun.json", "value"], rows))
    if sun.get("method"):
        parts.append(f'<p class="note">{esc(sun["method"])}</p>')
    if f.probe is not None and "direction" in sun:
        mask = _read_image(f.never_recorded)[..., 0] > 0.5 if f.never_recorded is not None else None
        z = _sun_zoom(_read_image(f.probe), mask, sun)
        if z:
            parts.append(z)
    ver = folder / "verification.png"
    if ver.is_file():
        rms = sun.get("rms_error")
        parts.append(F.file_picture("verification (the chapter's Fig. 6.18): real sphere, rendered sphere, "
                                    "difference", ver, "" if rms is None else f"RMS error {100 * float(rms):.2f} %"))
    pair = [(n, folder / f"{n}.exr") for n in ("probe_complete", "probe_nosun")]
    ev = None
    for n, p in pair:
        if p.is_file():
            img = _read_image(p)
            if ev is None:
                from iblkit.io.preview import auto_exposure
                ev = auto_exposure(as_rgb(img))
            parts.append(F.hdr_figure(n, img, {"probe_complete": "the probe with the sun put back as a disk",
                                               "probe_nosun": "the probe with the sun removed (filled)"}[n], ev=ev))
    return _section("sun", "Sun: detection, disk model, verification", parts, tables)


# ---------------------------------------------------------------------------
# composite

def _plate(f: Found):
    if f.shoot is None:
        return None
    meta = _read(f.shoot / "shoot.json")
    p = f.shoot / str(meta.get("plate", "plate.exr"))
    return _read_image(p) if p.is_file() else None


def composite_section(f: Found) -> str:
    folder = f.composite
    doc = _read(folder / "composite.json")
    outs = {k: Path(v) for k, v in (doc.get("outputs") or {}).items()}
    get = lambda key, name: outs.get(key) if outs.get(key, Path("-")).is_file() else (  # noqa: E731
        folder / name if (folder / name).is_file() else None)
    parts, tables = [], []
    plate = _plate(f)
    comp = get("composite", "composite.exr")
    from iblkit.io.preview import auto_exposure
    ev = auto_exposure(as_rgb(plate)) if plate is not None else None
    if plate is not None:
        parts.append(F.hdr_figure("plate", plate, "the background photograph (linear)", ev=ev))
    if plate is not None and comp is not None:
        parts.append(F.before_after("composite: before / after", plate, _read_image(comp),
                                    "Drag the slider: the plate (before) and the composite (after).", ev=ev))
    elif comp is not None:
        parts.append(F.hdr_figure("composite", _read_image(comp), ev=ev))
    for key, name, title, cap in [
            ("irradiance", "irradiance.exr", "irradiance on the local scene", "E, plate units"),
            ("albedo", "albedo.exr", "recovered albedo", "albedo = radiance / irradiance (0 EV shows it as is)"),
            ("render_without", "render_without_objects.exr", "render without the objects", ""),
            ("render_with", "render_with_objects.exr", "render with the objects", "")]:
        p = get(key, name)
        if p is not None:
            parts.append(F.hdr_figure(title, _read_image(p), cap, ev={"albedo": 0.0, "irradiance": None}.get(key, ev)))
    oor = get("albedo_out_of_range", "albedo_out_of_range.png")
    alb = get("albedo", "albedo.exr")
    if oor is not None and alb is not None:
        from iblkit.io import tonemap_srgb
        m = _read_image(oor)[..., 0] > 0.5
        disp = overlay_mask(tonemap_srgb(as_rgb(_read_image(alb)), 0.0), m)
        a = doc.get("albedo") or {}
        parts.append(F.picture("albedo out of [0, 1] (magenta)", data_uri(png_bytes(fit_size(disp))),
                               f"{a.get('out_of_range_above_1', '?')} pixels above 1, "
                               f"{a.get('out_of_range_below_0', '?')} below 0"))
    noise = get("relnoise", "composite_relnoise.exr")
    if noise is not None:
        parts.append(F.hdr_figure("noise map", _read_image(noise), "relative standard error of the render "
                                  "difference per pixel (false colour: log10)", view="false"))
    fig = get("figure", "composite_figure.png")
    if fig is not None:
        parts.append(F.file_picture("composite figure", fig))
    tables.append(F.table(["composite.json", "value"],
                          [[k, v] for k, v in F.flatten(doc) if not k.startswith("outputs.")]))
    return _section("composite", "Composite: local scene, albedo, differential render", parts, tables)


# ---------------------------------------------------------------------------
# lights

def lights_section(path: Path) -> str:
    from iblkit.lights import load_latlong, read_lights_json
    from iblkit.probe import direction_to_pixel
    doc = read_lights_json(path)
    arr = doc["arrays"]
    n = len(arr["solid_angles"])
    parts = []
    src = doc.get("source_image")
    if src and Path(src).is_file():
        ll = fit_size(load_latlong(src).radiance.astype(np.float32))
        h, w = ll.shape[:2]
        items = []
        if n:
            xs, ys = direction_to_pixel("latlong", arr["directions"], h, w)
            cone = np.degrees(2 * np.arccos(np.clip(1 - arr["solid_angles"] / (2 * np.pi), -1, 1)))
            for i, (x, y, c) in enumerate(zip(np.atleast_1d(xs), np.atleast_1d(ys), cone)):
                r = max(2.0, c / 2 / 180 * h)  # the cone's half angle in rows (π rad = H rows)
                items.append(f'<circle cx="{x + 0.5:.2f}" cy="{y + 0.5:.2f}" r="{r:.2f}" fill="none" '
                             f'stroke="#ff3030" stroke-width="1"/><text x="{x + 0.5 + r:.1f}" y="{y + 0.5:.1f}" '
                             f'fill="#ffff60" font-size="{max(h / 40, 6):.1f}">{i}</text>')
        from iblkit.io import tonemap_srgb
        parts.append(F.picture(f"{n} lights over the lat-long map", data_uri(png_bytes(tonemap_srgb(ll))),
                               f"{esc(Path(src).name)} in iblkit's lat-long convention; circle = the cone of "
                               f"each light's solid angle (at least 2 px).", F.svg_overlay(w, h, "".join(items))))
    irr = arr["irradiance"]
    total = float(luminance(irr).sum()) if n else 0.0
    rows = []
    for i in range(n):
        d = arr["directions"][i]
        rows.append([i, [round(float(v), 4) for v in d], float(arr["solid_angles"][i]),
                     [float(v) for v in arr["radiance"][i]], [float(v) for v in irr[i]],
                     float(luminance(irr[i]) / total) if total > 0 else 0.0, bool(arr["illum"][i])])
    table = F.table(["#", "direction", "solid angle (sr)", "radiance", "irradiance = power (radiance × Ω)",
                     "share of luminance", "illum"], rows)
    return _section(f"lights-{esc(path.parent.name)}",
                    f"Lights: {esc(doc.get('method'))} ({esc(path.parent.name)}/{esc(path.name)})", parts, [table])


# ---------------------------------------------------------------------------

def _section(sid: str, title: str, parts: list[str], tables: list[str]) -> str:
    return (f'<section id="{esc(sid)}"><h2>{title}</h2><div class="figs">{"".join(parts)}</div>'
            f'{"".join(tables)}</section>')
