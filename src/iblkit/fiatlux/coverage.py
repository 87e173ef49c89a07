"""What an area light covers in a probe image, and the power balance it must keep (chapter §6.2.3).

A mirror-ball probe is an orthographic view of a ball of radius ρ at c: the ray
of image point (u, v) leaves the ball's surface at S = c + ρ R n, n = (u, v,
√(1 − u² − v²)), in the direction D = R (2 n_z n − ẑ) (R: probe → world). Its
pixels all span the same direction measure, dω_D = 4 du dv (the ball is an
equal-area map), but the rays do not start from one point, so a light a few
metres away covers more pixels than its solid angle from c says (≈ 1 + ρ/d:
1–2 % for a 5 cm ball and a lamp 2 m away).

**Coverage.** Each pixel is split into s × s sub-rays; f_p is the fraction of
them that meet the light's shape (a sphere, or a planar polygon), and J_p the
mean, over those that meet it, of the change of measure from the ray's
direction to the direction from the ball's centre,

    dω_c / dω_D = |(∂X/∂u × ∂X/∂v) · (X − c)| / (4 |X − c|³),
    ∂X/∂u = (I − D Nᵀ / (D·N)) (∂S/∂u + t ∂D/∂u)        (X = S + t D on the light, normal N),

so that Σ_p f_p J_p ω_p is the light's solid angle from c (what it subtends
from the probe's position), with the light's parts the ball does not see left
out. Radiance is the same along a ray, and a light's radiance does not depend
on direction, so the change of variables is exact.

**Recorded power.** Over the pixels the light covers (f_p > 0), with B the
image filled harmonically across them (and one pixel more) from the ring
around them — the wall behind a window, the ceiling around a lamp:

    additive  P_k = Σ_p (L_p − B_p) ω_p J_p              (a source the background shows through)
    opaque    P_k = Σ_p (L_p − (1 − f_p) B_p) ω_p J_p    (a source that hides what is behind it)

(:func:`recorded_power`; which model a light follows is decided by the probes'
agreement, :func:`iblkit.fiatlux.arealights.power_balance`).

**Sees.** A probe sees a source when the light's whole image lies in the ball's
well-sampled field, u² + v² ≤ ``WELL_SAMPLED_R2`` (the bake's rim limit): there
a pixel spans at most ≈ 6° radially. Beyond it the reflection grazes the ball,
a pixel spans tens of degrees, and the part of a source behind the ball is not
imaged at all, so the probe's record of the source is incomplete.
"""
from __future__ import annotations

import numpy as np

#: a probe sees a source if the source's whole image lies within this u² + v² (the bake's rim limit)
WELL_SAMPLED_R2 = 0.985
#: sub-rays per pixel side for the coverage
SUBSAMPLES = 16


def _probe_frame(p: dict):
    c = np.asarray(p["position"], np.float64)
    R = np.asarray(p.get("rotation", np.eye(3)), np.float64)
    rho = float(p.get("ball_radius_m") or 0.0)
    return c, R, rho


def subrays(p: dict, n: int, rows, cols, ss: int = SUBSAMPLES):
    """Sub-rays of the mirror-ball pixels (rows, cols) (M,) of an n×n probe, ss × ss each.

    Returns a dict of (M·ss², …) arrays: ``pixel`` (index into rows/cols), ``S``, ``D`` (world),
    ``dS`` and ``dD`` ((2, M·ss², 3): derivatives by u and v), ``r2`` (u² + v²), ``ok`` (on the ball).
    """
    c, R, rho = _probe_frame(p)
    o = (np.arange(ss) + 0.5) / ss
    rows = np.asarray(rows, np.int64)
    cols = np.asarray(cols, np.int64)
    x = (cols[:, None, None] + o[None, None, :] - 0.5)           # continuous pixel coordinates
    y = (rows[:, None, None] + o[None, :, None] - 0.5)
    x, y = np.broadcast_arrays(x, y)
    u = ((x + 0.5) * (2.0 / n) - 1.0).ravel()
    v = (1.0 - (y + 0.5) * (2.0 / n)).ravel()
    pix = np.repeat(np.arange(len(rows)), ss * ss)
    r2 = u * u + v * v
    ok = r2 < 1.0
    nz = np.sqrt(np.clip(1.0 - r2, 1e-12, 1.0))
    nl = np.stack([u, v, nz], -1)
    dl = 2.0 * nz[:, None] * nl - np.array([0.0, 0.0, 1.0])
    dn_u = np.stack([np.ones_like(u), np.zeros_like(u), -u / nz], -1)
    dn_v = np.stack([np.zeros_like(u), np.ones_like(u), -v / nz], -1)
    dD_u = 2.0 * (-u / nz)[:, None] * nl + 2.0 * nz[:, None] * dn_u
    dD_v = 2.0 * (-v / nz)[:, None] * nl + 2.0 * nz[:, None] * dn_v
    def w(a):
        # probe → world, written out (a small-matrix product of tall arrays is slow in numpy)
        if np.array_equal(R, np.eye(3)):
            return a
        return a[:, 0:1] * R[:, 0] + a[:, 1:2] * R[:, 1] + a[:, 2:3] * R[:, 2]
    return {"pixel": pix, "S": c + rho * w(nl), "D": w(dl), "dS": np.stack([rho * w(dn_u), rho * w(dn_v)]),
            "dD": np.stack([w(dD_u), w(dD_v)]), "r2": r2, "ok": ok}


def _hit_sphere(S, D, centre, radius):
    oc = S - centre
    b = np.einsum("ij,ij->i", D, oc)
    disc = b * b - (np.einsum("ij,ij->i", oc, oc) - radius * radius)
    t = -b - np.sqrt(np.maximum(disc, 0.0))
    hit = (disc > 0) & (t > 0)
    X = S + t[:, None] * D
    return hit, t, (X - centre) / radius


def _plane(poly):
    P = np.asarray(poly, np.float64)
    o = P.mean(0)
    _, _, vt = np.linalg.svd(P - o)
    return o, vt[0], vt[1], vt[2]


def _hit_polygon(S, D, poly):
    from matplotlib.path import Path as MplPath
    o, e1, e2, nrm = _plane(poly)
    den = D @ nrm
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((o - S) @ nrm) / den
    hit = np.isfinite(t) & (t > 0)
    X = S + np.where(hit, t, 0.0)[:, None] * D
    q = np.stack([(X - o) @ e1, (X - o) @ e2], -1)
    P2 = np.stack([(np.asarray(poly) - o) @ e1, (np.asarray(poly) - o) @ e2], -1)
    lo, hi = P2.min(0), P2.max(0)
    cand = hit & (q >= lo).all(1) & (q <= hi).all(1)
    inside = np.zeros(len(S), bool)
    if cand.any():
        inside[cand] = MplPath(P2).contains_points(q[cand])
    return inside, t, np.broadcast_to(nrm, S.shape)


def hit_light(light: dict, S, D):
    """(hit (N,), t (N,), normal at the hit (N, 3)) of rays against a scene-schema light (sphere / polygon)."""
    if light["shape"] == "sphere":
        return _hit_sphere(S, D, np.asarray(light["center"], np.float64), float(light["radius"]))
    return _hit_polygon(S, D, light["polygon"])


def change_of_measure(r: dict, t, N, centre) -> np.ndarray:
    """dω_c / dω_D of sub-rays that meet a surface of normal N at distance t (see the module docstring)."""
    D = r["D"]
    X = r["S"] + t[:, None] * D
    dn = np.einsum("ij,ij->i", D, N)
    dn = np.where(np.abs(dn) < 1e-12, 1e-12, dn)

    def tangent(a):
        return a - D * (np.einsum("ij,ij->i", a, N) / dn)[:, None]
    xu = tangent(r["dS"][0] + t[:, None] * r["dD"][0])
    xv = tangent(r["dS"][1] + t[:, None] * r["dD"][1])
    w = X - centre
    dist = np.sqrt(np.einsum("ij,ij->i", w, w))
    return np.abs(np.einsum("ij,ij->i", np.cross(xu, xv), w)) / (4.0 * dist ** 3)


def _candidate_pixels(p: dict, n: int, light: dict) -> np.ndarray:
    """(n, n) bool: pixels near where the light's points map from the ball's centre, grown by three
    pixels (the rays leave the ball's surface, which moves the image by ≲ 2 pixels)."""
    from scipy import ndimage
    from iblkit.probe import direction_to_pixel
    c, R, _ = _probe_frame(p)
    g = np.linspace(0.0, 1.0, 48)
    if light["shape"] == "sphere":
        a, b = np.meshgrid(np.arccos(1 - 2 * g), 2 * np.pi * g)
        X = np.asarray(light["center"]) + float(light["radius"]) * np.stack(
            [np.sin(a) * np.cos(b), np.sin(a) * np.sin(b), np.cos(a)], -1).reshape(-1, 3)
    else:
        from matplotlib.path import Path as MplPath
        P = np.asarray(light["polygon"], np.float64)
        o, e1, e2, _ = _plane(P)
        q = np.stack([(P - o) @ e1, (P - o) @ e2], -1)
        lo, hi = q.min(0), q.max(0)
        a, b = np.meshgrid(lo[0] + (hi[0] - lo[0]) * np.linspace(0, 1, 96), lo[1] + (hi[1] - lo[1]) * np.linspace(0, 1, 96))
        ab = np.stack([a.ravel(), b.ravel()], -1)
        ab = ab[MplPath(q).contains_points(ab)]
        X = o + ab[:, :1] * e1 + ab[:, 1:] * e2
        X = np.concatenate([X, (P[:, None] * (1 - g[None, :, None]) + np.roll(P, -1, 0)[:, None] * g[None, :, None])
                            .reshape(-1, 3)])
    d = (X - c) @ R                                                   # world → probe frame
    x, y = direction_to_pixel("mirrorball", d, n, n)
    m = np.zeros((n, n), bool)
    m[np.clip(np.rint(y).astype(int), 0, n - 1), np.clip(np.rint(x).astype(int), 0, n - 1)] = True
    return ndimage.binary_dilation(m, np.ones((3, 3)), iterations=3)


def sphere_as_disk(light: dict, point, sides: int = 256) -> dict:
    """A sphere light as the disk through its centre, perpendicular to the view from *point*, that its
    tangent cone from *point* cuts out (radius d r / √(d² − r²); a regular polygon of the same area):
    the same solid angle from *point*, and, unlike the sphere's surface, every point of it seen from
    every point of the ball, so the change of measure to the ball's centre is one-to-one."""
    C = np.asarray(light["center"], np.float64)
    r = float(light["radius"])
    a = C - np.asarray(point, np.float64)
    d = float(np.linalg.norm(a))
    a /= d
    rd = d * r / np.sqrt(max(d * d - r * r, 1e-30))
    rd *= np.sqrt(2 * np.pi / (sides * np.sin(2 * np.pi / sides)))     # polygon area = π rd²
    e1 = np.cross(a, [0.0, 1.0, 0.0] if abs(a[1]) < 0.9 else [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    phi = 2 * np.pi * np.arange(sides) / sides
    return {"shape": "polygon", "polygon": C + rd * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)}


def coverage(p: dict, n: int, light: dict, ss: int = SUBSAMPLES):
    """(f (n, n), J (n, n), rim (bool)) of *light* in mirror-ball probe *p*: the covered fraction of each
    pixel, the mean dω_c/dω_D over its covered part (0 where f = 0), and whether any covered sub-ray
    lies outside the well-sampled field. A sphere is taken as :func:`sphere_as_disk`."""
    c, _, _ = _probe_frame(p)
    if light["shape"] == "sphere":
        light = sphere_as_disk(light, c)
    f = np.zeros((n, n))
    J = np.zeros((n, n))
    ii, jj = np.nonzero(_candidate_pixels(p, n, light))
    rim = False
    # ss² sub-rays a pixel, then (4 ss)² for the pixels the light's edge crosses
    for level, m in enumerate((ss, 4 * ss)):
        if len(ii) == 0:
            break
        fk, Jk, rk = _cover_pixels(p, n, light, ii, jj, m, c)
        f[ii, jj], J[ii, jj] = fk, Jk
        rim |= rk
        edge = (fk > 0) & (fk < 1)
        ii, jj = ii[edge], jj[edge]
    return f, J, rim


def _cover_pixels(p, n, light, ii, jj, ss, c):
    r = subrays(p, n, ii, jj, ss)
    hit, t, N = hit_light(light, r["S"], r["D"])
    hit &= r["ok"]
    jac = np.zeros(len(hit))
    if hit.any():
        sub = {k: (v[:, hit] if k in ("dS", "dD") else v[hit]) for k, v in r.items()}
        jac[hit] = change_of_measure(sub, t[hit], N[hit], c)
    cnt = np.bincount(r["pixel"], hit.astype(float), minlength=len(ii))
    jsum = np.bincount(r["pixel"], jac, minlength=len(ii))
    return (cnt / (ss * ss), np.where(cnt > 0, jsum / np.maximum(cnt, 1), 0.0),
            bool((hit & (r["r2"] > WELL_SAMPLED_R2)).any()))


def harmonic_background(image: np.ndarray, region: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """The image with *region* (H, W) filled by the discrete Laplace equation (4-neighbour), its boundary
    values the *valid* pixels around it (pixels off the ball are no boundary: zero flux there)."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.linalg import spsolve
    h, w = region.shape
    ii, jj = np.nonzero(region)
    idx = -np.ones((h, w), np.int64)
    idx[ii, jj] = np.arange(len(ii))
    rows, cols = [], []
    diag = np.zeros(len(ii))
    rhs = np.zeros((len(ii), image.shape[2]))
    for di, dj in ((-1, 0), (1, 0), (0, -1), (0, 1)):
        ni, nj = ii + di, jj + dj
        inb = (ni >= 0) & (ni < h) & (nj >= 0) & (nj < w)
        ni_c, nj_c = np.clip(ni, 0, h - 1), np.clip(nj, 0, w - 1)
        q = idx[ni_c, nj_c]
        unknown = inb & (q >= 0)
        known = inb & (q < 0) & valid[ni_c, nj_c]
        diag += unknown | known
        rows.append(np.flatnonzero(unknown))
        cols.append(q[unknown])
        rhs[known] += image[ni_c[known], nj_c[known]]
    k = np.arange(len(ii))
    A = csr_matrix((np.concatenate([np.full(sum(len(r) for r in rows), -1.0), np.maximum(diag, 1.0)]),
                    (np.concatenate(rows + [k]), np.concatenate(cols + [k]))), shape=(len(ii), len(ii)))
    out = image.copy()
    sol = spsolve(A.tocsc(), rhs)
    out[ii, jj] = sol.reshape(len(ii), -1)
    return out


def recorded_power(p: dict, image: np.ndarray, light: dict, ss: int = SUBSAMPLES) -> dict:
    """What mirror-ball probe *p* records from *light* over the pixels the light's shape covers.

    Returns ``additive`` (3,): Σ (L_p − B_p) ω_p J_p, the light the source adds over the background
    (a source that lets what is behind it show, like a lamp that does not occlude); ``opaque`` (3,):
    Σ (L_p − (1 − f_p) B_p) ω_p J_p, the light of a source that hides what is behind it (a window: the
    background only fills the uncovered part of its edge pixels); ``solid_angle``: Σ f J ω (sr, the
    covered part, from the ball's centre); ``analytic_solid_angle``: the light's exact solid angle from
    the ball's centre; ``sees``: the light's whole image lies in the well-sampled field; ``pixels``.
    """
    from scipy import ndimage
    from iblkit.fiatlux.sources import polygon_solid_angle, sphere_solid_angle
    n = image.shape[0]
    c, _, _ = _probe_frame(p)
    analytic = (sphere_solid_angle(light["center"], light["radius"], c) if light["shape"] == "sphere"
                else polygon_solid_angle(np.asarray(light["polygon"]), c))
    if p.get("mapping", "mirrorball") != "mirrorball":
        return _recorded_power_central(p, image, light, analytic, ss)
    f, J, rim = coverage(p, n, light, ss)
    cov = f > 0
    out = {"additive": np.zeros(3), "opaque": np.zeros(3), "solid_angle": 0.0,
           "analytic_solid_angle": float(analytic), "sees": False, "pixels": int(cov.sum())}
    if not cov.any():
        return out
    om = 16.0 / (n * n)                                  # every mirror-ball pixel: 4 du dv
    yy, xx = np.mgrid[0:n, 0:n]
    far = ((np.abs(xx + 0.5 - n / 2) + 0.5) ** 2 + (np.abs(yy + 0.5 - n / 2) + 0.5) ** 2) * (2.0 / n) ** 2
    onball = far <= 1.0                                  # pixels wholly on the ball
    # the background: filled across the light's pixels and one pixel more (its boundary values hold
    # no light of the source)
    region = ndimage.binary_dilation(cov, np.ones((3, 3)))
    B = harmonic_background(image[..., :3], region, onball & ~region)
    L = image[..., :3]
    wgt = (cov * J * om)[..., None]
    out.update(additive=((L - B) * wgt).sum((0, 1)), opaque=((L - (1.0 - f[..., None]) * B) * wgt).sum((0, 1)),
               solid_angle=float((f * J).sum() * om), sees=(not rim) and bool(onball[region].all()),
               measured_solid_angle=_measured_solid_angle(image, f, J, om, onball))
    return out


def _measured_solid_angle(image, f, J, om, onball):
    """The source's solid angle from the ball's centre as the image says, whatever the light's modelled
    size: its excess power over the background (all of it: the covered pixels grown by one) over the
    excess radiance of its wholly covered pixels, Ω = Σ (L − B) ω J / (L_in − B_in) (luminance; the
    same for a source that hides its background and one that lets it show). None without such pixels."""
    from scipy import ndimage
    inner = f >= 0.999
    if inner.sum() < 1:
        return None
    cov = f > 0
    grown = ndimage.binary_dilation(cov, np.ones((3, 3)))
    region = ndimage.binary_dilation(grown, np.ones((3, 3)))
    Y = (np.asarray(image)[..., :3] @ np.array([0.2126, 0.7152, 0.0722]))[..., None]
    B = harmonic_background(Y, region, onball & ~region)[..., 0]
    _, (ni, nj) = ndimage.distance_transform_edt(~cov, return_indices=True)
    Jr = np.where(cov, J, J[ni, nj])
    excess = float(((Y[..., 0] - B) * grown * Jr).sum() * om)
    inside = float((Y[..., 0] - B)[inner].mean())
    return excess / inside if inside > 0 else None


def _recorded_power_central(p: dict, image: np.ndarray, light: dict, analytic: float, ss: int) -> dict:
    """:func:`recorded_power` for a probe whose rays all leave its centre (any other mapping): J = 1,
    the pixels' own solid angles, every pixel well sampled."""
    from scipy import ndimage
    from iblkit.probe import pixel_to_direction, resolve, solid_angles
    fmt, conv = resolve(p["mapping"], p.get("convention"))
    h, w = image.shape[:2]
    c, R, _ = _probe_frame(p)
    om = solid_angles(fmt, h, w, conv)
    o = (np.arange(ss) + 0.5) / ss - 0.5
    f = np.zeros((h, w))
    for a in o:
        for b in o:
            yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
            d, ok = pixel_to_direction(fmt, xx + a, yy + b, h, w, conv)
            hit, _, _ = hit_light(light, np.broadcast_to(c, (h * w, 3)), d.reshape(-1, 3) @ R.T)
            f += (hit & ok.ravel()).reshape(h, w)
    f /= ss * ss
    cov = f > 0
    out = {"additive": np.zeros(3), "opaque": np.zeros(3), "solid_angle": float((f * om).sum()),
           "analytic_solid_angle": float(analytic), "sees": bool(cov.any()), "pixels": int(cov.sum())}
    if cov.any():
        region = ndimage.binary_dilation(cov, np.ones((3, 3)))
        B = harmonic_background(image[..., :3], region, (om > 0) & ~region)
        L = image[..., :3]
        wgt = (cov * om)[..., None]
        out.update(additive=((L - B) * wgt).sum((0, 1)), opaque=((L - (1.0 - f[..., None]) * B) * wgt).sum((0, 1)))
    return out
