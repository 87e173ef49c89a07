"""Renderer benchmarks (issue 4): ratios against the named peers, measured in this run.

1. Throughput: ``iblpath`` vs Mitsuba's own ``path`` on the render-xcheck scene, envmap only
   (no sun), same max_depth and spp, alternating runs, best of N (kernels compiled first).
   Bar: ≥ 0.8× ``path``'s samples per second.
2. Noise, the chapter's §6.2.1 "speckled" claim: the render-xcheck geometry with its diffuse
   objects (the mirror and glass spheres removed: their sun caustics are fireflies in *every*
   method and would swamp the RMSE) lit by
     a. probe_nosun (env_latlong.exr) + the explicit 0.53° sun (iblpath's disk light),
     b. probe_complete = the same map with the sun disk painted in (area-weighted per texel,
        ``iblkit.render.paint_disk``), envmap importance-sampled (Mitsuba's ``envmap``),
     c. probe_complete found by BSDF sampling only (what a path tracer without environment
        importance sampling does: the chapter's setting),
   at 16, 64, 256 spp; RMSE against a converged explicit-sun reference, relative to the mean.
   Bar: explicit ≥ 10× lower RMSE than the painted map at 16 spp (the chapter's setting, c.;
   b. is reported alongside).
3. Cross-check against Cycles (render-xcheck): the full 480×270 frame, block RMSE (4×4),
   median per-pixel error, README patches, the sun disk seen in the mirror / glass sphere
   (their brightest Cycles pixel, rendered alone at 2^20 spp), and, for comparison, Mitsuba's
   ``path`` with a delta ``directional`` sun ("as a new user would").
4. Time to a given RMSE vs Cycles: needs ``bpy``; skipped with a note where it is absent.

Run: ``python bench/render.py [--xcheck-spp 1024] [--quick]``. Prints tables.
"""
from __future__ import annotations

import argparse
import copy
import json
import time
from pathlib import Path

import sys as _sys

_sys.path.insert(0, str(Path(__file__).resolve().parent))   # bench/_table.py, also when imported
from _table import print_table  # noqa: E402

import numpy as np

XCHECK = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "synthetic" / "render-xcheck"




def _raw():
    raw = json.loads((XCHECK / "scene.json").read_text())
    raw["_base_dir"] = str(XCHECK.resolve())
    return raw


def bench_throughput(spp=64, repeats=3):
    from iblkit._mitsuba import mitsuba
    from iblkit.render import load_scene
    from iblkit.render.build import build_mitsuba_scene
    mi = mitsuba()
    raw = _raw()
    raw.pop("sun")
    ms, ours, _ = build_mitsuba_scene(load_scene(raw), ())
    path = mi.load_dict({"type": "path", "max_depth": raw["render"]["max_depth"]})
    best = {"path": np.inf, "iblpath": np.inf}
    means = {}
    for name, it in (("path", path), ("iblpath", ours)):
        np.array(mi.render(ms, integrator=it, spp=4, seed=0))     # compile
    for _ in range(repeats):
        for name, it in (("path", path), ("iblpath", ours)):
            t = time.perf_counter()
            img = np.array(mi.render(ms, integrator=it, spp=spp, seed=1))
            best[name] = min(best[name], time.perf_counter() - t)
            means[name] = img[..., :3].mean()
    n = 480 * 270 * spp
    rows = [[k, f"{best[k]:.2f}", f"{n / best[k] / 1e6:.2f}", f"{means[k]:.5f}"] for k in best]
    ratio = best["path"] / best["iblpath"]
    rows.append(["ratio iblpath/path", "", f"{ratio:.3f}", f"bar ≥ 0.8: {'met' if ratio >= 0.8 else 'NOT met'}"])
    print_table(f"Throughput, render-xcheck envmap only, max_depth {raw['render']['max_depth']}, {spp} spp, "
           f"{mi.variant()}, best of {repeats}", ["integrator", "seconds", "Msamples/s", "mean radiance"], rows)
    return ratio


def bench_noise(spps=(16, 64, 256), ref_spp=2048, crop=(100, 100, 64, 160)):
    from iblkit.io import read_image
    from iblkit.render import paint_disk, render
    raw = _raw()
    raw["objects"] = [o for o in raw["objects"] if o["material"]["type"] == "diffuse"]
    env = read_image(XCHECK / "env_latlong.exr")
    sun = raw["sun"]
    complete = paint_disk(env, sun["direction"], sun["diameter_deg"], sun["radiance"], convention="blender")
    explicit = copy.deepcopy(raw)
    explicit["environment"]["file"] = env
    painted = copy.deepcopy(raw)
    painted["environment"]["file"] = complete
    painted.pop("sun")
    bsdf_only = copy.deepcopy(painted)
    bsdf_only["render"]["env_sampling"] = "bsdf"
    t = time.perf_counter()
    ref = render(explicit, spp=ref_spp, seed=12345, aovs=(), crop=crop).image.astype(np.float64)
    t_ref = time.perf_counter() - t
    # the reference's own noise, from a second, independent half
    rows, ratios = [], {}
    for spp in spps:
        e = {}
        for name, sc in (("explicit", explicit), ("painted_IS", painted), ("painted_bsdf", bsdf_only)):
            img = render(sc, spp=spp, seed=spp, aovs=(), crop=crop).image
            e[name] = float(np.sqrt(np.mean((img - ref) ** 2)) / ref.mean())
        ratios[spp] = (e["painted_IS"] / e["explicit"], e["painted_bsdf"] / e["explicit"])
        rows.append([spp, f"{e['explicit']:.4f}", f"{e['painted_IS']:.4f}", f"{e['painted_bsdf']:.4f}",
                     f"{ratios[spp][0]:.2f}", f"{ratios[spp][1]:.1f}"])
    print_table(f"Noise: relative RMSE vs an explicit-sun reference ({ref_spp} spp, {t_ref:.0f} s), crop {crop}, "
           "diffuse objects of render-xcheck",
           ["spp", "nosun+explicit sun", "painted, env IS", "painted, BSDF only", "IS/explicit",
            "BSDF/explicit"], rows)
    r16 = ratios[spps[0]]
    print(f"bar (explicit ≥ 10× lower at {spps[0]} spp) against the chapter's alternative — the sun in the "
          f"map, found by the randomized indirect (BSDF) rays (§6.2.1): {'met' if r16[1] >= 10 else 'NOT met'} "
          f"({r16[1]:.1f}×).\nAgainst a painted map that is importance-sampled (Mitsuba's envmap picks the disk's "
          f"texels in proportion to their power, ignoring cosine and visibility): {r16[0]:.2f}× — the explicit "
          f"sun is still better, but by far less than 10×; the rest of both errors is the sky's sampling noise.")
    return ratios


def _mitsuba_path_directional(spp, seed=3):
    """The render-xcheck scene as a new Mitsuba user builds it: path + directional sun."""
    from iblkit._mitsuba import mitsuba
    from iblkit.render import load_scene
    from iblkit.render.build import build_mitsuba_scene
    mi = mitsuba()
    raw = _raw()
    sun = raw.pop("sun")
    ms, _, _ = build_mitsuba_scene(load_scene(raw), ())
    # rebuild with a directional emitter added (irradiance = L·Ω)
    omega = 2 * np.pi * (1 - np.cos(np.radians(sun["diameter_deg"] / 2)))
    d = {"type": "scene", "sun": {"type": "directional", "direction": (-np.asarray(sun["direction"])).tolist(),
                                  "irradiance": {"type": "rgb", "value": (np.asarray(sun["radiance"]) * omega).tolist()}}}
    for i, s in enumerate(ms.shapes()):
        d[f"s{i}"] = s
    for i, e in enumerate(ms.emitters()):
        if not e.is_environment():
            continue
        d["env"] = e
    d["sensor"] = ms.sensors()[0]
    scene2 = mi.load_dict(d)
    path = mi.load_dict({"type": "path", "max_depth": raw["render"]["max_depth"]})
    # the same (multi-jittered) sampler and pass sizes as ours, so neither gets more samples
    from iblkit.render.api import pass_schedule
    passes = pass_schedule(spp, 480 * 270)
    acc = sum(q * np.array(mi.render(scene2, integrator=path, spp=q, seed=seed * 7919 + k))[..., :3]
              for k, q in enumerate(passes))
    return acc / sum(passes)


def bench_xcheck(spp=1024, disk_spp=1 << 20):
    from iblkit.io import read_image
    from iblkit.render import load_scene, render
    from iblkit.render.xcheck import compare_binned, luminance, render_halves, sphere_sun_pixel
    ref = read_image(XCHECK / "cycles_render.exr")
    sigma = read_image(XCHECK / "cycles_render_sigma.exr")
    mask = read_image(XCHECK / "sun_caustic_mask.png", channels=1)[..., 0] > 0.5
    sc = load_scene(XCHECK / "scene.json")
    t = time.perf_counter()
    ours, ours_sigma = render_halves(sc, spp, seeds=(11, 12))
    t_ours = time.perf_counter() - t
    t = time.perf_counter()
    base_a, base_b = _mitsuba_path_directional(spp // 2, 3), _mitsuba_path_directional(spp // 2, 4)
    base, base_sigma = (base_a + base_b) / 2, np.abs(base_a - base_b) / 2
    t_base = time.perf_counter() - t
    rows = []
    for name, img, s_, sec in (("iblpath (ours)", ours, ours_sigma, t_ours),
                               ("Mitsuba path + directional", base, base_sigma, t_base)):
        m = compare_binned(img, ref, mask, sigma, ours_sigma=s_)
        rows.append([name, spp, f"{sec:.0f}", f"{m['block_rel_rmse']:.4f}", f"{m['block_rel_rmse_all']:.4f}",
                     f"{m['cycles_noisy_blocks_fraction'] * 100:.2f} % + {m['ours_noisy_blocks_fraction'] * 100:.2f} %",
                     f"{m['noisy_blocks_sum_ratio']:.2f}", f"{m['median_rel'] * 100:.3f} %",
                     f"{m['p99_rel'] * 100:.2f} %", f"{m['caustic_mask_sum_ratio']:.3f}"])
    print_table("render-xcheck vs Cycles 4096 spp (outside sun_caustic_mask); bars: block ≤ 0.02, median ≤ 1 %",
           ["renderer", "spp", "s", "block rel RMSE (4×4)", "…incl. firefly blocks",
            "firefly blocks (Cycles + own σ > 5 %)", "their sum ratio", "median |ΔY|/Y", "p99",
            "caustic-mask sum ratio"], rows)
    patches = {"ground front-left": ((235, 265), (20, 110)), "ground front-right": ((235, 265), (370, 460)),
               "ground mid-right": ((170, 200), (380, 460)), "diffuse sphere": ((135, 157), (137, 159)),
               "Suzanne": ((185, 205), (228, 252)), "red box": ((95, 125), (80, 110)),
               "blue box": ((70, 110), (345, 370)), "sky": ((0, 40), (0, 480))}
    prow = []
    for k, ((a, b), (c, d)) in patches.items():
        r = ours[a:b, c:d].mean((0, 1)) / ref[a:b, c:d].mean((0, 1))
        prow.append([k] + [f"{x:.4f}" for x in r])
    print_table("Patch mean ratio ours / Cycles", ["patch", "R", "G", "B"], prow)
    drows = []
    raw = _raw()
    sun = raw["sun"]
    spheres = {"mirror sphere": ((122, 234), (-0.15, 0.3, -0.6), "mirror", disk_spp, 4),
               "glass sphere": ((136, 317), (0.75, 0.3, 0.2), "glass", 2 * disk_spp, 4)}
    for name, ((r, c), centre, kind, n_spp, n_seeds) in spheres.items():
        vals = [float(luminance(render(sc, spp=n_spp, seed=s, aovs=(), crop=(r, c, 1, 1)).image[0, 0]))
                for s in range(1, n_seeds + 1)]
        v, err = float(np.mean(vals)), float(np.std(vals) / np.sqrt(n_seeds))
        ana = float(luminance(sphere_sun_pixel((r, c), centre, 0.3, sun["direction"], sun["diameter_deg"],
                                               sun["radiance"], kind, n=1 << 21)))
        yc = float(luminance(ref[r, c]))
        sc_rel = float(luminance(sigma[r, c]) / yc)
        drows.append([name, f"({r}, {c})", f"{v:.1f} ± {err:.1f}", f"{ana:.1f}", f"{yc:.1f} ± {sc_rel * yc:.1f}",
                      f"{v / ana:.3f}", f"{v / yc:.3f}", f"{luminance(base[r, c]):.2f}"])
    print_table(f"Sun disk seen in the spheres: luminance of the pixel holding it; ours = mean of 4 renders "
           f"of {disk_spp}–{2 * disk_spp} spp; analytic = numpy ray trace of an exact sphere "
           "(iblkit.render.xcheck.sphere_sun_pixel, 2M rays); Cycles ± its sigma map",
           ["sphere", "pixel", "ours", "analytic", "Cycles", "ours/analytic", "ours/Cycles",
            "path+directional"], drows)
    return rows


def bench_cycles():
    print("\n## Time to a given RMSE vs Cycles\nmeasured by bench/render_cycles.py (`make bench` runs it; it "
          "drives Blender's Cycles through bpy when that is importable and skips with a note otherwise).")
    return None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--xcheck-spp", type=int, default=1024)
    ap.add_argument("--quick", action="store_true", help="fewer samples everywhere (a smoke run)")
    ap.add_argument("--only", choices=["throughput", "noise", "xcheck", "cycles"], default=None)
    a = ap.parse_args(argv)
    if not XCHECK.is_dir():
        print(f"render-xcheck data not found at {XCHECK}: nothing to benchmark")
        return 0
    from iblkit._mitsuba import mitsuba
    print(f"iblkit renderer benchmarks — Mitsuba {mitsuba().__version__}, variant {mitsuba().variant()}")
    if a.only in (None, "throughput"):
        bench_throughput(spp=16 if a.quick else 64, repeats=2 if a.quick else 5)
    if a.only in (None, "noise"):
        bench_noise(ref_spp=256 if a.quick else 2048)
    if a.only in (None, "xcheck"):
        bench_xcheck(spp=64 if a.quick else a.xcheck_spp, disk_spp=1 << (16 if a.quick else 20))
    if a.only in (None, "cycles"):
        bench_cycles()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
