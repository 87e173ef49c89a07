"""Scene schema: the light — an environment of one of three kinds, suns, extracted lights.

Frames are stated once (``docs/scene-format.md``): inline suns are in the world
frame; a ``sun.json`` or a ``lights.json`` is in the probe's frame (it turns
with ``environment.rotation_deg``) unless it says ``"frame": "world"``;
positional light (probe positions, the ILF plane, area lights) is always in
the world frame.
"""
from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from iblkit.errors import IblkitError
from iblkit.render.schema.keys import (ENV_KIND_KEYS, ILF_OUTSIDE, LATLONG_CONVENTIONS, MAPPINGS, PROBE_BLENDS,
                                       PROBE_FORMATS, PROBE_KEYS, SUN_KEYS)
from iblkit.render.schema.objects import rotation
from iblkit.validate import boolean, check_keys, choice, err as _err, num, resolve, unit_vec, vec


def environment_kind(e: dict) -> str:
    """``map`` (a file or a constant), ``ilf`` (an incident light field) or ``probes`` (on a proxy)."""
    kinds = [k for k in ("ilf", "probes") if k in e]
    if len(kinds) > 1:
        raise ValueError("both")
    return kinds[0] if kinds else "map"


def environment(e, base, src):
    """``environment`` → a normalised dict with ``kind`` (see :func:`environment_kind`)."""
    if e is None:
        return None
    check_keys(e, set().union(*ENV_KIND_KEYS.values()), "environment", src)
    try:
        kind = environment_kind(e)
    except ValueError:
        raise _err("give one kind of environment: 'ilf' or 'probes' (or a map 'file')", "environment", src) from None
    check_keys(e, ENV_KIND_KEYS[kind], "environment", src)
    return {"map": _distant_map, "ilf": _ilf, "probes": _probes}[kind](e, base, src)


def _distant_map(e, base, src, where="environment") -> dict:
    out = {"kind": "map", "strength": num(e.get("strength", 1.0), f"{where}.strength", src, lo=0),
           "rotation": rotation(e.get("rotation_deg", 0.0), f"{where}.rotation_deg", src)}
    if "constant" in e:
        if "file" in e:
            raise _err("give either 'file' or 'constant', not both", where, src)
        out["constant"] = vec(e["constant"], 3, f"{where}.constant", src, positive=True)
        return out
    if "file" not in e:
        raise _err("missing (an environment image, or 'constant')", f"{where}.file", src)
    out["file"] = resolve(e["file"], base, f"{where}.file", src)
    out["mapping"] = choice(e.get("mapping", "auto"), MAPPINGS + ("auto",), f"{where}.mapping", src)
    conv = e.get("convention")
    if conv is not None:
        if out["mapping"] == "auto":
            raise _err("needs a 'mapping' (a probe format such as latlong)", f"{where}.convention", src)
        if out["mapping"] not in PROBE_FORMATS:
            raise _err(f"'{out['mapping']}' is already a lat-long convention; 'convention' is for formats "
                       f"({', '.join(PROBE_FORMATS)})", f"{where}.convention", src)
        from iblkit import probe
        try:
            probe.resolve(out["mapping"], conv)
        except IblkitError as e_:
            raise _err(e_.message, f"{where}.convention", src, e_.hint) from None
    out["convention"] = conv
    if "resolution" in e:
        out["resolution"] = num(e["resolution"], f"{where}.resolution", src, lo=4, hi=16384, integer=True)
    return out


def _ilf(e, base, src) -> dict:
    """An incident light field (chapter §6.2.4): the manifest, and what rays outside the grid see."""
    out = {"kind": "ilf", "ilf": resolve(e["ilf"], base, "environment.ilf", src, what="ILF manifest"),
           "outside": choice(e.get("outside", "clamp"), ILF_OUTSIDE, "environment.outside", src),
           "strength": num(e.get("strength", 1.0), "environment.strength", src, lo=0),
           "dome_radius": None, "proxy": None, "map": None}
    if "dome_radius" in e and "proxy" in e:
        raise _err("give a dome radius or a proxy mesh, not both", "environment", src)
    if "dome_radius" in e:
        out["dome_radius"] = num(e["dome_radius"], "environment.dome_radius", src, lo=0, lo_open=True)
    if "proxy" in e:
        out["proxy"] = resolve(e["proxy"], base, "environment.proxy", src, what="proxy mesh")
        if Path(out["proxy"]).suffix.lower() not in (".obj", ".ply"):
            raise _err("must be an .obj or .ply mesh", "environment.proxy", src)
    if out["outside"] == "environment":
        if "file" not in e:
            raise _err("outside = 'environment' needs a distant map 'file' to fade in", "environment.file", src)
        out["map"] = _distant_map({k: e[k] for k in ("file", "mapping", "convention", "rotation_deg") if k in e},
                                  base, src)
    elif "file" in e:
        raise _err("a distant map 'file' is used only with outside = 'environment'", "environment.file", src)
    return out


def _probes(e, base, src) -> dict:
    """Light probes with positions, projected onto a proxy model of the room (chapter §6.2.3)."""
    spec, pbase, psrc = e["probes"], base, src
    where = "environment.probes"
    if isinstance(spec, (str, os.PathLike)):
        from iblkit.io import read_json
        psrc = resolve(spec, base, where, src, what="probe list")
        doc = read_json(psrc, "probe list")
        pbase, where = Path(psrc).parent, "probes"
        check_keys(doc, {"probes", "frame"}, "", psrc)
        choice(doc.get("frame", "world"), ("world",), "frame", psrc)
        spec = doc.get("probes")
    if not isinstance(spec, list) or not spec:
        raise _err("must be a non-empty list of probes", where, psrc)
    probes = [light_probe(p, pbase, psrc, f"{where}[{i}]") for i, p in enumerate(spec)]
    out = {"kind": "probes", "probes": probes, "proxy": None,
           "blend": choice(e.get("blend", "weighted"), PROBE_BLENDS, "environment.blend", src),
           "strength": num(e.get("strength", 1.0), "environment.strength", src, lo=0)}
    if "proxy" not in e:
        raise _err("missing (a mesh of the room the probes are projected onto)", "environment.proxy", src)
    out["proxy"] = resolve(e["proxy"], base, "environment.proxy", src, what="proxy mesh")
    if Path(out["proxy"]).suffix.lower() not in (".obj", ".ply"):
        raise _err("must be an .obj or .ply mesh", "environment.proxy", src)
    return out


def light_probe(p, base, src, where) -> dict:
    """One probe with a position (world frame, metres) and its own radiometric scale."""
    check_keys(p, PROBE_KEYS, where, src)
    for k in ("file", "position"):
        if k not in p:
            raise _err("missing", f"{where}.{k}", src)
    out = {"name": p.get("name", Path(str(p["file"])).stem),
           "file": resolve(p["file"], base, f"{where}.file", src, what="probe image"),
           "mapping": choice(p.get("mapping", "mirrorball"), MAPPINGS, f"{where}.mapping", src),
           "convention": p.get("convention"),
           "position": vec(p["position"], 3, f"{where}.position", src),
           "rotation": rotation(p.get("rotation_deg", 0.0), f"{where}.rotation_deg", src),
           "ball_radius_m": None, "mirror_reflectivity": vec(p.get("mirror_reflectivity", 1.0), 3,
                                                            f"{where}.mirror_reflectivity", src, positive=True),
           "scale": vec(p.get("scale", 1.0), 3, f"{where}.scale", src, positive=True)}
    if "ball_radius_m" in p:
        out["ball_radius_m"] = num(p["ball_radius_m"], f"{where}.ball_radius_m", src, lo=0, lo_open=True)
    if min(out["mirror_reflectivity"]) <= 0 or max(out["mirror_reflectivity"]) > 1:
        raise _err("must be in (0, 1]", f"{where}.mirror_reflectivity", src)
    return out


def sun(s, base, src, where, *, default_frame: str = "world") -> dict | None:
    """An inline sun table (world frame by default) or a sun.json path (probe frame unless it says world).

    Returns the renderer's disk light {direction, one_minus_cos, radiance, illum, frame}, or None when
    a sun.json says no sun was found.
    """
    if isinstance(s, (str, os.PathLike)):
        from iblkit.sun import read_sun_light
        p = resolve(s, base, where, src, what="sun file")
        d = read_sun_light(p)
        if d is None:
            return None
        return sun(d, base, p, "sun", default_frame="probe")
    check_keys(s, SUN_KEYS, where, src)
    if "file" in s:
        got = sun(s["file"], base, src, f"{where}.file")
        if got is not None and "illum" in s:
            got["illum"] = boolean(s["illum"], f"{where}.illum", src)
        return got
    for k in ("direction", "diameter_deg"):
        if k not in s:
            raise _err("missing", f"{where}.{k}", src)
    d = unit_vec(s["direction"], f"{where}.direction", src)
    diam = num(s["diameter_deg"], f"{where}.diameter_deg", src, lo=0, hi=180, lo_open=True)
    omc = 2.0 * math.sin(math.radians(diam / 4)) ** 2          # 1 − cos(diam/2), without cancellation
    omega = 2 * math.pi * omc
    if "radiance" in s:
        L = vec(s["radiance"], 3, f"{where}.radiance", src, positive=True)
    elif "irradiance" in s:
        L = [x / omega for x in vec(s["irradiance"], 3, f"{where}.irradiance", src, positive=True)]
    else:
        raise _err("missing (radiance or irradiance)", f"{where}.radiance", src)
    return {"direction": d, "one_minus_cos": omc, "radiance": L,
            "illum": boolean(s.get("illum", False), f"{where}.illum", src),
            "frame": choice(s.get("frame", default_frame), ("world", "probe"), f"{where}.frame", src)}


def suns(value, base, src, *, default_frame: str = "world") -> list[dict]:
    """``sun``: one sun (a table or a sun.json path) or a list of them."""
    items = value if isinstance(value, list) else [value]
    out = []
    for i, s in enumerate(items):
        got = sun(s, base, src, "sun" if not isinstance(value, list) else f"sun[{i}]", default_frame=default_frame)
        if got is not None:
            out.append(got)
    return out


def lights_file(spec, base, src, area_lights: list | None = None):
    """A lights.json of the light-extraction stage: its disks → suns, its residual_map → the environment,
    its positional lights (version 2) → appended to *area_lights*."""
    from iblkit.lights import read_lights_json
    p = src if isinstance(spec, dict) else resolve(spec, base, "lights", src, what="lights file")
    doc = read_lights_json(spec if isinstance(spec, dict) else p)
    A = doc["arrays"]
    if area_lights is not None:
        area_lights += doc.get("area_lights", [])
    elif doc.get("area_lights"):
        raise _err("this lights file has lights with a position; read it as a scene's 'lights'", "lights", p)
    out = [{"direction": A["directions"][i].tolist(), "one_minus_cos": float(A["solid_angles"][i]) / (2 * math.pi),
            "radiance": A["radiance"][i].tolist(), "illum": bool(A["illum"][i]), "frame": doc["frame"]}
           for i in range(len(A["solid_angles"]))]
    env = None
    if doc.get("residual_map"):
        rm = doc["residual_map"]
        if isinstance(spec, dict) and base is not None and not Path(rm).is_absolute():
            rm = str(Path(base) / rm)
        env = {"kind": "map", "file": resolve(rm, None, "lights.residual_map", p), "mapping": "latlong",
               "convention": choice(doc.get("convention", "iblkit"), LATLONG_CONVENTIONS, "lights.convention", p),
               "strength": 1.0, "rotation": np.eye(3).tolist()}
    return out, env
