"""Camera response recovery that holds over the whole code range (Debevec & Malik 1997, refined).

Debevec & Malik's least squares (SIGGRAPH 1997, eq. 3)

    O(g, E) = Σ_ij a_ij (g(Z_ij) − ln E_i − ln Δt_j)²  +  λ Σ_k ρ_k (g''(k))²

is solved here with four changes, each aimed at the dark end of an 8-bit stack
(the toe, seen only in the longest frames):

1. **Samples stratified over code and frame** (:func:`sample_by_code_and_frame`):
   up to *k* pixels for every (frame, code) pair that occurs, so every code is
   constrained in every frame that records it, instead of pixels stratified on
   one middle frame.
2. **Per-pixel unknowns eliminated** (:func:`debevec1997_normal_equations`):
   for fixed g the best ln E_i is the weighted mean of g(Z_ij) − ln Δt_j, so O
   is a quadratic in g alone, g·A·g − 2 b·g + c with A = diag(n) − Uᵀ diag(1/s) U
   (the Schur complement of the E block; exactly the same minimiser), an L × L
   system whatever the number of samples.
3. **Smoothness in the log-odds of the code** (:func:`smoothness_matrix`):
   g'' is taken with respect to u = ln((z − b)/(s − z)) (b black level,
   s saturation), in which power-law toes (g = γ ln z: gamma, the linear toe of
   sRGB) and rational shoulders (g = ln z − ln(s − z)) are straight lines, so the
   penalty does not flatten them, and codes that never occur (below the lowest
   one seen) are extended as the power law of the lowest codes seen.
4. **λ by leave-one-frame-out cross-validation** (:func:`debevec1997_cv`):
   each frame's codes are predicted from the curve and radiances fitted
   without it; λ minimises the mean squared prediction error in code values.

Black level: codes at or below the floor where the shortest frame's dark pixels
pile up (:func:`detect_black_floor`) carry no exposure information (they are
censored, like clipped codes) and get weight 0 in the solve and in the merge.
The table holds them at the value of the first level above the floor, so that a
pixel dark in every frame gets that upper bound (as one clipped in every frame
gets the lower bound). In the memorial stack codes 1–9 never occur and the floor
is at 14.5 / 21.3 / 20.5 (R/G/B): those codes are below it and held; codes
between the floor and the lowest code seen are extended as a power law.

Noise-aware variant (:func:`iblkit.capture.noise_aware_response`): the same curve,
plus the code noise σ_z(z) measured from the residuals of each frame predicted from
the others; the merge then weighs each sample by the inverse variance
1/(g'(z) σ_z(z))² of its log exposure (:func:`inverse_variance_levels`), the
maximum-likelihood combination under Gaussian noise (the principle of Robertson,
Borman & Stevenson 2003, who weight in the linear domain with a fixed w(z)).
Re-fitting the curve itself with those weights was tried and is worse (they
concentrate on the top codes, whose noise is clipped on one side): 0.03–0.05
stops off the true curve instead of 0.01–0.03 on the synthetic stacks.
"""
from __future__ import annotations

import numpy as np
# loaded with this module, so that the BLAS-thread limit set around the solves applies to its LAPACK too
from scipy.linalg import cho_factor, cho_solve

#: λ grid of the cross-validation: the weight of the smoothness term relative to the data term (λ = 1:
#: equal traces of the two matrices; the trace of S is dominated by the mid-range levels, where u is
#: finely spaced, so λ = 1 still smooths little: synthetic cameras choose 10⁻¹ … 10⁰, the memorial stack 10² … 10⁵)
LAMBDA_GRID = 10.0 ** np.arange(-3.0, 6.01, 1.0)


# ---------------------------------------------------------------------------
# samples

def sample_by_code_and_frame(Z: np.ndarray, per_level: int, lo: float, hi: float,
                             rng: np.random.Generator, roughness: np.ndarray | None = None) -> np.ndarray:
    """Indices of candidate pixels such that every (frame, code) pair present gets up to *per_level* of them.

    Z : int (M, P) codes of M candidate pixels in P frames (one channel).
    Codes outside (lo, hi) (black, clipped) do not count. For each frame j and
    code z the *per_level* candidates with Z[:, j] == z that lie in the smoothest
    surroundings (lowest *roughness*, (M,); ties in a seeded random order) are
    taken — Debevec & Malik's advice to sample regions of low variation, where a
    sub-pixel shift between frames changes nothing; the union over frames is
    returned (sorted, unique). A pixel picked for one frame brings its codes in
    all the others, so each code ends up constrained by many more than *per_level* samples.
    """
    M, P = Z.shape
    # one order for every frame: smoothest first, ties at random (seeded); then a stable sort by code
    # (radix sort for small integer codes) keeps that order within each code
    tie = rng.permutation(M)
    order = tie if roughness is None else tie[np.argsort(np.asarray(roughness)[tie], kind="stable")]
    small = np.uint16 if Z.max(initial=0) < 65536 else np.int64
    picked = []
    for j in range(P):
        z = Z[:, j][order]
        idx = np.flatnonzero((z > lo) & (z < hi))
        if idx.size == 0:
            continue
        zz = z[idx].astype(small)
        srt = np.argsort(zz, kind="stable")
        zs = zz[srt]
        start = np.r_[0, np.flatnonzero(np.diff(zs)) + 1]
        rank = np.arange(zs.size) - np.repeat(start, np.diff(np.r_[start, zs.size]))
        picked.append(idx[srt[rank < per_level]])
    if not picked:
        return np.zeros(0, np.int64)
    return np.unique(order[np.concatenate(picked)])


def detect_black_floor(Z_short: np.ndarray, levels: int, min_fraction: float = 0.01) -> float:
    """Level at or below which codes carry no exposure information, from the shortest frame's codes.

    In the shortest frame most dark pixels receive (almost) no light and pile up
    at the camera's black output plus noise. If the most frequent level of the
    lower quarter of the range holds at least *min_fraction* of the pixels, it
    is that floor m; its noise spread σ is read from the pile's lower side
    (which holds nothing but noise) and the floor returned is m + 3σ + ½ level.
    A pile at level 0 (clipped at the format's black) returns 0. No pile: 0.
    """
    z = np.asarray(Z_short).ravel().astype(np.int64)
    if z.size == 0:
        return 0.0
    h = np.bincount(np.clip(z, 0, levels - 1), minlength=levels).astype(np.float64)
    q = max(2, levels // 4)
    # level 0 also holds pixels black in every channel (borders): look at the levels above it first
    m = int(np.argmax(h[1:q])) + 1
    # a pile: many pixels, far more than a few levels further up (a smooth histogram of dark scene
    # content is no floor), and not a noise tail of a larger pile at level 0 (the format's black)
    above = h[m + 4: m + 4 + max(4, levels // 64)]
    if h[m] < min_fraction * z.size or h[0] >= h[m] or (above.size and h[m] < 3.0 * above.max()):
        return 0.0
    below = np.arange(1, m)
    n_below = h[1:m].sum()
    if n_below <= 0:
        return float(m)
    var = (h[1:m] * (below - m) ** 2).sum() / (n_below + 0.5 * h[m])  # half-normal: the mode counts half
    return float(min(m + 3.0 * np.sqrt(var) + 0.5, q))


# ---------------------------------------------------------------------------
# the quadratic in g

def debevec1997_normal_equations(Z: np.ndarray, log_t: np.ndarray, a_level: np.ndarray,
                                 frame_mask: np.ndarray | None = None):
    """Data term of Debevec & Malik's eq. 3 with every ln E_i eliminated: (A (L, L), b (L,), n (L,)).

    Σ_ij a_ij (g(Z_ij) − ln E_i − ln t_j)² minimised over E is, with
    a_ij = a_level[Z_ij] (Debevec & Malik's w², zero for censored codes),
    s_i = Σ_j a_ij and r_ij = g(Z_ij) − ln t_j:  Σ_i [Σ_j a_ij r_ij² − (Σ_j a_ij r_ij)² / s_i],
    i.e. g·A·g − 2 b·g + const with

        A = diag(Σ_{ij: Z_ij = k} a_ij) − Uᵀ diag(1/s) U,      U_ik = Σ_{j: Z_ij = k} a_ij,
        b_k = Σ_{ij: Z_ij = k} a_ij ln t_j − Σ_i U_ik (Σ_j a_ij ln t_j) / s_i.

    Z : int (N, P) levels; log_t : (P,); frame_mask : (P,) bool, frames to use (default all).
    n : number of samples with a > 0 at each level.
    """
    N, P = Z.shape
    L = a_level.size
    a = a_level[Z]
    if frame_mask is not None:
        a = a * np.asarray(frame_mask, np.float64)[None, :]
    keep = np.count_nonzero(a > 0, axis=1) >= 2  # one frame alone says nothing about g
    a, Zk = a[keep], Z[keep]
    s = a.sum(axis=1)
    at = a @ log_t
    flat_z, flat_a = Zk.ravel(), a.ravel()
    diag = np.bincount(flat_z, weights=flat_a, minlength=L)
    # Uᵀ diag(1/s) U as one histogram over the pairs of weighted entries of every pixel: the entries with
    # a > 0 in pixel order, paired with the entry d places further on while it is the same pixel's
    # (d = 0 … P−1: a loop over frame offsets, not pixels); off-diagonal pairs count twice, by symmetry
    nz = flat_a > 0
    row = np.repeat(np.arange(Zk.shape[0]), P)[nz]
    lev = flat_z[nz]
    wn = (a / np.sqrt(s)[:, None]).ravel()[nz]
    UU = np.zeros(L * L)
    for d in range(P):
        same = row[d:] == row[:row.size - d]
        if not same.any():
            break
        i1, i2 = lev[:lev.size - d][same], lev[d:][same]
        w = wn[:wn.size - d][same] * wn[d:][same]
        UU += np.bincount(i1 * L + i2, weights=w, minlength=L * L)
        if d:
            UU += np.bincount(i2 * L + i1, weights=w, minlength=L * L)
    UU = UU.reshape(L, L)
    A = np.diag(diag) - UU
    b = np.bincount(flat_z, weights=flat_a * np.tile(log_t, Zk.shape[0]), minlength=L) \
        - np.bincount(flat_z, weights=(a * (at / s)[:, None]).ravel(), minlength=L)
    n = np.bincount(flat_z, weights=(flat_a > 0).astype(np.float64), minlength=L)
    return A, b, n


def active_levels(black: float, sat: float) -> tuple[int, int]:
    """First and last level strictly between the black floor and saturation: the levels the solve determines."""
    return int(np.floor(black)) + 1, int(np.ceil(sat)) - 1


def smoothness_matrix(levels: int, black: float, sat: float) -> tuple[np.ndarray, np.ndarray]:
    """S (L, L) with g·S·g = Σ_k ρ_k (∂²g/∂u²)_k², u = ln((k − black)/(sat − k)); and u (L,) (NaN outside).

    Second divided differences on the non-uniform grid u_k of the active levels
    (:func:`active_levels`), weighted by the grid's measure ρ_k = ½(u_{k+1} − u_{k−1})
    (a discretised ∫ (g_uu)² du). Levels outside carry no rows: the solve holds them.
    """
    lo, hi = active_levels(black, sat)
    k = np.arange(levels, dtype=np.float64)
    u = np.full(levels, np.nan)
    act = np.arange(lo, hi + 1)
    u[act] = np.log((k[act] - black) / (sat - k[act]))
    S = np.zeros((levels, levels))
    if act.size < 3:
        return S, u
    ua = u[act]
    h1 = ua[1:-1] - ua[:-2]
    h2 = ua[2:] - ua[1:-1]
    n = act.size - 2
    D = np.zeros((n, levels))
    r = np.arange(n)
    c = 2.0 / (h1 + h2)
    D[r, act[:-2]] = c / h1
    D[r, act[1:-1]] = -c * (1.0 / h1 + 1.0 / h2)
    D[r, act[2:]] = c / h2
    rho = 0.5 * (h1 + h2)
    return D.T @ (rho[:, None] * D), u


def _solve(A, b, S, lams, ref: int, lo: int, hi: int) -> np.ndarray:
    """g (n_λ, L) minimising g·(A + λ (tr A / tr S) S)·g − 2 b·g with g[ref] = 0 over levels lo … hi, for each λ;
    levels below lo hold g[lo], levels above hi hold g[hi] (censored codes).

    The matrix is symmetric positive definite (a tiny ridge, 10⁻¹² of the mean
    diagonal, keeps it so in floating point): Cholesky.
    """
    L = A.shape[0]
    keep = np.setdiff1d(np.arange(lo, hi + 1), [ref])
    Ak = A[np.ix_(keep, keep)]
    Sk = S[np.ix_(keep, keep)]
    bk = b[keep]
    scale = max(np.trace(Ak), 1e-300)
    Ak[np.diag_indices(keep.size)] += 1e-12 * scale / keep.size
    rel = scale / max(np.trace(Sk), 1e-300)
    g = np.zeros((len(lams), L))
    for k, lam in enumerate(lams):
        M = Ak + (lam * rel) * Sk
        try:
            g[k, keep] = cho_solve(cho_factor(M, check_finite=False), bk, check_finite=False)
        except np.linalg.LinAlgError:  # not positive definite in floating point: the general solver
            g[k, keep] = np.linalg.lstsq(M, bk, rcond=None)[0]
        g[k, :lo] = g[k, lo]
        g[k, hi + 1:] = g[k, hi]
    return g


#: least total weight of the other frames for a prediction of a held-out sample to count: one frame with a hat
#: weight of 0.1 (a code 5 % of the range from black or saturation). A pixel clipped in every other frame but
#: for one noisy code just below the clip would otherwise predict nonsense and dominate a squared error.
MIN_PREDICTOR_WEIGHT = 0.01


def _radiance(g, Z, log_t, a_level, frame_mask=None):
    """Weighted ln E_i from the frames in frame_mask, (N,), and its weight sum s_i."""
    a = a_level[Z]
    if frame_mask is not None:
        a = a * frame_mask[None, :]
    s = a.sum(axis=1)
    lnE = (a * (g[Z] - log_t[None, :])).sum(axis=1) / np.maximum(s, 1e-300)
    return lnE, s


def predict_codes(g: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Continuous level whose log exposure is q, by interpolating the (monotonised) curve g, (…)."""
    gm = np.maximum.accumulate(g)
    gm = gm + np.arange(g.size) * 1e-9  # strictly increasing for np.interp
    return np.interp(q, gm, np.arange(g.size, dtype=np.float64))


def debevec1997_cv(Z, log_t, a_level, S, ref: int, valid, bounds, lams=LAMBDA_GRID, folds: int = 4):
    """Cross-validation of λ across frames. Returns the mean squared prediction error (n_λ,), in levels².

    The frames, sorted by exposure, are dealt into *folds* interleaved groups
    (``folds = P``: leave one frame out). For each group and each λ: fit g on
    the other frames, estimate ln E_i from them, predict the level of each held-out
    Z_ij as g⁻¹(ln E_i + ln t_j) and take the squared difference, over samples
    valid in frame j (between black and saturation) and seen in another frame.
    Held-out frames at the ends of the stack are what tests the extrapolated toe
    and shoulder. Four groups cost a quarter of leaving each of 16 frames out and
    choose the same λ on the stacks we tried.
    """
    N, P = Z.shape
    sse = np.zeros(len(lams))
    cnt = 0
    order = np.argsort(log_t)
    for f in range(min(folds, P)):
        out = order[f::min(folds, P)]
        mask = np.ones(P)
        mask[out] = 0.0
        A, b, _ = debevec1997_normal_equations(Z, log_t, a_level, mask)
        gs = _solve(A, b, S, lams, ref, *active_levels(*bounds))
        rows = valid[:, out].any(axis=1)
        Zr, vr = Z[rows], valid[rows]
        for li, g in enumerate(gs):
            lnE, s = _radiance(g, Zr, log_t, a_level, mask)
            for j in out:
                ok = vr[:, j] & (s >= MIN_PREDICTOR_WEIGHT)
                e = predict_codes(g, lnE[ok] + log_t[j]) - Zr[ok, j]
                sse[li] += np.sum(e * e)
                if li == 0:
                    cnt += e.size
    return sse / max(cnt, 1)


def _leave_one_frame_out(g, Z, log_t, a_level, valid):
    """Per sample (N, P): ln E_i from the other frames, and whether that prediction counts (valid sample,
    other frames weighing ≥ MIN_PREDICTOR_WEIGHT). One pass: the full weighted sums minus frame j's term."""
    a = a_level[Z]
    r = g[Z] - log_t[None, :]
    s_all = a.sum(axis=1, keepdims=True)
    t_all = (a * r).sum(axis=1, keepdims=True)
    s = s_all - a
    lnE = (t_all - a * r) / np.maximum(s, 1e-300)
    return lnE, valid & (s >= MIN_PREDICTOR_WEIGHT)


def prediction_residuals(g, Z, log_t, a_level, valid):
    """(levels observed, predicted − observed) of every valid sample, each frame predicted from the others."""
    lnE, use = _leave_one_frame_out(g, Z, log_t, a_level, valid)
    pred = predict_codes(g, lnE[use] + np.broadcast_to(log_t, Z.shape)[use])
    return Z[use], pred - Z[use]


def code_noise(levels_obs, resid, levels: int, black: float, sat: float, window: int = 7) -> np.ndarray:
    """Standard deviation σ_z(k) of a code at each level, (L,), from prediction residuals.

    Robust per-level spread 1.4826 × the median absolute deviation from the
    level's median (so that a bias of the curve does not count as noise), pooled
    over a moving window of *window* levels (sample-count weighted), floored at
    the quantisation step's 1/√12 and extended (nearest) to levels with fewer than 5 residuals.
    """
    k = np.asarray(levels_obs, np.int64)
    r = np.asarray(resid, np.float64)
    if k.size == 0:
        return np.full(levels, 1.0)

    def level_median(v):
        srt = np.lexsort((v, k))
        ks, vs = k[srt], v[srt]
        cnt = np.bincount(ks, minlength=levels)
        start = np.r_[0, np.cumsum(cnt)[:-1]]
        mid = np.clip(start + cnt // 2, 0, max(vs.size - 1, 0))
        return np.where(cnt > 0, vs[mid], np.nan), cnt

    med, cnt = level_median(r)
    mad, _ = level_median(np.abs(r - med[k]))
    sig = 1.4826 * mad
    ok = (cnt >= 5) & np.isfinite(sig)
    # pooled over the window, weighted by counts (a moving average of variances)
    ker = np.ones(window)
    num = np.convolve(np.where(ok, cnt * sig ** 2, 0.0), ker, "same")
    den = np.convolve(np.where(ok, cnt, 0.0), ker, "same")
    pooled = np.sqrt(num / np.maximum(den, 1e-300))
    good = den > 0
    if not good.any():
        return np.full(levels, 1.0)
    idx = np.flatnonzero(good)
    near = idx[np.clip(np.searchsorted(idx, np.arange(levels)), 0, idx.size - 1)]
    return np.maximum(pooled[near], 1.0 / np.sqrt(12.0))


def frame_consistency(g, Z, log_t, a_level, valid) -> dict:
    """How well each frame agrees with the others under the curve g.

    For every frame j: RMS over samples valid in frame j of the difference, in
    stops, between the log radiance frame j alone gives (g(Z_ij) − ln t_j) and
    the weighted mean of all other frames (weights a_level: Debevec & Malik's squared
    hat), the RMS weighted by a_level of frame j's own sample, so that codes near
    black and saturation count little; and the RMS in code values of frame j's
    codes predicted from the other frames (g⁻¹(ln E_i + ln t_j) − Z_ij). Only
    samples whose other frames weigh at least MIN_PREDICTOR_WEIGHT count.
    Returns {"rms_stops": [P], "rms_codes": [P], "samples": [P]} (NaN where a frame has no valid samples)
    and the sample-weighted totals "rms_stops_all", "rms_codes_all".
    """
    N, P = Z.shape
    lnE, use = _leave_one_frame_out(g, Z, log_t, a_level, valid)
    lt = np.broadcast_to(log_t, Z.shape)
    d = np.where(use, (g[Z] - lt - lnE) / np.log(2.0), 0.0)
    w = np.where(use, a_level[Z], 0.0)
    e = np.zeros(Z.shape)
    e[use] = predict_codes(g, lnE[use] + lt[use]) - Z[use]
    ns = use.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        st = np.sqrt((w * d * d).sum(axis=0) / w.sum(axis=0))
        cd = np.sqrt((e * e).sum(axis=0) / ns)
    st[ns == 0] = np.nan
    cd[ns == 0] = np.nan
    tot_s, tot_w, tot_c, tot_n = float((w * d * d).sum()), float(w.sum()), float((e * e).sum()), int(ns.sum())
    return {"rms_stops": st.tolist(), "rms_codes": cd.tolist(), "samples": ns.tolist(),
            "rms_stops_all": float(np.sqrt(tot_s / tot_w)) if tot_w > 0 else float("nan"),
            "rms_codes_all": float(np.sqrt(tot_c / tot_n)) if tot_n else float("nan")}


def hat_weight_levels(levels: int, black: float, sat: float) -> np.ndarray:
    """Debevec & Malik's hat over [black, sat] in levels, squared (their rows are multiplied by w), (L,)."""
    k = np.arange(levels, dtype=np.float64)
    mid = 0.5 * (black + sat)
    w = np.where(k <= mid, k - black, sat - k) / max(mid - black, 1e-12)
    w = np.clip(w, 0.0, None) * ((k > black) & (k < sat))
    return w * w


def inverse_variance_levels(g: np.ndarray, sigma_z: np.ndarray, black: float, sat: float,
                            taper: int = 3) -> np.ndarray:
    """Inverse variance 1/(g'(k) σ_z(k))² of a sample's log exposure at each level, normalised to ≤ 1, (L,).

    g' by central differences of the monotonised curve; 0 at and below black and
    at and above saturation, tapering linearly to 0 over the *taper* levels
    below saturation (their noise is clipped on one side, which biases them).
    """
    L = g.size
    gm = np.maximum.accumulate(g)
    d = np.gradient(gm)
    d = np.maximum(d, 1e-6 * max(np.ptp(gm), 1e-12) / L)
    w = 1.0 / (d * sigma_z) ** 2
    k = np.arange(L, dtype=np.float64)
    w *= (k > black) & (k < sat)
    w *= np.clip((sat - k) / (taper + 1.0), 0.0, 1.0)
    m = w.max()
    return w / m if m > 0 else w


# ---------------------------------------------------------------------------
# the drivers

def recover_channel(Z, log_t, levels: int, black: float, sat: float, *, lam=None, noise_aware: bool = False,
                    monotonic: bool = True, lams=LAMBDA_GRID) -> dict:
    """Recover g for one channel. Z : int (N, P) levels. Returns a dict of g (L,), λ, CV error, σ_z, weights, consistency.

    lam None: λ by cross-validation across frames over *lams* (see :func:`_solve` for
    the units); a number: that λ. noise_aware: also measure the code noise σ_z at each
    level from the residuals of each frame predicted from the others
    (:func:`code_noise`), for inverse-variance merge weights.
    """
    L = levels
    valid = (Z > black) & (Z < sat)
    S, _ = smoothness_matrix(L, black, sat)
    seen = np.flatnonzero(np.bincount(Z[valid], minlength=L) > 0)
    ref = int(np.clip(L // 2, seen.min(), seen.max())) if seen.size else L // 2
    if seen.size < 2:
        from iblkit.errors import IblkitError
        raise IblkitError(f"fewer than two code levels between the black floor {black:g} and saturation {sat:g} "
                          "occur in the samples: no response to recover",
                          hint="check --black / --saturation, or bracket more widely")
    a_level = hat_weight_levels(L, black, sat)
    info = {}
    if lam is None:
        mse = debevec1997_cv(Z, log_t, a_level, S, ref, valid, (black, sat), lams)
        # the smoothest curve that predicts as well as the best, within 1 % of its squared error (the spirit of
        # the one-standard-error rule, Hastie, Tibshirani & Friedman, 2009, §7.10): where every level has data
        # the error is flat as λ → 0 and the smallest λ would only add ripple
        lam_used = float(np.max(np.asarray(lams)[mse <= 1.01 * mse.min()]))
        info["cv_mse_codes"] = mse.tolist()
    else:
        lam_used = float(lam)
    A, b, n = debevec1997_normal_equations(Z, log_t, a_level)
    lo, hi = active_levels(black, sat)
    g = _solve(A, b, S, [lam_used], ref, lo, hi)[0]
    if monotonic and np.any(np.diff(g[int(np.ceil(black)):int(sat) + 1]) < 0):
        from iblkit.capture.response import isotonic_increasing
        g = isotonic_increasing(g, n + 1e-3)
        info["monotonised"] = True
    g[:lo] = g[lo]  # censored levels hold (the isotonic fit may have moved the ends)
    g[hi + 1:] = g[hi]
    if noise_aware:
        info["sigma_codes"] = code_noise(*prediction_residuals(g, Z, log_t, a_level, valid), L, black, sat)
    info.update(g=g, lam=lam_used, weights=a_level, ref=ref,
                consistency=frame_consistency(g, Z, log_t, a_level, valid))
    return info


def stack_black_floor(infos, offsets=None) -> np.ndarray:
    """Per-channel black floor (code values) of a stack: :func:`detect_black_floor` on every pixel of its
    shortest frame, (C,)."""
    from iblkit.capture.frames import read_frame_pixels
    f0 = infos[0]
    C = 3 if f0.channels >= 3 else 1
    short = infos[int(np.argmin([fi.exposure for fi in infos]))]
    px = read_frame_pixels(short)[:, :, :C]
    L = min(int(f0.max_code) + 1, 1024)
    scale = (L - 1) / f0.max_code
    lev = np.rint(px.reshape(-1, C) * scale).astype(np.int64) if L != f0.max_code + 1 else px.reshape(-1, C)
    return np.array([detect_black_floor(lev[:, c], L) for c in range(C)]) / scale


def sample_stack_by_code(infos, per_level: int = 2, *, seed: int = 0, offsets=None,
                         max_candidates: int = 1 << 16) -> np.ndarray:
    """Code values (N, P, C) of pixels picked by :func:`sample_by_code_and_frame` in every channel (union).

    Candidates: a regular lattice of about *max_candidates* pixels (every pixel of
    a small frame), read in one pass over the frames; their roughness is the
    largest code difference to the right and lower neighbours where neither is
    clipped, over four frames spread over the exposures.
    """
    from iblkit.capture.frames import read_frame_pixels
    from iblkit.capture.stream import _shift
    f0 = infos[0]
    H, W = f0.height, f0.width
    C = 3 if f0.channels >= 3 else 1
    step = max(1, int(np.ceil(np.sqrt(H * W / max_candidates))))
    ys = np.arange(step // 2, H, step)
    xs = np.arange(step // 2, W, step)
    down, right = np.minimum(ys + 1, H - 1), np.minimum(xs + 1, W - 1)
    top = int(f0.max_code)
    P = len(infos)
    cand = np.empty((C, P, ys.size * xs.size), np.uint16 if top > 255 else np.uint8)  # channel- and frame-major
    rough = np.zeros((ys.size, xs.size), np.int32)
    every = max(1, P // 4)  # an edge is an edge in every frame: four frames spread over the stack tell it
    by_exposure = np.argsort([fi.exposure for fi in infos])
    rough_frames = set(by_exposure[every // 2::every].tolist())
    for k, fi in enumerate(infos):
        px = read_frame_pixels(fi)[:, :, :C]
        if offsets is not None:
            px = _shift(px, *offsets[k])
        rows = px[ys]
        centre = rows[:, xs]
        if k in rough_frames:
            c32 = centre.astype(np.int32)
            for other in (px[down][:, xs], rows[:, right]):
                d = np.abs(c32 - other)
                d[(c32 >= top) | (other >= top)] = 0
                np.maximum(rough, d.max(axis=2), out=rough)
        cand[:, k, :] = centre.reshape(-1, C).T
    rough = rough.ravel()
    # A pixel whose code drops while the exposure grows saw something else than a static scene (a moving
    # object, a padded border): it would teach the solve a wrong curve. Keep pixels whose codes never
    # decrease with exposure beyond 1 % of the range (noise), if enough remain.
    tol = 0.01 * top
    consistent = np.ones(cand.shape[2], bool)
    for c in range(C):
        for a_, b_ in zip(by_exposure[:-1], by_exposure[1:]):
            consistent &= cand[c, b_].astype(np.int32) >= cand[c, a_].astype(np.int32) - tol
    if consistent.sum() >= 64:
        cand, rough = cand[:, :, consistent], rough[consistent]
    rng = np.random.default_rng(seed)
    idx = np.unique(np.concatenate([sample_by_code_and_frame(cand[c].T, per_level, 0, top, rng, rough)
                                    for c in range(C)]))
    return cand[:, :, idx].transpose(2, 1, 0).astype(np.float64)
