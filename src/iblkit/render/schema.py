"""The scene-file schema: validation, defaults and path resolution.

A scene is a TOML or JSON file (or a dict) with the top-level keys
``camera``, ``environment``, ``sun``, ``lights``, ``area_lights``,
``ground_plane``, ``objects`` and ``render`` (see ``docs/scene-format.md``).
:func:`validate_scene` turns it into a normalised dict: every key known (unknown
keys are errors with a did-you-mean), every default filled in, every relative
path resolved against the scene file's folder. Keys starting with ``_`` are
comments and ignored. Values may be numpy arrays wherever a file is expected
(textures, the environment, meshes) so that the Python API needs no files.
"""
from __future__ import annotations

import difflib
import json
import math
import os
from pathlib import Path

import numpy as np

from iblkit.errors import IblkitError

LATLONG_CONVENTIONS = ("iblkit", "blender", "mitsuba", "openexr")
PROBE_FORMATS = ("latlong", "mirrorball", "angular", "cross", "cube", "octahedral")
#: ``environment.mapping`` values: a lat-long convention by name, ``pbrt`` (pbrt-v4's
#: equal-area octahedral map) or a probe format (then ``convention`` picks its frame).
MAPPINGS = LATLONG_CONVENTIONS + ("pbrt",) + PROBE_FORMATS

#: Mitsuba 3's tabulated conductors (its ``conductor.material`` values, each checked to load).
MITSUBA_CONDUCTORS = ("a-C", "Ag", "Al", "AlAs", "AlAs_palik", "AlSb", "AlSb_palik", "Au", "Be", "Be_palik", "Cr",
                      "CsI", "CsI_palik", "Cu", "Cu_palik", "Cu2O", "Cu2O_palik", "CuO", "CuO_palik", "d-C",
                      "d-C_palik", "Hg", "Hg_palik", "HgTe", "HgTe_palik", "Ir", "Ir_palik", "K", "K_palik", "Li",
                      "Li_palik", "MgO", "MgO_palik", "Mo", "Mo_palik", "Na_palik", "Nb", "Nb_palik", "Ni_palik",
                      "Rh", "Rh_palik", "Se", "Se_palik", "SiC", "SiC_palik", "SnTe", "SnTe_palik", "Ta",
                      "Ta_palik", "Te", "Te_palik", "ThF4", "ThF4_palik", "TiC", "TiC_palik", "TiN", "TiN_palik",
                      "TiO2", "TiO2_palik", "VC", "VC_palik", "V_palik", "VN", "VN_palik", "W")
#: ``conductor.metal``: plain names → Mitsuba's symbols, and every symbol as itself. (Mitsuba has
#: no iron, titanium or platinum data: those names are not offered rather than failing late.)
METALS = {"gold": "Au", "silver": "Ag", "copper": "Cu", "aluminium": "Al", "aluminum": "Al",
          "chrome": "Cr", "chromium": "Cr", "nickel": "Ni_palik", "tungsten": "W", "mercury": "Hg",
          "iridium": "Ir", "molybdenum": "Mo", "rhodium": "Rh", "tantalum": "Ta", "beryllium": "Be",
          "vanadium": "V_palik", "niobium": "Nb", "lithium": "Li", "potassium": "K", "sodium": "Na_palik",
          **{m: m for m in MITSUBA_CONDUCTORS}}

_TEXTURE_KEYS = {"texture", "texture_encoding", "texture_filter", "texture_wrap"}
MATERIAL_KEYS = {
    "diffuse": {"reflectance"} | _TEXTURE_KEYS,
    "mirror": {"reflectivity"},
    "glass": {"ior", "ext_ior"},
    "plastic": {"reflectance", "ior", "ext_ior", "roughness", "specular"} | _TEXTURE_KEYS,
    "conductor": {"reflectivity", "metal", "roughness"},
    "dielectric": {"ior", "ext_ior", "roughness"},
    "stone": {"ior", "ext_ior", "roughness", "absorption", "color", "distance"},
    "emissive": {"radiance", "strength", "sample_as_light"} | _TEXTURE_KEYS,
}
SCENE_KEYS = {"camera", "environment", "sun", "lights", "area_lights", "ground_plane", "objects", "render"}
CAMERA_KEYS = {"position", "look_at", "up", "vfov_deg", "width", "height", "pixel_filter", "projection",
               "ortho_height", "intrinsics", "world_to_camera", "camera_to_world"}
ENV_KEYS = {"file", "mapping", "convention", "strength", "rotation_deg", "constant", "resolution"}
SUN_KEYS = {"direction", "diameter_deg", "radiance", "irradiance", "illum", "file", "frame"}
AREA_KEYS = {"name", "shape", "center", "normal", "size", "radius", "radiance", "strength", "illum",
             "up", "two_sided", "transform", "mesh", "vertices"}
GROUND_KEYS = {"point", "normal", "size", "material", "name", "visible_to_camera", "casts_shadows"}
OBJECT_KEYS = {"name", "mesh", "sphere", "rectangle", "polygon", "transform", "material",
               "visible_to_camera", "casts_shadows", "flip_normals"}
RENDER_KEYS = {"spp", "max_depth", "seed", "time_budget", "rr_depth", "pass_spp", "env_sampling"}
TRANSFORM_KEYS = {"matrix", "translate", "rotate_deg", "scale"}
PIXEL_FILTERS = ("box", "gaussian", "tent")


def _err(msg: str, key: str, src=None, hint: str | None = None) -> IblkitError:
    """An error naming the scene file (if any) and the key."""
    return IblkitError(f"{key}: {msg}" if key else msg, path=src, hint=hint)


def check_keys(d: dict, allowed: set, where: str, src) -> None:
    """Unknown keys → an error naming the closest known key."""
    if not isinstance(d, dict):
        raise _err(f"must be a table/object, got {type(d).__name__}", where, src)
    for k in d:
        if isinstance(k, str) and k.startswith("_"):
            continue
        if k not in allowed:
            close = difflib.get_close_matches(str(k), sorted(allowed), n=1, cutoff=0.5)
            hint = f"did you mean '{close[0]}'?" if close else f"known keys: {', '.join(sorted(allowed))}"
            raise _err(f"unknown key '{k}'", f"{where}.{k}" if where else k, src, hint)


def vec(v, n: int, where: str, src, *, positive: bool = False, finite: bool = True) -> list[float]:
    """A length-n number list (a scalar is broadcast for colours)."""
    try:
        a = np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError):
        raise _err(f"must be {n} numbers, got {v!r}", where, src) from None
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,):
        raise _err(f"must be {n} numbers, got {list(np.ravel(a))}", where, src)
    if finite and not np.all(np.isfinite(a)):
        raise _err("must be finite", where, src)
    if positive and np.any(a < 0):
        raise _err("must be ≥ 0", where, src)
    return [float(x) for x in a]


def num(v, where: str, src, *, lo=None, hi=None, integer=False, lo_open=False):
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise _err(f"must be a number, got {v!r}", where, src)
    if integer and float(v) != int(v):
        raise _err(f"must be an integer, got {v!r}", where, src)
    x = int(v) if integer else float(v)
    if not math.isfinite(float(x)):
        raise _err("must be finite", where, src)
    if lo is not None and (x <= lo if lo_open else x < lo):
        raise _err(f"must be {'>' if lo_open else '≥'} {lo}, got {x}", where, src)
    if hi is not None and x > hi:
        raise _err(f"must be ≤ {hi}, got {x}", where, src)
    return x


def boolean(v, where, src) -> bool:
    if not isinstance(v, (bool, np.bool_)):
        raise _err(f"must be true or false, got {v!r}", where, src)
    return bool(v)


def choice(v, options, where, src) -> str:
    if not isinstance(v, str) or v not in options:
        close = difflib.get_close_matches(str(v), options, n=1, cutoff=0.4)
        hint = f"did you mean '{close[0]}'?" if close else f"one of: {', '.join(options)}"
        raise _err(f"unknown value {v!r}", where, src, hint)
    return v


def resolve(p, base: Path | None, where: str, src, *, must_exist=True):
    """A file path relative to the scene folder, or an array passed through."""
    if isinstance(p, np.ndarray) or (isinstance(p, dict)):
        return p
    if not isinstance(p, (str, os.PathLike)):
        raise _err(f"must be a file path, got {type(p).__name__}", where, src)
    q = Path(p).expanduser()
    if not q.is_absolute() and base is not None:
        q = base / q
    if must_exist and not q.is_file():
        raise _err(f"file not found: {q}", where, src, "paths are relative to the scene file's folder")
    return str(q)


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


# ---------------------------------------------------------------------------------------------
def validate_scene(raw: dict, base: Path | None = None, src=None) -> dict:
    """Check *raw* against the schema; return the normalised scene dict."""
    check_keys(raw, SCENE_KEYS, "", src)
    if "camera" not in raw:
        raise _err("missing (a scene needs a camera)", "camera", src)
    out = {"camera": _camera(raw["camera"], src)}
    out["environment"] = _environment(raw.get("environment"), base, src)
    suns = []
    if raw.get("sun") is not None:
        suns.append(_sun(raw["sun"], base, src, "sun"))
    lights_env = None
    if raw.get("lights") is not None:
        extra, lights_env = _lights_file(raw["lights"], base, src)
        suns += extra
    out["suns"] = suns
    if lights_env is not None:
        if out["environment"] is not None:
            # the residual is the rest of *that* probe: rendering it on top of another environment
            # (or the full map it came from) would count light twice
            raise _err("the lights file gives the environment (its residual_map); a scene 'environment' "
                       "as well would light the scene twice", "environment", src,
                       "remove 'environment', or extract the lights without a residual map")
        out["environment"] = lights_env
    al = raw.get("area_lights", [])
    if not isinstance(al, list):
        raise _err("must be a list", "area_lights", src)
    out["area_lights"] = [_area_light(a, base, src, f"area_lights[{i}]") for i, a in enumerate(al)]
    objs = raw.get("objects", [])
    if not isinstance(objs, list):
        raise _err("must be a list", "objects", src)
    out["objects"] = [_object(o, base, src, f"objects[{i}]") for i, o in enumerate(objs)]
    if raw.get("ground_plane") is not None:
        out["objects"].append(_ground(raw["ground_plane"], base, src))
    names = [o["name"] for o in out["objects"]]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise _err(f"object names must be unique, repeated: {sorted(dup)}", "objects", src)
    out["render"] = _render(raw.get("render", {}), src)
    return out


def _camera(c, src) -> dict:
    check_keys(c, CAMERA_KEYS, "camera", src)
    out = {}
    for k in ("width", "height"):
        if k not in c:
            raise _err("missing", f"camera.{k}", src)
        out[k] = num(c[k], f"camera.{k}", src, lo=1, hi=32768, integer=True)
    out["pixel_filter"] = choice(c.get("pixel_filter", "box"), PIXEL_FILTERS, "camera.pixel_filter", src)
    out["projection"] = choice(c.get("projection", "perspective"), ("perspective", "orthographic"),
                               "camera.projection", src)
    if "intrinsics" in c or "world_to_camera" in c or "camera_to_world" in c:
        return _camera_opencv(c, out, src)
    for k in ("position", "look_at"):
        if k not in c:
            raise _err("missing", f"camera.{k}", src)
    pos = np.array(vec(c["position"], 3, "camera.position", src))
    at = np.array(vec(c["look_at"], 3, "camera.look_at", src))
    up = np.array(vec(c.get("up", [0, 1, 0]), 3, "camera.up", src))
    f = at - pos
    if np.linalg.norm(f) < 1e-9:
        raise _err("look_at equals position: the view direction is undefined", "camera.look_at", src)
    f /= np.linalg.norm(f)
    if np.linalg.norm(up) < 1e-12 or np.linalg.norm(np.cross(f, up / np.linalg.norm(up))) < 1e-6:
        raise _err("up is parallel to the view direction (or zero)", "camera.up", src,
                   "pick an up vector not along look_at − position")
    out.update(position=pos.tolist(), look_at=at.tolist(), up=up.tolist())
    if out["projection"] == "perspective":
        out["vfov_deg"] = num(c.get("vfov_deg", 40.0), "camera.vfov_deg", src, lo=0, hi=179.9, lo_open=True)
    else:
        if "ortho_height" not in c:
            raise _err("missing (the view's height in metres)", "camera.ortho_height", src)
        out["ortho_height"] = num(c["ortho_height"], "camera.ortho_height", src, lo=0, lo_open=True)
    return out


def _camera_opencv(c, out, src) -> dict:
    """OpenCV-style K and pose (x right, y down, z forward) → position/look_at/up/vfov."""
    if "intrinsics" not in c:
        raise _err("missing (a 3×3 OpenCV camera matrix)", "camera.intrinsics", src)
    K = np.asarray(c["intrinsics"], dtype=np.float64)
    if K.shape != (3, 3) or not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise _err("must be a 3×3 matrix [[fx,0,cx],[0,fy,cy],[0,0,1]] with fx, fy > 0",
                   "camera.intrinsics", src)
    if abs(K[0, 0] - K[1, 1]) > 1e-3 * K[0, 0] or abs(K[0, 1]) > 1e-9:
        raise _err("fx ≠ fy or skew ≠ 0: only square pixels are supported", "camera.intrinsics", src)
    if "world_to_camera" in c:
        M = np.asarray(c["world_to_camera"], dtype=np.float64)
        key = "camera.world_to_camera"
    elif "camera_to_world" in c:
        M = np.asarray(c["camera_to_world"], dtype=np.float64)
        key = "camera.camera_to_world"
    else:
        raise _err("missing (a 4×4 or 3×4 pose with intrinsics)", "camera.world_to_camera", src)
    if M.shape == (3, 4):
        M = np.vstack([M, [0, 0, 0, 1]])
    if M.shape != (4, 4) or not np.all(np.isfinite(M)):
        raise _err("must be a 4×4 (or 3×4) matrix", key, src)
    if key == "camera.world_to_camera":
        M = np.linalg.inv(M)
    R, t = M[:3, :3], M[:3, 3]
    if abs(np.linalg.det(R) - 1) > 1e-3:
        raise _err("rotation part is not a proper rotation", key, src)
    fwd, down = R[:, 2], R[:, 1]
    out.update(position=t.tolist(), look_at=(t + fwd).tolist(), up=(-down).tolist())
    fy = K[1, 1]
    out["vfov_deg"] = math.degrees(2 * math.atan(out["height"] / (2 * fy)))
    # principal point offset in Mitsuba's units (fractions of the film size)
    out["principal_point"] = [(K[0, 2] - out["width"] / 2) / out["width"],
                              (K[1, 2] - out["height"] / 2) / out["height"]]
    return out


def _environment(e, base, src):
    if e is None:
        return None
    check_keys(e, ENV_KEYS, "environment", src)
    out = {"strength": num(e.get("strength", 1.0), "environment.strength", src, lo=0)}
    rot = e.get("rotation_deg", 0.0)
    if isinstance(rot, (list, tuple, np.ndarray)):
        r = np.asarray(rot, dtype=np.float64)
        if r.shape not in ((3,), (3, 3)) or not np.all(np.isfinite(r)):
            raise _err("must be a yaw about +Y, [yaw, pitch, roll] degrees or a 3×3 rotation matrix",
                       "environment.rotation_deg", src)
        if r.shape == (3, 3):
            from iblkit import probe
            try:
                probe.as_rotation(r)
            except IblkitError as err:
                raise _err(err.message, "environment.rotation_deg", src, err.hint) from None
        out["rotation"] = r.tolist()
    else:
        out["rotation"] = num(rot, "environment.rotation_deg", src)
    if "constant" in e:
        if "file" in e:
            raise _err("give either 'file' or 'constant', not both", "environment", src)
        out["constant"] = vec(e["constant"], 3, "environment.constant", src, positive=True)
        return out
    if "file" not in e:
        raise _err("missing (an environment image, or 'constant')", "environment.file", src)
    out["file"] = resolve(e["file"], base, "environment.file", src)
    out["mapping"] = choice(e.get("mapping", "auto"), MAPPINGS + ("auto",), "environment.mapping", src)
    conv = e.get("convention")
    if conv is not None:
        if out["mapping"] == "auto":
            raise _err("needs a 'mapping' (a probe format such as latlong)", "environment.convention", src)
        if out["mapping"] not in PROBE_FORMATS:
            raise _err(f"'{out['mapping']}' is already a lat-long convention; 'convention' is for formats "
                       f"({', '.join(PROBE_FORMATS)})", "environment.convention", src)
        from iblkit import probe
        try:
            probe.resolve(out["mapping"], conv)
        except IblkitError as err:
            raise _err(err.message, "environment.convention", src, err.hint) from None
    out["convention"] = conv
    if "resolution" in e:
        out["resolution"] = num(e["resolution"], "environment.resolution", src, lo=4, hi=16384, integer=True)
    return out


def _sun(s, base, src, where) -> dict:
    if isinstance(s, (str, os.PathLike)):
        p = resolve(s, base, where, src)
        try:
            d = json.loads(Path(p).read_text())
        except Exception as e:  # noqa: BLE001
            raise IblkitError(f"cannot read sun file: {e}", path=p) from None
        if not isinstance(d, dict):
            raise IblkitError("a sun.json must hold an object", path=p)
        if "direction" in d and d["direction"] is None:
            raise IblkitError("this sun.json holds no sun (direction null: the sun was not found)", path=p,
                              hint=f"remove '{where}' from the scene, or re-run `iblkit sun`")
        # a sun.json carries more (uncertainties, time …): take what the renderer needs. Its direction
        # is in the probe's frame unless `iblkit sun --rotate` already took it to the world ("frame": "world")
        frame = "world" if d.get("frame") == "world" else "probe"
        d = {k: d[k] for k in ("direction", "diameter_deg", "radiance", "irradiance", "illum") if k in d}
        d["frame"] = frame
        return _sun(d, base, p, "sun")
    check_keys(s, SUN_KEYS, where, src)
    if "file" in s:
        return _sun(s["file"], base, src, f"{where}.file") | (
            {"illum": boolean(s["illum"], f"{where}.illum", src)} if "illum" in s else {})
    for k in ("direction", "diameter_deg"):
        if k not in s:
            raise _err("missing", f"{where}.{k}", src)
    d = np.array(vec(s["direction"], 3, f"{where}.direction", src))
    if np.linalg.norm(d) < 1e-12:
        raise _err("must not be zero", f"{where}.direction", src)
    diam = num(s["diameter_deg"], f"{where}.diameter_deg", src, lo=0, hi=180, lo_open=True)
    omc = 1.0 - math.cos(math.radians(diam / 2))
    omc = 2.0 * math.sin(math.radians(diam / 4)) ** 2          # same, without cancellation
    omega = 2 * math.pi * omc
    if "radiance" in s:
        L = vec(s["radiance"], 3, f"{where}.radiance", src, positive=True)
    elif "irradiance" in s:
        L = [x / omega for x in vec(s["irradiance"], 3, f"{where}.irradiance", src, positive=True)]
    else:
        raise _err("missing (radiance or irradiance)", f"{where}.radiance", src)
    return {"direction": (d / np.linalg.norm(d)).tolist(), "one_minus_cos": omc, "radiance": L,
            "illum": boolean(s.get("illum", False), f"{where}.illum", src),
            "frame": choice(s.get("frame", "world"), ("world", "probe"), f"{where}.frame", src)}


def _lights_file(spec, base, src):
    """A lights.json of the light-extraction stage: disks → suns, residual_map → environment."""
    if isinstance(spec, dict):
        d, p, lbase = spec, src, base
    else:
        p = resolve(spec, base, "lights", src)
        try:
            d = json.loads(Path(p).read_text())
        except Exception as e:  # noqa: BLE001
            raise IblkitError(f"cannot read lights file: {e}", path=p) from None
        lbase = Path(p).parent
    check_keys(d, {"format", "lights", "residual_map", "convention", "method", "source_image"}, "lights", p)
    fmt = d.get("format", "iblkit-lights/1")
    if fmt != "iblkit-lights/1":
        raise _err(f"unsupported format {fmt!r}", "lights.format", p, "expected 'iblkit-lights/1'")
    ls = d.get("lights", [])
    if not isinstance(ls, list):
        raise _err("must be a list of lights", "lights.lights", p)
    suns = []
    for i, L in enumerate(ls):
        w = f"lights[{i}]"
        check_keys(L, {"type", "direction", "solid_angle", "radiance", "irradiance", "illum", "name",
                       "label", "pixels"}, w, p)
        choice(L.get("type", "disk"), ("disk",), f"{w}.type", p)
        if "solid_angle" not in L:
            raise _err("missing (sr of the light's region)", f"{w}.solid_angle", p)
        # a region may be larger than a hemisphere (one light for a whole map: 4π); a cone of
        # half-angle α covers Ω = 2π(1 − cos α) up to the full sphere (α = π), so any Ω ≤ 4π is a cone
        omega = num(L["solid_angle"], f"{w}.solid_angle", p, lo=0, hi=4 * math.pi * (1 + 1e-9), lo_open=True)
        omega = min(omega, 4 * math.pi)
        if "direction" not in L:
            raise _err("missing", f"{w}.direction", p)
        dvec = np.array(vec(L["direction"], 3, f"{w}.direction", p))
        if np.linalg.norm(dvec) < 1e-12:
            raise _err("must not be zero", f"{w}.direction", p)
        if "radiance" in L:
            rad = vec(L["radiance"], 3, f"{w}.radiance", p, positive=True)
        elif "irradiance" in L:
            rad = [x / omega for x in vec(L["irradiance"], 3, f"{w}.irradiance", p, positive=True)]
        else:
            raise _err("missing (radiance or irradiance)", f"{w}.radiance", p)
        # extracted lights are directions of the probe they came from: they turn with the environment
        suns.append({"direction": (dvec / np.linalg.norm(dvec)).tolist(), "one_minus_cos": omega / (2 * math.pi),
                     "radiance": rad, "illum": boolean(L.get("illum", False), f"{w}.illum", p),
                     "frame": "probe"})
    env = None
    if d.get("residual_map") is not None:
        env = {"file": resolve(d["residual_map"], lbase, "lights.residual_map", p), "mapping": "latlong",
               "convention": choice(d.get("convention", "iblkit"), LATLONG_CONVENTIONS, "lights.convention", p),
               "strength": 1.0, "rotation": 0.0}
    return suns, env


def _material(m, base, src, where) -> dict:
    if isinstance(m, str):
        m = {"type": m}
    if not isinstance(m, dict) or "type" not in m:
        raise _err("must be a table with a 'type'", where, src)
    t = choice(m["type"], tuple(MATERIAL_KEYS), f"{where}.type", src)
    check_keys(m, MATERIAL_KEYS[t] | {"type", "name"}, where, src)
    out = {"type": t}
    if "texture" in m:
        out["texture"] = resolve(m["texture"], base, f"{where}.texture", src)
        out["texture_encoding"] = choice(m.get("texture_encoding", "auto"), ("auto", "linear", "srgb"),
                                         f"{where}.texture_encoding", src)
        out["texture_filter"] = choice(m.get("texture_filter", "bilinear"), ("nearest", "bilinear"),
                                       f"{where}.texture_filter", src)
        out["texture_wrap"] = choice(m.get("texture_wrap", "clamp"), ("clamp", "repeat", "mirror"),
                                     f"{where}.texture_wrap", src)
        if "reflectance" in m or "radiance" in m:
            raise _err("give a constant or a texture, not both", where, src)
    if t in ("diffuse", "plastic"):
        out["reflectance"] = vec(m.get("reflectance", 0.5), 3, f"{where}.reflectance", src, positive=True)
        if max(out["reflectance"]) > 1:
            raise _err("must be ≤ 1 (energy conservation)", f"{where}.reflectance", src)
    if t == "mirror":
        out["reflectivity"] = vec(m.get("reflectivity", 1.0), 3, f"{where}.reflectivity", src, positive=True)
    if t == "conductor":
        if "metal" in m and "reflectivity" in m:
            raise _err("give 'metal' or 'reflectivity', not both", where, src)
        if "metal" in m:
            out["metal"] = METALS[choice(m["metal"], tuple(METALS), f"{where}.metal", src)]
        else:
            out["reflectivity"] = vec(m.get("reflectivity", 1.0), 3, f"{where}.reflectivity", src, positive=True)
    if t in ("glass", "dielectric", "plastic", "stone"):
        out["ior"] = num(m.get("ior", {"plastic": 1.49, "stone": 1.55}.get(t, 1.5)), f"{where}.ior", src,
                         lo=1.0)
        out["ext_ior"] = num(m.get("ext_ior", 1.0), f"{where}.ext_ior", src, lo=1.0)
    if t in ("plastic", "conductor", "dielectric", "stone"):
        out["roughness"] = num(m.get("roughness", 0.3 if t == "stone" else 0.0), f"{where}.roughness", src,
                               lo=0, hi=1)
    if t == "plastic":
        out["specular"] = num(m.get("specular", 1.0), f"{where}.specular", src, lo=0, hi=1)
    if t == "stone":
        if "absorption" in m:
            out["absorption"] = vec(m["absorption"], 3, f"{where}.absorption", src, positive=True)
        else:
            # colour after `distance` metres inside (onyx default: honey, 2 cm)
            col = vec(m.get("color", [0.9, 0.75, 0.5]), 3, f"{where}.color", src, positive=True)
            dist = num(m.get("distance", 0.02), f"{where}.distance", src, lo=0, lo_open=True)
            if min(col) <= 0 or max(col) > 1:
                raise _err("must be in (0, 1]", f"{where}.color", src)
            out["absorption"] = [-math.log(c) / dist for c in col]
    if t == "emissive":
        out["radiance"] = vec(m.get("radiance", 1.0), 3, f"{where}.radiance", src, positive=True)
        out["strength"] = num(m.get("strength", 1.0), f"{where}.strength", src, lo=0)
        out["sample_as_light"] = boolean(m.get("sample_as_light", True), f"{where}.sample_as_light", src)
    return out


def _transform(t, src, where):
    if t is None:
        return None
    if isinstance(t, (list, np.ndarray)):
        t = {"matrix": t}
    check_keys(t, TRANSFORM_KEYS, where, src)
    M = np.eye(4)
    if "matrix" in t:
        A = np.asarray(t["matrix"], dtype=np.float64)
        if A.shape == (3, 4):
            A = np.vstack([A, [0, 0, 0, 1]])
        if A.shape != (4, 4) or not np.all(np.isfinite(A)) or abs(np.linalg.det(A[:3, :3])) < 1e-12:
            raise _err("must be an invertible 4×4 (or 3×4) matrix", f"{where}.matrix", src)
        M = A
    S = np.diag(vec(t.get("scale", 1.0), 3, f"{where}.scale", src) + [1.0])
    if abs(np.linalg.det(S)) < 1e-12:
        raise _err("must not be zero", f"{where}.scale", src)
    rx, ry, rz = np.radians(vec(t.get("rotate_deg", 0.0), 3, f"{where}.rotate_deg", src))
    R = _rot(2, rz) @ _rot(1, ry) @ _rot(0, rx)          # XYZ order: x first
    T = np.eye(4)
    T[:3, 3] = vec(t.get("translate", 0.0), 3, f"{where}.translate", src)
    Rm = np.eye(4)
    Rm[:3, :3] = R
    return (T @ Rm @ S @ M).tolist()


def _rot(axis, a):
    c, s = math.cos(a), math.sin(a)
    R = np.eye(3)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


def _object(o, base, src, where) -> dict:
    check_keys(o, OBJECT_KEYS, where, src)
    kinds = [k for k in ("mesh", "sphere", "rectangle", "polygon") if k in o]
    if len(kinds) != 1:
        raise _err("needs exactly one of 'mesh', 'sphere', 'rectangle', 'polygon'", where, src)
    kind = kinds[0]
    name = o.get("name")
    if name is None:
        if kind == "mesh" and isinstance(o["mesh"], (str, os.PathLike)):
            name = Path(o["mesh"]).stem
        else:
            name = f"{kind}_{where.split('[')[-1].rstrip(']')}"
    if not isinstance(name, str) or not name:
        raise _err("must be a non-empty string", f"{where}.name", src)
    out = {"name": name, "kind": kind, "transform": _transform(o.get("transform"), src, f"{where}.transform"),
           "material": _material(o.get("material", {"type": "diffuse"}), base, src, f"{where}.material"),
           "visible_to_camera": boolean(o.get("visible_to_camera", True), f"{where}.visible_to_camera", src),
           "casts_shadows": boolean(o.get("casts_shadows", True), f"{where}.casts_shadows", src),
           "flip_normals": boolean(o.get("flip_normals", False), f"{where}.flip_normals", src)}
    g = o[kind]
    if kind == "mesh":
        if isinstance(g, dict):
            out["mesh"] = _mesh_arrays(g, src, f"{where}.mesh")
        else:
            p = resolve(g, base, f"{where}.mesh", src)
            if Path(p).suffix.lower() not in (".obj", ".ply"):
                raise _err("meshes must be .obj or .ply files", f"{where}.mesh", src)
            out["mesh"] = p
    elif kind == "sphere":
        check_keys(g, {"center", "radius"}, f"{where}.sphere", src)
        out["sphere"] = {"center": vec(g.get("center", [0, 0, 0]), 3, f"{where}.sphere.center", src),
                         "radius": num(g.get("radius", 1.0), f"{where}.sphere.radius", src, lo=0, lo_open=True)}
    elif kind == "rectangle":
        check_keys(g, {"center", "normal", "size", "up"}, f"{where}.rectangle", src)
        out["rectangle"] = _rect(g, src, f"{where}.rectangle")
    else:
        P = np.asarray(g, dtype=np.float64) if not isinstance(g, dict) else None
        if P is None or P.ndim != 2 or P.shape[1] != 3 or P.shape[0] < 3 or not np.all(np.isfinite(P)):
            raise _err("must be a list of ≥ 3 points [x, y, z]", f"{where}.polygon", src)
        out["polygon"] = P.tolist()
    return out


def _rect(g, src, where):
    n = np.array(vec(g.get("normal", [0, 0, 1]), 3, f"{where}.normal", src))
    if np.linalg.norm(n) < 1e-12:
        raise _err("must not be zero", f"{where}.normal", src)
    size = g.get("size", [2.0, 2.0])
    sz = vec(size, 2, f"{where}.size", src, positive=True) if not np.isscalar(size) else [float(size)] * 2
    if min(sz) <= 0:
        raise _err("must be > 0", f"{where}.size", src)
    up = g.get("up")
    return {"center": vec(g.get("center", [0, 0, 0]), 3, f"{where}.center", src),
            "normal": (n / np.linalg.norm(n)).tolist(), "size": sz,
            "up": vec(up, 3, f"{where}.up", src) if up is not None else None}


def _mesh_arrays(g, src, where) -> dict:
    check_keys(g, {"vertices", "faces", "uv", "normals"}, where, src)
    if "vertices" not in g or "faces" not in g:
        raise _err("a mesh given as arrays needs 'vertices' (N×3) and 'faces' (M×3)", where, src)
    V = np.asarray(g["vertices"], dtype=np.float64)
    F = np.asarray(g["faces"])
    if V.ndim != 2 or V.shape[1] != 3 or len(V) < 3:
        raise _err("must be an N×3 array", f"{where}.vertices", src)
    if not np.all(np.isfinite(V)):
        raise _err("contains NaN or infinite vertices", f"{where}.vertices", src)
    if F.ndim != 2 or F.shape[1] != 3 or len(F) == 0:
        raise _err("must be a non-empty M×3 array of vertex indices", f"{where}.faces", src)
    if not np.issubdtype(F.dtype, np.integer) or F.min() < 0 or F.max() >= len(V):
        raise _err(f"indices must be integers in [0, {len(V) - 1}]", f"{where}.faces", src)
    out = {"vertices": V.astype(np.float32), "faces": F.astype(np.uint32)}
    for k, w in (("uv", 2), ("normals", 3)):
        if g.get(k) is not None:
            A = np.asarray(g[k], dtype=np.float32)
            if A.shape != (len(V), w) or not np.all(np.isfinite(A)):
                raise _err(f"must be an N×{w} array (one per vertex)", f"{where}.{k}", src)
            out[k] = A
    return out


def _ground(g, base, src) -> dict:
    check_keys(g, GROUND_KEYS, "ground_plane", src)
    p = vec(g.get("point", [0, 0, 0]), 3, "ground_plane.point", src)
    n = np.array(vec(g.get("normal", [0, 1, 0]), 3, "ground_plane.normal", src))
    if np.linalg.norm(n) < 1e-12:
        raise _err("must not be zero", "ground_plane.normal", src)
    size = g.get("size", 200.0)
    sz = [float(size)] * 2 if np.isscalar(size) else vec(size, 2, "ground_plane.size", src)
    if min(sz) <= 0:
        raise _err("must be > 0", "ground_plane.size", src)
    return {"name": g.get("name", "ground_plane"), "kind": "rectangle", "transform": None,
            "rectangle": {"center": p, "normal": (n / np.linalg.norm(n)).tolist(), "size": sz, "up": None},
            "material": _material(g.get("material", {"type": "diffuse"}), base, src, "ground_plane.material"),
            "visible_to_camera": boolean(g.get("visible_to_camera", True), "ground_plane.visible_to_camera", src),
            "casts_shadows": boolean(g.get("casts_shadows", True), "ground_plane.casts_shadows", src),
            "flip_normals": False}


def _area_light(a, base, src, where) -> dict:
    check_keys(a, AREA_KEYS, where, src)
    shape = choice(a.get("shape", "rectangle"), ("rectangle", "sphere", "disk", "mesh", "polygon"),
                   f"{where}.shape", src)
    out = {"name": a.get("name", where.replace("[", "_").rstrip("]")), "shape": shape,
           "radiance": [x * num(a.get("strength", 1.0), f"{where}.strength", src, lo=0)
                        for x in vec(a.get("radiance", 1.0), 3, f"{where}.radiance", src, positive=True)],
           "illum": boolean(a.get("illum", False), f"{where}.illum", src),
           "transform": _transform(a.get("transform"), src, f"{where}.transform")}
    if shape in ("rectangle", "disk"):
        out["rectangle"] = _rect({k: a[k] for k in ("center", "normal", "size", "up") if k in a}, src, where)
        if shape == "disk":
            out["radius"] = num(a.get("radius", 0.5), f"{where}.radius", src, lo=0, lo_open=True)
    elif shape == "sphere":
        out["center"] = vec(a.get("center", [0, 0, 0]), 3, f"{where}.center", src)
        out["radius"] = num(a.get("radius", 0.5), f"{where}.radius", src, lo=0, lo_open=True)
    elif shape == "mesh":
        if "mesh" not in a:
            raise _err("missing", f"{where}.mesh", src)
        out["mesh"] = (_mesh_arrays(a["mesh"], src, f"{where}.mesh") if isinstance(a["mesh"], dict)
                       else resolve(a["mesh"], base, f"{where}.mesh", src))
    else:
        P = np.asarray(a.get("vertices", []), dtype=np.float64)
        if P.ndim != 2 or P.shape[1:] != (3,) or len(P) < 3:
            raise _err("must be a list of ≥ 3 points", f"{where}.vertices", src)
        out["polygon"] = P.tolist()
    return out


def _render(r, src) -> dict:
    check_keys(r, RENDER_KEYS, "render", src)
    out = {"spp": None if r.get("spp") is None else num(r["spp"], "render.spp", src, lo=1, hi=2 ** 24,
                                                         integer=True),
           "max_depth": num(r.get("max_depth", 10), "render.max_depth", src, lo=-1, hi=1024, integer=True),
           "seed": num(r.get("seed", 0), "render.seed", src, lo=0, hi=2 ** 31 - 1, integer=True),
           "rr_depth": num(r.get("rr_depth", 5), "render.rr_depth", src, lo=1, hi=1024, integer=True),
           "pass_spp": num(r.get("pass_spp", 16), "render.pass_spp", src, lo=1, hi=2 ** 16, integer=True),
           "time_budget": None,
           "env_sampling": choice(r.get("env_sampling", "importance"), ("importance", "bsdf"),
                                  "render.env_sampling", src)}
    if out["max_depth"] == 0:
        raise _err("must be −1 (unbounded) or ≥ 1", "render.max_depth", src)
    if r.get("time_budget") is not None:
        out["time_budget"] = num(r["time_budget"], "render.time_budget", src, lo=0, lo_open=True)
    return out
