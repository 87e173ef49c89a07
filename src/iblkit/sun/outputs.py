"""What ``iblkit sun`` writes and how the other stages read it back.

``sun.json``: exact keys ``direction`` (unit vector, probe frame unless
rotated), ``diameter_deg``, ``radiance`` (RGB, the disk's full radiance in
the probe's units), ``alpha`` (RGB multiplier of the unit sun),
``unit_radiance``, ``rms_error`` (verification, RMS relative to the mean per
pixel), ``method``; plus ``solar`` when a solar position was computed.
``sun.rad``: the chapter's Table 6.7 with the solved radiance.
"""
from __future__ import annotations

import math
import os
from dataclasses import replace
from pathlib import Path

import numpy as np

from iblkit.errors import IblkitError
from iblkit.probe.rotation import as_rotation
from iblkit.sun.result import SUN_JSON_KEYS, SunResult


def rotate_sun(result: SunResult, rotation) -> SunResult:
    """The same sun with its direction (and cross-check directions) mapped by ``rotation`` (3×3)."""
    r = as_rotation(rotation)
    rot = (lambda v: None if v is None else r @ np.asarray(v, dtype=np.float64))
    solar = None
    if result.solar is not None:
        solar = dict(result.solar)
        if solar.get("direction") is not None:
            solar["direction"] = [float(x) for x in rot(solar["direction"])]
    prev = result.rotation if result.rotation is not None else np.eye(3)
    return replace(result, direction=rot(result.direction), direction_centroid=rot(result.direction_centroid),
                   direction_footprint=rot(result.direction_footprint),
                   direction_shading=rot(result.direction_shading), solar=solar, rotation=r @ prev,
                   method=result.method + "; direction rotated to the world frame")


def sun_rad_text(result: SunResult) -> str:
    """sun.rad in exactly the form of the chapter's Table 6.7, with the solved radiance."""
    if not result.found or result.direction is None:
        return "# sun.rad\n# " + result.method + "\n"
    r, d = result.radiance, result.direction
    return ("# sun.rad\n"
            f"void light suncolor 0 0 3 {r[0]:.6g} {r[1]:.6g} {r[2]:.6g}\n"
            f"suncolor source sun 0 0 4 {d[0]:.6g} {d[1]:.6g} {d[2]:.6g} {result.diameter_deg:g}\n")


def write_sun_outputs(result: SunResult, out_dir: str | os.PathLike, *, rotation=None,
                      figure: bool = True) -> dict:
    """Write sun.json, sun.rad, sun_report.json, probe_complete.exr, probe_nosun.exr and verification.png.

    sun_report.json holds everything measured (both α, residuals, RMS per
    pixel / on 4×4 means / per channel, the regions considered, notes, the
    truth comparison when known); it is written last.

    Every file is written atomically. The images stay in the probe's and the
    gray sphere's frames; ``rotation`` (any form :func:`iblkit.probe.as_rotation` reads) maps the
    directions of sun.json / sun.rad to a world frame. Returns {name: path}.
    """
    from iblkit.io import atomic_output, write_image, write_json

    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise IblkitError(f"cannot create the output folder: {e.strerror}", path=out) from None
    res = rotate_sun(result, rotation) if rotation is not None else result
    paths = {}

    def dump(name, doc):
        paths[name] = str(write_json(out / name, doc))

    dump("sun.json", res.sun_json())
    report = res.report()
    p = out / "sun.rad"
    with atomic_output(p) as tmp:
        Path(tmp).write_text(sun_rad_text(res))
    paths["sun.rad"] = str(p)
    meta = {"iblkit:mapping": "mirrorball", "iblkit:frame": "probe"}
    if result.probe_complete is not None:
        write_image(out / "probe_complete.exr", result.probe_complete, metadata=meta)
        paths["probe_complete.exr"] = str(out / "probe_complete.exr")
    if result.probe_nosun is not None:
        write_image(out / "probe_nosun.exr", result.probe_nosun, metadata=meta)
        paths["probe_nosun.exr"] = str(out / "probe_nosun.exr")
    if figure and result.rendered is not None and result.d_complete is not None:
        from iblkit.sun.figure import write_verification_figure
        span = write_verification_figure(out / "verification.png", result.d_complete, result.rendered,
                                         result.verify_mask, rms=result.rms_error)
        paths["verification.png"] = str(out / "verification.png")
        report["verification_figure"] = {
            "file": "verification.png", "panels": "(a) real sphere | (b) incomplete probe + recovered sun | "
            "(c) (b − a)/mean(a), blue −, white 0, red + | colour bar", "span": span}
    dump("sun_report.json", report)
    return paths


def load_sun_json(path: str | os.PathLike) -> SunResult:
    """Read a sun.json back as a :class:`SunResult` (no images). Raises IblkitError on a bad file."""
    p = Path(path)
    if p.is_dir():
        p = p / "sun.json"
    from iblkit.io import read_json
    doc = read_json(p, "sun.json", hint="run `iblkit sun ... --out DIR` (again)")
    missing = [k for k in SUN_JSON_KEYS if k not in doc]
    if missing:
        raise IblkitError(f"sun.json lacks {', '.join(missing)}", path=p, hint="re-run `iblkit sun`")
    try:
        radiance = np.asarray(doc["radiance"], dtype=np.float64).reshape(3)
        alpha = np.asarray(doc["alpha"], dtype=np.float64).reshape(3)
        direction = None
        if doc["direction"] is not None:
            direction = np.asarray(doc["direction"], dtype=np.float64).reshape(3)
            direction = direction / np.linalg.norm(direction)
        diameter = float(doc["diameter_deg"])
        unit = float(doc["unit_radiance"])
    except (TypeError, ValueError) as e:
        raise IblkitError(f"sun.json has a malformed value: {e}", path=p, hint="re-run `iblkit sun`") from None
    rms = doc.get("rms_error")
    return SunResult(found=direction is not None and bool(np.any(radiance > 0)), direction=direction,
                     diameter_deg=diameter, radiance=radiance, alpha=alpha, unit_radiance=unit,
                     rms_error=None if rms is None else float(rms), method=str(doc["method"]),
                     solar=doc.get("solar"),
                     rotation=None if doc.get("rotation") is None else np.asarray(doc["rotation"], np.float64))


#: keys of a sun.json the renderer reads (the rest — uncertainties, solar position … — is for people)
SUN_LIGHT_KEYS = ("direction", "diameter_deg", "radiance", "irradiance", "illum", "frame")


def read_sun_light(path: str | os.PathLike) -> dict | None:
    """The one reader of a sun.json as a light: ``{"direction", "diameter_deg", "radiance" | "irradiance",
    "frame", ["illum"]}`` (values as written, checked by the scene schema), or None when the file says
    the sun was not found (``direction`` null: an overcast probe is the whole light).

    ``frame`` is ``"probe"`` (directions in the probe's frame, as :func:`write_sun_outputs` writes
    them) unless the file says ``"frame": "world"`` (written with ``--rotate``).
    """
    from iblkit.io import read_json
    p = Path(path)
    if p.is_dir():
        p = p / "sun.json"
    doc = read_json(p, "sun file", hint="run `iblkit sun ... --out DIR`, or give the sun inline")
    if not isinstance(doc, dict):
        raise IblkitError("a sun.json must hold an object", path=p)
    if "direction" in doc and doc["direction"] is None:
        return None
    frame = doc.get("frame", "probe")
    if frame not in ("probe", "world"):
        raise IblkitError(f"frame: unknown value {frame!r}", path=p, hint="'probe' (default) or 'world'")
    light = {k: doc[k] for k in SUN_LIGHT_KEYS if k in doc}
    light["frame"] = frame
    return light
