"""Benchmark of ``iblkit sun`` (§6.2.1) and of its irradiance integration.

1. End to end: ``iblkit sun`` (a subprocess, imports included) on a 1024² probe and a 512² gray
   sphere made from the Cycles sun-dev shoot (its float probe upsampled 2×, clipped as the
   1/1000 s bracket clips; its white-sphere render), target < 5 s on 2 cores; plus the
   recovered sun against the shoot's truth.
2. Irradiance integration throughput (normals × probe elements per second): the brute-force
   chunked matrix product and the horizon-culled exact sum, both exact.
3. Spherical-harmonic order 2 (Ramamoorthi & Hanrahan) and order 8 against the exact sum: time
   and error, with and without the sun in the probe.

Usage: python bench/sun.py [--quick]
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SUN_DEV = (ROOT / ".." / "shared" / "data" / "synthetic" / "sun-dev").resolve()


def _timed(fn, *a, repeat=1, **k):
    best, out = float("inf"), None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn(*a, **k)
        best = min(best, time.perf_counter() - t)
    return best, out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="smaller normal sets for sections 2-3")
    args = ap.parse_args()
    if not SUN_DEV.is_dir():
        print(f"needs {SUN_DEV}", file=sys.stderr)
        return 2
    from iblkit.io import read_image, write_image
    from iblkit.sun import (angle_between_deg, diffuse_irradiance, diffuse_irradiance_culled,
                            diffuse_sphere_normals, harmonic_fill, mirrorball_pixel_directions,
                            probe_flux_elements, sh_diffuse_irradiance, sphere_tiles)

    meta = json.loads((SUN_DEV / "shoot.json").read_text())
    truth = json.loads((SUN_DEV / "truth.json").read_text())
    cal = meta["calibration"]
    mirror, refl, lens = (np.array(cal[k]) for k in ("mirror_reflectivity", "gray_reflectance", "lens_ratio"))
    probe512 = read_image(SUN_DEV / "probe_float.exr")
    gray = read_image(SUN_DEV / "gray_float.exr")
    clip = meta["saturation_dn"] / min(meta["exposures"].values()) * lens / mirror
    rows = []

    # ---- 1. end to end ------------------------------------------------------------------------
    probe = np.repeat(np.repeat(probe512, 2, axis=0), 2, axis=1)
    never = np.any(probe > clip, axis=-1)
    probe = np.minimum(probe, clip)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        write_image(tmp / "probe.exr", probe * mirror / lens)     # back to camera units (DN/s)
        write_image(tmp / "gray.exr", gray * refl / lens)
        write_image(tmp / "mask.png", never.astype(np.float32))
        cmd = [sys.executable, "-m", "iblkit.cli", "sun", "--probe", str(tmp / "probe.exr"),
               "--probe-mask", str(tmp / "mask.png"), "--diffuse", str(tmp / "gray.exr"),
               "--reflectance", ",".join(map(str, refl)), "--mirror-reflectivity", ",".join(map(str, mirror)),
               "--lens-ratio", ",".join(map(str, lens)), "--out", str(tmp / "out"), "--json"]
        t = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.perf_counter() - t
        if proc.returncode:
            print(proc.stderr, file=sys.stderr)
            return 1
        doc = json.loads(proc.stdout)
    ratio = np.array(doc["radiance"]) / np.array(truth["sun_radiance_dn"])
    err = angle_between_deg(doc["direction"], truth["sun_direction"])
    print("1. iblkit sun end to end, 1024² probe + 512² gray sphere (subprocess, imports included)")
    print(f"   wall {wall:.2f} s (target < 5 s on 2 cores): {'met' if wall < 5 else 'NOT met'}")
    print(f"   radiance / truth ({ratio[0]:.4f}, {ratio[1]:.4f}, {ratio[2]:.4f}), direction {err:.3f}° off, "
          f"RMS {100 * doc['rms_error']:.2f} %/px, {100 * doc['rms_error_block4']:.2f} % on 4×4 means")

    # ---- 2. throughput ----------------------------------------------------------------------------
    m = 512
    nrm, cov = diffuse_sphere_normals(m)
    on = cov > 0
    n_all = nrm[on]
    tiles = sphere_tiles(m)[on]
    _, sa = mirrorball_pixel_directions(1024)
    sun_px = np.zeros(probe.shape[:2], bool)
    sun_px[never] = True
    nosun = harmonic_fill(probe, np.asarray(sun_px), valid=sa > 0)
    sub = np.arange(0, n_all.shape[0], 64 if args.quick else 16)
    print("\n2. irradiance integration, normals × probe elements per second (exact sums)")
    print(f"   {'method':<34}{'normals':>9}{'elements':>10}{'time s':>9}{'G pairs/s':>11}{'max rel err':>13}")
    ref_sub = {}
    for size in (None, 256, 128):
        d, fl = probe_flux_elements(nosun, size=size)
        tb, eb = _timed(diffuse_irradiance, n_all[sub], d, fl)
        ref_sub[size] = eb
        label = f"{1024 if size is None else size}² probe"
        print(f"   {'brute force, ' + label:<34}{sub.size:>9}{d.shape[0]:>10}{tb:>9.3f}"
              f"{sub.size * d.shape[0] / tb / 1e9:>11.2f}{'(ref)':>13}")
        if size is not None:
            tc, ec = _timed(diffuse_irradiance_culled, n_all, d, fl, tiles)
            e = np.abs(ec[sub] / eb - 1).max()
            print(f"   {'horizon-culled, ' + label:<34}{n_all.shape[0]:>9}{d.shape[0]:>10}{tc:>9.3f}"
                  f"{n_all.shape[0] * d.shape[0] / tc / 1e9:>11.2f}{e:>13.1e}")
            rows.append((size, tc))
    for size in (256, 128):
        r = np.abs(ref_sub[size] / ref_sub[None] - 1)
        print(f"   block merging to {size}² vs every 1024² pixel: RMS {np.sqrt((r ** 2).mean()):.1e}, "
              f"max {r.max():.1e}")

    # ---- 3. spherical harmonics -----------------------------------------------------------------
    print("\n3. spherical harmonics vs the exact sum (white sphere, interior normals of the 512² sphere)")
    print(f"   {'probe':<20}{'method':<16}{'time s':>9}{'× exact time':>14}{'RMS rel err':>13}{'max rel err':>13}")
    interior = (cov >= 1)[on]
    for name, img in (("with the sun", probe512), ("sun filled", None)):
        if img is None:
            _, sa5 = mirrorball_pixel_directions(512)
            img = harmonic_fill(probe512, np.any(probe512 > clip, axis=-1), valid=sa5 > 0)
        d, fl = probe_flux_elements(img)            # every pixel: SH and the exact sum see the same light
        te, ex = _timed(diffuse_irradiance_culled, n_all, d, fl, tiles)
        print(f"   {name:<20}{'exact, 512²':<16}{te:>9.3f}{1.0:>14.2f}{'0':>13}{'0':>13}")
        d1, f1 = probe_flux_elements(img, size=128)    # what `iblkit sun` uses by default
        t1, e1 = _timed(diffuse_irradiance_culled, n_all, d1, f1, tiles)
        r = np.abs(e1[interior] / ex[interior] - 1)
        print(f"   {name:<20}{'exact, 128²':<16}{t1:>9.3f}{t1 / te:>14.2f}"
              f"{np.sqrt((r ** 2).mean()):>13.2e}{r.max():>13.2e}")
        for order in (2, 8):
            ts, es = _timed(sh_diffuse_irradiance, n_all, d, fl, order=order)
            r = np.abs(es[interior] / ex[interior] - 1)
            print(f"   {name:<20}{f'SH order {order}':<16}{ts:>9.3f}{ts / te:>14.2f}"
                  f"{np.sqrt((r ** 2).mean()):>13.2e}{r.max():>13.2e}")
    print("\n(2 cores shared with other work: times vary by ±30 %; ratios within one run are the comparison)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
