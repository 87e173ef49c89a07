"""Reading a composite: a scene file, or a shoot folder, into a :class:`CompositeScene`.

A composite scene is the render scene plus the composite's keys (the plate, the
local scene, options), checked by the one validator,
:func:`iblkit.render.schema.validate_scene`. A shoot folder is either a
captured shoot (``shoot.json`` + brackets: the light is recovered by the
capture and sun stages) or a *scene-only* shoot (``scene.json`` naming the
plate and a given light — a probe, an incident light field, probes on a
proxy). Ground-truth files of synthetic shoots are found under both naming
schemes (``truth_composite.exr``/``object_mask.exr`` and
``truth.exr``/``mask_<object>.exr``) and used for checking only.
"""
from __future__ import annotations

import copy
import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from iblkit.composite.camera import Camera, CameraSolve, camera_from_spec, read_points_csv, solve_camera_pnp
from iblkit.composite.lighting import Lighting, lighting_from_shoot, lighting_from_spec
from iblkit.composite.local_scene import local_surface_from_spec
from iblkit.errors import IblkitError


@dataclass
class CompositeScene:
    """Everything a composite needs, in memory.

    plate : (H, W, 3) float32 radiance (plate units). camera : :class:`Camera`.
    local : local surfaces. objects : scene-file object entries (absolute mesh paths).
    lighting : :class:`Lighting`. max_depth, seed : render settings.
    area_lights : the scene's ``area_lights`` (local light sources), rendered in every pass.
    version : the scene-file version the objects are written in (their rotations' meaning).
    options : the file's ``composite`` table (None where not given).
    """

    plate: np.ndarray
    camera: Camera
    local: list
    objects: list
    lighting: Lighting
    max_depth: int = 10
    seed: int = 0
    plate_path: str | None = None
    camera_solve: CameraSolve | None = None
    truth: dict = field(default_factory=dict)
    source: str | None = None
    area_lights: list = field(default_factory=list)
    version: int = 1
    options: dict = field(default_factory=dict)
    caustics: str = "auto"
    caustic_photons: int = 1 << 22


def scene_from_dict(d: dict, *, base, plate_path=None, lighting: Lighting | None = None, points=None,
                    source: str | None = None, vanishing=None) -> CompositeScene:
    """A composite scene from a scene dict (the scene schema plus the composite's keys).

    ``plate_path``, ``points`` (a correspondence CSV) and ``vanishing`` (a vanishing-line
    file) override the file's ``plate``, ``camera_points`` and ``camera_vanishing``;
    ``lighting`` (a shoot's recovered light) replaces the file's light. Relative paths
    resolve against *base*. See ``docs/scene-format.md`` for the schema.
    """
    from iblkit.render.schema import validate_scene
    base = Path(base)
    raw = dict(d)
    # paths given here are the caller's (the CLI's: relative to the working folder), not the scene's
    if plate_path is not None:
        raw["plate"] = str(Path(plate_path).resolve())
    if points is not None:
        raw["camera_points"] = str(Path(points).resolve())
    if vanishing is not None:
        raw["camera_vanishing"] = str(Path(vanishing).resolve())
        raw.pop("camera_points", None)
    spec = validate_scene(raw, base, source)
    comp = spec["composite"]
    if comp["plate"] is None:
        raise IblkitError("missing key 'plate' (the background photograph, linear HDR)", path=source)
    plate = read_plate(comp["plate"])
    camera, solve = _camera(raw, spec, plate.shape[:2], source)
    local = [local_surface_from_spec(s) for s in ([comp["ground_plane"]] if comp["ground_plane"] else [])
             + comp["local_scene"]]
    if not local:
        raise IblkitError("no local scene: give a 'ground_plane' or 'local_scene' surfaces", path=source)
    if lighting is None:
        lighting = lighting_from_spec(spec)
        if lighting.probe is None and lighting.environment is None and lighting.sun is None \
                and not spec["area_lights"]:
            raise IblkitError("the scene gives no light: 'environment' (the probe without the sun, in plate "
                              "units, or a positional light), 'sun' or 'area_lights'", path=source)
    r = spec["render"]
    return CompositeScene(plate=plate, camera=camera, local=local, lighting=lighting,
                          objects=_absolute_paths(raw.get("objects", []) or [], base),
                          area_lights=_absolute_paths(raw.get("area_lights", []) or [], base)
                          + _positional_lights(spec, raw),
                          max_depth=r["max_depth"], seed=r["seed"], caustics=r["caustics"],
                          caustic_photons=r["caustic_photons"],
                          plate_path=comp["plate"], camera_solve=solve, source=source,
                          version=spec["version"], options=comp["options"])


def _camera(raw, spec, plate_hw, source) -> tuple[Camera, CameraSolve | None]:
    """The plate camera: given, solved from correspondences, or from vanishing lines."""
    comp = spec["composite"]
    H, W = plate_hw
    if comp["camera_vanishing"]:
        return camera_from_vanishing_file(comp["camera_vanishing"], W, H), None
    if comp["camera_points"]:
        c = raw.get("camera", {}) or {}
        solve = solve_camera_from_points(comp["camera_points"], int(c.get("width", W)), int(c.get("height", H)),
                                         vfov_deg=c.get("vfov_deg"))
        return solve.camera, solve
    return camera_from_spec(spec["camera"], src=source), None


def _positional_lights(spec: dict, raw: dict) -> list[dict]:
    """The positional lights of a ``lights`` file (lights.json version 2) as scene ``area_lights`` entries
    (the validator appends them after the scene's own ``area_lights``)."""
    out = []
    for a in spec["area_lights"][len(raw.get("area_lights") or []):]:
        e = {"name": a["name"], "shape": a["shape"], "radiance": list(a["radiance"]), "illum": bool(a["illum"])}
        e.update({"vertices": a["polygon"]} if a["shape"] == "polygon" else
                 {"center": list(a["center"]), "radius": float(a["radius"])})
        out.append(e)
    return out


def _absolute_paths(entries: list, base: Path) -> list[dict]:
    """Scene entries (objects, area lights) with their mesh paths made absolute."""
    out = []
    for o in entries:
        o = copy.deepcopy(o)
        if isinstance(o.get("mesh"), str) and not os.path.isabs(o["mesh"]):
            o["mesh"] = str((base / o["mesh"]).resolve())
        out.append(o)
    return out


def read_plate(path) -> np.ndarray:
    """The background plate as (H, W, 3) float32 linear radiance; integer images are refused."""
    from iblkit.io import load_image
    img = load_image(path)
    if not img.is_float:
        raise IblkitError("the plate is an integer image, not linear radiance", path=path,
                          hint="give the plate as a linear HDR file (EXR/HDR/PFM) in the probe's units")
    px = img.pixels
    if px.shape[2] < 3:
        px = np.repeat(px[..., :1], 3, -1)
    return np.ascontiguousarray(px[..., :3], np.float32)


def load_composite_scene(path, points=None, vanishing=None) -> CompositeScene:
    """Read a composite scene file (TOML or JSON) → :class:`CompositeScene`."""
    from iblkit.render.schema import read_scene_file
    path = Path(path)
    return scene_from_dict(read_scene_file(path), base=path.parent, points=points, source=str(path),
                           vanishing=vanishing)


def read_shoot(folder, *, points=None, vanishing=None) -> CompositeScene:
    """A shoot folder → :class:`CompositeScene` with its truth files (for checking) attached.

    With ``shoot.json``: a captured shoot; its probe is assembled and its sun recovered
    (:func:`iblkit.composite.lighting.lighting_from_shoot`), its ``scene.json`` gives the
    camera, the local scene and the objects. Without: a scene-only shoot, whose
    ``scene.json`` also gives the light.
    """
    from iblkit.io import read_json
    from iblkit.render.schema import read_scene_file
    folder = Path(folder)
    shoot_json = folder / "shoot.json"
    if shoot_json.is_file():
        cal = read_json(shoot_json, "shoot file")
        scene_path = folder / cal.get("scene", "scene.json")
        if not scene_path.is_file():
            raise IblkitError("the shoot has no scene file (camera, ground plane, objects)", path=scene_path)
        cs = scene_from_dict(read_scene_file(scene_path), base=folder, plate_path=folder / cal.get("plate", "plate.exr"),
                             lighting=lighting_from_shoot(folder), points=points, source=str(scene_path),
                             vanishing=vanishing)
    elif (folder / "scene.json").is_file():
        cs = scene_from_dict(read_scene_file(folder / "scene.json"), base=folder, points=points,
                             source=str(folder / "scene.json"), vanishing=vanishing)
    else:
        raise IblkitError("not a shoot folder (no shoot.json and no scene.json)", path=folder,
                          hint="a captured shoot has shoot.json + brackets; a scene-only shoot has scene.json")
    cs.truth = truth_files(folder, [o.get("name") for o in cs.objects])
    return cs


def truth_files(folder, object_names=()) -> dict:
    """Paths of a synthetic shoot's ground truth (empty for a real shoot).

    Both layouts: sun shoots (``truth_composite.exr``, ``object_mask.exr``, ``ground_albedo.exr``,
    ``truth_composite_relnoise.exr``) and scene-only shoots (``truth.exr``,
    ``truth_nocaustics.exr``, ``mask_<object>.exr``, ``truth.json``); ``layout`` says which.
    """
    folder = Path(folder)
    t = {}
    for key, name in (("composite", "truth_composite.exr"), ("composite", "truth.exr"),
                      ("composite_nocaustics", "truth_nocaustics.exr"), ("plate", "plate.exr"),
                      ("albedo", "ground_albedo.exr"), ("object_mask", "object_mask.exr"),
                      ("relnoise", "truth_composite_relnoise.exr"), ("truth_json", "truth.json")):
        if key not in t and (folder / name).is_file():
            t[key] = str(folder / name)
    # the sun shoots' truth is a composite with its own noise map; a scene-only shoot's is a render
    t["layout"] = "sun" if (folder / "truth_composite.exr").is_file() else "scene-only"
    masks = {n: str(folder / f"mask_{n}.exr") for n in object_names if n and (folder / f"mask_{n}.exr").is_file()}
    if masks:
        t["object_masks"] = masks
    return t if "composite" in t else {}


def downsample_scene(cs: CompositeScene, factor: int) -> CompositeScene:
    """The same scene at 1/factor resolution: the plate box-downsampled (a box-filtered pixel of the
    small plate is the mean of the big one's), the camera's pixel grid divided, the field of view kept."""
    from iblkit.composite.metrics import box_downsample
    f = int(factor)
    if f == 1:
        return cs
    if f < 1 or cs.camera.width % f or cs.camera.height % f:
        raise IblkitError(f"downsample factor {factor} must divide the plate size "
                          f"{cs.camera.width}×{cs.camera.height}")
    cam = dataclasses.replace(cs.camera, width=cs.camera.width // f, height=cs.camera.height // f)
    return dataclasses.replace(cs, plate=box_downsample(cs.plate, f), camera=cam)


def solve_camera_from_points(points_csv, width: int, height: int, *, vfov_deg: float | None = None) -> CameraSolve:
    """``--points``: solve the plate camera from a CSV of x_px, y_px, X, Y, Z.

    With ≥ 6 points the focal length is solved too (the points replace the
    scene's camera; a solved field of view more than 2 % from ``vfov_deg`` is
    warned about); with 4–5 points ``vfov_deg`` is required and kept.
    """
    xy, XYZ = read_points_csv(points_csv)
    if len(xy) < 6 and vfov_deg is None:
        raise IblkitError(f"{len(xy)} correspondences and no known focal length: solving the focal length "
                          "needs at least 6", path=points_csv,
                          hint="mark 6 or more points, or give the camera's vfov_deg in the scene")
    try:
        sol = solve_camera_pnp(xy, XYZ, width, height, vfov_deg=vfov_deg if len(xy) < 6 else None)
    except IblkitError as e:
        raise IblkitError(e.message, path=points_csv, hint=e.hint) from None
    if sol.focal_solved and vfov_deg is not None and abs(sol.camera.vfov_deg / float(vfov_deg) - 1) > 0.02:
        sol.warnings.append(f"camera solve: the correspondences give vfov {sol.camera.vfov_deg:.2f}° but the scene "
                            f"says {float(vfov_deg):.2f}°; using the solved one")
    return sol


def camera_from_vanishing_file(path, width: int, height: int) -> Camera:
    """fSpy-style camera from a JSON file (see :func:`camera_from_vanishing_points`)::

        {"lines_a": [[[x1, y1], [x2, y2]], [[x1, y1], [x2, y2]]], "axis_a": "x",
         "lines_b": [[[x1, y1], [x2, y2]], [[x1, y1], [x2, y2]]], "axis_b": "z",
         "origin_px": [x, y], "length_point_px": [x, y], "length_m": 1.0, "length_axis": "x"}
    """
    from iblkit.composite.vanishing import camera_from_vanishing_points
    from iblkit.io import read_json
    from iblkit.validate import check_keys, num
    p = Path(path)
    v = read_json(p, "vanishing-line file")
    check_keys(v, {"lines_a", "lines_b", "axis_a", "axis_b", "origin_px", "length_point_px", "length_m",
                   "length_axis"}, "", p)
    for k in ("lines_a", "lines_b", "origin_px", "length_point_px", "length_m"):
        if k not in v:
            raise IblkitError(f"missing key {k!r}", path=p)
    try:
        return camera_from_vanishing_points(v["lines_a"], v["lines_b"], width, height, axis_a=v.get("axis_a", "x"),
                                            axis_b=v.get("axis_b", "z"), origin_px=v["origin_px"],
                                            length_point_px=v["length_point_px"],
                                            length_m=num(v["length_m"], "length_m", p, lo=0, lo_open=True),
                                            length_axis=v.get("length_axis"))
    except IblkitError as e:
        raise IblkitError(e.message, path=p, hint=e.hint) from None
