"""``export_usd``: a run's recovered lighting, local scene and plate camera as one OpenUSD stage.

Layout of the stage (``defaultPrim`` /World; metres, +Y up)::

    /World/Lights          variant set "lighting": one variant per light rig found
        sun_and_dome       Sun (DistantLight) + Environment (DomeLight of probe_nosun)
        <lights folder>    L000, L001 … (DistantLights of lights.json) + Residual (DomeLight)
    /World/AreaLights      the scene file's area lights (RectLight, DiskLight, SphereLight, mesh lights)
    /World/Scene           the scene's objects and ground, and LocalGround: the ground the plate
                           camera sees, textured with the recovered albedo by projection
    /World/Looks           UsdPreviewSurface materials
    /World/PlateCamera     the plate camera (UsdGeom.Camera); /Render/Settings gives its resolution

The rigs are variants because each one is the whole light of the scene on
its own: a stage holding two at once would count the light twice.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from iblkit.errors import IblkitError
from iblkit.export import usd_geometry as G
from iblkit.export import usd_lights as L
from iblkit.export import usd_positional as P

POSITIONAL_NOTE = ("Fiat Lux lights (lights.json version 2) are RectLights (rectangles), meshes with "
                   "MeshLightAPI (other polygons, emitting on the side their winding is counter-clockwise "
                   "from) and SphereLights. A proxy ('probes') environment has no UsdLux equivalent: it is "
                   "its baked proxy, an emissive mesh (UsdPreviewSurface emissiveColor = the baked radiance, "
                   "a texture per atlas cell; black diffuse). An incident light field has none either: it is "
                   "the DomeLight of its probe nearest the local scene (the field's change across its plane "
                   "is lost: a warning).")
UNITS_NOTE = ("Light intensities are in the probe's linear units (plate units: camera DN/s after calibration), "
              "not photometric: emitted radiance = inputs:intensity × inputs:color (normalize = false, exposure "
              "= 0). A DistantLight's irradiance normal to it is intensity × color × Ω, Ω = 2π(1 − cos(angle/2)) "
              "(as in sun.json: irradiance = radiance × the disk's solid angle); an area light's power is "
              "π × intensity × color × area. Frame: right-handed, +Y up, metres. DomeLight textures are lat-long "
              "in OpenEXR's ImfEnvmap convention (UsdLux DomeLight's). " + "Positional lighting: " + POSITIONAL_NOTE)


def _prim_name(text: str) -> str:
    s = re.sub(r"[^A-Za-z0-9_]", "_", str(text))
    return s if s and not s[0].isdigit() else f"_{s}"


def _write_latlong(image_path: Path, out: Path) -> Path:
    """Any probe iblkit reads → a lat-long EXR in OpenEXR's convention (power-preserving resample)."""
    from iblkit.io import load_image, write_image
    from iblkit.probe import detect_format, envmap_metadata, resample
    img = load_image(image_path)
    fmt, conv = detect_format(img)
    px = img.pixels[..., :3]
    if fmt == "latlong" and conv == "openexr":
        ll = px
    else:
        h = px.shape[0] if fmt == "latlong" else max(16, px.shape[0])
        ll = resample(px, fmt, "latlong", h, src_convention=conv, dst_convention="openexr")
    return write_image(out, np.asarray(ll, np.float32), metadata=envmap_metadata("latlong", "openexr"))


def _sun(found):
    if found.sun is None or not (found.sun / "sun.json").is_file():
        return None
    from iblkit.io import read_json
    doc = read_json(found.sun / "sun.json", "sun file")
    if doc.get("direction") is None or doc.get("radiance") is None:
        return None
    return doc


def _scene(found):
    """The shoot's scene file, normalised by the renderer's loader (or None)."""
    if found.shoot is None:
        return None
    from iblkit.io import read_json
    meta = read_json(found.shoot / "shoot.json", "shoot file")
    p = found.shoot / str(meta.get("scene", "scene.json"))
    if not p.is_file():
        return None
    from iblkit.render import load_scene
    return load_scene(p).spec


def _probes_environment(found, scene):
    """The ``probes`` environment (Fiat Lux: probes with positions + a proxy) of the run's scene, or None.

    The scene is the shoot's, else the one ``iblkit lights --sources --scene`` names in sources.json.
    """
    env = (scene or {}).get("environment")
    if env is not None and env.get("kind") == "probes" and env.get("proxy"):
        return env
    from iblkit.io import read_json
    from iblkit.render import load_scene
    for rep in found.fiatlux:
        p = Path(str(read_json(rep, "Fiat Lux report").get("scene", "")))
        if p.is_file():
            env = load_scene(p).spec.get("environment")
            if env is not None and env.get("kind") == "probes" and env.get("proxy"):
                return env
    return None


def _composite(found):
    if found.composite is None:
        return None
    from iblkit.io import read_json
    return read_json(found.composite / "composite.json", "composite file")


def export_usd(run_dir, out, *, rotation=None, lights=None) -> dict:
    """Write the lighting of the run in *run_dir* as USD (``.usda``, ``.usdc`` or ``.usd``) at *out*.

    rotation : probe → world (None: the probe frame is the world frame, as the demo's shoots say;
        a yaw in degrees, (yaw, pitch, roll) or 3×3, see :func:`iblkit.probe.as_rotation`). Ignored
        for a sun.json that says ``"frame": "world"``: its rotation is used.
    lights : which lights.json files to export as rigs (default: every one found).
    Textures go beside *out* as ``<stem>_*.exr``; every file is written atomically.
    Returns a summary: files, the rigs and their prims, counts and warnings.
    """
    try:
        from pxr import UsdGeom
    except ImportError:
        raise IblkitError("OpenUSD's Python module (pxr) is not installed", path=out,
                          hint="pip install usd-core") from None
    from iblkit.io import atomic_output
    from iblkit.probe import as_rotation
    from iblkit.report import discover

    out = Path(out)
    if out.suffix.lower() not in (".usda", ".usdc", ".usd"):
        raise IblkitError("the USD file must end in .usda, .usdc or .usd", path=out)
    found = discover(run_dir)
    sun, scene, comp = _sun(found), _scene(found), _composite(found)
    light_files = found.lights + found.positional_lights if lights is None else [Path(p).resolve() for p in lights]
    probes_env = _probes_environment(found, scene)
    ilf_path = found.ilf[0] if found.ilf else None
    if rotation is not None and np.isscalar(rotation):
        rotation = (float(rotation), 0.0, 0.0)  # a yaw about +Y
    R = np.asarray(as_rotation(rotation), np.float64)
    if sun is not None and sun.get("frame") == "world" and sun.get("rotation") is not None:
        R = np.asarray(sun["rotation"], np.float64)
    nosun = found.sun / "probe_nosun.exr" if found.sun is not None else None
    env_src = nosun if (sun is not None and nosun is not None and nosun.is_file()) else found.probe
    if sun is None and env_src is None and not light_files and probes_env is None and ilf_path is None:
        raise IblkitError("no light to export (no sun.json with a sun, no probe, no lights.json, no ILF, "
                          "no proxy)", path=run_dir,
                          hint="run iblkit demo, iblkit sun or iblkit lights into this folder first")
    out.parent.mkdir(parents=True, exist_ok=True)
    summary: dict = {"usd": str(out), "textures": [], "rigs": {}, "warnings": []}
    stage = _new_stage(out, found, R)

    def texture(tag: str, src: Path) -> str:
        dst = out.with_name(f"{out.stem}_{tag}.exr")
        _write_latlong(src, dst)
        summary["textures"].append(str(dst))
        return "./" + dst.name

    def image_texture(tag: str, img: np.ndarray, meta=None) -> str:
        from iblkit.io import write_image
        dst = out.with_name(f"{out.stem}_{tag}.exr")
        write_image(dst, np.asarray(img, np.float32), metadata=meta)
        summary["textures"].append(str(dst))
        return "./" + dst.name

    rigs = []
    if sun is not None or env_src is not None:
        rigs.append(("sun_and_dome" if sun is not None else "dome", None))
    for p in light_files:
        rigs.append((_prim_name(p.parent.name if p.name == "lights.json" else p.stem), p))
    if probes_env is not None:
        rigs.append(("proxy", "proxy"))
    if ilf_path is not None:
        rigs.append(("ilf_nearest_probe", "ilf"))
    vset = UsdGeom.Scope.Define(stage, "/World/Lights").GetPrim().GetVariantSets().AddVariantSet("lighting")
    for name, path in rigs:
        vset.AddVariant(name)
        vset.SetVariantSelection(name)
        with vset.GetVariantEditContext():
            if path is None:
                summary["rigs"][name] = _sun_rig(stage, sun, env_src, R, texture)
            elif path == "proxy":
                summary["rigs"][name] = P.proxy_rig(stage, probes_env, None, name, image_texture, summary)
            elif path == "ilf":
                summary["rigs"][name] = P.ilf_rig(stage, ilf_path, scene, image_texture, summary)
            else:
                summary["rigs"][name] = _lights_rig(stage, path, R, name, texture, probes_env, image_texture,
                                                    summary)
    vset.SetVariantSelection(rigs[0][0])
    if scene is not None:
        summary.update(_scene_prims(stage, scene, found, out, summary))
    cam = (comp or {}).get("camera") or (scene or {}).get("camera")
    if cam and cam.get("vfov_deg") is not None:
        summary["camera"] = _camera(stage, cam)
    with atomic_output(out) as tmp:
        if not stage.GetRootLayer().Export(str(tmp)):
            raise IblkitError("USD could not write the file", path=out)
    return summary


def _new_stage(out: Path, found, R: np.ndarray):
    """An in-memory stage with /World as default prim; units, frames and conventions in its metadata."""
    from pxr import Gf, Usd, UsdGeom
    stage = Usd.Stage.CreateInMemory(out.name)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/World").GetPrim())
    layer = stage.GetRootLayer()
    layer.documentation = "iblkit export of " + str(found.root) + ". " + UNITS_NOTE
    layer.customLayerData = {"iblkit": {"units": "probe linear units (no photometric conversion)",
                                        "metersPerUnit": 1.0, "upAxis": "Y", "frame": "right-handed, +Y up",
                                        "dome_convention": "OpenEXR ImfEnvmap lat-long", "source": str(found.root),
                                        "positional": POSITIONAL_NOTE,
                                        "probe_to_world": Gf.Matrix3d(R.T.tolist())}}
    return stage


def _sun_rig(stage, sun, env_src, R, texture) -> list[str]:
    """The sun of sun.json as a DistantLight and the environment without it as a DomeLight."""
    prims = []
    if sun is not None:
        d = np.asarray(sun["direction"], np.float64)
        d = d if sun.get("frame") == "world" else R @ d
        L.distant_light(stage, "/World/Lights/Sun", d, float(sun["diameter_deg"]), sun["radiance"],
                        "the sun of sun.json: intensity × color = its radiance")
        prims.append("/World/Lights/Sun")
    if env_src is not None:
        L.dome_light(stage, "/World/Lights/Environment", texture("environment", env_src), R,
                     f"{env_src.name}: the environment" + (" without the sun" if sun else ""))
        prims.append("/World/Lights/Environment")
    return prims


def _camera(stage, cam: dict) -> str:
    """The plate camera and the render settings that give its resolution."""
    from pxr import Gf, Sdf, UsdRender
    G.plate_camera(stage, "/World/PlateCamera", cam)
    rs = UsdRender.Settings.Define(stage, "/Render/Settings")
    rs.CreateResolutionAttr(Gf.Vec2i(int(cam["width"]), int(cam["height"])))
    rs.CreatePixelAspectRatioAttr(1.0)
    rs.CreateCameraRel().SetTargets([Sdf.Path("/World/PlateCamera")])
    return "/World/PlateCamera"


def _lights_rig(stage, path: Path, R, name: str, texture, probes_env=None, image_texture=None,
                summary=None) -> list[str]:
    """A lights.json as DistantLights (one per cone light), its positional lights (version 2) as
    Rect/Sphere/mesh lights with the proxy baked without them, and its residual map as a dome."""
    from iblkit.lights import read_lights_json
    doc = read_lights_json(path)
    a = doc["arrays"]
    if doc.get("frame") == "world":
        R = np.eye(3)
    prims = []
    area = doc.get("area_lights") or []
    for i, spec in enumerate(area):
        info = P.positional_light(stage, f"/World/Lights/{_prim_name(spec.get('name') or f'area_{i}')}", spec)
        prims.append(info["prim"])
        if summary is not None:
            summary.setdefault("positional_lights", []).append(info)
    if area and probes_env is not None:
        # the rest of the room's light: the proxy baked with these lights' pixels left out (as the renderer does)
        prims += P.proxy_rig(stage, probes_env, area, name, image_texture, summary)
    for i in range(len(a["solid_angles"])):
        if not np.any(np.asarray(a["radiance"][i]) > 0):
            continue
        p = f"/World/Lights/L{i:03d}"
        L.distant_light(stage, p, R @ a["directions"][i], L.cone_angle_deg(float(a["solid_angles"][i])),
                        a["radiance"][i], f"light {i} of {path.name} ({doc.get('method')}): a cone of "
                        f"{float(a['solid_angles'][i]):.6g} sr")
        if a["illum"][i]:
            from pxr import Sdf
            stage.GetPrimAtPath(p).CreateAttribute("iblkit:illum", Sdf.ValueTypeNames.Bool).Set(True)
        prims.append(p)
    if doc.get("residual_map"):
        L.dome_light(stage, "/World/Lights/Residual", texture(f"{name}_residual", Path(doc["residual_map"])), R,
                     "the map left once the lights' sources were taken out")
        prims.append("/World/Lights/Residual")
    return prims


def _scene_prims(stage, scene: dict, found, out: Path, summary: dict) -> dict:
    from pxr import UsdGeom
    UsdGeom.Scope.Define(stage, "/World/Looks")
    UsdGeom.Scope.Define(stage, "/World/Scene")
    UsdGeom.Scope.Define(stage, "/World/AreaLights")
    objs, area = [], []
    ground = None
    for o in scene.get("objects", []):
        n = _prim_name(o["name"])
        mat = G.preview_material(stage, f"/World/Looks/{n}", o["material"])
        G.scene_object(stage, f"/World/Scene/{n}", o, mat)
        objs.append(f"/World/Scene/{n}")
        if o["name"] == "ground_plane" and o["kind"] == "rectangle":
            ground = o["rectangle"]
    for i, a in enumerate(scene.get("area_lights", [])):
        p = f"/World/AreaLights/{_prim_name(a.get('name') or f'area_{i}')}"
        L.area_light(stage, p, a)
        area.append(p)
    comp_dir = found.composite
    albedo = comp_dir / "albedo.exr" if comp_dir is not None else None
    cam = scene.get("camera")
    if ground is not None and albedo is not None and albedo.is_file() and cam and cam.get("vfov_deg"):
        from iblkit.io import read_json
        c = read_json(comp_dir / "composite.json", "composite file").get("camera") or cam
        g = G.ground_under_camera(c, ground["center"], ground["normal"])
        if g is not None:
            import shutil
            dst = out.with_name(f"{out.stem}_albedo.exr")
            from iblkit.io import atomic_output
            with atomic_output(dst) as tmp:
                shutil.copyfile(albedo, tmp)
            summary["textures"].append(str(dst))
            mat = G.preview_material(stage, "/World/Looks/LocalGround", {"type": "diffuse"}, "./" + dst.name)
            V, F, st = g
            mesh = G.define_mesh(stage, "/World/Scene/LocalGround", V + 1e-4 * np.asarray(ground["normal"]), F, st)
            G.bind(mesh.GetPrim(), mat)
            objs.append("/World/Scene/LocalGround")
    return {"objects": objs, "area_lights": area}
