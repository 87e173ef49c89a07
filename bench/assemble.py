"""Benchmark of HDR merging: iblkit vs OpenCV (MergeDebevec / MergeRobertson) vs colour-hdri.

Measured in one run, on the same machine, with the frames already decoded in
memory (the peers take arrays), merge only (responses are recovered once,
outside the timing):

1. the Memorial Church stack (16 × 512×768 8-bit, ../shared/data/real/memorial-stack);
2. a synthetic 3 × 24-megapixel 16-bit linear stack generated in memory. OpenCV's
   merges accept 8-bit frames only, so they get the same stack shifted to 8 bits;
   colour-hdri (float64 throughout) gets the top third of it (8 MP) to stay in a
   shared machine's memory: its time is reported per megapixel.

Peak memory: the process's peak resident set (VmHWM, reset through
/proc/self/clear_refs before each run) minus the resident set before it, i.e.
everything the merge allocates (numpy, OpenCV and OpenImageIO buffers alike),
given as a multiple of one float32 output image.

Usage: python bench/assemble.py [--quick]   (prints a table; < 3 min on 2 cores)
"""
from __future__ import annotations

import argparse
import gc
import warnings
import glob
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = (ROOT / ".." / "shared" / "data").resolve()


def _status() -> dict:
    out = {}
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(("VmRSS", "VmHWM")):
                k, v = line.split(":")
                out[k] = int(v.split()[0]) * 1024
    return out


def _libc():
    import ctypes
    try:
        libc = ctypes.CDLL("libc.so.6")
        # big blocks straight from mmap and back on free, so that the resident set follows allocations
        libc.mallopt(-3, 1 << 20)  # M_MMAP_THRESHOLD
        return libc
    except OSError:
        return None


LIBC = _libc()


CPU = {}


def measure(fn, repeat: int = 1):
    """(best wall time s, peak extra bytes, result) of fn(); the CPU time (user + sys, all threads) of the
    fastest run goes to CPU[fn] (on a shared machine wall time depends on the neighbours, CPU time less)."""
    import resource
    best, peak, res = np.inf, 0, None
    for _ in range(repeat):
        res = None
        gc.collect()
        if LIBC is not None:
            LIBC.malloc_trim(0)
        try:
            with open("/proc/self/clear_refs", "w") as f:
                f.write("5")
        except OSError:
            pass
        base = _status()["VmRSS"]
        r0 = resource.getrusage(resource.RUSAGE_SELF)
        t0 = time.perf_counter()
        res = fn()
        dt = time.perf_counter() - t0
        r1 = resource.getrusage(resource.RUSAGE_SELF)
        peak = max(peak, _status()["VmHWM"] - base)
        if dt < best:
            best = dt
            CPU["last"] = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return best, peak, res


def colour_stack(frames01, times):
    from colour_hdri import Image, ImageStack, Metadata
    stack = ImageStack()
    for k, (a, t) in enumerate(zip(frames01, times)):
        img = Image(f"frame{k}")
        img.data = a
        img.metadata = Metadata(f_number=8.0, exposure_time=float(t), iso=100.0)
        stack.append(img)
    return stack


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="6-MP synthetic stack instead of 24 MP")
    args = ap.parse_args()
    warnings.filterwarnings("ignore")  # colour-hdri warns about every frame holding zeros
    import cv2
    cv2.setNumThreads(os.cpu_count() or 1)
    from iblkit.capture import (debevec1997_response, frames_from_arrays, merge_debevec1997, merge_linear,
                                merge_robertson2003, read_times_file, robertson2003_response, sample_stack,
                                stack_info)
    rows = []

    def add(case, name, t, peak, out_bytes, note="", ref=None):
        rows.append((case, name, t, CPU.get("last", np.nan), peak, peak / out_bytes, note, ref))

    # ------------------------------------------------------------------ memorial
    md = DATA / "real" / "memorial-stack"
    if md.is_dir():
        files = sorted(glob.glob(str(md / "memorial*.png")))
        times = read_times_file(md / "shutter_times.txt")
        infos = stack_info(files, times)
        rgb = [cv2.imread(f, cv2.IMREAD_UNCHANGED)[..., ::-1].copy() for f in files]
        bgr = [a[..., ::-1].copy() for a in rgb]
        mem = frames_from_arrays(rgb, times)
        h, w = rgb[0].shape[:2]
        out_bytes = h * w * 3 * 4
        t32 = np.array(times, np.float32)
        R_deb = debevec1997_response(sample_stack(infos, 100), times, 255)
        R_rob = robertson2003_response(sample_stack(infos, 10000), times, 255)
        cv_deb = np.exp(R_deb.log_exposure()).T[:, None, ::-1].astype(np.float32).copy()  # 256×1×3 BGR
        cv_rob = R_rob.exposure.T[:, None, ::-1].astype(np.float32).copy()
        rep = 3
        t, p, _ = measure(lambda: merge_debevec1997(mem, R_deb), rep)
        add("memorial 16×0.4MP", "iblkit merge_debevec1997", t, p, out_bytes)
        t, p, _ = measure(lambda: merge_robertson2003(mem, R_rob), rep)
        add("memorial 16×0.4MP", "iblkit merge_robertson2003", t, p, out_bytes)
        t, p, _ = measure(lambda: merge_debevec1997(infos, R_deb), rep)
        add("memorial 16×0.4MP", "iblkit debevec from files", t, p, out_bytes, "incl. PNG decoding")
        t, p, _ = measure(lambda: cv2.createMergeDebevec().process(bgr, t32, cv_deb), rep)
        add("memorial 16×0.4MP", "OpenCV MergeDebevec", t, p, out_bytes, ref="iblkit merge_debevec1997")
        t, p, _ = measure(lambda: cv2.createMergeRobertson().process(bgr, t32, cv_rob), rep)
        add("memorial 16×0.4MP", "OpenCV MergeRobertson", t, p, out_bytes, ref="iblkit merge_robertson2003")
        try:
            from colour_hdri import image_stack_to_HDRI, weighting_function_Debevec1997
            crf = np.exp(R_deb.log_exposure()).T
            f01 = [a.astype(np.float64) / 255.0 for a in rgb]  # its input: float images (not timed)
            t, p, _ = measure(lambda: image_stack_to_HDRI(colour_stack(f01, times),
                                                          weighting_function_Debevec1997, crf), 1)
            add("memorial 16×0.4MP", "colour-hdri image_stack_to_HDRI", t, p, out_bytes,
                ref="iblkit merge_debevec1997")
        except ImportError:
            rows.append(("memorial", "colour-hdri", np.nan, np.nan, 0, np.nan, "not installed"))
        del rgb, bgr, mem
    else:
        print(f"memorial stack not found under {md}: skipped", file=sys.stderr)

    # ------------------------------------------------------------------ synthetic 3 × 24 MP
    H, W = (2000, 3000) if args.quick else (4000, 6000)
    mp = H * W / 1e6
    times = [1 / 60, 1 / 250, 1 / 1000]
    rng = np.random.default_rng(0)
    frames16 = [np.empty((H, W, 3), np.uint16) for _ in times]
    xs = np.linspace(0, 1, W, dtype=np.float32)
    for r0 in range(0, H, 250):  # generated in blocks: a shot+read noise sensor, a sun that clips everywhere
        r1 = min(H, r0 + 250)
        y = np.linspace(r0 / H, r1 / H, r1 - r0, endpoint=False, dtype=np.float32)[:, None]
        L = 3e4 * np.exp(7.0 * xs[None, :] * (0.6 + 0.4 * np.cos(9 * y)))  # DN/s, 3e4 … 3e7
        L = L[..., None] * np.array([1.0, 0.9, 0.7], np.float32)
        if r0 <= H // 3 < r1:
            L[:, W // 2: W // 2 + 20] = 1e10
        for f, t in zip(frames16, times):
            mean = L * t
            dn = mean + rng.standard_normal(mean.shape, dtype=np.float32) * np.sqrt(mean / 0.6 + 4.0)
            f[r0:r1] = np.clip(np.rint(dn), 0, 65535).astype(np.uint16)
    out_bytes = H * W * 3 * 4
    case = f"synthetic 3×{mp:.0f}MP 16-bit"
    infos = frames_from_arrays(frames16, times)
    t, p, _ = measure(lambda: merge_linear(infos), 2)
    add(case, "iblkit merge_linear", t, p, out_bytes, "16-bit, weights=shot (default, 1 pass)")
    t, p, _ = measure(lambda: merge_linear(infos, weights="variance", gain=0.6, read_noise=2.0), 1)
    add(case, "iblkit merge_linear weights=variance", t, p, out_bytes, "16-bit, shot+read noise, 2 passes",
        ref="iblkit merge_linear")
    frames8 = [(f >> 8).astype(np.uint8)[..., ::-1].copy() for f in frames16]
    lin = np.linspace(1e-3, 1.0, 256, dtype=np.float32)[:, None, None].repeat(3, axis=2)
    t32 = np.array(times, np.float32)
    t, p, _ = measure(lambda: cv2.createMergeDebevec().process(frames8, t32, lin), 1)
    add(case, "OpenCV MergeDebevec", t, p, out_bytes, "8-bit input (OpenCV's only)", ref="iblkit merge_linear")
    t, p, _ = measure(lambda: cv2.createMergeRobertson().process(frames8, t32, lin), 1)
    add(case, "OpenCV MergeRobertson", t, p, out_bytes, "8-bit input", ref="iblkit merge_linear")
    del frames8
    gc.collect()
    try:
        from colour_hdri import image_stack_to_HDRI, weighting_function_Debevec1997
        hc = H // 3
        sub_bytes = hc * W * 3 * 4

        def run_colour():
            st = colour_stack([f[:hc].astype(np.float64) / 65535.0 for f in frames16], times)
            return image_stack_to_HDRI(st, weighting_function_Debevec1997)

        t, p, _ = measure(run_colour, 1)
        rows.append((case, "colour-hdri image_stack_to_HDRI", t * H / hc, CPU["last"] * H / hc, p, p / sub_bytes,
                     f"run on {hc * W / 1e6:.0f} MP, times ×{H / hc:.0f}", "iblkit merge_linear"))
    except ImportError:
        pass

    # ------------------------------------------------------------------ table
    print(f"{'case':<24} {'method':<34} {'wall s':>7} {'cpu s':>7} {'peak MB':>7} {'peak/out':>8} "
          f"{'wall/ibl':>8} {'cpu/ibl':>8}  note")
    by = {(r[0], r[1]): r for r in rows}
    for case, name, t, cpu, peak, ratio, note, ref in rows:
        rr = by.get((case, ref))
        wr = f"{t / rr[2]:8.2f}" if rr else f"{'':8}"
        cr = f"{cpu / rr[3]:8.2f}" if rr else f"{'':8}"
        print(f"{case:<24} {name:<34} {t:7.3f} {cpu:7.3f} {peak / 2**20:7.0f} {ratio:8.2f} {wr} {cr}  {note}")
    print("peak/out = extra resident memory at peak ÷ one float32 output image; target: iblkit < 4 and fastest")
    return 0


if __name__ == "__main__":
    sys.exit(main())
