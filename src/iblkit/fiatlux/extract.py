"""``iblkit lights --sources --scene scene.json``: a scene's probes → positional area lights (lights.json v2).

Writes, into the output folder, ``lights.json`` (version 2: world-frame area
and sphere lights, ``illum``), ``sources.json`` (the report: per source its
probes, triangulated point and ray gap, shape, and the power balance per
probe; per probe its regions; the bake's report: atlas resolution, unseen
cells, how well overlapping probes agree) and ``proxy_unseen.obj`` (the
unseen proxy points, a point cloud), and with a proxy ``proxy_coverage.exr`` /
``proxy_radiance.exr`` (which probe each proxy cell came from, seen from the
mean probe position: :mod:`iblkit.fiatlux.proxy_panorama`). Everything is computed before anything is
written, so bad input leaves no output.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from iblkit.errors import IblkitError


def read_probe_regions(path, n_probes: int) -> list:
    """``{"regions": [{"probe": K, "polygon": [[x, y], …]}, …]}`` → [(K, polygon (M, 2), path)]."""
    from iblkit.io import read_json
    doc = read_json(path, "regions file")
    regs = doc.get("regions") if isinstance(doc, dict) else None
    if not isinstance(regs, list) or not regs:
        raise IblkitError('expected a non-empty list under "regions"', path=path,
                          hint='{"regions": [{"probe": 0, "polygon": [[x, y], …]}, …]} in probe pixels')
    out = []
    for k, r in enumerate(regs):
        if not isinstance(r, dict) or "polygon" not in r or "probe" not in r:
            raise IblkitError(f'region {k} needs "probe" (an index into the scene\'s probes) and "polygon"',
                              path=path)
        pk = r["probe"]
        if isinstance(pk, bool) or not isinstance(pk, int) or not 0 <= pk < n_probes:
            raise IblkitError(f"region {k}: probe {pk!r} is not one of the scene's {n_probes} probes (0 … "
                              f"{n_probes - 1})", path=path)
        try:
            poly = np.asarray(r["polygon"], dtype=np.float64)
        except (TypeError, ValueError):
            raise IblkitError(f"region {k}: polygon must be a list of [x, y] numbers", path=path) from None
        out.append((pk, poly, str(path)))
    return out


def scene_sources(scene_path, *, regions=None, illum: bool = True, **threshold):
    """Compute the positional lights of a scene's probes → (lights, report); writes nothing."""
    from iblkit.fiatlux.arealights import probe_regions, source_lights
    from iblkit.fiatlux.bake import load_probe_image
    from iblkit.fiatlux.proxy import check_inside, read_proxy
    from iblkit.render.schema import read_scene_file, validate_scene
    sp = Path(scene_path)
    spec = validate_scene(read_scene_file(sp), sp.parent, sp)
    env = spec.get("environment")
    if env is None or env["kind"] != "probes":
        raise IblkitError("the scene's environment has no probes with positions", path=sp,
                          hint='give "environment": {"probes": "probes.json", "proxy": "room.obj"}')
    probes = env["probes"]
    proxy = read_proxy(env["proxy"]) if env.get("proxy") else None
    if proxy is not None:
        check_inside(proxy, [p["position"] for p in probes], [p["name"] for p in probes], sp)
    images = [load_probe_image(p) for p in probes]
    regs = read_probe_regions(regions, len(probes)) if regions is not None else None
    bake = None
    if proxy is not None:
        # first: the bake refuses probes whose positions contradict their images
        from iblkit.fiatlux.bake import bake_probes
        bake = bake_probes(env, proxy, images=images, source=sp)
    per_probe = probe_regions(probes, images, regs, **threshold)
    lights, rep = source_lights(env, per_probe, proxy, illum=illum, images=images)
    cov = None
    if bake is not None:
        from iblkit.fiatlux.proxy_panorama import coverage_latlong
        cov = coverage_latlong(bake, proxy)
    report = {"scene": str(sp.resolve()), "sources": rep,
              "bake": None if bake is None else {k: v for k, v in bake.report.items()},
              "unseen_points": [] if bake is None else bake.atlas.centre[bake.unseen].tolist(),
              "coverage_maps": None if cov is None else {k: cov.pop(k) for k in ("coverage", "radiance")},
              "coverage": cov,
              "regions": [{"probe": p["name"], "count": len(r),
                           "pixels": [x.pixels for x in r]} for p, r in zip(probes, per_probe)],
              "max_power_balance_error": max((b["relative_error"] for s in rep for b in s["power_balance"]),
                                             default=0.0)}
    return lights, report


def _write_points(path, points) -> Path:
    """The proxy points no probe saw (the unseen mask, as an OBJ point cloud any 3-D viewer opens)."""
    from iblkit.io import atomic_output
    with atomic_output(path) as tmp:
        tmp.write_text("# proxy texel centres no probe saw (filled from the nearest seen texel)\n"
                       + "".join(f"v {x:.4f} {y:.4f} {z:.4f}\n" for x, y, z in points))
    return path


def write_scene_sources(scene_path, out_dir, **kw) -> dict:
    """:func:`scene_sources`, then lights.json (v2) and sources.json in *out_dir*; returns {name: path}."""
    from iblkit.io import write_json
    from iblkit.lights.export import write_positional_lights_json
    lights, report = scene_sources(scene_path, **kw)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    unseen = report.pop("unseen_points")
    maps = report.pop("coverage_maps")
    files = {}
    if maps is not None:
        # which probe each proxy cell came from, as a panorama (iblkit.fiatlux.proxy_panorama)
        from iblkit.io import write_image
        files["coverage"] = str(write_image(out / "proxy_coverage.exr", maps["coverage"]))
        files["radiance"] = str(write_image(out / "proxy_radiance.exr", maps["radiance"]))
        report["coverage"].update(file="proxy_coverage.exr", radiance_file="proxy_radiance.exr",
                                  mapping="latlong", channels="R: dominant probe index (-1 unseen), "
                                  "G: its share of the blend weight, B: 1 where no probe saw the cell")
    files.update({"json": str(write_positional_lights_json(out / "lights.json", lights)),
             "report": str(write_json(out / "sources.json", report, indent=1)),
             "unseen": str(_write_points(out / "proxy_unseen.obj", unseen))})
    return {"files": files, "lights": len(lights), **report}
