"""Rendering with an incident light field: the light lookup of :mod:`iblkit.render.lookup`.

``eval`` follows the chapter (§6.2.4, Fig. 6.27; Levoy & Hanrahan 1996, Gortler
et al. 1996 for the two-plane idea): a ray ``p + t d`` leaving the local
geometry upward through the plane's side (d · n > 0) is traced back along its
line to the plane Π; the hit point, in grid units (a, b), picks the four
nearest probes, weighted bilinearly, and inside each probe the direction's
fisheye position is interpolated bilinearly between the four nearest pixel
centres (texels without data — outside the field of view, or masked — hold
their nearest recorded texel's value). Where (a, b) leaves the rectangle of
probe centres, ``outside`` decides: ``clamp`` (the edge probes: "the nearest
observed rays of the same direction"), ``black`` (beyond half a spacing past
the edge probes), or ``environment`` (a distant map faded in over one spacing:
w_ILF = 1 − e, e = the distance past the edge in spacings).

``sample`` draws from the probes' own distributions. The field's compact lights
are triangulated once (:func:`light_points`). At p, one *set* of four probes
lies around p's foot straight down the normal (a fifth of the samples), and one
around the point where the line from each light X_L through p meets the plane
(the rest, by the lights' power): there the probes see X_L along the very ray
that reaches p. A set, then a probe (bilinear weights over the lit probes),
then a pixel from that probe's CDF (p ∝ L̄ Ω, L̄ = mean of RGB) is picked, and a
point in (u, v) with a tent around the pixel centre, so the density in (u, v)
is the bilinear interpolation of the pixel probabilities — the reconstruction
``eval`` uses. The direction ℓ, recorded at the set's foot q, is re-aimed
through auxiliary geometry (the chapter's dome): followed from q to a sphere of
radius R around the plane origin (R = the light's distance; for the vertical
set ``environment.dome_radius`` or the lights' mean distance), and d points
from p at that point X. Its density converts with the dome's area measure,

    pdf_p(d) = Σ_sets share Σ_k w_k pdf_k(ℓ) · (cos_q / |X − q|²) · (|X − p|² / cos_p),

ℓ = (X − q)/|X − q|, cos = |· · n_X| — exact, so MIS with the BSDF (power
heuristic, in the integrator) stays unbiased however good the lights' positions are.

Memory on the device: the tiles, float32 RGB (12 B/pixel), and a float32 pmf and
CDF per probe pixel (8 B/pixel): 20 n_i n_j T² bytes (ilf-dev: 12.8 MB).
"""
from __future__ import annotations

import math

import numpy as np

from iblkit.errors import IblkitError
from iblkit.ilf.field import IncidentLightField
from iblkit.render.lookup import LightLookup

mi = None   # set on first use (Mitsuba variants are chosen at run time)
dr = None


def _modules():
    global mi, dr
    if mi is None:
        from iblkit._mitsuba import mitsuba
        import drjit
        mi, dr = mitsuba(), drjit
    return mi, dr


def light_points(field: IncidentLightField, max_lights: int = 3, cone_deg: float = 4.0) -> list[tuple]:
    """Positions of the field's compact lights, triangulated from the probes: [(X (3,), power share)].

    Every probe's local maxima that carry ≥ 2 % of its power are rays (x_k, d, power). Greedily, the
    strongest ray not yet explained seeds a light; the rays whose direction passes within *cone_deg*
    of the current estimate are explained by it, and the estimate is their power-weighted
    least-squares intersection (three rounds). A light must be seen by two probes whose rays are not
    parallel. Broad light (a sky) explains itself by no point and is simply left out: the points only
    pick which probes sampling draws from, never what is rendered.
    """
    T = field.tile
    d, inside = field.world_directions()
    om = field.solid_angles() * inside
    t = field.tiles().mean(axis=-1) * om                          # (n_j, n_i, T, T) power per pixel
    pad = np.pad(t, ((0, 0), (0, 0), (1, 1), (1, 1)))
    peak = np.ones(t.shape, bool)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dy or dx:
                peak &= t >= pad[:, :, 1 + dy:1 + dy + T, 1 + dx:1 + dx + T]
    tot = t.sum(axis=(2, 3), keepdims=True)
    peak &= (t > 0.02 * tot) & (t > 0)
    jj, ii, yy, xx = np.nonzero(peak)
    if jj.size < 2:
        return []
    # a peak's power: its 3 × 3 neighbourhood (a lamp straddles pixels)
    w = sum(pad[jj, ii, 1 + yy + dy, 1 + xx + dx] for dy in (-1, 0, 1) for dx in (-1, 0, 1))
    x = field.positions()[jj, ii]
    dirs = d[yy, xx]
    free = np.ones(len(w), bool)
    cos_tol = np.cos(np.radians(cone_deg))
    out = []
    for _ in range(max_lights):
        if not free.any() or w[free].sum() < 0.05 * w.sum():
            break
        seed = np.flatnonzero(free)[np.argmax(w[free])]
        member = np.zeros(len(w), bool)
        member[seed] = True
        X = None
        for _ in range(3):
            if X is None:
                # start from the seed's direction: every ray within the cone of it, from any probe
                member = free & (dirs @ dirs[seed] > np.cos(np.radians(4 * cone_deg)))
            else:
                v = X[None, :] - x
                r = np.linalg.norm(v, axis=1)
                member = free & (np.einsum("kc,kc->k", v, dirs) > cos_tol * r)
            if member.sum() < 2:
                break
            P = np.eye(3)[None] - dirs[member][:, :, None] * dirs[member][:, None, :]
            wm = w[member] / w[member].sum()
            A = np.einsum("k,kab->ab", wm, P)
            if np.linalg.cond(A) > 1e6:
                break
            X = np.linalg.solve(A, np.einsum("k,kab,kb->a", wm, P, x[member]))
        free[seed] = False
        if X is None or member.sum() < 2 or (X - field.origin) @ field.normal <= 0:
            continue
        free &= ~member
        out.append((X, float(w[member].sum() / w.sum())))
    return out


def _unexplained_power(field: IncidentLightField, points, cone_deg: float = 12.0) -> float:
    """Fraction of the field's power (Σ L̄ Ω over every probe) in pixels farther than *cone_deg* from
    every one of *points* as seen from their probe."""
    d, inside = field.world_directions()
    pw = field.tiles().mean(axis=-1) * (field.solid_angles() * inside)[None, None]
    total = float(pw.sum())
    if total <= 0:
        return 0.0
    near = np.zeros(pw.shape, bool)
    pos = field.positions()
    c = np.cos(np.radians(cone_deg))
    for X in points:
        v = X[None, None, :] - pos
        v /= np.linalg.norm(v, axis=-1, keepdims=True)
        near |= np.einsum("jic,yxc->jiyx", v, d) > c
    return float(pw[~near].sum() / total)


class IlfLookup(LightLookup):
    """An incident light field as a light lookup (see the module docstring)."""

    def __init__(self, field: IncidentLightField, *, outside: str = "clamp", strength: float = 1.0,
                 dome_radius: float | None = None, environment=None, importance: bool = True):
        mi, dr = _modules()
        f = self.field = field
        self.outside = outside
        self.strength = float(strength)
        self.ni, self.nj, self.T = f.n_i, f.n_j, f.tile
        self.si, self.sj = (float(s) for s in f.spacing)
        self.theta_max = math.radians(f.fov_deg) / 2.0
        self.projection = f.projection
        T = self.T
        tiles = np.ascontiguousarray(f.tiles(), dtype=np.float32)          # (n_j, n_i, T, T, 3)
        _, inside = f.local_directions()
        valid = np.broadcast_to(inside, (f.n_j, f.n_i, T, T)).astype(np.float32)
        if f.mask is not None:
            valid = valid * f.mask.reshape(f.n_j, T, f.n_i, T).transpose(0, 2, 1, 3)
        # texels without data (outside the field of view, masked) take their nearest recorded texel's
        # value, so plain bilinear interpolation near the rim uses recorded light only
        self.rad = mi.Float(_fill_from_nearest(tiles, valid > 0).ravel())
        # per-probe pixel CDFs, p ∝ mean(RGB) · Ω
        om = f.solid_angles()
        pw = tiles.mean(axis=-1).astype(np.float64) * om * valid
        pw = pw.reshape(f.n_j * f.n_i, T * T)
        tot = pw.sum(axis=1)
        self.has_light = mi.Float((tot > 0).astype(np.float32))
        with np.errstate(invalid="ignore", divide="ignore"):
            pmf = np.where(tot[:, None] > 0, pw / tot[:, None], 0.0)
        cdf = np.cumsum(pmf, axis=1)
        cdf[tot > 0, -1] = 1.0
        self.cdf = mi.Float(cdf.astype(np.float32).ravel())
        self.pmf = mi.Float(pmf.astype(np.float32).ravel())
        self.select_weight = float((np.einsum("jiyxc,yx->c", tiles, om.astype(np.float32))).mean())
        v3 = lambda a: mi.Vector3f(*(float(x) for x in a))    # noqa: E731
        self.O, self.N = v3(f.origin), v3(f.normal)
        self.Ai, self.Aj = v3(f.axis_i), v3(f.axis_j)
        self.R_, self.U_, self.Z_ = v3(f.image_right), v3(f.image_up), v3(f.optical_axis)
        pts = light_points(f)
        # the vertical foot keeps a fifth of the samples: light no point explains (a sky, a wall) is
        # still sampled from the probes right below p
        unexplained = _unexplained_power(f, [X for X, _ in pts])
        # the vertical foot samples the light no triangulated point explains (a sky, a wall); where the
        # points explain all but 1 % of the power it is left out (one set less to evaluate)
        self.vertical_share = 1.0 if not pts else (0.0 if unexplained < 0.01 else max(0.2, unexplained))
        self.unexplained_power = unexplained
        self.lights = [(X, (1.0 - self.vertical_share) * w / sum(w_ for _, w_ in pts),
                        float(np.linalg.norm(X - f.origin))) for X, w in pts]
        if dome_radius is None and pts:
            dome_radius = float(sum(w * np.linalg.norm(X - f.origin) for X, w in pts) / sum(w for _, w in pts))
        self.dome_radius = dome_radius
        self.env = environment
        self.importance = bool(importance)     # False: found by BSDF sampling only (a baseline)
        self.nbytes = tiles.nbytes + 2 * cdf.size * 4          # radiance, CDF, pmf (float32)

    # ------------------------------------------------------------ geometry helpers
    def _grid_coords(self, q):
        v = q - self.O
        a = dr.dot(v, self.Ai) / self.si + (self.ni - 1) * 0.5
        b = dr.dot(v, self.Aj) / self.sj + (self.nj - 1) * 0.5
        return a, b

    def _corners(self, a, b):
        """The four probes around (a, b) (clamped to the grid) and their bilinear weights."""
        a = dr.clip(a, 0.0, self.ni - 1.0)
        b = dr.clip(b, 0.0, self.nj - 1.0)
        i0 = dr.minimum(mi.Int32(dr.floor(a)), max(self.ni - 2, 0))
        j0 = dr.minimum(mi.Int32(dr.floor(b)), max(self.nj - 2, 0))
        fa = dr.clip(a - mi.Float(i0), 0.0, 1.0)
        fb = dr.clip(b - mi.Float(j0), 0.0, 1.0)
        i1 = dr.minimum(i0 + 1, self.ni - 1)
        j1 = dr.minimum(j0 + 1, self.nj - 1)
        return [(i0, j0, (1 - fa) * (1 - fb)), (i1, j0, fa * (1 - fb)),
                (i0, j1, (1 - fa) * fb), (i1, j1, fa * fb)]

    def _to_uv(self, d):
        """World direction → fisheye (u, v) and whether it lies inside the field of view."""
        x, y, z = dr.dot(d, self.R_), dr.dot(d, self.U_), dr.dot(d, self.Z_)
        theta = dr.acos(dr.clip(z, -1.0, 1.0))
        if self.projection == "equidistant":
            r = theta / self.theta_max
        else:
            r = dr.sin(theta * 0.5) / math.sin(self.theta_max * 0.5)
        s = dr.sqrt(dr.maximum(x * x + y * y, 1e-20))
        return r * x / s, r * y / s, (theta <= self.theta_max) & (r <= 1.0)

    def _from_uv(self, u, v):
        r = dr.sqrt(u * u + v * v)
        if self.projection == "equidistant":
            theta = r * self.theta_max
        else:
            theta = 2.0 * dr.asin(dr.minimum(r * math.sin(self.theta_max * 0.5), 1.0))
        st, ct = dr.sincos(theta)
        k = dr.select(r > 1e-9, st / dr.maximum(r, 1e-9), 0.0)
        return dr.normalize(self.R_ * (k * u) + self.U_ * (k * v) + self.Z_ * ct)

    def _jacobian(self, u, v):
        """dΩ/(du dv) of the projection (docs/conventions.md, 'Fisheye hemispheres')."""
        if self.projection == "equidistant":
            r = dr.sqrt(u * u + v * v)
            return dr.select(r > 1e-6, self.theta_max * dr.sin(self.theta_max * r) / dr.maximum(r, 1e-6),
                             self.theta_max * self.theta_max)
        return mi.Float(4.0 * math.sin(self.theta_max * 0.5) ** 2)

    def _texels(self, u, v):
        """The four texels around (u, v) (flat index inside a tile) and their bilinear weights (0 off the tile)."""
        T = self.T
        c = (u + 1.0) * (0.5 * T) - 0.5
        r = (1.0 - v) * (0.5 * T) - 0.5
        c0, r0 = dr.floor(c), dr.floor(r)
        fc, fr = c - c0, r - r0
        c0, r0 = mi.Int32(c0), mi.Int32(r0)
        out = []
        for dc, dr_, w in ((0, 0, (1 - fc) * (1 - fr)), (1, 0, fc * (1 - fr)), (0, 1, (1 - fc) * fr),
                           (1, 1, fc * fr)):
            cc, rr = c0 + dc, r0 + dr_
            ok = (cc >= 0) & (cc < T) & (rr >= 0) & (rr < T)
            out.append((mi.UInt32(dr.clip(rr, 0, T - 1) * T + dr.clip(cc, 0, T - 1)), dr.select(ok, w, 0.0)))
        return out

    # ------------------------------------------------------------------- eval
    def eval(self, p, d, camera_ray, active):
        dn = dr.dot(d, self.N)
        act = mi.Bool(active) & (dn > 1e-6)
        t = dr.dot(self.O - p, self.N) / dr.select(act, dn, 1.0)
        a, b = self._grid_coords(p + t * d)
        u, v, in_fov = self._to_uv(d)
        act &= in_fov
        T = self.T
        c = dr.clip((u + 1.0) * (0.5 * T) - 0.5, 0.0, T - 1.0)
        r = dr.clip((1.0 - v) * (0.5 * T) - 0.5, 0.0, T - 1.0)
        c0 = dr.minimum(mi.Int32(c), T - 2)
        r0 = dr.minimum(mi.Int32(r), T - 2)
        fc, fr = c - mi.Float(c0), r - mi.Float(r0)
        texels = [(r0 * T + c0, (1 - fc) * (1 - fr)), (r0 * T + c0 + 1, fc * (1 - fr)),
                  (r0 * T + T + c0, (1 - fc) * fr), (r0 * T + T + c0 + 1, fc * fr)]
        acc = mi.Spectrum(0.0)
        for i, j, wp in self._corners(a, b):
            base = (j * self.ni + i) * (T * T)
            for pix, wt in texels:
                k = mi.UInt32(base + pix) * 3
                acc += (wp * wt) * mi.Spectrum(dr.gather(mi.Float, self.rad, k, act),
                                               dr.gather(mi.Float, self.rad, k + 1, act),
                                               dr.gather(mi.Float, self.rad, k + 2, act))
        L = dr.select(act, acc, 0.0) * self.strength
        if self.outside == "clamp":
            return L
        e = dr.maximum(dr.maximum(dr.maximum(-a, a - (self.ni - 1)), dr.maximum(-b, b - (self.nj - 1))), 0.0)
        if self.outside == "black":
            return dr.select(e <= 0.5, L, 0.0)
        w_ilf = dr.clip(1.0 - e, 0.0, 1.0)
        return w_ilf * L + (1.0 - w_ilf) * self._env_eval(d, mi.Bool(active) & (w_ilf < 1.0))

    def _env_eval(self, d, active):
        if self.env is None:
            return mi.Spectrum(0.0)
        si = dr.zeros(mi.SurfaceInteraction3f)
        si.wi = -d
        return self.env.eval(si, active)

    # --------------------------------------------------------------- sampling
    def _probe_sets(self, p):
        """The sets of four probes sampling draws from at p: [(probes [(i, j, w)], share, foot, R)].

        One set around p's foot straight down the normal, and, for each triangulated light X_L, one
        around the point where the line from X_L through p meets the plane (there the probes see that
        light along the very ray that reaches p). Weights are bilinear over the lit probes; *foot* is
        the (unclamped) world point the set's rays are re-aimed from; *R* its dome radius.
        """
        feet = []
        if self.vertical_share > 0:
            feet.append((p - dr.dot(p - self.O, self.N) * self.N, mi.Bool(True), self.vertical_share,
                         self.dome_radius))
        for X, share, R in self.lights:
            m = dr.normalize(mi.Vector3f(*(float(c) for c in X)) - p)
            above = dr.dot(m, self.N) > 1e-4
            h = dr.dot(p - self.O, self.N) / dr.maximum(dr.dot(m, self.N), 1e-4)
            feet.append((p - h * m, above, share, R))
        sets = []
        for q, valid, share, R in feet:
            a, b = self._grid_coords(q)
            corners = self._corners(a, b)
            ws = [w * dr.gather(mi.Float, self.has_light, mi.UInt32(j * self.ni + i)) for i, j, w in corners]
            total = ws[0] + ws[1] + ws[2] + ws[3]
            ok = valid & (total > 0)
            inv = dr.select(ok, dr.rcp(dr.maximum(total, 1e-12)), 0.0)
            sets.append(([(i, j, w * inv) for (i, j, _), w in zip(corners, ws)], dr.select(ok, share, 0.0), q, R))
        norm = sum(st[1] for st in sets)
        inv = dr.select(norm > 0, dr.rcp(dr.maximum(norm, 1e-12)), 0.0)
        return [(probes, sh * inv, q, R) for probes, sh, q, R in sets]

    def _dome_hit(self, o, d, R):
        """Distance along o + t d (o inside the dome) to the sphere of radius R around the origin."""
        oc = o - self.O
        bq = dr.dot(oc, d)
        cq = dr.squared_norm(oc) - R * R
        return -bq + dr.sqrt(dr.maximum(bq * bq - cq, 0.0))

    def sample(self, p, u1, u2, active):
        if not self.importance:
            return mi.Vector3f(0.0, 0.0, 1.0), mi.Float(0.0)
        T = self.T
        sets = self._probe_sets(p)
        act = mi.Bool(active) & (sum(st[1] for st in sets) > 0)
        # pick a set and a probe with u1; what is left of u1 picks the pixel
        cum = mi.Float(0.0)
        pick_i, pick_j = mi.Int32(0), mi.Int32(0)
        foot = mi.Vector3f(p)
        radius = mi.Float(0.0)
        u_rest = mi.Float(u1)
        for probes, share, q, R in sets:
            for i, j, w in probes:
                ws = share * w
                here = (u1 >= cum) & (u1 < cum + ws) & (ws > 0)
                pick_i = dr.select(here, i, pick_i)
                pick_j = dr.select(here, j, pick_j)
                foot = dr.select(here, q, foot)
                if R is not None:
                    radius = dr.select(here, R, radius)
                u_rest = dr.select(here, (u1 - cum) / dr.maximum(ws, 1e-12), u_rest)
                cum += ws
        u_rest = dr.clip(u_rest, 0.0, 0.99999994)
        base = mi.UInt32((pick_j * self.ni + pick_i) * (T * T))
        n = T * T
        idx = dr.binary_search(0, n - 1, lambda k: dr.gather(mi.Float, self.cdf, base + k, act) <= u_rest)
        idx = dr.minimum(idx, n - 1)
        col, row = mi.Float(idx % T), mi.Float(idx // T)
        # a tent around the texel centre in each axis: the density of (u, v) is then the bilinear
        # interpolation of the pixel probabilities, the same reconstruction eval uses
        u = 2.0 * (col + 0.5 + _tent(u2.x)) / T - 1.0
        v = 1.0 - 2.0 * (row + 0.5 + _tent(u2.y)) / T
        act &= (u * u + v * v) <= 1.0
        ell = self._from_uv(u, v)
        if self.dome_radius is None:      # (then no set has a radius: the probes' directions as they are)
            d = ell
        else:
            X = foot + self._dome_hit(foot, ell, radius) * ell
            d = dr.normalize(X - p)
        pdf = self.pdf(p, d, act)
        return d, dr.select(act, pdf, 0.0)

    def pdf(self, p, d, active):
        if not self.importance:
            return mi.Float(0.0)
        T = self.T
        act = mi.Bool(active)
        total = mi.Float(0.0)
        for probes, share, q, R in self._probe_sets(p):
            if R is None:
                ell, jac = d, mi.Float(1.0)
            else:
                # d from p ↔ ℓ from the set's foot through the same dome point X (area measure on the dome)
                tp = self._dome_hit(p, d, R)
                X = p + tp * d
                nX = dr.normalize(X - self.O)
                v = X - q
                r2 = dr.squared_norm(v)
                ell = v * dr.rsqrt(r2)
                jac = dr.abs(dr.dot(ell, nX)) / r2 * (tp * tp) / dr.maximum(dr.abs(dr.dot(d, nX)), 1e-8)
            u, vv, in_fov = self._to_uv(ell)
            a_ = act & in_fov & (share > 0) & (u * u + vv * vv <= 1.0)
            texels = self._texels(u, vv)
            mix = mi.Float(0.0)
            for i, j, w in probes:
                base = mi.UInt32((j * self.ni + i) * (T * T))
                for pix, wt in texels:
                    mix += w * wt * dr.gather(mi.Float, self.pmf, base + pix, a_ & (w > 0))
            pdf_s = mix * (T * T / 4.0) / dr.maximum(self._jacobian(u, vv), 1e-12) * jac
            total += dr.select(a_, share * pdf_s, 0.0)
        return total


def _fill_from_nearest(tiles: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Tiles (n_j, n_i, T, T, 3) with every texel where *valid* is False set to its nearest valid texel."""
    from scipy import ndimage
    out = np.array(tiles, np.float32, copy=True)
    nj, ni = valid.shape[:2]
    if (valid == valid[:1, :1]).all():            # one field-of-view mask for every probe: index once
        v = valid[0, 0]
        if v.all() or not v.any():
            return out if v.all() else out * 0.0
        _, (yy, xx) = ndimage.distance_transform_edt(~v, return_indices=True)
        return np.ascontiguousarray(out[:, :, yy, xx])
    for j in range(nj):
        for i in range(ni):
            v = valid[j, i]
            if v.all():
                continue
            if not v.any():
                out[j, i] = 0.0
                continue
            _, (yy, xx) = ndimage.distance_transform_edt(~v, return_indices=True)
            out[j, i] = out[j, i][yy, xx]
    return out


def _tent(u):
    """A sample of the tent density 1 − |x| on [−1, 1] from u ∈ [0, 1)."""
    return dr.select(u < 0.5, dr.sqrt(2.0 * u) - 1.0, 1.0 - dr.sqrt(dr.maximum(2.0 - 2.0 * u, 0.0)))


def _load_environment(env_map: dict):
    """The distant map faded in outside the grid, as a Mitsuba ``envmap`` emitter (its own lookup)."""
    mi, dr = _modules()
    from iblkit.render.api import Scene
    from iblkit.render.envmap import to_mitsuba_bitmap
    s = Scene(spec={"environment": env_map})
    img = s.environment_image()
    mapping, conv = s.environment_mapping()
    bmp = to_mitsuba_bitmap(img, mapping, conv, env_map.get("resolution"))
    T = np.eye(4)
    T[:3, :3] = np.asarray(env_map["rotation"], np.float64)
    return mi.load_dict({"type": "envmap", "bitmap": mi.Bitmap(np.ascontiguousarray(bmp)),
                         "scale": env_map["strength"], "to_world": mi.ScalarTransform4f(T.tolist())})


def lookups(env: dict, spec: dict) -> list:
    """The factory named in :data:`iblkit.render.lookup.ENVIRONMENT_KINDS` for ``"ilf"`` environments."""
    from iblkit.ilf.manifest import read_ilf
    if env.get("proxy") is not None:
        raise IblkitError("an ILF mapped onto a proxy mesh is not supported yet; the plane lookup "
                          "(optionally with a dome_radius) is", path=env["ilf"],
                          hint="drop environment.proxy, or give environment.dome_radius")
    field = env["ilf"] if isinstance(env["ilf"], IncidentLightField) else read_ilf(env["ilf"])
    emitter = _load_environment(env["map"]) if env.get("map") else None
    importance = (spec.get("render") or {}).get("env_sampling", "importance") == "importance"
    return [IlfLookup(field, outside=env["outside"], strength=env["strength"], dome_radius=env.get("dome_radius"),
                      environment=emitter, importance=importance)]
