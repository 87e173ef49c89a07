"""Incident-light-field benchmarks on the ilf-dev shoot (chapter §6.2.4), ratios against named peers.

1. Throughput: the ilf-dev scene (table, card captured in the field, the three objects; caustics
   off) lit by the ILF vs the same scene lit by a distant map (the probe nearest the objects'
   centroid as a lat-long ``envmap``, Mitsuba's importance sampling), equal spp, kernels compiled
   first, best of 2. Bar: ILF ≥ 0.5× the distant map's samples per second.
2. Noise at equal time: a crop around the objects, the ILF with its importance sampling (per-probe
   CDFs around the triangulated lights' feet, MIS with the BSDF) vs found by BSDF sampling only,
   the BSDF-only run given the importance-sampled run's wall time (time budget); RMSE against the
   importance-sampled method at 64× the samples, relative to the reference's mean. Bar: ≥ 10×.
3. Accuracy against Cycles (truth_nocaustics.exr) over the diffuse objects' pixels (mask > 0.99),
   all RGB values together: relative RMSE and each object's mean ratio, for the ILF and for the
   single nearest probe used as a distant map. Bars: ILF ≤ 8 % and every mean within 4 %;
   single probe ≥ 3× worse.

4. The composite (``iblkit composite`` on ilf-dev as a scene-only shoot, caustics off): the same
   metrics for the ILF composite and the single-probe composite, and the Fig. 6.28 figure
   (ILF composite | one probe | Cycles truth).

Run: ``python bench/ilf.py [--spp 256] [--quick] [--composite DIR | --only-composite]``. Prints tables.
"""
from __future__ import annotations

import argparse
import json
import sys as _sys
import tempfile
import time
from pathlib import Path

_sys.path.insert(0, str(Path(__file__).resolve().parent))
from _table import print_table  # noqa: E402

import numpy as np  # noqa: E402

DEV = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "synthetic" / "ilf-dev"
CROP = (55, 95, 120, 150)          # rows, cols, height, width around the three objects (320 × 240 plate)


def dev_scene(env, spp, caustics="off", env_sampling="importance"):
    """ilf-dev as a render scene: local scene (table 0.5, card captured in the field) + objects."""
    from iblkit.ilf import captured_in
    sc = json.loads((DEV / "scene.json").read_text())
    truth = json.loads((DEV / "truth.json").read_text())["scene_notes"]["local_scene_materials"]
    objs = []
    for o in sc["local_scene"]:
        mat = truth[o["mesh"]]
        V = _obj_vertices(DEV / o["mesh"])
        captured = "ilf" in env and captured_in(DEV / env["ilf"], {"mesh": {"vertices": V}})
        objs.append({"name": o["name"], "mesh": str(DEV / o["mesh"]), "material": mat,
                     **({"captured": True} if captured else {})})
    objs += [{"name": o["name"], "mesh": str(DEV / o["mesh"]), "material": o["material"]} for o in sc["objects"]]
    return {"camera": sc["camera"], "environment": env, "objects": objs, "_base_dir": str(DEV),
            "render": {"max_depth": sc["render"].get("max_depth", 10), "spp": spp, "caustics": caustics,
                       "env_sampling": env_sampling}}


def _obj_vertices(path):
    return np.array([[float(x) for x in ln.split()[1:4]] for ln in open(path) if ln.startswith("v ")])


def nearest_probe_map(tmp):
    """The probe nearest the objects' centroid, as a lat-long distant map (iblkit convention)."""
    from iblkit.ilf import read_ilf
    from iblkit.io import write_image
    sc = json.loads((DEV / "scene.json").read_text())
    c = np.mean([_obj_vertices(DEV / o["mesh"]).mean(axis=0) for o in sc["objects"]], axis=0)
    f = read_ilf(DEV / "ilf.json")
    i, j = f.nearest_probe(c)
    p = Path(tmp) / "nearest_probe_latlong.exr"
    write_image(p, f.probe_latlong(i, j, 256))
    return {"file": str(p), "mapping": "latlong", "convention": "iblkit"}, (i, j)


def _render(scene, spp, seed=1, crop=None, budget=None):
    from iblkit.render.api import render
    t = time.perf_counter()
    r = render(scene, spp=spp, seed=seed, aovs=(), crop=crop, time_budget=budget)
    return r, time.perf_counter() - t


def throughput(env_ilf, env_map, spp):
    rows, rate = [], {}
    for name, env in (("ILF", env_ilf), ("distant map (nearest probe)", env_map)):
        _render(dev_scene(env, spp), spp, seed=1)                     # compile (kernels are per spp)
        best = min(_render(dev_scene(env, spp), spp, seed=s)[1] for s in (2, 3))
        rate[name] = 320 * 240 * spp / best
        rows.append([name, spp, f"{best:.2f}", f"{rate[name] / 1e6:.3f}"])
    ratio = rate["ILF"] / rate["distant map (nearest probe)"]
    rows.append(["ratio ILF / map", "", "", f"{ratio:.2f}× (bar ≥ 0.5×)"])
    print_table("1. Throughput, equal spp (samples/s)", ["environment", "spp", "seconds", "Msamples/s"], rows)
    return ratio


def equal_time_noise(env_ilf, spp):
    """Kernels are compiled per spp, so each method's rate is measured warm at the spp it then runs."""
    crop = CROP
    ref, _ = _render(dev_scene(env_ilf, spp * 64), spp * 64, seed=9, crop=crop)
    _render(dev_scene(env_ilf, spp), spp, seed=5, crop=crop)                     # compile
    ims, t_is = _render(dev_scene(env_ilf, spp), spp, seed=1, crop=crop)
    probe_spp = 4 * spp
    bs = lambda n, seed: _render(dev_scene(env_ilf, n, env_sampling="bsdf"), n, seed=seed, crop=crop)  # noqa: E731
    bs(probe_spp, 5)
    _, t_probe = bs(probe_spp, 6)
    n_b = max(1, int(round(probe_spp * t_is / t_probe)))
    bs(n_b, 7)                                                                    # compile at that spp
    bsdf, t_b = bs(n_b, 1)
    R = ref.image
    rm = lambda x: float(np.sqrt(np.mean((x - R) ** 2)) / R.mean())  # noqa: E731
    e_is, e_b = rm(ims.image), rm(bsdf.image)
    print_table(f"2. Equal-time noise on the objects' crop (reference: importance sampling at {spp * 64} spp)",
                ["sampling", "spp", "seconds", "rel. RMSE"],
                [["ILF importance + MIS", ims.spp, f"{t_is:.2f}", f"{e_is:.4f}"],
                 ["BSDF only", bsdf.spp, f"{t_b:.2f}", f"{e_b:.4f}"],
                 ["ratio BSDF / importance", "", "", f"{e_b / e_is:.1f}× (bar ≥ 10×)"]])
    return e_b / e_is


def accuracy(env_ilf, env_map, spp):
    from iblkit.io import read_image
    truth = read_image(DEV / "truth_nocaustics.exr")
    names = [o["name"] for o in json.loads((DEV / "scene.json").read_text())["objects"]
             if o["material"]["type"] == "diffuse"]
    masks = {n: read_image(DEV / f"mask_{n}.exr")[..., 0] > 0.99 for n in names}
    allm = np.any(np.stack(list(masks.values())), axis=0)
    rows, out = [], {}
    for label, env in (("ILF", env_ilf), ("nearest probe as distant map", env_map)):
        r, t = _render(dev_scene(env, spp), spp, seed=4)
        img = r.image
        e = float(np.sqrt(np.mean((img[allm] - truth[allm]) ** 2)) / truth[allm].mean())
        means = {n: float(img[m].mean() / truth[m].mean()) for n, m in masks.items()}
        out[label] = e
        rows.append([label, spp, f"{e:.4f}"] + [f"{means[n]:.3f}" for n in names])
    rows.append(["ratio probe / ILF", "", f"{out['nearest probe as distant map'] / out['ILF']:.1f}× (bar ≥ 3×)"]
                + [""] * len(names))
    print_table("3. Against Cycles truth_nocaustics (diffuse objects, mask > 0.99)",
                ["lighting", "spp", "rel. RMSE"] + [f"mean {n}" for n in names], rows)
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--spp", type=int, default=256, help="spp of the accuracy renders")
    ap.add_argument("--noise-spp", type=int, default=8, help="spp of the equal-time noise run (reference 64×)")
    ap.add_argument("--quick", action="store_true", help="small spp everywhere")
    ap.add_argument("--composite", metavar="DIR", help="also run the composites (section 4) and write the figure")
    ap.add_argument("--only-composite", action="store_true", help="run section 4 only")
    a = ap.parse_args()
    if a.quick:
        a.spp, a.noise_spp = 32, 4
    env_ilf = {"ilf": "ilf.json", "outside": "clamp"}
    if not a.only_composite:
        with tempfile.TemporaryDirectory() as tmp:
            env_map, ij = nearest_probe_map(tmp)
            print(f"nearest probe to the objects' centroid: (i, j) = {ij}")
            throughput(env_ilf, env_map, 16)
            equal_time_noise(env_ilf, a.noise_spp)
            accuracy(env_ilf, env_map, a.spp)
    if a.composite or a.only_composite:
        composites(a.spp, Path(a.composite or "ilf_composite_out"))



# --------------------------------------------------------------------------- 4. the composite (Fig. 6.28)

def _shoot_copy(dst: Path, environment: dict | None = None):
    """ilf-dev as a scene-only shoot with caustics off (for truth_nocaustics), optionally another light."""
    import shutil
    dst.mkdir(parents=True, exist_ok=True)
    for p in DEV.iterdir():
        if p.name != "scene.json":
            (dst / p.name).symlink_to(p.resolve(), target_is_directory=p.is_dir())
    sc = json.loads((DEV / "scene.json").read_text())
    sc.setdefault("render", {})["caustics"] = "off"
    if environment is not None:
        sc["environment"] = environment
    (dst / "scene.json").write_text(json.dumps(sc, indent=1))
    return dst, shutil


def composites(spp, out: Path):
    """The ILF composite and the single-probe composite of ilf-dev against truth_nocaustics; the figure."""
    from iblkit.composite import composite_shoot
    from iblkit.io import read_image, tonemap_srgb, write_image
    from iblkit.io.preview import auto_exposure
    out.mkdir(parents=True, exist_ok=True)
    truth = read_image(DEV / "truth_nocaustics.exr")
    names = [o["name"] for o in json.loads((DEV / "scene.json").read_text())["objects"]
             if o["material"]["type"] == "diffuse"]
    masks = {n: read_image(DEV / f"mask_{n}.exr")[..., 0] > 0.99 for n in names}
    allm = np.any(np.stack(list(masks.values())), axis=0)
    with tempfile.TemporaryDirectory() as tmp:
        env_map, _ = nearest_probe_map(tmp)
        results = {}
        for label, env in (("ILF", None), ("nearest probe as distant map", env_map)):
            shoot, _ = _shoot_copy(Path(tmp) / label.replace(" ", "_"), env)
            t = time.perf_counter()
            res = composite_shoot(shoot, out / label.replace(" ", "_"), spp=spp, figure=True, seed=1)
            img = res.composite
            e = float(np.sqrt(np.mean((img[allm] - truth[allm]) ** 2)) / truth[allm].mean())
            results[label] = (img, e, {n: float(img[m].mean() / truth[m].mean()) for n, m in masks.items()},
                              res.stats.get("no_light_pixels"), time.perf_counter() - t)
    rows = [[k, spp, f"{e:.4f}"] + [f"{means[n]:.3f}" for n in names] + [nl, f"{t:.0f}"]
            for k, (_, e, means, nl, t) in results.items()]
    ratio = results["nearest probe as distant map"][1] / results["ILF"][1]
    rows.append(["ratio probe / ILF", "", f"{ratio:.1f}× (bar ≥ 3×)"] + [""] * (len(names) + 2))
    print_table("4. Composite (iblkit composite, caustics off) against truth_nocaustics, diffuse objects",
                ["lighting", "spp", "rel. RMSE (bar ≤ 0.08)"] + [f"mean {n} (bar ±4 %)" for n in names]
                + ["no-light px (plate kept)", "seconds"], rows)
    ev = auto_exposure(truth)
    panels = [tonemap_srgb(results["ILF"][0], ev), tonemap_srgb(results["nearest probe as distant map"][0], ev),
              tonemap_srgb(truth, ev)]
    fig = np.concatenate([np.pad(p, ((0, 0), (0, 4), (0, 0)), constant_values=1.0) for p in panels], axis=1)
    write_image(out / "ilf_fig6_28.png", np.clip(fig, 0, 1))
    print(f"figure (ILF composite | single nearest probe | Cycles truth): {out / 'ilf_fig6_28.png'}")
    return results


if __name__ == "__main__":
    main()
