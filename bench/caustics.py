"""Caustic-pass benchmarks: ratios against plain path tracing and against Cycles, measured in this run.

1. Time to 5 % relative RMSE of the caustic irradiance, caustic pass (``caustics = photon``)
   vs path tracing alone (``caustics = path``), on the reference scene of
   tests/render/test_caustics_photon.py: a glass sphere (IOR 1.5, r = 0.3 m) on a white
   diffuse plane, 0.53° sun at 60° elevation. An orthographic camera looks straight down
   with 1 cm pixels aligned to the independent numpy reference's bins
   (tests/render/_numpy_caustics.py, 10⁷ rays); the sphere is hidden from the camera
   (``visible_to_camera = false``), so every pixel sees the plane, under the sphere too.
   Caustic irradiance of a render = π (render − direct) / ρ, the direct part from a long
   ``caustics = off`` render (next-event estimation only: it converges fast). RMSE over the
   pixels where the reference exceeds 10 % of its peak, relative to their mean. Path tracing
   alone runs at growing spp until the budget; its time to 5 % is extrapolated from its last
   RMSE with RMSE ∝ 1/√spp (said so in the table). Target: ≥ 20×.
2. render-xcheck against Cycles (the issue's bars): 512 spp, two seeds, full frame:
   4×4 blocks whose Cycles block σ (cycles_render_sigma.exr) ≤ 5 % of the value: none off by
   more than 25 %; our median per-pixel noise (|A − B|/√2 over the mean) inside
   sun_caustic_mask.png < 10 %. ``--xcheck-spp`` lowers the count for a quick look.
3. Denoising: render-xcheck at 64 spp, RMSE against Cycles' 4096-spp render with and without
   OIDN (target ≥ 4× lower).

Run: ``python bench/caustics.py [--xcheck-spp 512] [--skip-xcheck] [--budget 300]``.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

_HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(_HERE))
sys.path.insert(0, str(_HERE.parent / "tests" / "render"))
from _table import print_table  # noqa: E402
from _numpy_caustics import sphere_caustic  # noqa: E402

XCHECK = _HERE.parent / ".." / "shared" / "data" / "synthetic" / "render-xcheck"
EL = math.radians(60.0)
SUN = [0.0, math.sin(EL), math.cos(EL)]
R = 0.3
HALF_EXTENT, PX = 0.6, 120          # 1 cm pixels over [−0.6, 0.6]²
RHO = 1.0


def reference_scene(mode: str, photons: int = 1 << 22) -> dict:
    return {"camera": {"position": [0.0, 5.0, 0.0], "look_at": [0.0, 0.0, 0.0], "up": [0, 0, -1],
                       "projection": "orthographic", "ortho_height": 2 * HALF_EXTENT, "width": PX, "height": PX},
            "sun": {"direction": SUN, "diameter_deg": 0.53, "irradiance": 1.0},
            "objects": [
                {"name": "ball", "sphere": {"center": [0, R, 0], "radius": R}, "visible_to_camera": False,
                 "material": {"type": "glass", "ior": 1.5}},
                {"name": "floor", "rectangle": {"center": [0.0, 0.0, 0.0], "normal": [0, 1, 0], "size": [4.0, 4.0]},
                 "material": {"type": "diffuse", "reflectance": RHO}}],
            "render": {"caustics": mode, "caustic_photons": photons, "max_depth": 12}}


def _caustic_E(img, direct):
    # camera up = −Z: image row 0 is z = −0.6 … the reference's rows are z ascending too
    return math.pi * (img[..., 0].astype(np.float64) - direct) / RHO


def time_to_rmse(budget: float):
    from iblkit.render import render
    ref, _, _ = sphere_caustic([0, R, 0], R, ("glass", 1.5), SUN, math.radians(0.265), 1.0,
                               extent=HALF_EXTENT, bins=PX, n_rays=10_000_000, seed=1)
    sel = ref > 0.1 * ref.max()
    direct = render(reference_scene("off"), spp=1024, seed=99, aovs=()).image[..., 0].astype(np.float64)

    def rmse(img):
        e = _caustic_E(img, direct)
        return float(np.sqrt(np.mean((e[sel] - ref[sel]) ** 2)) / ref[sel].mean())

    rows = []
    photon_t = None
    render(reference_scene("photon", 1 << 16), spp=4, seed=0, aovs=())        # compile
    for p in (18, 19, 20, 21, 22, 23):
        t = time.perf_counter()
        img = render(reference_scene("photon", 1 << p), spp=16, seed=1, aovs=()).image
        dt = time.perf_counter() - t
        e = rmse(img)
        rows.append(["photon", f"2^{p} photons, 16 spp", f"{dt:.1f}", f"{100 * e:.2f} %"])
        if e <= 0.05 and photon_t is None:
            photon_t = dt
            break
    path_t, extrap = None, False
    spent = 0.0
    render(reference_scene("path"), spp=4, seed=0, aovs=())
    spp = 64
    while True:
        t = time.perf_counter()
        img = render(reference_scene("path"), spp=spp, seed=2, aovs=()).image
        dt = time.perf_counter() - t
        spent += dt
        e = rmse(img)
        rows.append(["path", f"{spp} spp", f"{dt:.1f}", f"{100 * e:.2f} %"])
        if e <= 0.05:
            path_t = dt
            break
        if spent + 4 * dt > budget:
            path_t, extrap = dt * (e / 0.05) ** 2, True
            break
        spp *= 4
    print_table("Caustic irradiance on the plane vs the numpy reference (cells > 10 % of peak): RMSE / mean",
                ["method", "setting", "seconds", "rel. RMSE"], rows)
    ratio = path_t / photon_t if photon_t else float("nan")
    print_table("Time to 5 % relative RMSE (target: caustic pass ≥ 20× faster)",
                ["caustic pass (s)", "path tracing alone (s)", "ratio"],
                [[f"{photon_t:.1f}" if photon_t else "not reached",
                  f"{path_t:.0f}" + (" (extrapolated, RMSE ∝ 1/√spp)" if extrap else ""), f"{ratio:.0f}×"]])
    return ratio


def xcheck(spp: int, modes=("photon", "path")):
    from iblkit.io import read_image
    from iblkit.render import load_scene, render
    from iblkit.render.xcheck import block_means, luminance
    sc = load_scene(XCHECK / "scene.json")
    ref = read_image(XCHECK / "cycles_render.exr").astype(np.float64)
    sig = read_image(XCHECK / "cycles_render_sigma.exr").astype(np.float64)
    mask = read_image(XCHECK / "sun_caustic_mask.png", channels=1)[..., 0] > 0.5
    rows = []
    for mode in modes:
        sc.spec["render"]["caustics"] = mode
        t = time.perf_counter()
        a, b = (render(sc, spp=spp, seed=s, aovs=()).image.astype(np.float64) for s in (1, 2))
        dt = (time.perf_counter() - t) / 2
        cb = luminance(block_means(ref))
        sb = np.sqrt(block_means(luminance(sig) ** 2) / 16)
        keep = sb <= 0.05 * np.maximum(cb, 1e-6)
        in_mask = block_means(mask.astype(np.float64)) > 0
        worst = []
        for img in (a, b):
            rel = np.abs(luminance(block_means(img)) / np.maximum(cb, 1e-6) - 1)
            worst.append((int((rel[keep] > 0.25).sum()), int((rel[keep & in_mask] > 0.25).sum()),
                          float(rel[keep].max())))
        ya, yb = luminance(a), luminance(b)
        noise = np.abs(ya - yb) / math.sqrt(2) / np.maximum((ya + yb) / 2, 1e-6)
        rows.append([mode, f"{dt:.0f}", f"{int(keep.sum())}/{keep.size}",
                     f"{worst[0][0]}, {worst[1][0]}", f"{worst[0][1]}, {worst[1][1]}",
                     f"{100 * max(w[2] for w in worst):.0f} %", f"{100 * np.median(noise[mask]):.1f} %",
                     f"{luminance((a + b) / 2)[mask].sum() / luminance(ref)[mask].sum():.3f}"])
    print_table(f"render-xcheck vs Cycles 4096 spp, {spp} spp per seed, seeds 1 and 2 "
                "(bars: 0 blocks off > 25 % where Cycles' block σ ≤ 5 %; median noise in mask < 10 %)",
                ["caustics", "s / render", "blocks kept", "off > 25 % (seed 1, 2)", "of them in mask",
                 "worst kept block", "median noise in mask", "mask sum ours/Cycles"], rows)


def denoise_xcheck(spp: int = 64):
    """RMSE against Cycles' 4096-spp render, with and without OIDN (``--denoise``)."""
    from iblkit.io import read_image
    from iblkit.render import load_scene, render
    from iblkit.render.denoise import denoise_oidn
    from iblkit.render.xcheck import luminance
    sc = load_scene(XCHECK / "scene.json")
    ref = read_image(XCHECK / "cycles_render.exr").astype(np.float64)
    mask = read_image(XCHECK / "sun_caustic_mask.png", channels=1)[..., 0] > 0.5
    res = render(sc, spp=spp, seed=1, aovs=("albedo", "normal"))
    t = time.perf_counter()
    den = denoise_oidn(res.image, res.aovs["albedo"], res.aovs["normal"]).astype(np.float64)
    dt = time.perf_counter() - t
    rows = []
    yr = luminance(ref)
    glint = yr > np.quantile(yr, 0.999)          # the sun disk seen in the mirror/glass: a few huge pixels
    for name, img in (("render", res.image.astype(np.float64)), ("render --denoise", den)):
        d = luminance(img) - yr
        keep = ~mask & ~glint
        rows.append([name, f"{np.sqrt(np.mean(d[keep] ** 2)) / yr[keep].mean():.4f}",
                     f"{np.sqrt(np.mean(d[~glint] ** 2)) / yr[~glint].mean():.4f}"])
    ratio = float(rows[0][1]) / float(rows[1][1])
    rows.append(["ratio (target ≥ 4)", f"{ratio:.2f}", f"{float(rows[0][2]) / float(rows[1][2]):.2f}"])
    print_table(f"OIDN on render-xcheck at {spp} spp vs Cycles 4096 spp (luminance RMSE / mean; denoise {dt:.1f} s)",
                ["image", "outside caustic mask", "whole frame"], rows)
    print("(both without the 0.1 % brightest Cycles pixels: the sun disk in the mirror and glass spheres)")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--xcheck-spp", type=int, default=512)
    ap.add_argument("--skip-xcheck", action="store_true")
    ap.add_argument("--budget", type=float, default=300.0, help="seconds path tracing alone may take")
    ap.add_argument("--xcheck-modes", default="photon,path", help="caustics modes rendered on render-xcheck")
    ap.add_argument("--skip-rmse", action="store_true")
    ap.add_argument("--skip-denoise", action="store_true")
    a = ap.parse_args(argv)
    if not a.skip_rmse:
        time_to_rmse(a.budget)
    if not a.skip_xcheck:
        xcheck(a.xcheck_spp, tuple(a.xcheck_modes.split(",")))
    if not a.skip_denoise:
        denoise_xcheck()


if __name__ == "__main__":
    main()
