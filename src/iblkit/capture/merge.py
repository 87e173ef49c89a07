"""Merging bracketed frames into one radiance map, streaming frame by frame.

Every merge is a weighted mean over the P frames of a per-frame estimate of the
radiance, accumulated one frame at a time:

    X = Σ_j w_j(z) · x_j(z) / Σ_j w_j(z)

so memory holds the two running sums (numerator, denominator: 2 float images,
kept planar) and one decoded frame (uint16: ½; float: 1), i.e. < 4 float
output images at peak (measured: 2.3–2.9 ×, bench/assemble.py). For integer
frames w_j and w_j·x_j depend only on the code value z, so they are lookup
tables of 2^bits entries per channel and the merge is two table look-ups and
two additions per sample, spread over threads by blocks of rows.

Weights reach exactly 0 at black and at saturation, per channel (unlike
OpenCV's triangle weights: its bug report "HDR CalibrateDebevec:
triangleWeights() should be 0 at limits"). A pixel saturated in every frame in
some channel is *never recorded*: its value there is the lower bound
saturation / shortest exposure and it is flagged in the mask. A pixel dark in
every frame takes the longest exposure's (clipped) value.

Merges:

* :func:`merge_linear` — linear data (RAW, linear 16-bit TIFF, float), with the
  inverse-variance weight of a shot (+ read) noise sensor model
  (:func:`weight_linear_noise`); x_j = (z − black) / e_j.
* :func:`merge_debevec1997` — Debevec & Malik 1997, eq. 6, in the log domain:
  ln X = Σ w(z)(g(z) − ln e_j) / Σ w(z), hat weight.
* :func:`merge_robertson2003` — Robertson et al. 2003, eq. 8:
  X = Σ w(z) e_j I(z) / Σ w(z) e_j².
"""
from __future__ import annotations

import hashlib
import os
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from iblkit.capture.frames import KIND_FLOAT, KIND_INTEGER, FrameInfo, read_frame_pixels
from iblkit.capture.response import Response, weight_hat, weight_robertson
from iblkit.errors import IblkitError
from iblkit.progress import progress

#: Weights given to the fall-back estimates: saturated in the shortest frame (_EPS_SAT) and dark in the
#: longest (_EPS_DARK). Far below any real weight (those are normalised to ≤ 1 and floored at _W_MIN), far above
#: float32's smallest normal number, and _EPS_DARK > _NEVER > _EPS_SAT, so that after the merge Σw < _NEVER
#: tells exactly the channels saturated in every frame (Σw = _EPS_SAT: every other frame gave 0; Σw = 0 for
#: samples clipped at both ends, which nothing recorded either): the merge needs no per-sample bookkeeping.
_EPS_SAT = 1e-30
_NEVER = 1e-29
_EPS_DARK = 1e-28
_W_MIN = 1e-26
_BLOCK_SAMPLES = 1 << 20


@dataclass
class HDRResult:
    """An assembled radiance map.

    radiance : float32 (H, W, C), linear, in DN per second at the first frame's
        f-number and ISO (for linear data), or in the response's relative units.
    never_recorded : bool (H, W): saturated in every frame in at least one channel.
    saturation, black : (C,) code values used (saturation detected per channel unless given).
    method : ``"linear"``, ``"debevec1997"`` or ``"robertson2003"``.
    """

    radiance: np.ndarray
    never_recorded: np.ndarray
    frames: list[FrameInfo]
    saturation: np.ndarray
    black: np.ndarray
    method: str
    response: Response | None = None
    offsets: list | None = None
    stats: dict = field(default_factory=dict)


# ---------------------------------------------------------------------------
# weights

def _fallback_weights(w, x, z, sat_c: float, longest: bool, shortest: bool, clip_x: float):
    """Per-code weight and estimate tables of one channel, with the merge's fall-backs.

    w is 0 at and above saturation; the longest frame gives its dark codes the tiny
    weight _EPS_DARK and the shortest frame its saturated codes _EPS_SAT with the lower
    bound *clip_x*, so every pixel gets a value (a never-recorded one: that bound). Real
    weights are floored at _W_MIN so they always dominate the fall-backs. Returns (w, w·x).
    """
    w[z >= sat_c] = 0.0
    if longest:
        w[(w == 0) & (z < sat_c)] = _EPS_DARK
    if shortest:
        clip = z >= sat_c
        w[clip] = _EPS_SAT
        x[clip] = clip_x
    w = np.where((w > 0) & (w < _W_MIN) & (w != _EPS_SAT) & (w != _EPS_DARK), _W_MIN, w)
    return w, w * x


def weight_linear_noise(y, exposure: float, exposure_max: float, saturation: float, *, gain: float = 1.0,
                        read_noise: float = 2.0, expected=None, taper: float = 0.05):
    """Inverse-variance weight of a linear sample y = z − black (DN) taken with relative exposure e.

    The estimate y/e of the radiance X (DN per unit exposure) has variance
    Var/e² with Var = e·X/gain + σ_r² (shot noise of e·X·gain electrons, read
    noise σ_r DN), so the minimum-variance weight is e²/(e·X/gain + σ_r²)
    (Granados et al. 2010; Hasinoff et al. 2010). X must not be taken from y
    itself: weights that grow when the sample happens to be low bias the mean
    low (by ≈ 0.2 % on the sun-dev shoot). So:

    * ``expected`` = X̂ (an estimate independent of this frame's noise, e.g. a
      first merge): the full shot + read noise weight e²/(e·X̂/gain + σ_r²);
    * ``expected=None``: its shot-noise limit, which no longer depends on X:
      w ∝ e (relative weights between frames are e_i/e_j for every pixel).

    Either is multiplied by a taper that falls linearly to 0 over the top
    *taper* fraction of the range below *saturation* and over the first 2σ_r
    above black, so that clipped and censored samples get exactly 0, and is
    normalised to ≤ 1.

    y : DN above black (any shape); saturation : DN above black where the sensor clips.
    """
    y = np.asarray(y, dtype=np.float64)
    lo = max(2.0 * read_noise, 1.0)
    t = np.clip((saturation - y) / (taper * saturation), 0.0, 1.0) * np.clip(y / lo, 0.0, 1.0)
    if expected is None:
        return t * (exposure / exposure_max)
    var = np.maximum(np.asarray(expected, dtype=np.float64) * exposure, 0.0) / gain + read_noise ** 2
    return t * (exposure / exposure_max) ** 2 * (read_noise ** 2 / var)


# ---------------------------------------------------------------------------
# helpers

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
            sat_codes = detect_saturation(px, fi.max_code) if sat is None else sat
            sat_codes = _per_channel(sat_codes, C, "saturation")
            if fi.max_code is not None and np.any(sat_codes > fi.max_code):
                raise IblkitError(f"saturation level {sat_codes.tolist()} lies above the frame's largest code value "
                                  f"{fi.max_code:g}: clipped pixels would count as recorded", path=fi.path,
                                  hint=f"give --saturation ≤ {fi.max_code:g} (or leave it out: read from the data)")
            if np.any(sat_codes <= black):
                raise IblkitError(f"saturation level {sat_codes.tolist()} is not above the black level "
                                  f"{black.tolist()}", path=fi.path, hint="check --saturation / black level")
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
                          path=infos[i_short].path, hint="add shorter exposures or check --saturation")
    del den
    out = np.empty((H, W, C), np.float32)
    for c in range(C):
        out[:, :, c] = num[c]
    del num
    return out, never, sat_codes, {"pixels_without_data": n_empty}


# ---------------------------------------------------------------------------
# the merges

def merge_linear(infos: list[FrameInfo], *, saturation=None, black=0.0, gain: float = 1.0,
                 read_noise: float = 2.0, weights: str = "shot", offsets=None, allow_8bit: bool = False) -> HDRResult:
    """Merge linear frames (RAW, linear 16-bit TIFF/PNG, float) with noise-aware weights.

    X = Σ w_j (z_j − b)/e_j / Σ w_j with w from :func:`weight_linear_noise`.
    ``weights="shot"`` (default): the shot-noise-limited inverse-variance weight
    ∝ e_j, one pass of table look-ups. ``weights="variance"``: a second pass
    with the full shot + read noise weight e²/(e·X̂/gain + σ_r²) (sensor gain
    *gain* e⁻/DN, read noise *read_noise* DN), X̂ = the first pass; it differs
    from "shot" where read noise matters (dark pixels) and costs about 4× the time (per-sample arithmetic).
    Output: DN per unit relative exposure (DN/s for a fixed aperture and ISO),
    float32 (H, W, C). *saturation* (code value, scalar or per channel)
    overrides the level detected in the data; *black* is subtracted first.
    8-bit frames are refused (they are gamma-encoded in practice) unless *allow_8bit*.
    """
    if weights not in ("shot", "variance"):
        raise IblkitError(f"unknown weights {weights!r} (shot or variance)")
    C = 3 if infos[0].channels >= 3 else 1
    blk = _per_channel(black, C, "black level")
    for fi in infos:
        if fi.kind == KIND_INTEGER and fi.bits <= 8 and not allow_8bit:
            raise IblkitError("8-bit frames are not linear data (camera JPEG/PNG are gamma-encoded)",
                              path=fi.path, hint="use --response debevec or robertson, or 16-bit linear TIFF/RAW")
    e_max = max(fi.exposure for fi in infos)
    e_min = min(fi.exposure for fi in infos)

    def tables(fi, sat, longest, shortest):
        n = int(fi.max_code) + 1
        z = np.arange(n, dtype=np.float64)
        w_l, wx_l = [], []
        for c in range(C):
            y = z - blk[c]
            s = sat[c] - blk[c]
            w = weight_linear_noise(y, fi.exposure, e_max, s, gain=gain, read_noise=read_noise)
            x = np.maximum(y, 0.0) / fi.exposure
            w, wx = _fallback_weights(w, x, z, sat[c], longest, shortest, s / e_min)
            w_l.append(w)
            wx_l.append(wx)
        return np.array(w_l), np.array(wx_l)

    def arith(expected):
        """Per-sample weights (float frames; integer frames in the second pass): w, w·x for a block."""
        def fn(zb, fi, sat, longest, shortest, r0, r1):
            y = zb.astype(np.float32) - blk.astype(np.float32)
            np.maximum(y, 0, out=y)
            s = (sat - blk).astype(np.float32)
            finite = bool(np.all(np.isfinite(s)))
            if fi.kind == KIND_FLOAT and expected is None:
                # float frames carry no noise model in their units: shot-noise-limited weight ∝ e
                t = np.clip((s - y) / (0.05 * s), 0, 1) if finite else np.ones_like(y)
                t *= (y > 0)
                w = t * np.float32(fi.exposure / e_max)
            else:
                # weight_linear_noise with X̂ = the first pass, in float32 and in place (block-sized temporaries)
                lo = np.float32(max(2.0 * read_noise, 1.0))
                w = np.subtract(s, y)
                w /= np.float32(0.05) * s
                np.clip(w, 0, 1, out=w)
                w *= np.clip(y / lo, 0, 1)
                var = expected[:, r0:r1].transpose(1, 2, 0) * np.float32(fi.exposure / gain)
                np.maximum(var, 0, out=var)
                var += np.float32(read_noise ** 2)
                w *= np.float32((fi.exposure / e_max) ** 2 * read_noise ** 2)
                w /= var
                del var
                if finite:
                    w[y >= s] = 0.0
            w[(w > 0) & (w < _W_MIN)] = _W_MIN
            x = y / np.float32(fi.exposure)
            if longest:
                w[(w == 0) & (y < s)] = _EPS_DARK
            if shortest and finite:
                clip = y >= s
                w[clip] = _EPS_SAT
                x = np.where(clip, s / np.float32(e_min), x)
            return w, w * x
        return fn

    rad, never, sat, stats = _stream(infos, saturation, blk, tables, arith(None), log_domain=False,
                                     offsets=offsets)
    if weights == "variance":
        pilot = np.ascontiguousarray(rad.transpose(2, 0, 1))  # planar (C, H, W) like the sums
        del rad
        # per-sample arithmetic has ~6 block-sized float temporaries: smaller blocks keep them < ¼ image
        rad, never, sat, stats = _stream(infos, sat, blk, None, arith(pilot), log_domain=False,
                                         offsets=offsets, desc="merging (2nd pass)", block_fraction=64)
        del pilot
    stats["weights"] = weights
    return HDRResult(rad, never, infos, sat, blk, "linear", None, offsets, stats)


def _check_response(infos, response: Response, C: int):
    for fi in infos:
        if fi.kind == KIND_FLOAT:
            raise IblkitError("float frames are linear already: a camera response does not apply", path=fi.path,
                              hint="use --response linear")
        if abs(fi.max_code - response.max_code) > 0.5:
            raise IblkitError(f"response is for {response.max_code:g}-code data but the frame's largest code is "
                              f"{fi.max_code:g}", path=fi.path)
    if response.channels not in (1, C):
        raise IblkitError(f"response has {response.channels} channels, frames have {C}")


def merge_debevec1997(infos: list[FrameInfo], response: Response, *, saturation=None, black=0.0,
                      offsets=None) -> HDRResult:
    """Debevec & Malik 1997, eq. 6: ln X = Σ_j w(z_j)(g(z_j) − ln e_j) / Σ_j w(z_j), hat weight w.

    g = ln f⁻¹ from *response*; the hat runs from the black level to the
    per-channel saturation level (0 at both). Returns X = exp(ln X), float32.
    """
    C = 3 if infos[0].channels >= 3 else 1
    _check_response(infos, response, C)
    blk = _per_channel(black, C, "black level")
    g_all = response.lut(int(infos[0].max_code) + 1, log=True)
    e_min = min(fi.exposure for fi in infos)

    def tables(fi, sat, longest, shortest):
        z = np.arange(g_all.shape[1], dtype=np.float64)
        w_l, wx_l = [], []
        for c in range(C):
            g = g_all[c if response.channels == C else 0]
            w = weight_hat(z, blk[c], sat[c]) / (0.5 * (sat[c] - blk[c]))
            x = g - np.log(fi.exposure)
            w, wx = _fallback_weights(w, x, z, sat[c], longest, shortest, np.interp(sat[c], z, g) - np.log(e_min))
            w_l.append(w)
            wx_l.append(wx)
        return np.array(w_l), np.array(wx_l)

    rad, never, sat, stats = _stream(infos, saturation, blk, tables, None, log_domain=True, offsets=offsets)
    return HDRResult(rad, never, infos, sat, blk, "debevec1997", response, offsets, stats)


def merge_robertson2003(infos: list[FrameInfo], response: Response, *, saturation=None, black=0.0,
                        offsets=None) -> HDRResult:
    """Robertson et al. 2003, eq. 8: X = Σ_j w(z_j) e_j I(z_j) / Σ_j w(z_j) e_j², with I = f⁻¹.

    w is :func:`iblkit.capture.response.weight_robertson` between black and the
    per-channel saturation level (0 at both). Returns float32 (H, W, C).
    """
    C = 3 if infos[0].channels >= 3 else 1
    _check_response(infos, response, C)
    blk = _per_channel(black, C, "black level")
    I_all = response.lut(int(infos[0].max_code) + 1, log=False)
    e_min = min(fi.exposure for fi in infos)
    e_max = max(fi.exposure for fi in infos)

    def tables(fi, sat, longest, shortest):
        z = np.arange(I_all.shape[1], dtype=np.float64)
        w_l, wx_l = [], []
        for c in range(C):
            I = I_all[c if response.channels == C else 0]
            w = weight_robertson(z, blk[c], sat[c]) * (fi.exposure / e_max) ** 2
            x = I / fi.exposure
            w, wx = _fallback_weights(w, x, z, sat[c], longest, shortest, np.interp(sat[c], z, I) / e_min)
            w_l.append(w)
            wx_l.append(wx)
        return np.array(w_l), np.array(wx_l)

    rad, never, sat, stats = _stream(infos, saturation, blk, tables, None, log_domain=False, offsets=offsets)
    return HDRResult(rad, never, infos, sat, blk, "robertson2003", response, offsets, stats)
