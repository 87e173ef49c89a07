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
   The blocks that are off are listed with what the independent numpy tracer puts there
   (:func:`xcheck_off_blocks`): the sun caustic Cycles' 4096 spp do not hold.
3. The extra time a composite takes with the caustic pass (sun-dev, glass-dev; auto vs off).
4. glass-dev (bench/shoots/glass-dev): its test's numbers at more samples.
Denoising is measured by bench/denoise.py.

Run: ``python bench/caustics.py [--xcheck-spp 512] [--skip-xcheck] [--budget 300] [--skip-rmse]
[--skip-composite-time] [--skip-glass-dev]``.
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
        if mode == "photon":
            photon_img = (a + b) / 2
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
    if "photon" in modes:
        xcheck_off_blocks(photon_img)


def _xcheck_caustic_radiance(sc, alb, H=270, W=480, S=4):
    """The numpy tracer's sun caustics of render-xcheck's mirror and glass spheres on the ground, as
    the radiance ρ E / π a pixel sees (footprint mean of S×S rays), and the map itself (1 cm bins)."""
    sun = sc.spec["suns"][0]
    E = np.asarray(sun["radiance"]) * 2 * math.pi * sun["one_minus_cos"]
    ext, bins = 2.0, 400
    emap = np.zeros((bins, bins))
    for k, (c, mat) in enumerate([((-0.15, 0.3, -0.6), ("mirror", 0.9)), ((0.75, 0.3, 0.2), ("glass", 1.5))]):
        e, _, _ = sphere_caustic([0, 0.3, 0], 0.3, mat, sun["direction"], math.radians(0.265), 1.0, extent=ext,
                                 bins=bins, n_rays=4_000_000, seed=21 + k)
        emap += np.roll(np.roll(e, int(round(c[2] / 0.01)), axis=0), int(round(c[0] / 0.01)), axis=1)

    def on_ground(P, ok):
        ix, iz = np.floor((P[..., 0] + ext) / 0.01).astype(int), np.floor((P[..., 2] + ext) / 0.01).astype(int)
        ok = ok & (ix >= 0) & (ix < bins) & (iz >= 0) & (iz < bins)
        tc = np.clip(np.floor((P[..., 0] + 4) * 64).astype(int), 0, 511)
        tr = np.clip(np.floor((P[..., 2] + 4) * 64).astype(int), 0, 511)
        e = np.where(ok, emap[np.clip(iz, 0, bins - 1), np.clip(ix, 0, bins - 1)], 0.0)
        return alb[tr, tc] * e[..., None] * E / math.pi

    from iblkit.render.xcheck import pinhole_directions
    cam = {"position": (0.0, 1.3, 4.2), "look_at": (0.0, 0.35, 0.0), "up": (0.0, 1.0, 0.0), "vfov_deg": 40.0,
           "width": W, "height": H}         # render-xcheck's camera (its README)
    pos = np.array(cam["position"])
    direct, mirrored = np.zeros((H, W, 3)), np.zeros((H, W, 3))
    cm = np.array([-0.15, 0.3, -0.6])
    for k in range(S * S):
        cols, rows = np.meshgrid(np.arange(W) + (k % S + 0.5) / S, np.arange(H) + (k // S + 0.5) / S)
        d = pinhole_directions(cam, cols, rows)
        down = d[..., 1] < 0
        direct += on_ground(pos + d * (-pos[1] / np.where(down, d[..., 1], -1.0))[..., None], down) / (S * S)
        # seen in the mirror sphere (0.9): reflect at the sphere, then to the ground
        oc = pos - cm
        b = d @ oc
        disc = b * b - (oc @ oc - 0.09)
        hit = disc > 0
        p = pos + d * (-b - np.sqrt(np.maximum(disc, 0.0)))[..., None]
        n = (p - cm) / 0.3
        d2 = d - 2 * (d * n).sum(-1, keepdims=True) * n
        dn = hit & (d2[..., 1] < 0)
        mirrored += 0.9 * on_ground(p + d2 * (-p[..., 1] / np.where(dn, d2[..., 1], -1.0))[..., None], dn) / (S * S)
    return direct, mirrored


def xcheck_off_blocks(img):
    """The blocks off by > 25 % (Cycles' block σ ≤ 5 %) in *img* (ours, 512 spp), against what the
    independent numpy tracer puts there and what Cycles holds of it (sun_only − sun_only_nocaustics)."""
    from iblkit.io import read_image
    from iblkit.render import load_scene, render
    from iblkit.render.xcheck import block_means, luminance
    sc = load_scene(XCHECK / "scene.json")
    ref = read_image(XCHECK / "cycles_render.exr").astype(np.float64)
    sig = read_image(XCHECK / "cycles_render_sigma.exr").astype(np.float64)
    cyc_caustic = (read_image(XCHECK / "cycles_sun_only.exr").astype(np.float64)
                   - read_image(XCHECK / "cycles_sun_only_nocaustics.exr").astype(np.float64))
    mask = read_image(XCHECK / "sun_caustic_mask.png", channels=1)[..., 0] > 0.5
    res = render(sc, spp=4, seed=0, aovs=("mask",))
    idx, names = res.aovs["index"], res.object_names
    alb = read_image(XCHECK / "ground_albedo.png").astype(np.float64)
    direct, mirrored = _xcheck_caustic_radiance(sc, alb)
    ground, mirror = idx == names.index("ground"), idx == names.index("sphere_mirror")
    numpy_caustic = np.where(ground[..., None], direct, 0.0) + np.where(mirror[..., None], mirrored, 0.0)
    cb = luminance(block_means(ref))
    keep = np.sqrt(block_means(luminance(sig) ** 2) / 16) <= 0.05 * np.maximum(cb, 1e-6)
    off = keep & (np.abs(luminance(block_means(img)) / np.maximum(cb, 1e-6) - 1) > 0.25)
    rows = []
    for i, j in zip(*np.nonzero(off)):
        sl = (slice(4 * i, 4 * i + 4), slice(4 * j, 4 * j + 4))
        o, c = luminance(img[sl]).mean(), luminance(ref[sl]).mean()
        what = names[np.bincount(idx[sl].ravel() + 1).argmax() - 1] if (idx[sl] >= 0).any() else "sky"
        rows.append([f"({4 * i}, {4 * j})", what, f"{mask[sl].mean():.2f}", f"{o:.3f}", f"{c:.3f}", f"{o - c:.3f}",
                     f"{luminance(numpy_caustic[sl]).mean():.3f}", f"{luminance(cyc_caustic[sl]).mean():.3f}"])
    print_table("render-xcheck blocks off by > 25 % (Cycles' block σ ≤ 5 %): the light we add is the sun caustic "
                "the numpy tracer predicts, which Cycles' render lacks (luminance, block means)",
                ["block (row, col)", "first hit", "in mask", "ours", "Cycles", "ours − Cycles",
                 "numpy caustic", "Cycles' caustic (sun_only − nocaustics)"], rows)


def composite_time(spp: int = 64):
    """Extra time a composite takes with the caustic pass: sun-dev (its mirror sphere) at 1/2 size and
    glass-dev, ``caustics`` auto (photon pass) vs off, the same spp (a warm-up run compiles first)."""
    sys.path.insert(0, str(_HERE.parent / "tests" / "composite"))
    from _fixtures import downsampled_scene, truth_lighting
    from iblkit.composite import composite_scene
    rows = []
    for name, shoot, f in (("sun-dev 320×180", XCHECK.parent / "sun-dev", 2),
                           ("glass-dev 320×180", _HERE / "shoots" / "glass-dev", 1)):
        lighting = truth_lighting(shoot)
        secs = {}
        for mode in ("off", "auto", "off", "auto"):          # the first pair warms the kernels up
            cs = downsampled_scene(shoot, f, lighting)
            cs.caustics = mode
            t = time.perf_counter()
            composite_scene(cs, None, spp=spp, figure=False)
            secs[mode] = time.perf_counter() - t
        rows.append([name, f"{secs['off']:.1f}", f"{secs['auto']:.1f}", f"{secs['auto'] - secs['off']:+.1f}",
                     f"{secs['auto'] / secs['off']:.2f}×"])
    print_table(f"Composite time with the caustic pass (auto) vs without (off), {spp} spp",
                ["shoot", "off (s)", "auto (s)", "extra (s)", "ratio"], rows)


def glass_dev(spp: int):
    """glass-dev's numbers (tests/composite/test_glass_dev.py's checks) at *spp*: the test's own
    code, run with more samples, its printed lines shown."""
    import os
    import subprocess
    env = dict(os.environ, IBLKIT_GLASS_DEV_SPP=str(spp))
    env["PYTHONPATH"] = os.pathsep.join([str(_HERE.parent / "src"), env.get("PYTHONPATH", "")])
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-s", "-p", "no:cacheprovider",
                        str(_HERE.parent / "tests" / "composite" / "test_glass_dev.py")],
                       capture_output=True, text=True, env=env, check=False)
    print(f"## glass-dev at {spp} spp (tests/composite/test_glass_dev.py)")
    for line in r.stdout.splitlines():
        if line.startswith("glass-dev") or "passed" in line or "failed" in line:
            print(line)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--xcheck-spp", type=int, default=512)
    ap.add_argument("--skip-xcheck", action="store_true")
    ap.add_argument("--budget", type=float, default=300.0, help="seconds path tracing alone may take")
    ap.add_argument("--xcheck-modes", default="photon,path", help="caustics modes rendered on render-xcheck")
    ap.add_argument("--skip-rmse", action="store_true")
    ap.add_argument("--skip-composite-time", action="store_true")
    ap.add_argument("--skip-glass-dev", action="store_true")
    ap.add_argument("--glass-dev-spp", type=int, default=256)
    a = ap.parse_args(argv)
    if not a.skip_rmse:
        time_to_rmse(a.budget)
    if not a.skip_xcheck:
        xcheck(a.xcheck_spp, tuple(a.xcheck_modes.split(",")))
    if not a.skip_composite_time:
        composite_time()
    if not a.skip_glass_dev:
        glass_dev(a.glass_dev_spp)


if __name__ == "__main__":
    main()
