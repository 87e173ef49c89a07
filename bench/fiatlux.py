"""Fiat Lux (chapter §6.2.3) on a scene-only shoot: bake time, render throughput, composite accuracy.

    python bench/fiatlux.py [SHOOT] [--spp N]

SHOOT defaults to ../shared/data/synthetic/fiatlux-dev. Every number is read
from the shoot's files (truth.json for checking only). Prints tables of

* baking the proxy for the shoot's probes (seconds), and the render throughput
  with the proxy environment against a distant map (the probe nearest the
  objects, same scene, same spp, measured in the same run);
* the composites — the proxy as the shoot gives it, the proxy plus the lights of
  ``iblkit lights --sources --scene``, and the peer: the probe nearest the
  objects' centroid as a distant map — on each object's pixels (mask > 0.99):
  mean / truth, the 4×4-block relative RMSE over blocks wholly inside objects,
  and the floor albedo (median) / truth.json's;
* the sources: the lamp's triangulation error and the power balance per probe.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "bench"))
from _table import print_table  # noqa: E402


def block_rmse(c, t, mask, b=4):
    """Relative RMSE of b×b block means over the blocks wholly inside *mask*."""
    h, w = (mask.shape[0] // b) * b, (mask.shape[1] // b) * b
    def blocks(a):
        return a[:h, :w].reshape(h // b, b, w // b, b, -1).mean(axis=(1, 3))
    inside = mask[:h, :w].reshape(h // b, b, w // b, b).all(axis=(1, 3))
    cb, tb = blocks(c)[inside], blocks(t)[inside]
    return float(np.sqrt(np.mean(((cb - tb) / np.maximum(tb, 1e-6)) ** 2))), int(inside.sum())


def composite(shoot: Path, scene: dict, spp: int, work: Path, tag: str) -> Path:
    """Run ``iblkit composite --shoot`` on a copy of *shoot* whose scene.json is *scene*."""
    d = work / tag
    d.mkdir()
    for p in shoot.iterdir():
        if p.name != "scene.json":
            os.symlink(p, d / p.name)
    (d / "scene.json").write_text(json.dumps(scene))
    out = work / f"{tag}_out"
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    subprocess.run([sys.executable, "-m", "iblkit.cli", "composite", "--shoot", str(d), "--out", str(out),
                    "--spp", str(spp), "--quiet"], check=True, env=env)
    return out


def metrics(shoot: Path, out: Path, truth: dict) -> dict:
    from iblkit.io import read_image
    c = read_image(out / "composite.exr")
    t = read_image(shoot / "truth.exr")
    res = {}
    allm = np.zeros(c.shape[:2], bool)
    for mf in sorted(shoot.glob("mask_*.exr")):
        m = read_image(mf)[..., 0] > 0.99
        allm |= m
        res[mf.stem[5:]] = float(np.mean(c[m].mean(0) / t[m].mean(0)))
    res["block_rmse"], res["blocks"] = block_rmse(c, t, allm)
    alb = json.loads((out / "composite.json").read_text())["albedo"]["median_albedo"]
    res["floor_albedo"] = (np.asarray(alb) / np.asarray(truth["walls_albedo"]["floor"])).tolist()
    return res


def render_throughput(shoot: Path, scene: dict, env: dict, truth: dict, spp: int) -> dict:
    """Samples per second rendering the shoot's objects and floor: proxy environment vs a distant map."""
    from iblkit.render.api import load_scene, render
    base = {k: v for k, v in scene.items() if k not in ("plate", "environment", "lights")}
    base["objects"] = [{**o, "mesh": str(shoot / o["mesh"])} for o in scene["objects"]]
    near = min(env["probes"], key=lambda p: np.linalg.norm(
        np.subtract(p["position"], np.mean([o["center"] for o in truth["objects"]], axis=0))))
    scenes = {}
    for tag, e in (("distant", {"file": near["file"], "mapping": near["mapping"]}),
                   ("proxy", {"probes": str(shoot / scene["environment"]["probes"]),
                              "proxy": str(shoot / scene["environment"]["proxy"])})):
        scenes[tag] = load_scene({**base, "environment": e})
        render(scenes[tag], spp=4, seed=0)            # compile the kernels (and bake) outside the timing
    out = {tag: 0.0 for tag in scenes}
    for _ in range(3):                                # interleaved, best of three (shared machines)
        for tag, sc in scenes.items():
            t = time.perf_counter()
            r = render(sc, spp=spp, seed=1)
            out[tag] = max(out[tag], r.image.shape[0] * r.image.shape[1] * spp / (time.perf_counter() - t))
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("shoot", nargs="?", default=str(ROOT / ".." / "shared" / "data" / "synthetic" / "fiatlux-dev"))
    ap.add_argument("--spp", type=int, default=64)
    a = ap.parse_args()
    shoot = Path(a.shoot).resolve()
    truth = json.loads((shoot / "truth.json").read_text())
    scene = json.loads((shoot / "scene.json").read_text())

    from iblkit._mitsuba import mitsuba
    mitsuba()
    from iblkit.fiatlux.bake import bake_probes
    from iblkit.fiatlux.extract import scene_sources
    from iblkit.fiatlux.proxy import read_proxy
    from iblkit.render.schema import read_scene_file, validate_scene
    spec = validate_scene(read_scene_file(shoot / "scene.json"), shoot, shoot / "scene.json")
    env = spec["environment"]
    t0, c0 = time.perf_counter(), time.process_time()
    bake = bake_probes(env, read_proxy(env["proxy"]))
    t_bake, c_bake = time.perf_counter() - t0, time.process_time() - c0

    lights, rep = scene_sources(shoot / "scene.json")
    thr_render = render_throughput(shoot, scene, env, truth, a.spp)
    work = Path(tempfile.mkdtemp(prefix="iblkit-fiatlux-"))
    try:
        from iblkit.lights.export import write_positional_lights_json
        lj = write_positional_lights_json(work / "lights.json", lights)
        # the peer: the probe nearest the objects' centroid, as a distant map
        centroid = np.mean([o["center"] for o in truth["objects"]], axis=0)
        k = int(np.argmin([np.linalg.norm(np.subtract(p["position"], centroid)) for p in env["probes"]]))
        distant = {**scene, "environment": {"file": env["probes"][k]["file"], "mapping": env["probes"][k]["mapping"]}}
        with_lights = {**scene, "lights": str(lj)}
        rows, thr = [], {}
        for tag, sc in (("proxy", scene), ("proxy + lights", with_lights), ("nearest probe, distant", distant)):
            t1 = time.perf_counter()
            out = composite(shoot, sc, a.spp, work, tag.replace(" ", "_").replace(",", ""))
            thr[tag] = time.perf_counter() - t1
            m = metrics(shoot, out, truth)
            rows.append([tag] + [f"{m[n]:.3f}" for n in m if n not in ("block_rmse", "blocks", "floor_albedo")]
                        + [f"{100 * m['block_rmse']:.1f} %", " ".join(f"{x:.3f}" for x in m["floor_albedo"]),
                           f"{thr[tag]:.0f}"])
            names = [n for n in m if n not in ("block_rmse", "blocks", "floor_albedo")]
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print_table(f"Fiat Lux bake ({shoot.name})", ["probes", "cells", "texel (m)", "bake wall (s)", "bake CPU (s)", "unseen cells"],
                [[len(env["probes"]), bake.report["cells"], bake.report["texel_size_m"], f"{t_bake:.2f}",
                  f"{c_bake:.2f}",
                  bake.report["unseen_cells"]]])
    print_table(f"composite vs truth ({a.spp} spp): object mean / truth, block RMSE, floor albedo / truth.json",
                ["light"] + [f"{n} mean" for n in names] + ["4×4 block RMSE", "floor albedo", "composite (s)"], rows)
    print_table("throughput vs the distant map (measured in this run)",
                ["render samples/s: distant", "proxy", "ratio", "composite time ratio: proxy", "proxy + lights"],
                [[f"{thr_render['distant']:.0f}", f"{thr_render['proxy']:.0f}",
                  f"{thr_render['proxy'] / thr_render['distant']:.2f}",
                  f"{thr['nearest probe, distant'] / thr['proxy']:.2f}",
                  f"{thr['nearest probe, distant'] / thr['proxy + lights']:.2f}"]])
    srows = []
    lamp = truth.get("lamp")
    for s, l in zip(rep["sources"], lights):
        err = (f"{100 * np.linalg.norm(np.subtract(l['center'], lamp['center'])):.2f} cm"
               if l["shape"] == "sphere" and lamp else "")
        srows.append([s["name"], s["shape"], ",".join(s["probes"]), f"{s.get('ray_gap_m', 0) * 100:.2f} cm", err,
                      s.get("model", ""),
                      " ".join(f"{b['probe']} {100 * b['relative_error']:.3f} %" + ("" if b["sees"] else " (rim)")
                               for b in s["power_balance"])])
    print_table("sources (power balance: the probes that see each source; (rim): in the ball's rim, not counted)",
                ["source", "shape", "probes", "ray gap", "lamp error", "model", "power balance per probe"], srows)
    from iblkit.fiatlux.bake import bake_probes as _bake, load_probe_image
    from iblkit.fiatlux.raycast import proxy_scene
    from iblkit.fiatlux.reproduce import compare_with_probe
    proxy = read_proxy(env["proxy"])
    lit = _bake(env, proxy, exclude_lights=lights)
    sc = proxy_scene(proxy)
    rrows = []
    for p in env["probes"]:
        r = compare_with_probe(p, load_probe_image(p), lit, sc, lights, size=64)
        rrows.append([p["name"], r["blocks"], f"{100 * r['noise_block']:.2f} %", f"{r['median_abs_z']:.2f}",
                      f"{100 * r['fraction_over_3']:.1f} %", " ".join(f"{x:.4f}" for x in r["total_ratio"])])
    print_table("each probe re-rendered from its position: bake without the sources + the lights, 4×4-pixel blocks",
                ["probe", "blocks", "block noise", "median |z|", "blocks > 3σ", "total model / image"], rrows)


if __name__ == "__main__":
    main()
