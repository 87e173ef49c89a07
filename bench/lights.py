"""Benchmark of light extraction (issue 6) against colour-hdri, measured in the same run.

    python bench/lights.py [--peer-counts 16,256] [--peer-full] [--render] [--spp 4096]

1. Speed: median cut of the 1024×512 Grace map into 256 lights (target < 50 ms),
   our variance minimisation and k-means, and colour-hdri's
   ``light_probe_sampling_variance_minimization_Viriyothai2009`` on the same map
   (asked for (log₂ N)² to return N lights).
2. Accuracy: diffuse irradiance error ε (relative RMS over 4096 Fibonacci normals
   against the exact sum over every pixel) of N = 16, 64, 256 lights on Grace and
   on the Stage map (OpenEXR envmap=latlong, resampled into iblkit's lat-long), for
   each method and colour-hdri. colour-hdri's cut search is pure Python (minutes on
   a 1024×512 map), so by default it runs on the maps at 256×128 (and ours beside it
   on the same inputs); ``--peer-full`` runs it at full size.
3. ``--render``: the render checks with iblkit.render (64 median-cut lights vs the
   full map; residual + area lights vs the full map on a map with bright windows).
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "real"


def _timeit(fn, *args, repeat=10, cpu=False):
    """(best, median) wall-clock seconds of fn(*args); with *cpu*, also the best process CPU time
    (less sensitive to other jobs on a shared machine)."""
    fn(*args)  # warm caches (pixel geometry), imports
    ts, cs = [], []
    for _ in range(repeat):
        c = time.process_time()
        t = time.perf_counter()
        fn(*args)
        ts.append(time.perf_counter() - t)
        cs.append(time.process_time() - c)
    return (min(ts), statistics.median(ts), min(cs)) if cpu else (min(ts), statistics.median(ts))


def _downsample(a, f):
    h, w = a.shape[:2]
    return a.reshape(h // f, f, w // f, f, -1).mean(axis=(1, 3))


def load_maps(size=None):
    from iblkit.io import load_image
    from iblkit.probe import resample
    grace = load_image(DATA / "grace_latlong.exr").pixels[:, :, :3].astype(np.float64)
    img = load_image(DATA / "openexr_StageEnvLatLong.exr")
    h = 500 if size is None else size
    stage = np.asarray(resample(img.pixels[:, :, :3], "latlong", "latlong", size=(h, 2 * h),
                                src_convention="openexr", dst_convention="iblkit",
                                supersample=None if size is None else 4), dtype=np.float64)
    if size is not None:
        grace = _downsample(grace, grace.shape[0] // size)
    return {"grace": grace, "stage": stage}


def speed(peer_counts):
    from iblkit.lights import (colour_hdri_variance_minimization, fibonacci_sphere, irradiance_error,
                               kmeans_Cohen2001, lights_irradiance, map_irradiance, map_power,
                               median_cut_Debevec2005, variance_minimization_Viriyothai2009)
    grace = load_maps()["grace"]
    h, w = grace.shape[:2]
    nrm = fibonacci_sphere(4096)
    ref = map_irradiance(grace, nrm)
    total = map_power(grace)

    def quality(lights):
        return irradiance_error(ref, lights_irradiance(lights, nrm)), float(np.max(np.abs(lights.total_power / total - 1)))

    print(f"Speed on Grace {w}×{h} (float64 in, wall clock), best / median of 10 (k-means: of 2); "
          f"ε = diffuse irradiance error, 4096 normals")
    print(f"{'method':<34} {'N':>5} {'best ms':>10} {'median ms':>10} {'CPU ms':>8} {'lights':>7} {'ε':>8} "
          f"{'power err':>10}")
    rows = {}
    # The time of one cold call too (pixel geometry not cached yet), for the record.
    from iblkit.lights._common import _geometry_cached
    _geometry_cached.cache_clear()
    t = time.perf_counter()
    median_cut_Debevec2005(grace, 256)
    cold = time.perf_counter() - t
    for name, fn, rep in (("median cut (iblkit)", median_cut_Debevec2005, 10),
                          ("variance minimisation (iblkit)", variance_minimization_Viriyothai2009, 10),
                          ("k-means (iblkit)", kmeans_Cohen2001, 2)):
        best, med, cpu = _timeit(fn, grace, 256, repeat=rep, cpu=True)
        rows[name] = best
        lights = fn(grace, 256)
        e, pe = quality(lights)
        print(f"{name:<34} {256:>5} {best * 1e3:>10.1f} {med * 1e3:>10.1f} {cpu * 1e3:>8.1f} {len(lights):>7} "
              f"{e:>8.4f} {pe:>10.1e}")
    print(f"{'median cut, first call (cold)':<34} {256:>5} {cold * 1e3:>10.1f}")
    for n in peer_counts:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            t = time.perf_counter()
            lights = colour_hdri_variance_minimization(grace, n)
            dt = time.perf_counter() - t
        e, pe = quality(lights)
        print(f"{'colour-hdri variance minimisation':<34} {n:>5} {dt * 1e3:>10.1f} {'':>10} {'':>8} {len(lights):>7} "
              f"{e:>8.4f} {pe:>10.1e}")
        mc, _ = _timeit(median_cut_Debevec2005, grace, n, repeat=5)
        vm, _ = _timeit(variance_minimization_Viriyothai2009, grace, n, repeat=5)
        print(f"{'  time colour-hdri / median cut':<34} {n:>5} {dt / mc:>10.0f}×")
        print(f"{'  time colour-hdri / variance':<34} {n:>5} {dt / vm:>10.0f}×")
    ok = rows["median cut (iblkit)"] < 0.050
    print(f"target: median cut 1024×512 → 256 lights < 50 ms: {'met' if ok else 'NOT met'} "
          f"({rows['median cut (iblkit)'] * 1e3:.1f} ms wall, best of 10; load average now "
          f"{__import__('os').getloadavg()[0]:.1f})")
    return ok


def accuracy(peer_full: bool):
    from iblkit.lights import accuracy_table, colour_hdri_variance_minimization, format_table
    counts = (16, 64, 256)
    full = load_maps()
    print(f"\nAccuracy on the full-size maps (Grace {full['grace'].shape[1]}×{full['grace'].shape[0]}, "
          f"Stage {full['stage'].shape[1]}×{full['stage'].shape[0]}), 4096 normals")
    rows = accuracy_table(full, counts, normals=4096, peer=peer_full)
    print(format_table(rows))
    if not peer_full:
        small = load_maps(128)
        print("\nSame table on the maps at 256×128, beside colour-hdri (same inputs for all)")
        rows_s = accuracy_table(small, counts, normals=4096, peer=False)
        rows_s += accuracy_table(small, counts, {"colour-hdri": colour_hdri_variance_minimization},
                                 normals=4096, peer=False)
        rows_s.sort(key=lambda r: (r["map"], r["N"]))
        print(format_table(rows_s))
    falls = True
    for mp in ("grace", "stage"):
        for m in ("median-cut", "variance", "kmeans"):
            e = [r["error"] for r in rows if r["map"] == mp and r["method"] == m]
            falls &= all(a > b for a, b in zip(e, e[1:]))
    print(f"full-size maps: error falls with N for every method: {'yes' if falls else 'NO'}")


def render_checks(spp: int):
    from iblkit.lights import extract_sources, median_cut_Debevec2005, threshold_regions
    from iblkit.render import render
    sys.path.insert(0, str(ROOT))
    from tests.lights.test_render import CAMERA, OBJECTS, _env, _lights_for_renderer, _window_map

    cam = dict(CAMERA, width=96, height=64)
    grace = load_maps(256)["grace"]

    def compare(full, other, label, spp_other):
        a, a2 = (render(full, spp=spp, seed=s) for s in (1, 2))
        b, b2 = (render(other, spp=spp_other, seed=s) for s in (1, 2))
        for name in ("diffuse", "plastic"):
            m = a.aovs["mask." + name] > 0.999
            ref = np.sqrt(np.mean(a.image[m] ** 2))
            rel = lambda x, y: float(np.sqrt(np.mean((x[m] - y[m]) ** 2)) / ref)  # noqa: E731
            noise = np.hypot(rel(a.image, a2.image), rel(b.image, b2.image)) / np.sqrt(2)
            err = rel(a.image, b.image)
            bias = np.sqrt(max(err ** 2 - noise ** 2, 0.0))
            print(f"{label:<44} {name:<8} {err:>8.4f} {noise:>8.4f} {bias:>8.4f} "
                  f"{b.image[m].mean() / a.image[m].mean():>8.4f}")

    print(f"\nRender checks ({cam['width']}×{cam['height']}, full map {spp} spp, lights {spp // 4} spp; "
          f"device: {__import__('iblkit._mitsuba', fromlist=['x']).mitsuba().variant()})")
    print(f"{'comparison':<44} {'object':<8} {'relRMSE':>8} {'noise':>8} {'bias':>8} {'mean':>8}")
    lights = median_cut_Debevec2005(grace, 64)
    compare({"camera": cam, "objects": OBJECTS, "environment": _env(grace)},
            {"camera": cam, "objects": OBJECTS, "lights": _lights_for_renderer(lights)},
            "64 median-cut lights vs full Grace 512×256", spp // 4)
    wmap = _window_map(256, 512)
    src, res = extract_sources(wmap, threshold_regions(wmap))
    compare({"camera": cam, "objects": OBJECTS, "environment": _env(wmap)},
            {"camera": cam, "objects": OBJECTS, "lights": _lights_for_renderer(src), "environment": _env(res)},
            f"residual + {len(src)} area lights vs full (windows)", spp // 4)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--peer-counts", default="256",
                    help="N for colour-hdri on the full-size map in the speed table (default 256: about 1.5 min)")
    ap.add_argument("--peer-full", action="store_true", help="run colour-hdri on the full-size maps in the accuracy table")
    ap.add_argument("--render", action="store_true", help="run the render checks")
    ap.add_argument("--spp", type=int, default=4096, help="spp of the full-map renders (lights: spp/4)")
    ap.add_argument("--skip-accuracy", action="store_true")
    args = ap.parse_args(argv)
    speed([int(x) for x in args.peer_counts.split(",") if x])
    if not args.skip_accuracy:
        accuracy(args.peer_full)
    if args.render:
        render_checks(args.spp)
    return 0


if __name__ == "__main__":
    sys.exit(main())
