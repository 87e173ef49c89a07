"""Benchmark of camera response recovery + merge: iblkit vs OpenCV (CalibrateDebevec / CalibrateRobertson).

Measured in one run, on the same machine, with the frames already decoded in memory (the peers take arrays):

1. the Memorial Church stack (16 × 512×768 8-bit, ../shared/data/real/memorial-stack): time of recovery +
   merge (wall and CPU, best of --repeat), and accuracy by leave-one-frame-out prediction — each method
   recovers and merges the stack without frame j, and frame j's codes are predicted from that radiance map
   through that response (median |predicted − observed| code over frame j's pixels with codes 25…249),
   for j = the longest frame (32 s: tests the toe the others saw) and a middle one (2 s).
   Debevec's published radiance map of this stack is not available here, so that comparison can't be repeated.
2. synthetic stacks (tests/capture/test_response_recovery.py: 16 frames one stop apart through a gamma 2.2,
   an sRGB-like toe and a filmic S-curve camera; shot noise of a 20 000-electron sensor, read noise 0.5 code,
   8-bit): worst error of the recovered curve over codes 10…245 after one additive constant, and RMS error of the
   merged radiance after one scale per channel, both in stops.

Usage: python bench/response.py [--repeat 3] [--skip-synthetic]   (prints tables; ≈ 2 min on 2 cores)
"""
from __future__ import annotations

import argparse
import glob
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = (ROOT / ".." / "shared" / "data").resolve()
sys.path.insert(0, str(Path(__file__).resolve().parent))   # bench/_table.py
sys.path.insert(0, str(ROOT / "tests" / "capture"))        # the synthetic cameras of the tests
from _table import print_table  # noqa: E402


def _cpu():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def timed(fn, repeat):
    """(best wall s, CPU s of that run, result)."""
    best, cpu, res = np.inf, np.nan, None
    for _ in range(repeat):
        c0, t0 = _cpu(), time.perf_counter()
        res = fn()
        dt, dc = time.perf_counter() - t0, _cpu() - c0
        if dt < best:
            best, cpu = dt, dc
    return best, cpu, res


def methods():
    """name → fn(frames uint8 RGB list, times) → (radiance float (H, W, 3), inverse-response table (3, 256))."""
    import cv2
    from iblkit.capture import assemble_hdr, frames_from_arrays

    def ours(kind):
        def fn(frames, times):
            res = assemble_hdr(frames_from_arrays(frames, list(times)), response=kind)
            return res.radiance, res.response.lut(), res.response
        return fn

    def opencv(cal, mrg):
        def fn(frames, times):
            bgr = [f[..., ::-1] for f in frames]
            t = np.asarray(times, np.float32)
            crf = cal().process(bgr, t)
            return mrg().process(bgr, t, crf)[..., ::-1], np.nan_to_num(crf[:, 0, ::-1].T.astype(float)), None
        return fn

    return {"iblkit noise-aware (default)": ours("noise-aware"),
            "iblkit debevec": ours("debevec"),
            "iblkit robertson": ours("robertson"),
            "OpenCV CalibrateDebevec+MergeDebevec": opencv(cv2.createCalibrateDebevec, cv2.createMergeDebevec),
            "OpenCV CalibrateRobertson+MergeRobertson": opencv(cv2.createCalibrateRobertson,
                                                               cv2.createMergeRobertson)}


def held_out(fn, rgb, times, j):
    keep = [k for k in range(len(rgb)) if k != j]
    X, table, _ = fn([rgb[k] for k in keep], times[keep])
    z = rgb[j].astype(np.float64)
    out = []
    for c in range(3):
        e = np.maximum.accumulate(table[c]) + np.arange(table.shape[1]) * 1e-12
        pred = np.interp(X[..., c].astype(np.float64) * times[j], e, np.arange(table.shape[1], dtype=np.float64))
        ok = (z[..., c] >= 25) & (z[..., c] < 250)
        out.append(np.median(np.abs(pred[ok] - z[..., c][ok])))
    return out


def memorial(repeat):
    import cv2
    from iblkit.capture import read_times_file
    md = DATA / "real" / "memorial-stack"
    files = sorted(glob.glob(str(md / "memorial*.png")))
    if not files:
        print(f"memorial stack not found under {md}: skipped", file=sys.stderr)
        return
    times = np.array(read_times_file(md / "shutter_times.txt"))
    rgb = [cv2.imread(f, cv2.IMREAD_UNCHANGED)[..., ::-1].copy() for f in files]
    rows, ref = [], None
    for name, fn in methods().items():
        wall, cpu, (X, table, resp) = timed(lambda: fn(rgb, times), repeat)
        ref = ref or (wall, cpu)
        h0 = held_out(fn, rgb, times, 0)
        h4 = held_out(fn, rgb, times, 4)
        cons = ("/".join(f"{c['rms_stops_all']:.2f}" for c in resp.params["consistency"])
                if resp is not None and "consistency" in resp.params else "")
        rows.append([name, f"{wall:.3f}", f"{cpu:.3f}", f"{wall / ref[0]:.2f}", f"{cpu / ref[1]:.2f}",
                     "/".join(f"{v:.2f}" for v in h0), "/".join(f"{v:.2f}" for v in h4), cons])
    print_table(f"Memorial stack (16 × 512×768, in memory): recovery + merge, best of {repeat}; "
                f"{os.cpu_count()} CPUs; target iblkit default < 1 s",
                ["method", "wall s", "cpu s", "wall/ibl", "cpu/ibl", "held-out 32 s: median |Δcode| R/G/B",
                 "held-out 2 s", "frame consistency, stops R/G/B"], rows)


def synthetic():
    from test_response_recovery import CURVES, TIMES, curve_error_stops, recorded, synthetic_stack
    from iblkit.capture import Response
    rows = []
    ms = methods()
    for k, curve in enumerate(CURVES):
        X, frames = synthetic_stack(curve, seed=k)
        ok = recorded(curve, X)
        for name, fn in ms.items():
            rad, table, resp = fn(frames, np.array(TIMES))
            if resp is None:
                resp = Response(np.maximum(table, 1e-30), 255.0, "opencv")
            err = curve_error_stops(resp, curve)
            good = ok & np.isfinite(rad).all(axis=2) & (rad > 0).all(axis=2)
            d = np.log2(rad[good] / X[good])
            d -= np.median(d, axis=0)
            rms = np.sqrt(np.mean(d * d, axis=0))
            dark = X[good][:, 1] <= np.percentile(X[ok][:, 1], 20)
            rms_dark = np.sqrt(np.mean(d[dark] ** 2, axis=0))
            rows.append([curve, name, "/".join(f"{v:.3f}" for v in err), "/".join(f"{v:.3f}" for v in rms),
                         "/".join(f"{v:.3f}" for v in rms_dark)])
    print_table("Synthetic stacks (16 frames one stop apart, 20 000 e⁻ full well, read noise 0.5 code, 8-bit); "
                "bars: curve ≤ 0.05, merge RMS ≤ 0.05 stops",
                ["camera", "method", "curve, worst over codes 10–245 (stops) R/G/B", "merge RMS (stops) R/G/B",
                 "merge RMS, darkest 20 % R/G/B"], rows)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--skip-synthetic", action="store_true")
    args = ap.parse_args()
    import warnings
    warnings.filterwarnings("ignore")
    memorial(args.repeat)
    if not args.skip_synthetic:
        synthetic()
    return 0


if __name__ == "__main__":
    sys.exit(main())
