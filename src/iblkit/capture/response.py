"""Camera response curves: recovery (Debevec & Malik 1997, Robertson et al. 2003), files, plots.

A response is stored as its inverse: for each channel c and code level k
(k = 0 … L−1 standing for code value z = k·max_code/(L−1)), the relative
exposure X = f⁻¹(z) that produced it, normalised so that X = 1 at the middle
level. Debevec & Malik's g(z) = ln f⁻¹(z) is ``np.log(response.exposure)``.

Recovery uses a small set of pixels sampled from the stack (the solve is tiny);
the merge (:mod:`iblkit.capture.merge`) then runs at full resolution.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from iblkit.errors import IblkitError

RESPONSE_FORMAT = "iblkit-response"
RESPONSE_VERSION = 1


@dataclass
class Response:
    """Inverse camera response per channel.

    exposure : float64 (C, L): relative exposure f⁻¹ at each code level (1 at the middle level).
    max_code : the code value of the last level (255 for 8-bit, 65535 for 16-bit).
    method : ``"debevec1997"``, ``"ml"``, ``"robertson2003"``, ``"linear"``, or what a file says.
    params : how it was made (λ, samples, iterations, frame consistency …), kept in the file.
    black : (C,) code value at or below which codes carry no exposure information (the camera's black
        floor), or None; the merges give those codes weight 0.
    noise : (C, L) standard deviation of the code at each level (code values), or None; with it the
        merge can use inverse-variance weights.
    """

    exposure: np.ndarray
    max_code: float
    method: str = "unknown"
    params: dict = field(default_factory=dict)
    black: np.ndarray | None = None
    noise: np.ndarray | None = None

    @property
    def levels(self) -> int:
        return int(self.exposure.shape[1])

    @property
    def channels(self) -> int:
        return int(self.exposure.shape[0])

    def codes(self) -> np.ndarray:
        """Code value of each level, (L,)."""
        return np.linspace(0.0, self.max_code, self.levels)

    def log_exposure(self) -> np.ndarray:
        """Debevec & Malik's g = ln f⁻¹, (C, L); levels with zero exposure get the smallest positive one."""
        x = np.asarray(self.exposure, dtype=np.float64)
        pos = x[x > 0]
        floor = pos.min() * 0.5 if pos.size else 1e-30
        return np.log(np.maximum(x, floor))

    def lut(self, n_codes: int | None = None, log: bool = False) -> np.ndarray:
        """Table over every integer code 0 … max_code, (C, max_code + 1), by linear interpolation."""
        n = int(self.max_code) + 1 if n_codes is None else n_codes
        src = self.log_exposure() if log else np.asarray(self.exposure, dtype=np.float64)
        if self.levels == n:
            return src.copy()
        z = np.arange(n, dtype=np.float64)
        return np.stack([np.interp(z, self.codes(), s) for s in src])

    def is_monotonic(self) -> bool:
        """True if f⁻¹ never decreases along the code values (every channel)."""
        return bool(np.all(np.diff(self.exposure, axis=1) >= 0))


# ---------------------------------------------------------------------------
# weights

def weight_hat(z, z_min: float, z_max: float):
    """Debevec & Malik 1997, eq. 4: w(z) = z − z_min for z ≤ ½(z_min+z_max), else z_max − z.

    Zero at black (z_min) and at saturation (z_max), clipped at 0 outside.
    """
    z = np.asarray(z, dtype=np.float64)
    mid = 0.5 * (z_min + z_max)
    return np.clip(np.where(z <= mid, z - z_min, z_max - z), 0.0, None)


def weight_robertson(z, z_min: float, z_max: float):
    """Robertson et al. 2003's Gaussian-like weight exp(−4 (z−m)²/h²), shifted and rescaled to reach 0 at
    z_min and z_max (h = half range, m = middle); 1 at the middle.

    The plain Gaussian is exp(−4) ≈ 0.018 at both ends, i.e. it still trusts
    clipped pixels (OpenCV's bug report "HDR MergeRobertson: weights should be
    0 at limits"); the shift removes that.
    """
    z = np.asarray(z, dtype=np.float64)
    m = 0.5 * (z_min + z_max)
    h = 0.5 * (z_max - z_min)
    g = np.exp(-4.0 * ((z - m) / h) ** 2)
    e4 = np.exp(-4.0)
    return np.clip((g - e4) / (1.0 - e4), 0.0, None) * ((z > z_min) & (z < z_max))


def response_weight_tables(response: Response, blk, sat, n_codes: int, weights: str) -> np.ndarray:
    """Per-code merge weights (C, n_codes) in [0, 1], 0 at and below black and at and above saturation.

    ``"hat"``: Debevec & Malik's hat. ``"noise"``: the inverse variance 1/(g'(z) σ_z(z))² of a sample's log
    exposure, with σ_z the code noise the response measured (:func:`iblkit.capture.noise_aware_response`).
    """
    from iblkit.capture.response_fit import inverse_variance_levels
    C = len(blk)
    z = np.arange(n_codes, dtype=np.float64)
    out = np.zeros((C, n_codes))
    g_all = response.lut(n_codes, log=True)
    if weights == "noise":
        if response.noise is None:
            raise IblkitError("noise-aware merge weights need a response that measured the code noise",
                              hint="recover it with --response noise-aware, or merge with the hat weights")
        n_all = np.stack([np.interp(z, response.codes(), s) for s in np.asarray(response.noise, np.float64)])
    for c in range(C):
        k = c if response.channels == C else 0
        if weights == "noise":
            out[c] = inverse_variance_levels(g_all[k], n_all[k], blk[c], sat[c])
        else:
            out[c] = weight_hat(z, blk[c], sat[c]) / (0.5 * (sat[c] - blk[c]))
    return out


# ---------------------------------------------------------------------------
# pixel sampling

def sample_pixels_stratified(mid_frame_codes: np.ndarray, n: int, z_min: float, z_max: float,
                             rng: np.random.Generator) -> np.ndarray:
    """Pick *n* candidate indices whose codes in the middle exposure spread evenly over [z_min, z_max].

    Debevec & Malik choose pixels "with a reasonably even distribution of pixel
    values"; here: for n target values evenly spaced in the range, the candidate
    nearest to each (ties broken at random, seeded), without repeats.
    """
    z = np.asarray(mid_frame_codes, dtype=np.float64)
    order = rng.permutation(z.size)
    zs = z[order]
    srt = np.argsort(zs, kind="stable")
    targets = np.linspace(z_min, z_max, n)
    pos = np.clip(np.searchsorted(zs[srt], targets), 0, z.size - 1)
    picked = order[srt[np.unique(pos)]]
    if picked.size < n:  # few distinct values: fill at random with the rest
        rest = np.setdiff1d(order, picked, assume_unique=False)
        picked = np.concatenate([picked, rest[: n - picked.size]])
    return picked


# ---------------------------------------------------------------------------
# Debevec & Malik 1997

def debevec1997_gsolve(Z: np.ndarray, log_t: np.ndarray, lam: float, levels: int,
                       weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Debevec & Malik 1997, eq. 3 (their ``gsolve``) for one channel.

    Minimises  Σ_ij [w(Z_ij)(g(Z_ij) − ln E_i − ln Δt_j)]² + λ Σ_z [w(z) g''(z)]²
    subject to g(mid) = 0, by sparse linear least squares (normal equations,
    solved directly).

    Z : int (N, P) code levels 0 … levels−1 of N pixels in P frames.
    log_t : (P,) ln Δt_j. weights : (levels,) w(z).
    Returns g (levels,) and ln E (N,).
    """
    from scipy import sparse
    from scipy.sparse.linalg import spsolve

    N, P = Z.shape
    n = levels
    rows, cols, vals, rhs = [], [], [], []
    wij = weights[Z].ravel()
    k = np.arange(N * P)
    i = np.repeat(np.arange(N), P)
    # data rows: w g(Z) − w lnE_i = w ln t_j
    rows += [k, k]
    cols += [Z.ravel(), n + i]
    vals += [wij, -wij]
    rhs.append(wij * np.tile(log_t, N))
    r = N * P
    # g(mid) = 0
    rows.append(np.array([r]))
    cols.append(np.array([n // 2]))
    vals.append(np.array([1.0]))
    rhs.append(np.array([0.0]))
    r += 1
    # smoothness: λ w(z) (g(z−1) − 2 g(z) + g(z+1)) = 0, z = 1 … n−2
    z = np.arange(1, n - 1)
    sr = r + np.arange(z.size)
    sw = lam * weights[z]
    rows += [sr, sr, sr]
    cols += [z - 1, z, z + 1]
    vals += [sw, -2.0 * sw, sw]
    rhs.append(np.zeros(z.size))
    r += z.size
    A = sparse.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(r, n + N))
    b = np.concatenate(rhs)
    AtA = (A.T @ A).tocsc()
    # levels never seen and with zero weight are free: a tiny ridge keeps the system regular
    AtA = AtA + sparse.identity(n + N, format="csc") * 1e-10
    x = spsolve(AtA, A.T @ b)
    return x[:n], x[n:]


def _levels_black_sat(samples, max_code, L, black, saturation):
    """Per-channel black floor and saturation in levels (detected from the samples where not given)."""
    from iblkit.capture.response_fit import detect_black_floor
    C = samples.shape[2]
    short = int(np.argmin(samples.reshape(-1, samples.shape[1], C).mean(axis=(0, 2))))
    Zq = np.clip(np.rint(samples * ((L - 1) / max_code)), 0, L - 1).astype(np.int64)
    if black is None:
        blk = np.array([detect_black_floor(Zq[:, short, c], L) for c in range(C)])
    else:
        blk = np.broadcast_to(np.asarray(black, np.float64) * ((L - 1) / max_code), (C,)).copy()
    if saturation is None:
        sat = np.full(C, float(L - 1))
    else:
        sat = np.broadcast_to(np.asarray(saturation, np.float64) * ((L - 1) / max_code), (C,)).copy()
    return Zq, blk, sat


def _recover(samples, exposures, max_code, method, *, lam, levels, black, saturation, monotonic, noise_aware):
    from iblkit.capture.response_fit import recover_channel
    samples = np.asarray(samples, dtype=np.float64)
    if samples.ndim == 2:
        samples = samples[:, :, None]
    t = np.asarray(exposures, dtype=np.float64)
    L = int(levels or min(int(max_code) + 1, 1024))
    Zq, blk, sat = _levels_black_sat(samples, max_code, L, black, saturation)
    from threadpoolctl import threadpool_limits
    # hundreds of small (L × L) solves: BLAS threads only fight over them (10–100× slower on a busy machine)
    with threadpool_limits(limits=1, user_api="blas"):
        out = [recover_channel(Zq[:, :, c], np.log(t), L, blk[c], sat[c], lam=lam, noise_aware=noise_aware,
                               monotonic=monotonic) for c in range(samples.shape[2])]
    g = np.array([o["g"] for o in out])
    g -= g[:, L // 2: L // 2 + 1]
    to_code = max_code / (L - 1)
    params = {"lambda": lam if lam is not None else "cross-validated", "lambda_used": [o["lam"] for o in out],
              "samples": int(samples.shape[0]), "frames": int(samples.shape[1]),
              "black_level": (blk * to_code).tolist(),
              "consistency": [o["consistency"] for o in out],
              "exposures": t.tolist()}
    if lam is None:
        params["cv_mse_codes"] = [o["cv_mse_codes"] for o in out]
    if any(o.get("monotonised") for o in out):
        params["monotonised"] = [bool(o.get("monotonised")) for o in out]
    noise = np.array([o["sigma_codes"] for o in out]) * to_code if noise_aware else None
    return Response(np.exp(g), float(max_code), method, params, black=blk * to_code, noise=noise)


def debevec1997_response(samples: np.ndarray, exposures, max_code: float, *, lam: float | None = None,
                         levels: int | None = None, black=None, saturation=None, monotonic: bool = True) -> Response:
    """Recover the camera response with Debevec & Malik 1997 (eq. 3) from sampled pixels.

    Solved as in :mod:`iblkit.capture.response_fit`: per-pixel unknowns
    eliminated, hat-weighted data term, smoothness of ∂²g/∂u² with u the
    log-odds of the code (power-law toes are not penalised), λ by
    leave-one-frame-out cross-validation, codes at or below the black floor
    censored.

    samples : (N, P, C) code values of N pixels in P frames (any order of frames);
        best taken with :func:`iblkit.capture.response_fit.sample_stack_by_code`.
    exposures : (P,) exposure time (relative exposure) of each frame.
    lam : smoothness λ relative to the data matrix's mean diagonal; None (default):
        chosen by cross-validation (``params["cv_mse_codes"]`` holds the curve).
    black : code value of the black floor (scalar or per channel); None: detected
        where the shortest frame's dark pixels pile up. saturation : likewise, None: the top code.
    monotonic : project the curve on non-decreasing ones (weighted by sample counts) if it is not.
    ``params["consistency"]`` holds per channel :func:`~iblkit.capture.response_fit.frame_consistency`.
    """
    return _recover(samples, exposures, max_code, "debevec1997", lam=lam, levels=levels, black=black,
                    saturation=saturation, monotonic=monotonic, noise_aware=False)


def noise_aware_response(samples: np.ndarray, exposures, max_code: float, *, lam: float | None = None,
                         levels: int | None = None, black=None, saturation=None, monotonic: bool = True) -> Response:
    """The Debevec–Malik curve of :func:`debevec1997_response` plus the measured code noise (method ``"noise-aware"``).

    The standard deviation σ_z of the code at each level is measured from the
    residuals of each frame's codes predicted from the other frames
    (:func:`iblkit.capture.response_fit.code_noise`) and kept in
    ``Response.noise`` (code values, (C, L)); :func:`iblkit.capture.merge_debevec1997`
    with ``weights="noise"`` then weighs each sample by the inverse variance
    1/(g'(z) σ_z(z))² of its log exposure — the maximum-likelihood merge under
    Gaussian noise (Robertson, Borman & Stevenson 2003's principle, with the
    noise measured instead of a fixed w(z)).
    """
    return _recover(samples, exposures, max_code, "noise-aware", lam=lam, levels=levels, black=black,
                    saturation=saturation, monotonic=monotonic, noise_aware=True)


# ---------------------------------------------------------------------------
# Robertson, Borman & Stevenson 2003

def isotonic_increasing(y: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Weighted least-squares non-decreasing fit of y (pool-adjacent-violators), (n,) → (n,)."""
    vals, wts, lens = [], [], []
    for yi, wi in zip(np.asarray(y, float), np.maximum(np.asarray(w, float), 1e-12)):
        vals.append(yi)
        wts.append(wi)
        lens.append(1)
        while len(vals) > 1 and vals[-2] > vals[-1]:
            v2, w2, l2 = vals.pop(), wts.pop(), lens.pop()
            v1, w1, l1 = vals.pop(), wts.pop(), lens.pop()
            vals.append((v1 * w1 + v2 * w2) / (w1 + w2))
            wts.append(w1 + w2)
            lens.append(l1 + l2)
    return np.repeat(vals, lens)


def robertson2003_response(samples: np.ndarray, exposures, max_code: float, *, max_iter: int = 30,
                           tol: float = 1e-5, levels: int | None = None, monotonic: bool = True) -> Response:
    """Recover the camera response with Robertson, Borman & Stevenson 2003 (Gauss–Seidel iteration).

    Alternates  x_i = Σ_j w(z_ij) t_j I(z_ij) / Σ_j w(z_ij) t_j²   (eq. 8)
    and         I(m) = mean over {(i, j): z_ij = m} of t_j x_i      (eq. 10),
    normalising I so that I(middle) = 1, until the largest relative change of I
    is below *tol*. Weights: :func:`weight_robertson`. With *monotonic* each
    update of I is projected on non-decreasing curves (weighted isotonic
    regression, weights = sample counts): the toe of noisy 8-bit data otherwise
    comes out non-monotonic, which no camera is.

    samples : (N, P, C) code values; exposures : (P,) seconds.
    """
    samples = np.asarray(samples, dtype=np.float64)
    t = np.asarray(exposures, dtype=np.float64)[None, :]
    L = int(levels or min(int(max_code) + 1, 1024))
    Zq = np.clip(np.rint(samples * ((L - 1) / max_code)), 0, L - 1).astype(np.int64)
    w_lev = weight_robertson(np.arange(L), 0, L - 1)
    mid = L // 2
    out = []
    iters = []
    for c in range(samples.shape[2]):
        Z = Zq[:, :, c]
        I = np.arange(L, dtype=np.float64) / mid
        cnt = np.bincount(Z.ravel(), minlength=L)
        seen = cnt > 0
        w = w_lev[Z]
        it = 0
        for it in range(1, max_iter + 1):
            x = (w * t * I[Z]).sum(axis=1) / np.maximum((w * t * t).sum(axis=1), 1e-300)
            tx = (t * x[:, None]).ravel()
            s = np.bincount(Z.ravel(), weights=tx, minlength=L)
            I_new = np.where(seen, s / np.maximum(cnt, 1), 0.0)
            # levels without samples: interpolate from their neighbours
            I_new = np.interp(np.arange(L), np.flatnonzero(seen), I_new[seen])
            if monotonic:
                I_new = isotonic_increasing(I_new, cnt + 1e-3)
            ref = I_new[mid] if I_new[mid] > 0 else I_new[seen].mean()
            I_new /= ref
            change = np.max(np.abs(I_new - I) / np.maximum(np.abs(I_new), 1e-12))
            I = I_new
            if change < tol:
                break
        iters.append(it)
        out.append(I)
    return Response(np.array(out), float(max_code), "robertson2003",
                    {"iterations": iters, "samples": int(samples.shape[0]), "frames": int(samples.shape[1])})


# ---------------------------------------------------------------------------
# files and plots

def save_response(path: str | os.PathLike, response: Response) -> None:
    """Write a response as JSON (atomically).

    Format ``{"format": "iblkit-response", "version": 1, "method": …, "max_code": …,
    "levels": L, "channels": ["R", "G", "B"], "exposure": [[…L values…] per channel],
    "params": {…}}``, where ``exposure`` is the relative exposure f⁻¹ at each of
    the L code levels evenly spaced over [0, max_code]. Optional: ``"black"``
    (code value of the black floor per channel) and ``"noise"`` (standard
    deviation of the code at each level, code values, per channel).
    """
    from iblkit.io import write_json
    names = ["R", "G", "B"] if response.channels == 3 else [f"C{k}" for k in range(response.channels)]
    doc = {"format": RESPONSE_FORMAT, "version": RESPONSE_VERSION, "method": response.method,
           "max_code": response.max_code, "levels": response.levels, "channels": names,
           "exposure": np.asarray(response.exposure, dtype=np.float64).tolist(),
           "params": response.params}
    if response.black is not None:
        doc["black"] = np.asarray(response.black, dtype=np.float64).tolist()
    if response.noise is not None:
        doc["noise"] = np.asarray(response.noise, dtype=np.float64).tolist()
    write_json(path, doc, indent=1)


def load_response(path: str | os.PathLike) -> Response:
    """Read a response file written by :func:`save_response`; checks shape, finiteness and order."""
    from iblkit.io import read_json
    doc = read_json(path, "response file", hint="write one with iblkit assemble --save-response")
    if not isinstance(doc, dict) or doc.get("format") != RESPONSE_FORMAT:
        raise IblkitError(f"not an iblkit response file (format must be '{RESPONSE_FORMAT}')", path=path)
    try:
        x = np.asarray(doc["exposure"], dtype=np.float64)
        max_code = float(doc["max_code"])
    except (KeyError, TypeError, ValueError) as e:
        raise IblkitError(f"response file lacks a valid {e}", path=path) from None
    if x.ndim != 2 or x.shape[1] < 2 or x.shape[0] not in (1, 3) or not np.isfinite(x).all() \
            or not np.isfinite(max_code) or max_code <= 0:
        raise IblkitError(f"response table has shape {x.shape} or non-finite values", path=path)
    if (x < 0).any() or (np.diff(x, axis=1) < 0).mean() > 0.05:
        raise IblkitError("response is negative or not increasing", path=path,
                          hint="recover it again with a larger --lambda")
    extra = {}
    for key, shape in (("black", (x.shape[0],)), ("noise", x.shape)):
        if doc.get(key) is None:
            continue
        try:
            v = np.asarray(doc[key], dtype=np.float64)
        except (TypeError, ValueError):
            v = np.zeros(0)
        if v.shape != shape or not np.isfinite(v).all() or (v < 0).any():
            raise IblkitError(f"response '{key}' must be {shape} finite values ≥ 0, got shape {v.shape}", path=path)
        extra[key] = v
    return Response(x, max_code, str(doc.get("method", "file")), dict(doc.get("params") or {}), **extra)


def plot_response(path: str | os.PathLike, response: Response, title: str | None = None) -> None:
    """Plot the response to a PNG (atomic): ln f⁻¹(z) against code value z per channel (as Debevec & Malik's
    Fig. 2), and, where the response carries it (``params["consistency"]``), the frame consistency: for each
    frame, the RMS difference in stops between its radiance and the other frames' (see
    :func:`iblkit.capture.response_fit.frame_consistency`), against the frame's exposure.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from iblkit.io import atomic_output

    colours = ["tab:red", "tab:green", "tab:blue"] if response.channels == 3 else ["k"]
    cons = response.params.get("consistency") if isinstance(response.params, dict) else None
    times = response.params.get("exposures") if isinstance(response.params, dict) else None
    panels = 2 if cons and times else 1
    fig, axes = plt.subplots(1, panels, figsize=(5 * panels, 4), dpi=100, squeeze=False)
    ax = axes[0, 0]
    g = response.log_exposure()
    z = response.codes()
    for c in range(response.channels):
        ax.plot(g[c], z, color=colours[c % len(colours)], lw=1.2)
        if response.black is not None:
            ax.axhline(np.atleast_1d(response.black)[min(c, np.size(response.black) - 1)],
                       color=colours[c % len(colours)], lw=0.6, ls=":")
    ax.set_xlabel("log exposure  ln f⁻¹(z)")
    ax.set_ylabel("code value z  (dotted: black floor)" if response.black is not None else "code value z")
    ax.set_title(title or f"camera response ({response.method})")
    ax.grid(alpha=0.3)
    if panels == 2:
        ax = axes[0, 1]
        t = np.asarray(times, dtype=np.float64)
        for c, cc in enumerate(cons[: response.channels]):
            st = np.asarray(cc["rms_stops"], dtype=np.float64)
            ax.plot(t, st, "o-", ms=3, color=colours[c % len(colours)], lw=1,
                    label=f"all frames: {cc['rms_stops_all']:.3f} stops, {cc['rms_codes_all']:.2f} codes")
        ax.set_xscale("log", base=2)
        ax.set_xlabel("exposure of the frame")
        ax.set_ylabel("RMS vs the other frames (stops)")
        ax.set_title("frame consistency (lower is better)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    with atomic_output(path, suffix=".png") as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
