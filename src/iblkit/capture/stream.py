"""The streaming engine of every merge: Σ w·x and Σ w accumulated one frame at a time.

Memory holds the two running sums (planar float32) and one decoded frame; integer
frames go through per-code lookup tables, float frames through a function; blocks
of rows are spread over threads (numpy releases the GIL), each sample seeing the
same operations in the same order, so results do not depend on the threads.
See :mod:`iblkit.capture.merge` for the merges built on it.
"""
from __future__ import annotations

import hashlib
import os
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from iblkit.capture.frames import read_frame_pixels
from iblkit.errors import IblkitError
from iblkit.progress import progress

#: Σw below this after the merge: saturated in every frame (see the weights' floors in merge.py)
_NEVER = 1e-29
_BLOCK_SAMPLES = 1 << 20


def _per_channel(v, c: int, name: str) -> np.ndarray:
    a = np.atleast_1d(np.asarray(v, dtype=np.float64))
    if a.size == 1:
        a = np.repeat(a, c)
    if a.size != c:
        raise IblkitError(f"{name} needs 1 or {c} values, got {a.size}")
    return a


def detect_saturation(px: np.ndarray, max_code: float | None, min_count: int | None = None) -> np.ndarray:
    """Per-channel clipping level read from the data of the longest exposure, (C,).

    The level is the channel's maximum where at least *min_count* samples
    (default max(8, 10⁻⁴ of the pixels)) pile up exactly at it (a camera that
    clips below its largest code, or white balance applied after clipping);
    otherwise the format's largest code (*max_code*; +inf for float data).
    """
    h, w, c = px.shape
    if min_count is None:
        min_count = max(8, int(1e-4 * h * w))
    out = np.empty(c)
    for k in range(c):
        ch = px[:, :, k]
        m = ch.max()
        full = np.inf if max_code is None else max_code
        if m >= full:
            out[k] = full
        elif np.count_nonzero(ch == m) >= min_count and m > 0:
            out[k] = float(m)
        else:
            out[k] = full
    return out


def _frame_order_check(infos, means) -> None:
    """Frames sorted by exposure must not get darker (beyond noise): catches unsorted/wrong --times."""
    order = np.argsort([fi.exposure for fi in infos])
    for a, b in zip(order, order[1:]):
        ma, mb = means[a], means[b]
        # 10 % + 1 code of slack: the means come from a 1/49 subsample, which in a nearly black frame holds a
        # few bright pixels, and a shift of the camera puts other pixels under it (measured: 6 % between the two
        # darkest memorial frames moved by a few pixels)
        if infos[b].exposure > infos[a].exposure * 1.1 and mb < ma * 0.9 - 1.0:
            raise IblkitError(
                f"frame is darker (mean code {mb:.1f}) than {infos[a].path} (mean {ma:.1f}) although its "
                f"exposure is longer ({infos[b].exposure:.4g} vs {infos[a].exposure:.4g})",
                path=infos[b].path,
                hint="the exposure times do not match the frames: check the order of --times (file order)")


def _check_duplicate(fi, sub: np.ndarray, digests: dict, sat) -> None:
    """Two frames with identical pixels are one file given twice under two exposure times.

    Real brackets always differ (different exposure, noise); the order check cannot see this case
    because the two frames are equally bright. A subsample (every 7th row and column) is hashed, if it
    holds recorded mid-tones: frames that are only black and clipped (a noise-free render of a sun on
    black) may well be identical at two exposures.
    """
    if sub.size == 0 or not ((sub > sub.min()) & (sub < np.asarray(sat, dtype=np.float64))).any():
        return
    key = hashlib.blake2b(np.ascontiguousarray(sub).tobytes(), digest_size=16).digest()
    other = digests.get(key)
    if other is not None:
        raise IblkitError(f"frame has exactly the same pixels as {other.path} although their exposures differ "
                          f"({fi.exposure:.4g} vs {other.exposure:.4g})", path=fi.path,
                          hint="the same frame was given twice (a copied file?): pass each bracket once")
    digests[key] = fi


def _shift(px: np.ndarray, dy: int, dx: int) -> np.ndarray:
    """Translate by (dy, dx) pixels, repeating the edge into the uncovered border."""
    if dy == 0 and dx == 0:
        return px
    h, w = px.shape[:2]
    ys = np.clip(np.arange(h) - dy, 0, h - 1)
    xs = np.clip(np.arange(w) - dx, 0, w - 1)
    return px[ys][:, xs]


def _stream(infos, sat, black, tables, float_fn, *, log_domain: bool, offsets=None, desc="merging",
            block_fraction: int = 16):
    """Accumulate Σ w·x and Σ w frame by frame; returns (radiance, never_recorded, saturation used, stats).

    tables(fi, sat, is_longest, is_shortest) → (w_lut, wx_lut) each (C, n_codes) for integer frames
    (None: use float_fn for them too); float_fn(block, fi, sat, is_longest, is_shortest, r0, r1) → (w, wx)
    for float frames, (rows, W, C) each.
    The sums are kept planar (C, H, W) so that every table look-up and addition runs on contiguous rows.
    """
    f0 = infos[0]
    H, W = f0.height, f0.width
    C = 3 if f0.channels >= 3 else 1
    # blocks small against the image (temporaries: a few per block), large against Python's overhead
    rows = max(1, min(_BLOCK_SAMPLES, max(H * W * C // block_fraction, 1 << 14)) // (W * C))
    n_threads = _threads(H // rows + 1)
    pool = ThreadPoolExecutor(n_threads) if n_threads > 1 else None
    try:
        return _stream_frames(infos, sat, black, tables, float_fn, log_domain, offsets, desc, rows, pool, H, W, C)
    finally:
        if pool is not None:
            pool.shutdown()


def _all_saturated(px: np.ndarray, thr) -> bool:
    """True if every sample of the frame is at or above its channel's clipping level (a subsample first)."""
    sub = px[::16, ::16]
    if not (sub >= thr).all():
        return False
    return bool((px >= thr).all())


def _threads(n_blocks: int) -> int:
    """Worker threads for the merge: IBLKIT_THREADS, else the CPUs this process may use (at most 8)."""
    env = os.environ.get("IBLKIT_THREADS")
    if env and env.isdigit() and int(env) > 0:
        n = int(env)
    else:
        try:
            n = len(os.sched_getaffinity(0))
        except (AttributeError, OSError):
            n = os.cpu_count() or 1
    return max(1, min(n, 8, n_blocks))


def _stream_frames(infos, sat, black, tables, float_fn, log_domain, offsets, desc, rows, pool, H, W, C):
    # not zeroed: the first frame writes the sums, the others add to them
    num = np.empty((C, H, W), np.float32)
    den = np.empty((C, H, W), np.float32)
    ex = [fi.exposure for fi in infos]
    i_long, i_short = int(np.argmax(ex)), int(np.argmin(ex))
    order = np.argsort(ex)[::-1]  # longest first: it tells the clipping level
    means = np.zeros(len(infos))
    digests: dict = {}
    scratch = threading.local()
    sat_codes = None
    for k in progress(order, total=len(order), desc=desc):
        fi = infos[k]
        px = read_frame_pixels(fi)
        if px.shape[2] > C:
            px = px[:, :, :C]
        if sat_codes is None:
            sat_codes = _saturation_codes(px, fi, sat, black, C)
        # brightness and identity of the frame as given (before alignment repeats its borders)
        sub = px[::7, ::7]
        means[k] = float(np.minimum(sub.astype(np.float32), sat_codes.astype(np.float32)).mean())
        _check_duplicate(fi, sub, digests, sat_codes)
        if offsets is not None:
            px = _shift(px, *offsets[k])
        if px.dtype.kind == "f" or tables is None:
            thr = sat_codes.astype(np.float32) if px.dtype.kind == "f" else \
                np.minimum(np.ceil(sat_codes), np.iinfo(px.dtype).max).astype(px.dtype)
            lut = None
        else:
            thr = np.minimum(np.ceil(sat_codes), np.iinfo(px.dtype).max).astype(px.dtype)
            w_lut, wx_lut = tables(fi, sat_codes, k == i_long, k == i_short)
            lut = [(np.ascontiguousarray(w_lut[c], np.float32), np.ascontiguousarray(wx_lut[c], np.float32))
                   for c in range(C)]
        first = k == order[0]

        def block(r0, lut=lut, px=px, fi=fi, k=k, first=first):
            r1 = min(H, r0 + rows)
            zb = px[r0:r1]
            if lut is not None:
                # per-thread scratch rows, reused: no allocation (and no page faults) per block. The codes
                # are cast once into an intp buffer: np.take would otherwise make that copy twice, anew.
                if getattr(scratch, "t", None) is None:
                    scratch.t = np.empty((rows, W), np.float32)
                    scratch.i = np.empty((rows, W), np.intp)
                t, ib = scratch.t[: r1 - r0], scratch.i[: r1 - r0]
                for c in range(C):
                    np.copyto(ib, zb[:, :, c], casting="unsafe")
                    if first:
                        np.take(lut[c][1], ib, out=num[c, r0:r1])
                        np.take(lut[c][0], ib, out=den[c, r0:r1])
                        continue
                    np.take(lut[c][1], ib, out=t)
                    np.add(num[c, r0:r1], t, out=num[c, r0:r1])
                    np.take(lut[c][0], ib, out=t)
                    np.add(den[c, r0:r1], t, out=den[c, r0:r1])
            else:
                w, wx = float_fn(zb, fi, sat_codes, k == i_long, k == i_short, r0, r1)
                for c in range(C):
                    if first:
                        num[c, r0:r1] = wx[:, :, c]
                        den[c, r0:r1] = w[:, :, c]
                    else:
                        num[c, r0:r1] += wx[:, :, c]
                        den[c, r0:r1] += w[:, :, c]

        # blocks are disjoint rows of the sums, and numpy releases the GIL: threads share the work exactly
        # (each sample sees the same operations in the same order, so results do not depend on the threads)
        starts = range(0, H, rows)
        if pool is None:
            for r0 in starts:
                block(r0)
        else:
            list(pool.map(block, starts))
        if _all_saturated(px, thr):
            raise IblkitError(f"every pixel is saturated (at or above {sat_codes.tolist()})", path=fi.path,
                              hint="remove this frame, or give the right level with --saturation")
        del px
    _frame_order_check(infos, means)
    never, n_empty = _finish(num, den, log_domain, infos[i_short].path)
    del den                                     # before the interleaved copy: peak stays < 4 images
    out = np.empty((H, W, C), np.float32)
    for c in range(C):
        out[:, :, c] = num[c]
    del num
    return out, never, sat_codes, {"pixels_without_data": n_empty}


def _saturation_codes(px, fi, sat, black, C) -> np.ndarray:
    """The clipping level per channel: given, or read from the longest frame; checked against its codes."""
    sat_codes = _per_channel(detect_saturation(px, fi.max_code) if sat is None else sat, C, "saturation")
    if fi.max_code is not None and np.any(sat_codes > fi.max_code):
        raise IblkitError(f"saturation level {sat_codes.tolist()} lies above the frame's largest code value "
                          f"{fi.max_code:g}: clipped pixels would count as recorded", path=fi.path,
                          hint=f"give --saturation ≤ {fi.max_code:g} (or leave it out: read from the data)")
    if np.any(sat_codes <= black):
        raise IblkitError(f"saturation level {sat_codes.tolist()} is not above the black level "
                          f"{black.tolist()}", path=fi.path, hint="check --saturation / black level")
    return sat_codes


def _finish(num, den, log_domain: bool, shortest_path):
    """X = Σ w·x / Σ w in place in *num* (planar), channel by channel; Σ w < _NEVER marks the
    never-recorded samples. Returns (never-recorded mask (H, W), samples without any estimate).
    """
    C, H, W = num.shape
    never = np.zeros((H, W), bool)
    n_empty = 0
    with np.errstate(invalid="ignore", divide="ignore"):
        for c in range(C):  # in place, one channel at a time: no full-size temporaries
            nc = den[c] < _NEVER
            np.divide(num[c], den[c], out=num[c])
            if log_domain:
                np.exp(num[c], out=num[c])
            idx = np.flatnonzero(nc)
            if idx.size:
                v = num[c].reshape(-1)[idx]
                bad = ~np.isfinite(v)  # Σw = 0: no estimate at all
                n_empty = max(n_empty, int(np.count_nonzero(bad)))
                v[bad] = 0.0
                num[c].reshape(-1)[idx] = v
                never |= nc
    if never.all():
        raise IblkitError("every pixel is saturated in every frame: nothing was recorded",
                          path=shortest_path, hint="add shorter exposures or check --saturation")
    return never, n_empty
