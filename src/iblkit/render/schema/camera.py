"""Scene schema: the camera (look-at or OpenCV K + pose) and the render options."""
from __future__ import annotations

import math

import numpy as np

from iblkit.render.schema.keys import CAMERA_KEYS, CAUSTICS, PIXEL_FILTERS, RENDER_KEYS
from iblkit.validate import check_keys, choice, err as _err, num, vec


def camera(c, src) -> dict:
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


def render_options(r, src) -> dict:
    check_keys(r, RENDER_KEYS, "render", src)
    out = {"spp": None if r.get("spp") is None else num(r["spp"], "render.spp", src, lo=1, hi=2 ** 24,
                                                         integer=True),
           "max_depth": num(r.get("max_depth", 10), "render.max_depth", src, lo=-1, hi=1024, integer=True),
           "seed": num(r.get("seed", 0), "render.seed", src, lo=0, hi=2 ** 31 - 1, integer=True),
           "rr_depth": num(r.get("rr_depth", 5), "render.rr_depth", src, lo=1, hi=1024, integer=True),
           "pass_spp": num(r.get("pass_spp", 16), "render.pass_spp", src, lo=1, hi=2 ** 16, integer=True),
           "time_budget": None,
           "env_sampling": choice(r.get("env_sampling", "importance"), ("importance", "bsdf"),
                                  "render.env_sampling", src),
           "caustics": choice(r.get("caustics", "auto"), CAUSTICS, "render.caustics", src),
           # photons traced from the disk lights per render (the caustic pass's budget)
           "caustic_photons": num(r.get("caustic_photons", 1 << 22), "render.caustic_photons", src, lo=1 << 10,
                                  hi=1 << 30, integer=True)}
    if out["max_depth"] == 0:
        raise _err("must be −1 (unbounded) or ≥ 1", "render.max_depth", src)
    if r.get("time_budget") is not None:
        out["time_budget"] = num(r["time_budget"], "render.time_budget", src, lo=0, lo_open=True)
    return out
