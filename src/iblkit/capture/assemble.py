"""HDR assembly from bracketed exposures: the one call behind ``iblkit assemble``.

:func:`assemble_hdr` checks the stack (headers only), optionally aligns it
(Ward 2003), recovers or loads the camera response when the data are not
linear, merges streaming frame by frame (:mod:`iblkit.capture.merge`), and
optionally applies a calibration scale. :func:`hdr_summary` gives the numbers
the CLI prints.
"""
from __future__ import annotations

import os

import numpy as np

from iblkit.capture.frames import KIND_FLOAT, KIND_INTEGER, FrameInfo, read_frame_pixels, stack_info
from iblkit.capture.merge import HDRResult, merge_debevec1997, merge_linear, merge_robertson2003
from iblkit.capture.response import (Response, debevec1997_response, load_response, noise_aware_response,
                                     robertson2003_response, sample_pixels_stratified)
from iblkit.errors import IblkitError
from iblkit.progress import progress

RESPONSES = ("auto", "linear", "debevec", "noise-aware", "robertson")


def sample_stack(infos: list[FrameInfo], n_samples: int, *, seed: int = 0, grid: int | None = None,
                 offsets=None) -> np.ndarray:
    """Code values of *n_samples* pixels in every frame, (N, P, C), for response recovery.

    One pass over the frames keeps ~*grid* candidate pixels on a regular
    lattice (seeded jitter; default max(4096, 4·n_samples)); from them :func:`sample_pixels_stratified` picks,
    per channel, pixels whose codes in the middle exposure spread evenly over
    the code range (Debevec & Malik's advice). Returns samples per channel
    stacked on the last axis.
    """
    f0 = infos[0]
    H, W = f0.height, f0.width
    C = 3 if f0.channels >= 3 else 1
    rng = np.random.default_rng(seed)
    grid = grid or max(4096, 4 * n_samples)
    step = max(1, int(np.sqrt(H * W / grid)))
    ys = np.arange(step // 2, H, step)
    xs = np.arange(step // 2, W, step)
    yy, xx = np.meshgrid(ys, xs, indexing="ij")
    jy = rng.integers(-(step // 2), step - step // 2, size=yy.shape) if step > 1 else 0
    jx = rng.integers(-(step // 2), step - step // 2, size=xx.shape) if step > 1 else 0
    yy = np.clip(yy + jy, 0, H - 1).ravel()
    xx = np.clip(xx + jx, 0, W - 1).ravel()
    cand = np.empty((yy.size, len(infos), C), np.float64)
    from iblkit.capture.stream import _shift
    for k, fi in enumerate(progress(infos, total=len(infos), desc="sampling")):
        px = read_frame_pixels(fi)[:, :, :C]
        if offsets is not None:
            px = _shift(px, *offsets[k])
        cand[:, k, :] = px[yy, xx]
    order = np.argsort([fi.exposure for fi in infos])
    mid = int(order[len(infos) // 2])
    # A pixel whose code drops while the exposure grows saw something else than a static scene (a moving
    # object, a misregistered or padded border): it would teach the solve a wrong curve. Keep only pixels
    # whose codes never decrease with exposure, beyond a quantisation/noise tolerance of 1 % of the range.
    tol = 0.01 * f0.max_code
    steps = np.diff(cand[:, order, :], axis=1)
    consistent = (steps >= -tol).all(axis=(1, 2))
    if consistent.sum() >= max(n_samples, 16):
        cand = cand[consistent]
    n_samples = min(n_samples, len(cand))      # a small image: every candidate pixel, not more
    out = np.empty((n_samples, len(infos), C))
    for c in range(C):
        idx = sample_pixels_stratified(cand[:, mid, c], n_samples, 0, f0.max_code, rng)
        out[:, :, c] = cand[idx, :, c]
    return out


def _resolve_response(infos, response, lam, n_samples, seed, offsets, black=0.0):
    """→ (method, Response | None)."""
    f0 = infos[0]
    def kind(resp):
        if resp.method == "robertson2003":
            return "robertson"
        return "noise-aware" if resp.noise is not None else "debevec"

    if isinstance(response, Response):
        return kind(response), response
    r = str(response)
    if r not in RESPONSES:
        if os.path.exists(r) or r.endswith(".json"):
            resp = load_response(r)
            return kind(resp), resp
        raise IblkitError(f"unknown response {r!r}",
                          hint="use linear, noise-aware, debevec, robertson or a response .json file")
    if r == "auto":
        r = "noise-aware" if (f0.kind == KIND_INTEGER and f0.bits <= 8) else "linear"
    if r == "linear":
        return "linear", None
    if any(fi.kind == KIND_FLOAT for fi in infos):
        raise IblkitError(f"--response {r}: float frames are linear already", path=f0.path,
                          hint="use --response linear for OpenEXR/HDR/PFM frames")
    levels = min(int(f0.max_code) + 1, 1024)
    if r in ("debevec", "noise-aware") and lam is not None and not (np.isfinite(lam) and lam >= 0):
        raise IblkitError(f"the smoothness λ must be a finite number ≥ 0, got {lam}",
                          hint="leave --lambda out (cross-validated), or e.g. --lambda 0.01")
    samples_given = n_samples is not None
    if n_samples is None:
        # Debevec & Malik: N(P−1) > (Z_max − Z_min); twice that, and at least 100
        n_samples = max(100, int(np.ceil(2 * levels / max(1, len(infos) - 1))))
    else:
        # Debevec: N(P−1) > L − 1, fewer leave the solve underdetermined; Robertson takes ≥ 10⁴ anyway
        n_min = levels // max(1, len(infos) - 1) + 1 if r in ("debevec", "noise-aware") else 1
        if int(n_samples) != n_samples or n_samples < n_min:
            raise IblkitError(f"{n_samples} samples cannot determine a {levels}-level response from "
                              f"{len(infos)} frames" + (f" (Debevec & Malik: N·(P−1) > {levels - 1})"
                                                         if r != "robertson" else ""),
                              hint=f"use --samples {2 * n_min} or more, or leave it out (automatic)")
        n_samples = int(n_samples)
    ex = [fi.exposure for fi in infos]
    if r in ("debevec", "noise-aware"):
        from iblkit.capture.response_fit import sample_stack_by_code, stack_black_floor
        # every (frame, code) pair that occurs gets samples: per level, --samples spread over the levels
        per_level = max(1, int(np.ceil(n_samples / levels))) if samples_given else 2
        samples = sample_stack_by_code(infos, per_level, seed=seed, offsets=offsets)
        C = samples.shape[2]
        floor = np.maximum(stack_black_floor(infos), np.broadcast_to(np.asarray(black, np.float64), (C,)))
        fn = debevec1997_response if r == "debevec" else noise_aware_response
        return r, fn(samples, ex, f0.max_code, lam=lam, black=floor)
    samples = sample_stack(infos, max(n_samples, 10000), seed=seed, offsets=offsets)
    return "robertson", robertson2003_response(samples, ex, f0.max_code)


def assemble_hdr(frames, times=None, *, response="auto", lam: float | None = None, samples: int | None = None,
                 saturation=None, black=0.0, gain: float = 1.0, read_noise: float = 2.0, weights: str = "shot",
                 align: bool = False, scale=None, seed: int = 0) -> HDRResult:
    """Assemble an HDR radiance map from a bracketed stack.

    frames : file paths (any format :func:`iblkit.io.load_image` reads, camera RAW
        included) or :class:`FrameInfo` records (e.g. from
        :func:`iblkit.capture.frames_from_arrays`).
    times : exposure times in seconds, one per frame (overrides EXIF).
    response : ``"auto"`` (linear for RAW/16-bit/float, noise-aware for 8-bit),
        ``"linear"``, ``"noise-aware"`` (the Debevec–Malik curve plus the measured code
        noise, merged with inverse-variance weights), ``"debevec"`` (Debevec & Malik 1997
        curve and hat-weighted merge; smoothness *lam*, None: cross-validated; about
        *samples* pixels), ``"robertson"``, a :class:`Response`, or the path of a response file.
    saturation : clipping level in code values (scalar or per channel), else read
        from the data; black : black level (code values) subtracted first.
    gain, read_noise, weights : noise model of linear data (e⁻/DN, DN) and ``"shot"`` (one pass,
        shot-noise-limited inverse variance) or ``"variance"`` (two passes, shot + read noise);
        see :func:`iblkit.capture.merge_linear`.
    align : translate frames onto the middle exposure first (Ward 2003 MTB).
    scale : per-channel factor applied to the result (a calibration), or None.

    Returns an :class:`HDRResult` (radiance float32 (H, W, C), never-recorded mask).
    Raises :class:`IblkitError` naming the file for every bad input.
    """
    for name, v, positive in (("gain", gain, True), ("read_noise", read_noise, False)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.number)) or not np.isfinite(v) or \
                (v <= 0 if positive else v < 0):
            raise IblkitError(f"{name} must be a finite number {'> 0' if positive else '≥ 0'}, got {v!r}")
    for name, v in (("black", black), ("saturation", saturation)):
        if v is not None and not np.all(np.isfinite(np.asarray(v, dtype=np.float64))) or \
                (v is not None and np.any(np.asarray(v, dtype=np.float64) < 0)):
            raise IblkitError(f"{name} must be finite code values ≥ 0, got {v!r}")
    if frames and isinstance(frames[0], FrameInfo):
        infos = list(frames)
        if len(infos) < 2:
            raise IblkitError(f"HDR assembly needs at least 2 frames, got {len(infos)}")
    else:
        infos = stack_info(frames, times)
    offsets = None
    if align:
        from iblkit.capture.align import ward2003_align_stack
        offsets = ward2003_align_stack(infos)
    method, resp = _resolve_response(infos, response, lam, samples, seed, offsets, black)
    if method == "linear":
        res = merge_linear(infos, saturation=saturation, black=black, gain=gain, read_noise=read_noise,
                           weights=weights, offsets=offsets)
    elif method in ("debevec", "noise-aware"):
        res = merge_debevec1997(infos, resp, saturation=saturation, black=black, offsets=offsets,
                                weights="noise" if method == "noise-aware" else "hat")
    else:
        res = merge_robertson2003(infos, resp, saturation=saturation, black=black, offsets=offsets)
    if scale is not None:
        from iblkit.capture.calibration import apply_calibration
        s = np.atleast_1d(np.asarray(scale, dtype=np.float32))
        if s.size == 1:
            s = np.repeat(s, res.radiance.shape[2])
        if s.size != res.radiance.shape[2] or not np.all(np.isfinite(s)) or np.any(s <= 0):
            apply_calibration(res.radiance[:1, :1], s)  # raises the right message
        res.radiance *= s  # in place: no second float image
        res.stats["scale"] = s.tolist()
    return res


def hdr_summary(result: HDRResult) -> dict:
    """Size, per-channel min/max of recorded pixels, never-recorded count and dynamic range.

    dynamic_range = largest / smallest positive luminance (Rec. 709 weights) over
    recorded pixels, where "smallest" is not taken below the noise floor: one
    code value above black in the longest exposure. ``stops`` = log2 of it.
    """
    rad = result.radiance
    h, w, c = rad.shape
    rec = ~result.never_recorded
    flat = rad[rec]
    mins = flat.min(axis=0) if flat.size else np.zeros(c)
    maxs = flat.max(axis=0) if flat.size else np.zeros(c)
    lum = flat @ (np.array([0.2126, 0.7152, 0.0722], np.float32) if c == 3 else np.ones(1, np.float32))
    pos = lum[lum > 0]
    dr = None
    if pos.size:
        e_max = max(fi.exposure for fi in result.frames)
        scale = np.asarray(result.stats.get("scale", [1.0] * c), dtype=np.float64)
        if result.method == "linear":
            floor = 1.0 / e_max * float(np.mean(scale))
        elif result.response is not None:
            x = result.response.lut(int(result.frames[0].max_code) + 1).mean(axis=0)
            floor = float(x[min(int(np.ceil(result.black.max())) + 1, x.size - 1)]) / e_max * float(np.mean(scale))
        else:
            floor = 0.0
        lo = max(float(pos.min()), floor)
        dr = float(pos.max()) / lo if lo > 0 else None
    return {
        "width": w, "height": h, "channels": c, "method": result.method,
        "frames": len(result.frames),
        "min": [float(v) for v in mins], "max": [float(v) for v in maxs],
        "never_recorded": int(np.count_nonzero(result.never_recorded)),
        "dynamic_range": dr, "stops": (float(np.log2(dr)) if dr else None),
        "saturation": [float(v) for v in result.saturation],
    }


def summary_line(s: dict) -> str:
    """One line for people: size, min/max, never-recorded count, dynamic range."""
    rng = ", ".join(f"{a:.4g}…{b:.4g}" for a, b in zip(s["min"], s["max"]))
    dr = f"{s['dynamic_range']:.3g}:1 ({s['stops']:.1f} stops)" if s["dynamic_range"] else "n/a"
    return (f"{s['width']}×{s['height']} from {s['frames']} frames ({s['method']}); range per channel {rng}; "
            f"{s['never_recorded']} never-recorded pixels; dynamic range {dr}")
