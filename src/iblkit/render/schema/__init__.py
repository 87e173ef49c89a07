"""The scene-file schema: validation, defaults and path resolution — the one validator of a scene.

A scene is a TOML or JSON file (or a dict) with the top-level keys ``version``,
``camera``, ``environment``, ``sun``, ``lights``, ``area_lights``,
``ground_plane``, ``objects`` and ``render``, plus the composite's own keys
``plate``, ``camera_points``, ``camera_vanishing``, ``local_scene`` and
``composite`` (see ``docs/scene-format.md``). :func:`validate_scene` turns it
into a normalised dict: every key known (unknown keys are errors with a
did-you-mean), every default filled in, every relative path resolved against
the scene file's folder. Keys starting with ``_`` are comments. Values may be
numpy arrays wherever a file is expected (textures, the environment, meshes)
so that the Python API needs no files.

Versions: a file without ``version`` is version 1, read as it was meant then —
``transform.rotate_deg = [rx, ry, rz]`` as R_Z·R_Y·R_X, and in a composite
scene an inline ``sun`` in the probe's frame. Version 2 (:data:`SCENE_VERSION`)
reads ``rotate_deg`` like every rotation ([yaw, pitch, roll], a yaw, or a 3×3
matrix) and inline suns in the world frame in every command.
"""
from __future__ import annotations

import json
from pathlib import Path

from iblkit.errors import IblkitError
from iblkit.render.schema.camera import camera as _camera, render_options
from iblkit.render.schema.composite import composite_keys
from iblkit.render.schema.keys import (CAMERA_KEYS, COMPOSITE_KEYS, LATLONG_CONVENTIONS, MAPPINGS, MATERIAL_KEYS, METALS,  # noqa: F401
                                       PROBE_FORMATS, SCENE_KEYS)
from iblkit.render.schema.light import environment, lights_file, suns
from iblkit.render.schema.objects import area_light, ground_plane, scene_object
from iblkit.validate import check_keys, err as _err, num

#: the scene format this version of iblkit writes (see the module docstring for what changed)
SCENE_VERSION = 2


def read_scene_file(path) -> dict:
    """Parse a TOML or JSON scene file into a dict."""
    p = Path(path)
    if not p.is_file():
        raise IblkitError("scene file not found", path=p)
    text = p.read_bytes()
    try:
        if p.suffix.lower() == ".toml":
            import tomllib
            return tomllib.loads(text.decode("utf-8"))
        return json.loads(text.decode("utf-8"))
    except Exception as e:  # noqa: BLE001 - any parse error is the user's file
        raise IblkitError(f"cannot parse scene file: {e}", path=p,
                          hint="scene files are JSON (.json) or TOML (.toml)") from None


def validate_scene(raw: dict, base: Path | None = None, src=None) -> dict:
    """Check *raw* against the schema; return the normalised scene dict.

    Keys of the result: ``version``, ``camera`` (None when a composite solves it from
    ``camera_points``/``camera_vanishing``), ``environment`` (with its ``kind``), ``suns``,
    ``area_lights``, ``objects`` (the ground plane last, as a rectangle), ``render`` and
    ``composite`` (the composite's keys; ``ground_plane`` there as a local surface).
    """
    check_keys(raw, SCENE_KEYS, "", src)
    version = scene_version(raw, src)
    out = {"version": version, "composite": composite_keys(raw, base, src)}
    out["camera"] = _scene_camera(raw, out["composite"], src)
    out["area_lights"] = [area_light(a, base, src, f"area_lights[{i}]", version)
                          for i, a in enumerate(_list(raw, "area_lights", src))]
    _light(raw, out, base, src)
    out["objects"] = [scene_object(o, base, src, f"objects[{i}]", version)
                      for i, o in enumerate(_list(raw, "objects", src))]
    if raw.get("ground_plane") is not None:
        obj, surface = ground_plane(raw["ground_plane"], base, src)
        out["objects"].append(obj)
        out["composite"]["ground_plane"] = surface
    else:
        out["composite"]["ground_plane"] = None
    names = [o["name"] for o in out["objects"]]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise _err(f"object names must be unique, repeated: {sorted(dup)}", "objects", src)
    out["render"] = render_options(raw.get("render", {}) or {}, src)
    return out


def scene_version(raw: dict, src) -> int:
    """``version`` (default 1: files written before it existed); newer than this iblkit is refused."""
    v = num(raw.get("version", 1), "version", src, lo=1, integer=True)
    if v > SCENE_VERSION:
        raise _err(f"scene format {v} is newer than this iblkit reads ({SCENE_VERSION})", "version", src,
                   "upgrade iblkit")
    return v


def _scene_camera(raw, comp, src):
    if comp["camera_points"] or comp["camera_vanishing"]:
        # the composite solves the camera from the plate; a camera table may give its size and vfov
        c = raw.get("camera", {}) or {}
        check_keys(c, CAMERA_KEYS, "camera", src)
        for k, lo, hi, integer in (("width", 1, 32768, True), ("height", 1, 32768, True),
                                   ("vfov_deg", 0, 179.9, False)):
            if k in c:
                num(c[k], f"camera.{k}", src, lo=lo, hi=hi, integer=integer, lo_open=not integer)
        return None
    if "camera" in raw:
        return _camera(raw["camera"], src)
    raise _err("missing (a scene needs a camera)", "camera", src,
               "give the camera, or (composites) correspondences in camera_points")


def _light(raw, out, base, src) -> None:
    """``environment``, ``sun`` and ``lights`` → out["environment"], out["suns"] (frames as documented)."""
    out["environment"] = environment(raw.get("environment"), base, src)
    # version 1 composite scenes read an inline sun in the probe's frame (as the composite did then)
    legacy_composite = out["version"] < 2 and any(k in raw for k in COMPOSITE_KEYS)
    out["suns"] = [] if raw.get("sun") is None else suns(raw["sun"], base, src,
                                                        default_frame="probe" if legacy_composite else "world")
    if raw.get("lights") is not None:
        extra, lights_env = lights_file(raw["lights"], base, src, out["area_lights"])
        out["suns"] += extra
        if lights_env is not None:
            if out["environment"] is not None:
                # the residual is the rest of *that* probe: rendering it on top of another environment
                # (or the full map it came from) would count light twice
                raise _err("the lights file gives the environment (its residual_map); a scene 'environment' "
                           "as well would light the scene twice", "environment", src,
                           "remove 'environment', or extract the lights without a residual map")
            out["environment"] = lights_env


def _list(raw, key, src) -> list:
    v = raw.get(key, []) or []
    if not isinstance(v, list):
        raise _err("must be a list", key, src)
    return v
