"""Scene schema: the composite's own keys — the plate, a camera solved from it, the local scene, options.

A composite scene is the render scene plus these keys (``docs/scene-format.md``).
``iblkit render`` reads such a file too (it renders the objects and the light,
not the plate); ``iblkit composite`` uses all of it.
"""
from __future__ import annotations

from iblkit.render.schema.keys import COMPOSITE_MODES, COMPOSITE_OPTION_KEYS
from iblkit.render.schema.objects import local_surface
from iblkit.validate import check_keys, choice, err as _err, num, resolve


def composite_keys(raw: dict, base, src) -> dict:
    """The composite's keys of *raw*, checked and normalised (paths absolute)."""
    out = {"plate": None, "camera_points": None, "camera_vanishing": None, "local_scene": [],
           "options": composite_options(raw.get("composite", {}) or {}, src)}
    if raw.get("plate") is not None:
        out["plate"] = resolve(raw["plate"], base, "plate", src, what="plate image")
    for k in ("camera_points", "camera_vanishing"):
        if raw.get(k) is not None:
            out[k] = resolve(raw[k], base, k, src)
    if out["camera_points"] and out["camera_vanishing"]:
        raise _err("give camera correspondences or vanishing lines, not both", "camera_points", src)
    ls = raw.get("local_scene", []) or []
    if not isinstance(ls, list):
        raise _err("must be a list of surfaces", "local_scene", src)
    out["local_scene"] = [local_surface(s, base, src, f"local_scene[{i}]") for i, s in enumerate(ls)]
    return out


def composite_options(c: dict, src) -> dict:
    """``composite`` {mode, spp, albedo_iterations, albedo_spp}; absent values stay None (defaults apply)."""
    check_keys(c, COMPOSITE_OPTION_KEYS, "composite", src)
    out = {"mode": None, "spp": None, "albedo_iterations": None, "albedo_spp": None}
    if "mode" in c:
        out["mode"] = choice(c["mode"], COMPOSITE_MODES, "composite.mode", src)
    for k, hi in (("spp", 2 ** 24), ("albedo_spp", 2 ** 24), ("albedo_iterations", 20)):
        if k in c:
            out[k] = num(c[k], f"composite.{k}", src, lo=0 if k == "albedo_iterations" else 1, hi=hi, integer=True)
    return out
