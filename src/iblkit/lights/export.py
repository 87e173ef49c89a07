"""Write light sets: lights.json (read by :mod:`iblkit.render`), RADIANCE, Mitsuba 3.

lights.json (``"format": "iblkit-lights/1"``)::

    {"format": "iblkit-lights/1", "method": "median-cut", "source_image": "/abs/probe.exr",
     "lights": [{"type": "disk", "direction": [x, y, z], "solid_angle": Ω,
                 "radiance": [r, g, b], "irradiance": [r, g, b], "illum": false,
                 "label": 1, "pixels": 1234}, …],
     "residual_map": "residual.exr" | null}

* direction: unit vector towards the light, world frame = probe frame (+Y up);
* solid_angle: sr of the light's region; radiance: the region's mean radiance
  (for ``illum`` source lights: the mean radiance above the residual's fill);
* irradiance = radiance × solid_angle = ∫_region L dΩ: what the light adds to
  the irradiance of a surface facing it (the renderer models each light as a
  uniform cone of that solid angle and radiance);
* label: the light's value in the label image; pixels: its pixel count;
* residual_map: the environment still to be rendered with the lights (the map
  with the source regions filled), relative to the folder of lights.json, or
  null when the lights stand for the whole map.

lights.json version 2 (``"format": "iblkit-lights/2"``, ``"frame": "world"``)
adds lights with a position (chapter §6.2.3, written by ``iblkit lights
--sources --scene``)::

    {"type": "area", "vertices": [[x, y, z], …], "radiance": [r, g, b], "illum": true, "name": …}
    {"type": "sphere", "center": [x, y, z], "radius": r, "radiance": [r, g, b], "illum": true}

world-frame metres, radiance in the probes' units; ``illum`` (default true
for these) lights the scene but is invisible to camera rays. Optional
``power_balance`` (per probe: recorded vs light power) is kept for reference.
A version 2 file may also hold ``disk`` lights (as version 1).
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from iblkit.errors import IblkitError
from iblkit.lights._common import Lights

FORMAT = "iblkit-lights/1"
FORMAT_2 = "iblkit-lights/2"


def cone_angle_degrees(solid_angle) -> np.ndarray:
    """Full apex angle (degrees) of the cone of *solid_angle* sr: Ω = 2π(1 − cos(α/2))."""
    om = np.clip(np.asarray(solid_angle, dtype=np.float64), 0.0, 4.0 * np.pi)
    return np.degrees(2.0 * np.arccos(np.clip(1.0 - om / (2.0 * np.pi), -1.0, 1.0)))


def lights_document(lights: Lights, *, source_image: str | None = None, residual_map: str | None = None) -> dict:
    """The lights.json document (a dict) of a light set."""
    rad = lights.radiance
    items = []
    for i in range(len(lights)):
        items.append({
            "type": "disk",
            "direction": [float(v) for v in lights.directions[i]],
            "solid_angle": float(lights.solid_angles[i]),
            "radiance": [float(v) for v in rad[i]],
            "irradiance": [float(v) for v in lights.power[i]],
            "illum": bool(lights.illum[i]),
            "label": int(lights.label_ids[i]),
            "pixels": int(lights.pixels[i]),
        })
    return {"format": FORMAT, "method": lights.method, "source_image": source_image,
            "lights": items, "residual_map": residual_map}


def write_lights_json(path, lights: Lights, *, source_image=None, residual_map=None) -> Path:
    """Write lights.json atomically (see the module docstring for the schema)."""
    from iblkit.io import write_json
    doc = lights_document(lights, source_image=None if source_image is None else os.fspath(source_image),
                          residual_map=None if residual_map is None else os.fspath(residual_map))
    return write_json(path, doc, indent=1)


LIGHTS_KEYS = {"format", "lights", "residual_map", "convention", "method", "source_image", "frame"}
LIGHT_KEYS = {"type", "direction", "solid_angle", "radiance", "irradiance", "illum", "name", "label", "pixels"}
AREA_LIGHT_KEYS = {"type", "vertices", "center", "radius", "radiance", "illum", "name", "power_balance"}


def write_positional_lights_json(path, lights: list[dict], **extra) -> Path:
    """Write lights.json version 2 (see the module docstring) from scene-schema area lights
    (``shape`` ``polygon`` with ``polygon``, or ``sphere`` with ``center``/``radius``)."""
    from iblkit.io import write_json
    items = []
    for a in lights:
        it = {"type": "area" if a["shape"] == "polygon" else "sphere", "name": a.get("name")}
        if a["shape"] == "polygon":
            it["vertices"] = [[float(x) for x in v] for v in a["polygon"]]
        else:
            it["center"], it["radius"] = [float(x) for x in a["center"]], float(a["radius"])
        it["radiance"] = [float(x) for x in a["radiance"]]
        it["illum"] = bool(a.get("illum", True))
        if "power_balance" in a:
            it["power_balance"] = a["power_balance"]
        items.append(it)
    return write_json(path, {"format": FORMAT_2, "frame": "world", "lights": items, "residual_map": None, **extra},
                      indent=1)


def _area_light(L, w, path) -> dict:
    """One version-2 positional light → a scene-schema area light (polygon or sphere)."""
    from iblkit.validate import boolean, check_keys, err, num, vec
    check_keys(L, AREA_LIGHT_KEYS, w, path)
    out = {"name": str(L.get("name") or w.replace("[", "_").rstrip("]")),
           "radiance": vec(L.get("radiance"), 3, f"{w}.radiance", path, positive=True) if "radiance" in L else None,
           "illum": boolean(L.get("illum", True), f"{w}.illum", path), "transform": None}
    if out["radiance"] is None:
        raise err("missing", f"{w}.radiance", path)
    if L["type"] == "area":
        P = np.asarray(L.get("vertices", []), dtype=np.float64)
        if P.ndim != 2 or P.shape[1:] != (3,) or len(P) < 3 or not np.isfinite(P).all():
            raise err("must be a list of ≥ 3 finite [x, y, z] points (world frame, metres)", f"{w}.vertices", path)
        out.update(shape="polygon", polygon=P.tolist())
    else:
        if "center" not in L:
            raise err("missing", f"{w}.center", path)
        out.update(shape="sphere", center=vec(L["center"], 3, f"{w}.center", path),
                   radius=num(L.get("radius"), f"{w}.radius", path, lo=0, lo_open=True))
    return out


def read_lights_json(path) -> dict:
    """The one reader of a lights.json (a path, or the document as a dict for the API).

    Checks every key strictly (version 1 or 2) and returns the document with numpy arrays under
    ``"arrays"`` (directions (N, 3) unit, solid_angles (N,) sr, radiance (N, 3),
    irradiance (N, 3) = radiance · Ω, illum (N,)) for the disk lights, ``area_lights`` (version 2's
    positional lights as scene-schema area lights: ``shape`` polygon or sphere), ``residual_map`` resolved
    against the file's folder and ``frame`` (``"probe"`` unless the file says
    ``"world"``: extracted lights are directions of the probe they came from).
    """
    from iblkit.io import read_json
    from iblkit.validate import boolean, check_keys, choice, err, num, unit_vec, vec
    if isinstance(path, dict):
        doc, path, base = path, None, None
    else:
        path = Path(path)
        doc, base = read_json(path, "lights file"), path.parent
    if not isinstance(doc, dict) or doc.get("format", FORMAT) not in (FORMAT, FORMAT_2):
        raise IblkitError(f'not an iblkit lights file (expected "format": "{FORMAT}" or "{FORMAT_2}")', path=path)
    v2 = doc.get("format") == FORMAT_2
    check_keys(doc, LIGHTS_KEYS, "", path)
    ls = doc.get("lights", [])
    if not isinstance(ls, list):
        raise err("must be a list of lights", "lights", path)
    dirs, omegas, rads, illum, areas = [], [], [], [], []
    for i, L in enumerate(ls):
        w = f"lights[{i}]"
        if not isinstance(L, dict):
            raise err("must be a table", w, path)
        kind = choice(L.get("type", "disk"), ("disk", "area", "sphere") if v2 else ("disk",), f"{w}.type", path)
        if kind != "disk":
            areas.append(_area_light(L, w, path))
            continue
        check_keys(L, LIGHT_KEYS, w, path)
        if "solid_angle" not in L:
            raise err("missing (sr of the light's region)", f"{w}.solid_angle", path)
        # a region may be larger than a hemisphere (one light for a whole map: 4π); a cone of
        # half-angle α covers Ω = 2π(1 − cos α) up to the full sphere (α = π), so any Ω ≤ 4π is a cone
        om = min(num(L["solid_angle"], f"{w}.solid_angle", path, lo=0, hi=4 * np.pi * (1 + 1e-9), lo_open=True),
                 4 * np.pi)
        if "direction" not in L:
            raise err("missing", f"{w}.direction", path)
        dirs.append(unit_vec(L["direction"], f"{w}.direction", path))
        if "radiance" in L:
            rads.append(vec(L["radiance"], 3, f"{w}.radiance", path, positive=True))
        elif "irradiance" in L:
            rads.append([x / om for x in vec(L["irradiance"], 3, f"{w}.irradiance", path, positive=True)])
        else:
            raise err("missing (radiance or irradiance)", f"{w}.radiance", path)
        omegas.append(om)
        illum.append(boolean(L.get("illum", False), f"{w}.illum", path))
    rad = np.array(rads, dtype=np.float64).reshape(-1, 3)
    om = np.array(omegas, dtype=np.float64)
    doc = dict(doc)
    doc["arrays"] = {"directions": np.array(dirs, dtype=np.float64).reshape(-1, 3), "solid_angles": om,
                     "radiance": rad, "irradiance": rad * om[:, None], "illum": np.array(illum, dtype=bool)}
    doc["area_lights"] = areas
    doc["frame"] = choice(doc.get("frame", "probe"), ("probe", "world"), "frame", path)
    if areas and doc["frame"] != "world":
        raise err('lights with a position are in the world frame: the file must say "frame": "world"', "frame", path)
    if doc.get("residual_map"):
        rm = Path(doc["residual_map"])
        doc["residual_map"] = str((base / rm).resolve() if base is not None and not rm.is_absolute() else rm)
    return doc


def radiance_text(lights: Lights, *, source_image: str | None = None, residual_map: str | None = None) -> str:
    """RADIANCE scene description of the lights.

    Distant lights are ``light`` materials on ``source`` primitives; area
    lights of concentrated sources are ``illum`` (light for illumination
    computations, invisible when seen directly, as in Fiat Lux). A ``source``
    takes the direction and the full angle of a cone of the light's solid
    angle; the material its radiance (probe units: W/sr/m² if calibrated).
    """
    rad = lights.radiance
    ang = cone_angle_degrees(lights.solid_angles)
    lines = [f"# iblkit lights ({lights.method}): {len(lights)} distant lights"
             + (f" from {source_image}" if source_image else ""),
             "# frame: iblkit world = probe frame (right-handed, +Y up); radiance in the probe's units",
             "# light+source: distant light; illum+source: area light of a concentrated source"]
    if residual_map:
        lines.append(f"# the rest of the environment: {residual_map} (lat-long, iblkit convention)")
    for i in range(len(lights)):
        lab = int(lights.label_ids[i])
        r, g, b = (float(v) for v in rad[i])
        x, y, z = (float(v) for v in lights.directions[i])
        if lights.illum[i]:
            mat, geo = f"iblkit_illum_{lab}", f"iblkit_area_{lab}"
            lines += ["", f"void illum {mat}", "0", "0", f"3 {r:.9g} {g:.9g} {b:.9g}"]
        else:
            mat, geo = f"iblkit_light_{lab}", f"iblkit_distant_{lab}"
            lines += ["", f"void light {mat}", "0", "0", f"3 {r:.9g} {g:.9g} {b:.9g}"]
        lines += ["", f"{mat} source {geo}", "0", "0", f"4 {x:.9g} {y:.9g} {z:.9g} {float(ang[i]):.9g}"]
    return "\n".join(lines) + "\n"


def mitsuba_text(lights: Lights, *, residual_map: str | None = None) -> str:
    """Mitsuba 3 scene fragment: one ``directional`` emitter per light (irradiance = ∫ L dΩ of its region,
    propagating along −direction), plus an ``envmap`` of the residual map when there is one.

    The envmap is rotated 180° about +Y: Mitsuba's lat-long puts −Z at the
    image's left edge, iblkit's at its centre.
    """
    lines = ['<scene version="3.0.0">',
             f"    <!-- iblkit lights ({lights.method}): {len(lights)} lights; frame +Y up -->"]
    for i in range(len(lights)):
        x, y, z = (-float(v) for v in lights.directions[i])
        r, g, b = (float(v) for v in lights.power[i])
        kind = "source" if lights.illum[i] else "light"
        lines += [f'    <emitter type="directional" id="iblkit_{kind}_{int(lights.label_ids[i])}">',
                  f'        <vector name="direction" x="{x:.9g}" y="{y:.9g}" z="{z:.9g}"/>',
                  f'        <rgb name="irradiance" value="{r:.9g}, {g:.9g}, {b:.9g}"/>',
                  "    </emitter>"]
    if residual_map:
        lines += ['    <emitter type="envmap" id="iblkit_residual">',
                  f'        <string name="filename" value="{residual_map}"/>',
                  '        <transform name="to_world">',
                  '            <rotate y="1" angle="180"/>',
                  "        </transform>",
                  "    </emitter>"]
    lines.append("</scene>")
    return "\n".join(lines) + "\n"


def _latlong_metadata() -> dict:
    # iblkit's lat-long tags (no OpenEXR envmap: that would mean ImfEnvmap's convention, 180° off).
    from iblkit.probe import envmap_metadata
    return envmap_metadata("latlong", "iblkit")


def _write_text(path, text: str) -> Path:
    from iblkit.io import atomic_output
    path = Path(path)
    with atomic_output(path) as tmp:
        tmp.write_text(text)
    return path


def write_radiance(path, lights: Lights, **kw) -> Path:
    """Write :func:`radiance_text` atomically."""
    return _write_text(path, radiance_text(lights, **kw))


def write_mitsuba(path, lights: Lights, **kw) -> Path:
    """Write :func:`mitsuba_text` atomically."""
    return _write_text(path, mitsuba_text(lights, **kw))


def write_labels(path, labels: np.ndarray) -> Path:
    """Write a label image: float32 single-channel EXR (exact integers up to 2²⁴)."""
    from iblkit.io import write_image
    lab = np.asarray(labels)
    if lab.max(initial=0) >= 2 ** 24:
        raise IblkitError("too many labels for a float32 label image", path=path)
    return write_image(path, lab.astype(np.float32), metadata=_latlong_metadata())


def label_preview(labels: np.ndarray) -> np.ndarray:
    """An sRGB-ready (H, W, 3) picture of the regions: each region a distinct colour
    (golden-ratio hues, deterministic), borders dark."""
    lab = np.asarray(labels)
    n = int(lab.max(initial=0))
    k = np.arange(n + 1)
    hue = (k * 0.6180339887) % 1.0
    rgb = np.stack([0.5 + 0.5 * np.cos(2 * np.pi * (hue + o)) for o in (0.0, 1 / 3, 2 / 3)], axis=1)
    rgb = 0.15 + 0.8 * rgb
    rgb[0] = 0.0
    img = rgb[lab]
    edge = np.zeros(lab.shape, bool)
    edge[:, 1:] |= lab[:, 1:] != lab[:, :-1]
    edge[1:, :] |= lab[1:, :] != lab[:-1, :]
    img[edge] *= 0.3
    return img


def export_lights(out_dir, lights: Lights, *, source_image=None, residual: np.ndarray | None = None,
                  residual_in_json: bool = True) -> dict:
    """Write every output of a light set into *out_dir*; returns {name: path}.

    lights.json, lights.rad (RADIANCE), lights_mitsuba.xml, labels.exr (label
    image), labels_preview.png and, with *residual*, residual.exr
    (lat-long, iblkit convention); ``residual_in_json=False`` writes the
    residual but leaves ``residual_map`` null (its light is in the lights).
    """
    from iblkit.io import write_image, write_preview
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = {}
    res_name = None
    if residual is not None:
        files["residual"] = write_image(out / "residual.exr", np.asarray(residual, dtype=np.float32),
                                        metadata=_latlong_metadata())
        if residual_in_json:
            res_name = "residual.exr"
    src = None if source_image is None else str(Path(source_image).resolve())
    files["labels"] = write_labels(out / "labels.exr", lights.labels)
    # The preview's colours are linear; write_preview encodes them as sRGB at 0 EV.
    files["labels_preview"] = write_preview(out / "labels_preview.png", label_preview(lights.labels), exposure=0.0)
    files["radiance_scene"] = write_radiance(out / "lights.rad", lights, source_image=src, residual_map=res_name)
    files["mitsuba"] = write_mitsuba(out / "lights_mitsuba.xml", lights, residual_map=res_name)
    files["json"] = write_lights_json(out / "lights.json", lights, source_image=src, residual_map=res_name)
    return {k: str(v) for k, v in files.items()}
