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

from dataclasses import dataclass, field

import numpy as np

from iblkit.capture.frames import KIND_FLOAT, KIND_INTEGER, FrameInfo
from iblkit.capture.response import Response, response_weight_tables, weight_robertson
from iblkit.capture.stream import _per_channel, _stream, detect_saturation  # noqa: F401  (detect_saturation re-exported)
from iblkit.errors import IblkitError

#: Weights given to the fall-back estimates: saturated in the shortest frame (_EPS_SAT) and dark in the
#: longest (_EPS_DARK). Far below any real weight (those are normalised to ≤ 1 and floored at _W_MIN), far above
#: float32's smallest normal number, and _EPS_DARK > _NEVER > _EPS_SAT, so that after the merge Σw < _NEVER
#: tells exactly the channels saturated in every frame (Σw = _EPS_SAT: every other frame gave 0; Σw = 0 for
#: samples clipped at both ends, which nothing recorded either): the merge needs no per-sample bookkeeping.
_EPS_SAT = 1e-30
_EPS_DARK = 1e-28
_W_MIN = 1e-26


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
        return _linear_sample_weights(blk, e_max, e_min, gain, read_noise, expected)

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


def _linear_sample_weights(blk, e_max, e_min, gain, read_noise, expected):
    """Per-sample weights of :func:`merge_linear` (float frames; integer frames in the variance pass):
    a function (block, frame, saturation, longest, shortest, r0, r1) → (w, w·x) for a block of rows."""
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


def _black_with_response(blk, response: Response, C: int) -> np.ndarray:
    """The black level used: the larger of the one given and the response's black floor, per channel."""
    if response.black is None:
        return blk
    rb = _per_channel(response.black, C, "response black level") if response.channels == C else \
        np.repeat(np.max(response.black), C)
    return np.maximum(blk, rb)


def merge_debevec1997(infos: list[FrameInfo], response: Response, *, saturation=None, black=0.0,
                      offsets=None, weights: str = "hat") -> HDRResult:
    """Debevec & Malik 1997, eq. 6: ln X = Σ_j w(z_j)(g(z_j) − ln e_j) / Σ_j w(z_j).

    g = ln f⁻¹ from *response*. *weights*: ``"hat"`` (Debevec & Malik's, from the
    black level to the per-channel saturation level, 0 at both) or ``"noise"``
    (inverse variance of each sample's log exposure, from the code noise measured
    with the response: :func:`iblkit.capture.response.response_weight_tables`). The black level is the larger
    of *black* and the response's black floor. Returns X = exp(ln X), float32.
    """
    if weights not in ("hat", "noise"):
        raise IblkitError(f"unknown merge weights {weights!r} (hat or noise)")
    C = 3 if infos[0].channels >= 3 else 1
    _check_response(infos, response, C)
    blk = _black_with_response(_per_channel(black, C, "black level"), response, C)
    n_codes = int(infos[0].max_code) + 1
    g_all = response.lut(n_codes, log=True)
    e_min = min(fi.exposure for fi in infos)
    cache = {}

    def tables(fi, sat, longest, shortest):
        z = np.arange(n_codes, dtype=np.float64)
        if "w" not in cache:
            cache["w"] = response_weight_tables(response, blk, sat, n_codes, weights)
        w_l, wx_l = [], []
        for c in range(C):
            g = g_all[c if response.channels == C else 0]
            w = cache["w"][c].copy()
            x = g - np.log(fi.exposure)
            w, wx = _fallback_weights(w, x, z, sat[c], longest, shortest, np.interp(sat[c], z, g) - np.log(e_min))
            w_l.append(w)
            wx_l.append(wx)
        return np.array(w_l), np.array(wx_l)

    rad, never, sat, stats = _stream(infos, saturation, blk, tables, None, log_domain=True, offsets=offsets)
    stats["weights"] = weights
    return HDRResult(rad, never, infos, sat, blk, "noise-aware" if weights == "noise" else "debevec1997",
                     response, offsets, stats)


def merge_robertson2003(infos: list[FrameInfo], response: Response, *, saturation=None, black=0.0,
                        offsets=None) -> HDRResult:
    """Robertson et al. 2003, eq. 8: X = Σ_j w(z_j) e_j I(z_j) / Σ_j w(z_j) e_j², with I = f⁻¹.

    w is :func:`iblkit.capture.response.weight_robertson` between black and the
    per-channel saturation level (0 at both). Returns float32 (H, W, C).
    """
    C = 3 if infos[0].channels >= 3 else 1
    _check_response(infos, response, C)
    blk = _black_with_response(_per_channel(black, C, "black level"), response, C)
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
