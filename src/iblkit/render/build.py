"""Normalised scene dict → Mitsuba scene (shapes, BSDFs, textures, sensor, envmap).

Mitsuba does all the geometry and material work; we only translate. The
suns are not Mitsuba emitters: they live in the integrator's config.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from iblkit._mitsuba import mitsuba
from iblkit.errors import IblkitError
from iblkit.io.mesh import polygon_vector_area, triangulate_polygon
from iblkit.render import envmap as _env
from iblkit.render import integrator as _integ
from iblkit.probe.rotation import as_rotation
from iblkit.render.lookup import DiskLight, DiskLights, lookups_for_environment


def _rgb(mi, v):
    return {"type": "rgb", "value": [float(x) for x in np.broadcast_to(np.asarray(v, float), (3,))]}


def _srgb_to_linear(x):
    return np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4).astype(np.float32)


def load_texture(spec, key: str, *, default_encoding: str | None = None, scene_src=None) -> np.ndarray:
    """A texture file or array → linear float32 H×W×3 (decoded as ``texture_encoding`` says)."""
    src = spec["texture"]
    enc = spec.get("texture_encoding", "auto")
    if isinstance(src, np.ndarray):
        img, is_float = np.asarray(src, dtype=np.float32), np.issubdtype(src.dtype, np.floating)
        if not is_float:
            img = img / float(np.iinfo(src.dtype).max)
    else:
        from iblkit.io import load_image
        try:
            im = load_image(src, normalize=True)
        except IblkitError as e:
            raise IblkitError(f"{key}: the texture {src} cannot be loaded: {e.message}", path=scene_src,
                              hint=e.hint) from None
        img, is_float = im.pixels, im.is_float
    if img.ndim == 2:
        img = img[..., None]
    if img.ndim != 3 or img.shape[2] == 2 or img.shape[2] > 4:
        raise IblkitError(f"{key}: texture must be H×W×(1|3|4), got {img.shape}", path=None if
                          isinstance(src, np.ndarray) else src)
    img = np.repeat(img[..., :1], 3, axis=2) if img.shape[2] == 1 else img[..., :3]
    if not np.all(np.isfinite(img)):
        raise IblkitError(f"{key}: texture has NaN or infinite texels", path=None if
                          isinstance(src, np.ndarray) else src)
    if enc == "auto":
        enc = default_encoding or ("linear" if is_float else "srgb")
    if enc == "srgb":
        img = _srgb_to_linear(np.clip(img, 0, 1))
    return np.ascontiguousarray(img, dtype=np.float32)


def _bitmap_texture(mi, spec, key, *, default_encoding=None, scene_src=None):
    img = load_texture(spec, key, default_encoding=default_encoding, scene_src=scene_src)
    return {"type": "bitmap", "bitmap": mi.Bitmap(img), "raw": True,
            "filter_type": spec.get("texture_filter", "bilinear"),
            "wrap_mode": spec.get("texture_wrap", "clamp")}


def bsdf_dict(mi, m: dict, key: str, scene_src=None) -> dict:
    """One material of the scene schema → a Mitsuba BSDF dict."""
    t = m["type"]
    refl = None
    if t in ("diffuse", "plastic"):
        refl = (_bitmap_texture(mi, m, f"{key}.texture", scene_src=scene_src) if "texture" in m
                else _rgb(mi, m.get("reflectance", 0.5)))
    if t == "diffuse":
        return {"type": "diffuse", "reflectance": refl}
    if t == "mirror":
        # a silvered ball: constant reflectivity, no Fresnel
        return {"type": "conductor", "material": "none", "specular_reflectance": _rgb(mi, m["reflectivity"])}
    if t == "glass":
        return {"type": "dielectric", "int_ior": m["ior"], "ext_ior": m["ext_ior"]}
    if t == "dielectric":
        if m["roughness"] > 0:
            return {"type": "roughdielectric", "int_ior": m["ior"], "ext_ior": m["ext_ior"],
                    "distribution": "ggx", "alpha": m["roughness"]}
        return {"type": "dielectric", "int_ior": m["ior"], "ext_ior": m["ext_ior"]}
    if t == "plastic":
        d = {"int_ior": m["ior"], "ext_ior": m["ext_ior"], "diffuse_reflectance": refl,
             "specular_reflectance": _rgb(mi, [m["specular"]] * 3)}
        if m["roughness"] > 0:
            return {"type": "roughplastic", "distribution": "ggx", "alpha": m["roughness"], **d}
        return {"type": "plastic", **d}
    if t == "conductor":
        d = ({"material": m["metal"]} if "metal" in m else
             {"material": "none", "specular_reflectance": _rgb(mi, m["reflectivity"])})
        if m["roughness"] > 0:
            return {"type": "roughconductor", "distribution": "ggx", "alpha": m["roughness"], **d}
        return {"type": "conductor", **d}
    if t == "stone":
        # onyx: a rough dielectric boundary over an absorbing interior (absorption in the integrator)
        return {"type": "roughdielectric", "int_ior": m["ior"], "ext_ior": m["ext_ior"],
                "distribution": "ggx", "alpha": max(m["roughness"], 1e-3)}
    if t == "emissive":
        return {"type": "diffuse", "reflectance": _rgb(mi, [0.0, 0.0, 0.0])}
    raise IblkitError(f"{key}.type: unknown material {t!r}")  # pragma: no cover - schema catches it


def _frame_matrix(center, normal, size, up=None):
    """4×4 taking Mitsuba's rectangle ([-1,1]² in xy, normal +z) to a centre/normal/size."""
    n = np.asarray(normal, float)
    n /= np.linalg.norm(n)
    ref = np.asarray(up, float) if up is not None else (np.array([0, 0, -1.0]) if abs(n[1]) > 0.9
                                                        else np.array([0, 1.0, 0]))
    # x along ref × n; y = n × x (right-handed, z = n); for a +Y ground: x = +X, y = −Z
    x = np.cross(ref, n)
    x /= np.linalg.norm(x)
    y = np.cross(n, x)
    M = np.eye(4)
    M[:3, 0] = x * size[0] / 2
    M[:3, 1] = y * size[1] / 2
    M[:3, 2] = n
    M[:3, 3] = center
    return M


def _mesh_from_arrays(mi, name, g, props_extra):
    V, F = g["vertices"], g["faces"]
    props = mi.Properties()
    for k, v in props_extra.items():
        props[k] = v
    mesh = mi.Mesh(name, len(V), len(F), props=props, has_vertex_normals="normals" in g,
                   has_vertex_texcoords="uv" in g)
    params = mi.traverse(mesh)
    params["vertex_positions"] = mi.Float(V.ravel())
    params["faces"] = mi.UInt32(F.ravel())
    if "normals" in g:
        params["vertex_normals"] = mi.Float(g["normals"].ravel())
    if "uv" in g:
        # arrays use the OBJ convention (v = 0 at the image bottom), like the files Mitsuba loads
        uv = g["uv"].copy()
        uv[:, 1] = 1.0 - uv[:, 1]
        params["vertex_texcoords"] = mi.Float(uv.ravel())
    params.update()
    bad = ~np.isfinite(V).all()
    if bad:  # pragma: no cover - the schema checks
        raise IblkitError(f"{name}: NaN vertices")
    return mesh


def _check_mesh_file(path: str, key: str, scene_src=None):
    """Catch what Mitsuba would crash on or silently accept: no faces, NaN vertices."""
    p = Path(path)
    key = f"{key} ({p})"
    if p.suffix.lower() == ".obj":
        nv = nf = 0
        with open(p, "rb") as fh:
            for line in fh:
                if line.startswith(b"v "):
                    nv += 1
                    vals = line.split()[1:4]
                    try:
                        if not all(math.isfinite(float(x)) for x in vals) or len(vals) < 3:
                            raise ValueError
                    except ValueError:
                        raise IblkitError(f"{key}: vertex {nv} is not 3 finite numbers: "
                                          f"{line.decode(errors='replace').strip()!r}", path=scene_src,
                                          hint="fix or re-export the mesh") from None
                elif line.startswith(b"f "):
                    nf += 1
        if nf == 0 or nv == 0:
            raise IblkitError(f"{key}: mesh has no faces" if nv else f"{key}: mesh has no vertices",
                              path=scene_src, hint="export the mesh with its faces (triangles)")
    elif p.suffix.lower() == ".ply":
        head = p.read_bytes()[:4096]
        if not head.startswith(b"ply"):
            raise IblkitError(f"{key}: not a PLY file", path=scene_src)
        import re
        m = re.search(rb"element face (\d+)", head)
        if not m or int(m.group(1)) == 0:
            raise IblkitError(f"{key}: mesh has no faces", path=scene_src)


def _shape_dict(mi, o: dict, key: str, scene_src=None) -> dict | object:
    """One object of the schema → a Mitsuba shape dict (or a Mesh instance for arrays)."""
    kind = o["kind"]
    M = np.asarray(o["transform"]) if o.get("transform") is not None else None
    if kind == "mesh":
        if isinstance(o["mesh"], dict):
            g = dict(o["mesh"])
            if M is not None:
                V = np.c_[g["vertices"], np.ones(len(g["vertices"]))] @ M.T
                g["vertices"] = V[:, :3].astype(np.float32)
                if "normals" in g:
                    N = g["normals"] @ np.linalg.inv(M[:3, :3])
                    g["normals"] = (N / np.linalg.norm(N, axis=1, keepdims=True)).astype(np.float32)
            return {"__arrays__": g}
        _check_mesh_file(o["mesh"], f"{key}.mesh", scene_src)
        d = {"type": Path(o["mesh"]).suffix.lower()[1:], "filename": o["mesh"], "face_normals": False}
        if M is not None:
            d["to_world"] = mi.ScalarTransform4f(M.tolist())
        return d
    if kind == "sphere":
        s = o["sphere"]
        T = np.eye(4)
        T[:3, :3] *= s["radius"]
        T[:3, 3] = s["center"]
        if M is not None:
            T = M @ T
        return {"type": "sphere", "to_world": mi.ScalarTransform4f(T.tolist())}
    if kind == "rectangle":
        r = o["rectangle"]
        T = _frame_matrix(r["center"], r["normal"], r["size"], r.get("up"))
        if M is not None:
            T = M @ T
        return {"type": "rectangle", "to_world": mi.ScalarTransform4f(T.tolist())}
    if kind == "polygon":
        P = np.asarray(o["polygon"], np.float64)
        if M is not None:
            P = (np.c_[P, np.ones(len(P))] @ M.T)[:, :3]
        try:
            F = triangulate_polygon(P)
        except ValueError:
            F = np.zeros((0, 3), np.int64)
        tri_area = 0.5 * np.linalg.norm(np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]]), axis=1).sum()
        area = np.linalg.norm(polygon_vector_area(P))
        if not area > 0 or abs(tri_area - area) > 1e-6 * area:
            raise IblkitError(f"{key}.polygon: no area, or the outline crosses itself", path=scene_src,
                              hint="give the corners of a simple planar polygon, in order around it")
        F = F.astype(np.uint32)
        return {"__arrays__": {"vertices": P.astype(np.float32), "faces": F}}
    raise AssertionError(kind)  # pragma: no cover


def build_mitsuba_scene(scene, aovs=(), delta_emission_only: bool = False):
    """Build the Mitsuba scene and the ``iblpath`` integrator for a validated scene.

    delta_emission_only : the integrator returns only the light seen through delta lobes
    (render's ``component="delta_emission"``; no caustic map is built for it).

    Returns (mi_scene, integrator, object_names).
    """
    mi = mitsuba()
    _integ.register()
    spec = scene.spec
    d: dict = {"type": "scene", "sensor": sensor_dict(mi, spec["camera"])}
    env_entry, positional = environment_entries(mi, scene)
    d.update(env_entry)
    cfg = _integ.IntegratorConfig(max_depth=spec["render"]["max_depth"], rr_depth=spec["render"]["rr_depth"],
                                  aovs=tuple(aovs),
                                  emitter_nee=spec["render"]["env_sampling"] == "importance",
                                  caustics=spec["render"]["caustics"],
                                  delta_emission_only=bool(delta_emission_only))
    cfg.lookups = disk_lookups(spec) + positional
    shapes, flags = shape_entries(mi, scene)
    d.update(shapes)
    mscene = _load_scene(mi, d, scene)
    return mscene, _integrator(mi, mscene, cfg, flags, has_env=bool(env_entry), spec=spec), flags["names"]


def sensor_dict(mi, cam: dict) -> dict:
    """The plate camera: perspective (with an OpenCV principal point) or orthographic, a box/tent/gaussian
    pixel filter, an optional crop, and the stratified sampler."""
    to_world = mi.ScalarTransform4f().look_at(origin=cam["position"], target=cam["look_at"], up=cam["up"])
    film = {"type": "hdrfilm", "width": cam["width"], "height": cam["height"], "pixel_format": "rgb",
            "component_format": "float32", "rfilter": {"type": cam["pixel_filter"]}}
    if cam["projection"] == "perspective":
        sensor = {"type": "perspective", "fov": cam["vfov_deg"], "fov_axis": "y", "to_world": to_world,
                  "near_clip": 1e-3, "far_clip": 1e7}
        if "principal_point" in cam:
            # Mitsuba measures the offset the other way round (checked in tests/render)
            sensor["principal_point_offset_x"] = -cam["principal_point"][0]
            sensor["principal_point_offset_y"] = -cam["principal_point"][1]
    else:
        h = cam["ortho_height"] / 2
        aspect = cam["width"] / cam["height"]
        # Mitsuba's orthographic camera maps the film's x extent to [-1, 1] in camera space
        sensor = {"type": "orthographic", "to_world": to_world @ mi.ScalarTransform4f().scale([h * aspect, h, 1]),
                  "near_clip": 1e-4, "far_clip": 1e7}
    if cam.get("crop") is not None:
        r0, c0, ch, cw = cam["crop"]
        film["crop_offset_x"], film["crop_offset_y"] = int(c0), int(r0)
        film["crop_width"], film["crop_height"] = int(cw), int(ch)
    sensor["film"] = film
    # stratified (multi-jittered) samples: the xcheck scene's 4×4-block error at 64 spp falls from
    # 1.8 % (independent) to 1.0 %, and a pixel's tiny sun glint is hit a near-constant number of times
    sensor["sampler"] = {"type": "multijitter"}
    return sensor


def environment_entries(mi, scene) -> tuple[dict, list]:
    """The distant environment as a Mitsuba emitter entry ({} if none or black), and the lookups of a
    positional environment (an ILF, probes on a proxy), which the integrator queries instead."""
    spec = scene.spec
    env = spec.get("environment")
    if env is None:
        return {}, []
    if env["kind"] != "map":
        return {}, lookups_for_environment(env, spec, scene.source)
    T = np.eye(4)
    T[:3, :3] = as_rotation(env["rotation"])
    if "constant" in env:
        if max(env["constant"]) * env["strength"] <= 0:
            return {}, []
        return {"environment": {"type": "constant",
                                "radiance": _rgb(mi, np.asarray(env["constant"]) * env["strength"])}}, []
    mapping, conv = scene.environment_mapping()
    ck = (mapping, conv, env.get("resolution"))
    bmp = scene._bitmap_cache.get(ck)
    if bmp is None:
        bmp = _env.to_mitsuba_bitmap(scene.environment_image(), mapping, conv, env.get("resolution"),
                                     source=scene.describe("environment.file"))
        scene._bitmap_cache[ck] = bmp
    if env["strength"] <= 0 or bmp.max() <= 0:
        return {}, []
    return {"environment": {"type": "envmap", "bitmap": mi.Bitmap(np.ascontiguousarray(bmp)),
                            "scale": env["strength"], "to_world": mi.ScalarTransform4f(T.tolist())}}, []


def disk_lookups(spec: dict) -> list:
    """The suns and extracted disk lights as one :class:`DiskLights` lookup (world frame).

    Lights given in the probe's frame (a sun.json, extracted lights) turn with the distant
    environment's rotation; world-frame ones are used as they are.
    """
    env = spec.get("environment")
    R_env = as_rotation(env["rotation"]) if env is not None and env["kind"] == "map" else np.eye(3)
    disks = [DiskLight(tuple((R_env @ np.asarray(s["direction"])).tolist()
                             if s.get("frame") == "probe" else s["direction"]),
                       s["one_minus_cos"], tuple(s["radiance"]), s["illum"])
             for s in spec["suns"] if max(s["radiance"]) > 0]
    return [DiskLights(disks)] if disks else []


def shape_entries(mi, scene) -> tuple[dict, dict]:
    """Mitsuba entries of the objects (ids obj<i>) and area lights (light<j>), and the integrator's flags:
    {"names", "hidden", "shadowless", "absorbing", "emitters"}."""
    spec = scene.spec
    d, arrays = {}, {}
    flags = {"names": [], "hidden": [], "shadowless": [], "absorbing": [], "emitters": False, "captured": []}
    for i, o in enumerate(spec["objects"]):
        key = f"objects[{i}]" if o["name"] != "ground_plane" else "ground_plane"
        sid = f"obj{i}"
        sd = _shape_dict(mi, o, key, scene.source)
        m = o["material"]
        bsdf = bsdf_dict(mi, m, f"{key}.material", scene.source)
        extra = {}
        if m["type"] == "emissive":
            extra["emitter"] = _emissive_material(mi, m, key, scene.source)
            flags["emitters"] = True
        if "__arrays__" in sd:
            arrays[sid] = (sd["__arrays__"], bsdf, extra)
        else:
            sd["bsdf"] = bsdf
            if o.get("flip_normals"):
                sd["flip_normals"] = True
            sd.update(extra)
            d[sid] = sd
        flags["names"].append(o["name"])
        if not o["visible_to_camera"]:
            flags["hidden"].append(sid)
        if not o["casts_shadows"] or o.get("captured"):
            flags["shadowless"].append(sid)
        if o.get("captured"):
            flags["captured"].append(sid)
        if m["type"] == "stone":
            flags["absorbing"].append((sid, m["absorption"]))
    for j, a in enumerate(spec["area_lights"]):
        sid = f"light{j}"
        entry = _area_light_entry(mi, a, j, scene.source)
        if "__arrays__" in entry:
            arrays[sid] = (entry["__arrays__"], entry["bsdf"], {"emitter": entry["emitter"]})
        else:
            d[sid] = entry
        flags["emitters"] = True
        if a["illum"]:
            flags["hidden"].append(sid)
    for sid, (g, bsdf, extra) in arrays.items():
        p = {"bsdf": mi.load_dict(bsdf)}
        if "emitter" in extra:
            p["emitter"] = mi.load_dict(extra["emitter"])
        d[sid] = _mesh_from_arrays(mi, sid, g, p)
    return d, flags


def _emissive_material(mi, m: dict, key: str, scene_src) -> dict:
    """The area emitter of an ``emissive`` material (constant or textured radiance × strength)."""
    if "texture" in m:
        rad = _bitmap_texture(mi, m, f"{key}.material.texture", default_encoding=None, scene_src=scene_src)
        if m["strength"] != 1.0:
            # scale the texture itself (Mitsuba's area emitter has no scale of its own here)
            img = load_texture(m, f"{key}.material.texture", scene_src=scene_src) * m["strength"]
            rad = {**rad, "bitmap": mi.Bitmap(img)}
    else:
        rad = _rgb(mi, np.asarray(m["radiance"]) * m["strength"])
    em = {"type": "area", "radiance": rad}
    if not m["sample_as_light"]:
        # (almost) never chosen for NEE: found by BSDF rays (MIS weight → 1); not 0, which
        # Mitsuba rejects when it is the only emitter
        em["sampling_weight"] = 1e-6
    return em


def _area_light_entry(mi, a: dict, j: int, scene_src) -> dict:
    """One area light: a black one-sided emitting rectangle, disk, sphere, polygon or mesh."""
    em = {"type": "area", "radiance": _rgb(mi, a["radiance"])}
    black = {"type": "diffuse", "reflectance": _rgb(mi, [0, 0, 0])}
    if a["shape"] in ("rectangle", "disk"):
        r = a["rectangle"]
        T = _frame_matrix(r["center"], r["normal"], r["size"], r.get("up"))
        if a["shape"] == "disk":
            T[:3, 0] *= a["radius"] * 2 / r["size"][0]
            T[:3, 1] *= a["radius"] * 2 / r["size"][1]
    elif a["shape"] == "sphere":
        T = np.eye(4)
        T[:3, :3] *= a["radius"]
        T[:3, 3] = a["center"]
    else:
        o = {"kind": "mesh" if a["shape"] == "mesh" else "polygon", "mesh": a.get("mesh"),
             "polygon": a.get("polygon"), "transform": a["transform"]}
        sd = _shape_dict(mi, o, f"area_lights[{j}]", scene_src)
        return {**sd, "emitter": em, "bsdf": black}
    if a["transform"] is not None:
        T = np.asarray(a["transform"]) @ T
    return {"type": a["shape"], "to_world": mi.ScalarTransform4f(T.tolist()), "emitter": em, "bsdf": black}


def _load_scene(mi, d: dict, scene):
    """mi.load_dict, with Mitsuba's complaint turned into a message naming the scene key."""
    spec = scene.spec
    try:
        mscene = mi.load_dict(d)
    except RuntimeError as e:
        # name the scene key of the node Mitsuba complains about (its ids are ours: obj<i>, light<j>)
        import re
        m = re.search(r'dictionary node "((?:obj|light)\d+)"', str(e))
        where = ""
        if m:
            sid = m.group(1)
            i = int(sid.lstrip("objlight"))
            if sid.startswith("obj"):
                o = spec["objects"][i]
                where = ("ground_plane" if o["name"] == "ground_plane" else f"objects[{i}]") + \
                    (f".mesh ({o['mesh']})" if o["kind"] == "mesh" and isinstance(o["mesh"], str) else "")
            else:
                a = spec["area_lights"][i]
                where = f"area_lights[{i}]" + (f".mesh ({a['mesh']})" if isinstance(a.get("mesh"), str) else "")
        raise IblkitError(f"{where + ': ' if where else ''}Mitsuba could not build the scene: {_short(e)}",
                          path=scene.source, hint="check the mesh file (finite vertices, valid face indices)"
                          if ".mesh" in where else None) from None
    return mscene


def _integrator(mi, mscene, cfg, flags: dict, has_env: bool, spec: dict):
    """The ``iblpath`` integrator for *mscene*, with the shape sets it treats specially."""
    shapes = {s.id(): s for s in mscene.shapes()}
    names = flags["names"]
    cfg.has_emitters = (has_env or flags["emitters"]) and len(mscene.emitters()) > 0
    cfg.camera_hidden = [shapes[s] for s in flags["hidden"] if s in shapes]
    cfg.shadowless = [shapes[s] for s in flags["shadowless"] if s in shapes]
    cfg.absorbing = [(shapes[s], a) for s, a in flags["absorbing"] if s in shapes]
    cfg.see_through = [shapes[s] for s in flags["captured"] if s in shapes]
    cfg.mask_shapes = [(names[i], shapes.get(f"obj{i}")) for i in range(len(names))]
    # the delta-emission pass stops at the first non-delta vertex: no receiver, no caustic map
    cfg.caustics = "path" if cfg.delta_emission_only else caustics_mode(spec, cfg.lookups)
    if cfg.caustics == "photon":
        cfg.caustic_map = _caustic_map(mscene, spec, shapes, cfg.lookups[0])
    key = _integ.new_config(cfg)
    try:
        return mi.load_dict({"type": _integ.NAME, "config": key})
    finally:
        _integ.drop_config(key)      # the integrator holds it now; don't keep scenes alive


def caustics_mode(spec: dict, lookups: list) -> str:
    """``render.caustics`` resolved: "auto" and "photon" are "photon" when a disk light and a specular
    object exist (:func:`iblkit.render.caustics.caustic_pass_applies`), else "path"."""
    from iblkit.render.caustics import caustic_pass_applies
    mode = spec["render"]["caustics"]
    if mode not in ("auto", "photon"):
        return mode
    has_disk = bool(lookups) and isinstance(lookups[0], DiskLights)
    return "photon" if caustic_pass_applies(mode, has_disk, [o["material"] for o in spec["objects"]]) else "path"


def _caustic_map(mscene, spec, shapes, disks):
    """The caustic pass (render.caustics) over the scene's specular objects and diffuse receivers."""
    from iblkit.render.caustics import build_caustic_map, is_receiver_material, is_specular_material
    spec_shapes, receivers = [], []
    for i, o in enumerate(spec["objects"]):
        sh = shapes.get(f"obj{i}")
        if sh is None:
            continue
        if is_specular_material(o["material"]):
            spec_shapes.append(sh)
        elif is_receiver_material(o["material"]):
            receivers.append(sh)
    r = spec["render"]
    return build_caustic_map(mscene, disks, spec_shapes, receivers, r["caustic_photons"], seed=r["seed"])


def _short(e: Exception) -> str:
    s = str(e).strip().splitlines()
    return s[-1] if s else repr(e)
