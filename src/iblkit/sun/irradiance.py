"""A white diffuse sphere lit by a mirror-ball probe: D_incomplete of §6.2.1.

The diffuse sphere of the chapter is seen like the mirror ball (inscribed
circle, orthographic along −Z), so pixel (u, v) shows the surface normal
n = (u, v, √(1 − u² − v²)). Its radiance, for a white Lambertian surface, is

    D(n) = (1/π) ∫ L(ω) max(0, n·ω) dω ≈ (1/π) Σ_k max(0, n·d_k) L_k ΔΩ_k

summed over the probe's pixels k (directions d_k, solid angles ΔΩ_k). This
is done *exactly* over the pixels, as a matrix product normals × pixels in
cache-sized chunks: the low-order spherical-harmonic shortcut (Ramamoorthi &
Hanrahan 2001, :func:`sh_diffuse_irradiance`, kept for comparison) misses
several per cent near a bright source.
"""
from __future__ import annotations

import functools
import math
import os

import numpy as np

from iblkit.probe import mirrorball_coverage, mirrorball_pixel_uv


def _workers() -> int:
    try:
        return max(1, min(4, len(os.sched_getaffinity(0))))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, min(4, os.cpu_count() or 1))


def _parallel(fn, items) -> None:
    """Run ``fn`` over ``items`` on one thread per core, each with single-threaded BLAS.

    The hot loops issue many small matrix products; a multi-threaded BLAS
    spends more time synchronising its threads than computing on them (10–30×
    slower on a loaded 2-core machine), so the parallelism is ours instead.
    """
    from concurrent.futures import ThreadPoolExecutor

    from threadpoolctl import threadpool_limits
    items = list(items)
    with threadpool_limits(limits=1, user_api="blas"):
        if len(items) <= 1 or _workers() == 1:
            for it in items:
                fn(it)
            return
        with ThreadPoolExecutor(max_workers=_workers()) as ex:
            for f in [ex.submit(fn, it) for it in items]:
                f.result()


def _clean_coverage(n: int) -> np.ndarray:
    """Pixel coverage of the unit disk with the closed form's rounding (±1e-16) snapped to 0 and 1."""
    cov = mirrorball_coverage(n)
    return np.where(cov < 1e-9, 0.0, np.where(cov > 1.0 - 1e-9, 1.0, cov))


def diffuse_sphere_normals(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Normals (n, n, 3) at the pixel centres of an n×n diffuse-sphere image and its coverage (n, n).

    Coverage is the fraction of each pixel inside the sphere's silhouette;
    pixels with centres outside get the normal of the nearest rim point.
    """
    u, v = mirrorball_pixel_uv(n)
    r = np.hypot(u, v)
    scale = np.where(r > 1.0, 1.0 / np.maximum(r, 1e-300), 1.0)
    u, v = u * scale, v * scale
    nz = np.sqrt(np.maximum(0.0, 1.0 - u * u - v * v))
    return np.stack([u, v, nz], axis=-1), _clean_coverage(n)


@functools.lru_cache(maxsize=4)
def _mirrorball_pixel_directions(n: int, rim_supersample: int) -> tuple[np.ndarray, np.ndarray]:
    d, sa = _pixel_directions(n, rim_supersample)
    d.flags.writeable = False
    sa.flags.writeable = False
    return d, sa


def mirrorball_pixel_directions(n: int, *, rim_supersample: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Mean directions (n, n, 3) of the pixels of an n×n mirror ball and their exact solid angles (n, n).

    Solid angles are 16/n² sr × the pixel's coverage of the ball (zero
    outside). Near the rim the map is strongly non-linear (the last ring of
    pixels spans tens of degrees around −Z), so pixels within 8 px of the rim
    get the normalised mean direction of ``rim_supersample``² sub-pixel samples
    on the ball instead of the direction of their centre. Cached; read-only.
    """
    return _mirrorball_pixel_directions(int(n), int(rim_supersample))


def _pixel_directions(n: int, rim_supersample: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Uncached body of :func:`mirrorball_pixel_directions`."""
    u, v = mirrorball_pixel_uv(n)
    r2 = u * u + v * v
    scale = np.where(r2 > 1.0, 1.0 / np.sqrt(np.maximum(r2, 1e-300)), 1.0)
    uc, vc = u * scale, v * scale
    s = np.sqrt(np.maximum(0.0, 1.0 - uc * uc - vc * vc))
    d = np.stack([2.0 * uc * s, 2.0 * vc * s, 1.0 - 2.0 * (uc * uc + vc * vc)], axis=-1)
    cov = _clean_coverage(n)
    rim = (np.sqrt(r2) > 1.0 - 8.0 / n) & (cov > 0)
    if rim.any() and rim_supersample > 1:
        k = rim_supersample
        off = ((np.arange(k) + 0.5) / k - 0.5) * (2.0 / n)
        ou, ov = np.meshgrid(off, off)
        su = u[rim][:, None] + ou.ravel()[None, :]
        sv = v[rim][:, None] + ov.ravel()[None, :]
        sr2 = su * su + sv * sv
        w = (sr2 < 1.0).astype(np.float64)
        ss = np.sqrt(np.maximum(0.0, 1.0 - sr2))
        dd = np.stack([2.0 * su * ss, 2.0 * sv * ss, 1.0 - 2.0 * sr2], axis=-1) * w[..., None]
        mean = dd.sum(axis=1)
        norm = np.linalg.norm(mean, axis=-1, keepdims=True)
        ok = norm[:, 0] > 0
        dr = d[rim]
        dr[ok] = mean[ok] / norm[ok]
        d[rim] = dr
    return d, cov * (16.0 / (n * n))


def probe_flux_elements(probe: np.ndarray, *, size: int | None = None,
                        valid: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A mirror-ball probe (N, N, 3) as flux elements: directions (K, 3) float32 and L·ΔΩ (K, 3) float32.

    With ``size`` < N, pixels are merged in f×f blocks (f = ⌈N/size⌉): a
    block's flux is the exact sum Σ L_k ΔΩ_k of its pixels and its direction
    the normalised solid-angle-weighted mean of theirs. The irradiance error
    this causes is second order in the block size: 1.4·10⁻⁴ RMS (8·10⁻⁴ max) for
    the sun-dev courtyard at 128 blocks across, 4·10⁻⁵ at 256 (``bench/sun.py``),
    far below the per-pixel noise of a photographed sphere. ``valid`` (N, N) bool drops pixels.
    Elements with no flux are omitted.
    """
    p = np.asarray(probe, dtype=np.float64)
    if p.ndim != 3 or p.shape[0] != p.shape[1] or p.shape[2] < 3:
        raise ValueError(f"probe must be a square N×N×3 mirror-ball image, got shape {p.shape}")
    n = p.shape[0]
    d, dw = mirrorball_pixel_directions(n)
    if valid is not None:
        dw = dw * np.asarray(valid, dtype=bool)
    p = np.where(np.isfinite(p[..., :3]), p[..., :3], 0.0)
    flux = p * dw[..., None]
    if size is not None and size < n:
        f = math.ceil(n / size)
        m = math.ceil(n / f) * f
        pad = ((0, m - n), (0, m - n))

        def blocks(a):
            a = np.pad(a, pad + ((0, 0),) * (a.ndim - 2))
            return a.reshape((m // f, f, m // f, f) + a.shape[2:]).sum(axis=(1, 3))

        # solid-angle-weighted mean direction, exact flux. (Radiance-weighted directions, or a flux
        # scaled to keep the first moment, were both measured to be less accurate: the error is at
        # the blocks straddling a normal's horizon, not inside.)
        moment = blocks(dw[..., None] * d)
        flux, dw = blocks(flux), blocks(dw[..., None])[..., 0]
        norm = np.linalg.norm(moment, axis=-1)
        d = moment / np.where(norm > 0, norm, 1.0)[..., None]
    keep = (dw > 0) & np.any(flux != 0, axis=-1)
    return d[keep].astype(np.float32), flux[keep].astype(np.float32)


def diffuse_irradiance(normals: np.ndarray, directions: np.ndarray, flux: np.ndarray, *,
                       chunk_normals: int = 64, chunk_elements: int = 4096) -> np.ndarray:
    """Irradiance E(n) = Σ_k max(0, n·d_k) Φ_k of unit normals (M, 3) from flux elements, (M, C) float64.

    ``directions`` (K, 3) unit vectors, ``flux`` (K, C) = L_k ΔΩ_k. Exact sum,
    computed as chunked float32 matrix products (normals × elements → clamp →
    × flux) so that each block stays in cache; partial sums accumulate in
    float64. Cost M·K; throughput is reported by ``bench/sun.py``.
    """
    nrm = np.ascontiguousarray(np.asarray(normals, dtype=np.float32).reshape(-1, 3))
    dt = np.ascontiguousarray(np.asarray(directions, dtype=np.float32).T)
    fl = np.ascontiguousarray(np.asarray(flux, dtype=np.float32))
    if fl.ndim == 1:
        fl = fl[:, None]
    m, k = nrm.shape[0], dt.shape[1]
    out = np.zeros((m, fl.shape[1]), dtype=np.float64)

    def work(i0):
        i1 = min(i0 + 16 * chunk_normals, m)
        buf = np.empty((chunk_normals, min(chunk_elements, k)), dtype=np.float32)
        for j in range(0, k, chunk_elements):
            dj = np.ascontiguousarray(dt[:, j:j + chunk_elements])
            fj = fl[j:j + chunk_elements]
            for i in range(i0, i1, chunk_normals):
                x = buf[:min(chunk_normals, i1 - i), :dj.shape[1]]
                np.matmul(nrm[i:i + chunk_normals][:x.shape[0]], dj, out=x)
                np.maximum(x, 0.0, out=x)
                out[i:i + x.shape[0]] += x @ fj

    _parallel(work, range(0, m, 16 * chunk_normals))
    return out


def diffuse_irradiance_culled(normals: np.ndarray, directions: np.ndarray, flux: np.ndarray,
                              groups: np.ndarray, *, group_chunk: int = 64) -> np.ndarray:
    """The exact sum of :func:`diffuse_irradiance`, with horizon culling over groups of similar normals.

    For each group (``groups`` (M,) int labels, e.g. 8×8-pixel tiles of the
    sphere image) take the cone of its normals, axis n̄ and half-angle γ. An
    element with n̄·d > sin γ is above the horizon of every normal of the group,
    so its clamp is inactive and it adds n·(Φ d), summed once per group as a
    3×C matrix; one with n̄·d < −sin γ is below every horizon and adds nothing.
    Only the band |n̄·d| ≤ sin γ, a few per cent of the elements, needs the
    explicit clamp. Same result as the brute-force sum (to float32 rounding),
    ≈7× faster for a 512² sphere (``bench/sun.py``).
    """
    nrm = np.asarray(normals, dtype=np.float32).reshape(-1, 3)
    d = np.ascontiguousarray(np.asarray(directions, dtype=np.float32))
    fl = np.asarray(flux, dtype=np.float32)
    if fl.ndim == 1:
        fl = fl[:, None]
    c = fl.shape[1]
    groups = np.asarray(groups).reshape(-1)
    order = np.argsort(groups, kind="stable")
    ns = nrm[order]
    gs = groups[order]
    starts = np.concatenate([[0], np.flatnonzero(np.diff(gs)) + 1])
    ends = np.concatenate([starts[1:], [gs.size]])
    gid = np.repeat(np.arange(starts.size), ends - starts)
    nbar = np.add.reduceat(ns.astype(np.float64), starts, axis=0)
    nbar /= np.maximum(np.linalg.norm(nbar, axis=1, keepdims=True), 1e-300)
    cos_g = np.minimum.reduceat(np.einsum("ij,ij->i", ns.astype(np.float64), nbar[gid]), starts)
    sin_g = (np.sqrt(np.maximum(0.0, 1.0 - np.minimum(cos_g, 1.0) ** 2)) + 1e-5).astype(np.float32)
    nbar32 = nbar.astype(np.float32)
    phid = (fl[:, :, None] * d[:, None, :]).reshape(-1, c * 3)              # Φ_k d_kᵀ, (K, C·3)
    out = np.zeros((ns.shape[0], c), dtype=np.float64)

    def work(g0):
        g1 = min(g0 + group_chunk, starts.size)
        proj = nbar32[g0:g1] @ d.T                                            # (G, K)
        pos = proj > sin_g[g0:g1, None]
        band = np.abs(proj) <= sin_g[g0:g1, None]
        vpos = (pos.astype(np.float32) @ phid).reshape(-1, c, 3)              # (G, C, 3)
        for j, g in enumerate(range(g0, g1)):
            a, b = starts[g], ends[g]
            ng = ns[a:b]
            e = ng @ vpos[j].T                                                # linear part, (n_g, C)
            idx = np.flatnonzero(band[j])
            if idx.size:
                x = ng @ d[idx].T
                np.maximum(x, 0.0, out=x)
                e = e + x @ fl[idx]
            out[a:b] = e

    _parallel(work, range(0, starts.size, group_chunk))
    res = np.empty_like(out)
    res[order] = out
    return res


def sphere_tiles(size: int, tile: int = 8) -> np.ndarray:
    """Labels (size, size) of tile×tile pixel tiles: groups of similar normals for the culled sum."""
    t = np.arange(size) // tile
    return t[:, None] * (size // tile + 1) + t[None, :]


def diffuse_sphere_from_probe(probe: np.ndarray, size: int, *, integration_size: int | None = 128,
                              valid: np.ndarray | None = None) -> np.ndarray:
    """D: the size×size image of a white Lambertian sphere lit by a mirror-ball probe, (size, size, 3).

    D(n) = E(n)/π at each pixel centre's normal (:func:`diffuse_irradiance`);
    pixels outside the silhouette are 0. Uses the horizon-culled exact sum
    (:func:`diffuse_irradiance_culled`). ``integration_size`` merges the
    probe into at most that many blocks across (None: every pixel).
    """
    d, fl = probe_flux_elements(probe, size=integration_size, valid=valid)
    normals, cov = diffuse_sphere_normals(size)
    on = cov > 0
    out = np.zeros((size, size, fl.shape[1]))
    if d.shape[0]:
        e = diffuse_irradiance_culled(normals[on], d, fl, sphere_tiles(size)[on])
        out[on] = e / np.pi
    return out


# --- spherical-harmonic approximation, for comparison only (bench/sun.py) ---------------------

def _real_sh(order: int, d: np.ndarray) -> np.ndarray:
    """Real spherical harmonics Y_lm, l ≤ order, at unit directions (K, 3) → (K, (order+1)²)."""
    from scipy.special import sph_harm_y
    d = np.asarray(d, dtype=np.float64)
    theta = np.arccos(np.clip(d[:, 2], -1.0, 1.0))
    phi = np.arctan2(d[:, 1], d[:, 0])
    cols = []
    for l in range(order + 1):
        for m in range(-l, l + 1):
            y = sph_harm_y(l, abs(m), theta, phi)
            if m > 0:
                cols.append(np.sqrt(2.0) * (-1) ** m * y.real)
            elif m < 0:
                cols.append(np.sqrt(2.0) * (-1) ** m * y.imag)
            else:
                cols.append(y.real)
    return np.stack(cols, axis=-1)


def clamped_cosine_sh_coefficients(order: int) -> np.ndarray:
    """Â_l of the clamped cosine max(0, cos θ) (Ramamoorthi & Hanrahan 2001, eq. 8–9), l = 0…order.

    Â_0 = π, Â_1 = 2π/3, Â_l = 0 for odd l > 1, and for even l
    Â_l = 2π (−1)^{l/2−1} / ((l+2)(l−1)) · l! / (2^l ((l/2)!)²).
    """
    a = np.zeros(order + 1)
    for l in range(order + 1):
        if l == 0:
            a[l] = np.pi
        elif l == 1:
            a[l] = 2.0 * np.pi / 3.0
        elif l % 2 == 0:
            a[l] = (2.0 * np.pi * (-1) ** (l // 2 - 1) / ((l + 2) * (l - 1))
                    * math.factorial(l) / (2 ** l * math.factorial(l // 2) ** 2))
    return a


def sh_diffuse_irradiance(normals: np.ndarray, directions: np.ndarray, flux: np.ndarray,
                          order: int = 2) -> np.ndarray:
    """Irradiance (M, C) from the order-``order`` spherical-harmonic projection of the flux elements.

    E(n) ≈ Σ_{l≤order} Â_l Σ_m L_lm Y_lm(n), L_lm = Σ_k Φ_k Y_lm(d_k). Order 2
    is Ramamoorthi & Hanrahan's 9-coefficient irradiance environment map.
    """
    ylm_d = _real_sh(order, directions)
    llm = ylm_d.T @ np.asarray(flux, dtype=np.float64)                       # ((order+1)², C)
    a = clamped_cosine_sh_coefficients(order)
    ls = np.concatenate([[l] * (2 * l + 1) for l in range(order + 1)])
    return _real_sh(order, np.asarray(normals).reshape(-1, 3)) @ (a[ls][:, None] * llm)
