"""Benchmark: the whole ``iblkit composite --shoot`` on sun-dev at 640×360.

For each sample count (64, 256, 1024 spp by default) it runs the command in a
fresh process (assembly, sun recovery, albedo, both renders, composite,
outputs) and prints wall time, CPU time, peak memory (max RSS of the child)
and the errors against the Cycles truth (``truth_composite.exr``,
``ground_albedo.exr``) as defined in :mod:`iblkit.composite.metrics`.
The peer is the Cycles ground truth itself (2048 spp, two 1024-spp halves):
its own noise, RMS of the two halves' difference, is printed beside ours.

    python bench/composite.py [--spp 64,256,1024] [--shoot DIR] [--downsample 1]

Targets (issue 5): under 3 minutes on 2 cores for a result within the 3 %
bar (image), 5 % (shadows), 3 % (albedo median).
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def truth_noise(shoot: Path) -> dict:
    """The truth's own relative RMS noise (half-difference of its two seeds) over the image and shadows."""
    import numpy as np
    from iblkit.composite.metrics import shadow_region, unconverged_truth
    from iblkit.io import read_image
    T = read_image(shoot / "truth_composite.exr")
    N = read_image(shoot / "truth_composite_relnoise.exr")
    P = read_image(shoot / "plate.exr")
    M = read_image(shoot / "object_mask.exr")[..., 0]
    bad = unconverged_truth(shoot / "truth_composite.exr", shoot / "truth_composite_relnoise.exr", float(P.max()))
    sd = N * T  # (A − B)/2, which has the variance of the truth's own noise, ((A + B)/2 − E)
    ok = ~bad
    sh = shadow_region(T, P, M) & ok
    rms = lambda m: float(np.sqrt(np.sum(sd[m] ** 2) / np.sum(T[m] ** 2)))
    return {"image": rms(ok), "shadow": rms(sh)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shoot", default=str((ROOT / ".." / "shared" / "data" / "synthetic" / "sun-dev").resolve()))
    ap.add_argument("--spp", default="64,256,1024")
    ap.add_argument("--downsample", type=int, default=1)
    ap.add_argument("--keep", help="folder to keep the outputs in")
    a = ap.parse_args()
    shoot = Path(a.shoot)
    if not (shoot / "shoot.json").is_file():
        print(f"shoot not found: {shoot}")
        return 1
    spps = [int(x) for x in a.spp.split(",")]
    rows = []
    for spp in spps:
        out = Path(a.keep) / f"spp{spp}" if a.keep else Path(tempfile.mkdtemp(prefix=f"bench_composite_{spp}_"))
        cmd = [sys.executable, "-m", "iblkit.cli", "composite", "--shoot", str(shoot), "--out", str(out),
               "--spp", str(spp), "--downsample", str(a.downsample), "--json"]
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        p = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if p.returncode != 0:
            print(f"spp {spp}: failed (exit {p.returncode})\n{p.stderr[-2000:]}")
            return 1
        s = json.loads(p.stdout.strip().splitlines()[-1])
        t = s["stats"].get("truth", {})
        rows.append({"spp": spp, "wall_s": wall, "cpu_s": (after.ru_utime + after.ru_stime) -
                     (before.ru_utime + before.ru_stime), "peak_mb": after.ru_maxrss / 1024,
                     "timings": s["stats"]["timings"], **t})
        print(f"spp {spp:5d}: {wall:6.1f} s wall, image {100 * t.get('rel_rmse_image', float('nan')):.2f} %, "
              f"shadows {100 * t.get('rel_rmse_shadow', float('nan')):.2f} %, albedo "
              f"{100 * t.get('albedo_median_rel_error', float('nan')):.2f} %", flush=True)
    tn = truth_noise(shoot)
    from iblkit._mitsuba import variant
    print(f"\niblkit composite --shoot {shoot.name} ({640 // a.downsample}×{360 // a.downsample}), "
          f"Mitsuba variant {variant()}, {os.cpu_count()} CPUs")
    hdr = ("spp", "wall s", "cpu s", "peak MB", "albedo s", "renders s", "image %", "shadow %", "objects %",
           "albedo med %", "image/bar", "shadow/bar", "albedo/bar", "fireflies", "image all %")
    print(" | ".join(f"{h:>10}" for h in hdr))
    for r in rows:
        tm = r["timings"]
        vals = (r["spp"], r["wall_s"], r["cpu_s"], r["peak_mb"], tm["albedo_s"],
                tm["render_without_s"] + tm["render_with_s"], 100 * r["rel_rmse_image"],
                100 * r["rel_rmse_shadow"], 100 * r["rel_rmse_objects"], 100 * r["albedo_median_rel_error"],
                r["rel_rmse_image"] / 0.03, r["rel_rmse_shadow"] / 0.05, r["albedo_median_rel_error"] / 0.03,
                r.get("excluded_composite_pixels", 0), 100 * r["rel_rmse_image_all"])
        print(" | ".join(f"{v:>10.0f}" if i in (0, 13) else f"{v:>10.2f}" for i, v in enumerate(vals)))
    print(f"\npeer: the Cycles truth's own noise (2048 spp, RMS half-difference): image {100 * tn['image']:.2f} %, "
          f"shadows {100 * tn['shadow']:.2f} %; pixels excluded from the errors: truth unconverged or sun glint "
          f"{rows[-1].get('excluded_truth_pixels')}, plus our own fireflies (column 'fireflies'); 'image all %' "
          f"keeps every pixel (dominated by the sub-pixel sun glint in the mirror sphere)")
    print("cpu s < 2 × wall s means the 2 cores were shared with other work during the run")
    ok = [r for r in rows if r["rel_rmse_image"] < 0.03 and r["rel_rmse_shadow"] < 0.05 and
          r["albedo_median_rel_error"] < 0.03]
    if ok:
        best = min(ok, key=lambda r: r["wall_s"])
        print(f"fastest run within all bars: {best['spp']} spp in {best['wall_s']:.0f} s "
              f"({best['wall_s'] / 180:.2f} × the 3-minute target)")
    else:
        print("no run within all bars")
    return 0


if __name__ == "__main__":
    sys.exit(main())
