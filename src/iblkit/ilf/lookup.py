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

Compact lights (lamps smaller than a probe pixel) need more than that: above the plane, four
probes' images of the lamp, each pixelated differently and blended with weights that change
across the lamp's image, give its irradiance with ripples at the probe spacing (up to ~9 % low on
ilf-dev's objects; ``tests/ilf/test_focus.py``). So a ray passing within 2.5 pixels of a
triangulated light X_L is read depth-corrected at the light (Gortler et al. 1996, the Lumigraph's
depth correction; Isaksen et al. 2000): it meets the light's dome (radius |X_L − origin|) at X; the
four probes around the foot q_L of the line from X_L through p are read along q_L → X with their
bilinear weights at q_L — the geometry the sampling below draws from. Geometry marked
``captured`` in the scene (a card: its shadow is in the field) is used for one more thing there:
only probes whose ray toward the light meets it as p's own segment to X does are blended. Without
triangulated lights, or with a dome or proxy (``IlfLookup(focus=False)`` too), the plane lookup.

With auxiliary geometry (``dome_radius`` or a ``proxy`` mesh, the chapter's Fig. 6.27) the ray
meets it at X and each of the four probes is read along its own direction to X.

``sample`` draws from the probes' own distributions. The field's compact lights
are triangulated once (:func:`iblkit.ilf.tables.light_points`). At p, one *set* of four probes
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

Memory on the device (:func:`iblkit.ilf.tables.device_tables`): 64 (T + 1)² n_i n_j bytes of texel
records and 8 T² n_i n_j of alias tables, float32 (ilf-dev: 48 MB); downsample larger fields
(:meth:`IncidentLightField.downsampled`) before rendering.
"""
from __future__ import annotations

import math

import numpy as np

from iblkit._mitsuba import bind_modules
from iblkit.ilf.field import IncidentLightField
from iblkit.ilf.geometry import segment_hits
from iblkit.ilf.tables import device_tables, distant_map_emitter
from iblkit.render.lookup import LightLookup

mi = None   # set on first use (Mitsuba variants are chosen at run time)
dr = None


def _modules():
    return bind_modules(globals())


class IlfLookup(LightLookup):
    """An incident light field as a light lookup (see the module docstring)."""

    def __init__(self, field: IncidentLightField, *, outside: str = "clamp", strength: float = 1.0,
                 dome_radius: float | None = None, environment=None, importance: bool = True,
                 proxy_scene=None, environment_power: float | None = None, focus: bool = True,
                 captured_scene=None):
        mi, dr = _modules()
        f = self.field = field
        self.outside = outside
        self.strength = float(strength)
        self.ni, self.nj, self.T = f.n_i, f.n_j, f.tile
        self.n_probes = f.n_i * f.n_j
        self.si, self.sj = (float(s) for s in f.spacing)
        self.theta_max = math.radians(f.fov_deg) / 2.0
        self.projection = f.projection
        tab = device_tables(f)
        for k in ("has_light", "blocks", "block_pmf", "occupied", "alias", "select_weight"):
            setattr(self, k, tab[k])
        v3 = lambda a: mi.Vector3f(*(float(x) for x in a))    # noqa: E731
        self.O, self.N = v3(f.origin), v3(f.normal)
        self.Ai, self.Aj = v3(f.axis_i), v3(f.axis_j)
        self.R_, self.U_, self.Z_ = v3(f.image_right), v3(f.image_up), v3(f.optical_axis)
        pts, unexplained = tab["points"], tab["unexplained"]
        # the vertical foot samples the light no triangulated point explains (a sky, a wall); where the
        # points explain all but 1 % of the power it is left out (one set less to evaluate)
        self.vertical_share = 1.0 if not pts else (0.0 if unexplained < 0.01 else max(0.2, unexplained))
        self.unexplained_power = unexplained
        self.lights = [(X, (1.0 - self.vertical_share) * w / sum(w_ for _, w_ in pts),
                        float(np.linalg.norm(X - f.origin))) for X, w in pts]
        # auxiliary geometry the field is mapped onto (eval): a given dome, a proxy mesh, or none
        self.proxy_scene = proxy_scene
        self.captured_scene = captured_scene     # geometry present at capture (its shadow is in the field)
        self.aux = "proxy" if proxy_scene is not None else ("dome" if dome_radius is not None else None)
        self.focus = bool(focus) and bool(pts) and self.aux is None
        self.focus_tan2 = math.tan(2.5 * math.radians(f.fov_deg) / f.tile) ** 2
        self.aux_radius = dome_radius
        if dome_radius is None and pts:
            # sampling re-aims through a dome at the lights' distance even where eval has no dome
            dome_radius = float(sum(w * np.linalg.norm(X - f.origin) for X, w in pts) / sum(w for _, w in pts))
        self.dome_radius = dome_radius
        self.env = environment
        # outside = environment: the share of samples drawn from the map, by power (the map's Σ L̄ Ω over
        # the sphere against a mean probe's Σ L̄ Ω), kept within [0.1, 0.9] so neither strategy starves
        self.env_share = 0.0
        if environment is not None and outside == "environment":
            p_map = float(environment_power) if environment_power is not None else 1.0
            p_field = tab["mean_probe_power"]
            self.env_share = float(np.clip(p_map / max(p_map + p_field, 1e-30), 0.1, 0.9))
        self.importance = bool(importance)     # False: found by BSDF sampling only (a baseline)
        self.nbytes = 4 * (dr.width(self.blocks) + dr.width(self.block_pmf) + dr.width(self.alias))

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

    def _to_uv(self, d, density: bool = False):
        """World direction → fisheye (u, v), whether it lies inside the field of view, and with
        *density* also du dv/dΩ of the projection (docs/conventions.md, 'Fisheye hemispheres')."""
        x, y, z = dr.dot(d, self.R_), dr.dot(d, self.U_), dr.dot(d, self.Z_)
        theta = dr.acos(dr.clip(z, -1.0, 1.0))
        if self.projection == "equidistant":
            r = theta * (1.0 / self.theta_max)
        else:
            r = dr.sin(theta * 0.5) * (1.0 / math.sin(self.theta_max * 0.5))
        s = dr.sqrt(dr.maximum(x * x + y * y, 1e-20))         # sin θ
        k = r / s
        out = (k * x, k * y, (theta <= self.theta_max) & (r <= 1.0))
        if not density:
            return out
        if self.projection == "equidistant":
            # dΩ/(du dv) = θ_max sin(θ_max r)/r = θ_max² sin θ / θ
            inv_j = dr.select(theta > 1e-6, theta / (self.theta_max ** 2 * s), 1.0 / self.theta_max ** 2)
        else:
            inv_j = mi.Float(1.0 / (4.0 * math.sin(self.theta_max * 0.5) ** 2))
        return out + (inv_j,)

    def _from_uv(self, u, v):
        r = dr.sqrt(u * u + v * v)
        if self.projection == "equidistant":
            theta = r * self.theta_max
        else:
            theta = 2.0 * dr.asin(dr.minimum(r * math.sin(self.theta_max * 0.5), 1.0))
        st, ct = dr.sincos(theta)
        k = dr.select(r > 1e-9, st / dr.maximum(r, 1e-9), 0.0)
        return dr.normalize(self.R_ * (k * u) + self.U_ * (k * v) + self.Z_ * ct)

    def _texels(self, u, v):
        """The texel block around (u, v) (record row, column) and the four texels' bilinear weights.

        Texels past the tile have probability 0 in the records, so they add nothing.
        """
        T = self.T
        c = (u + 1.0) * (0.5 * T) - 0.5
        r = (1.0 - v) * (0.5 * T) - 0.5
        c0, r0 = dr.floor(c), dr.floor(r)
        fc, fr = c - c0, r - r0
        cb = dr.clip(mi.Int32(c0) + 1, 0, T)
        rb = dr.clip(mi.Int32(r0) + 1, 0, T)
        return rb, cb, ((1 - fc) * (1 - fr), fc * (1 - fr), (1 - fc) * fr, fc * fr)

    # ------------------------------------------------------------------- eval
    def _block_index(self, probe, rb, cb):
        """Index of the texel-block record (rb, cb) of *probe* (:func:`iblkit.ilf.tables.texel_blocks`)."""
        return mi.UInt32((rb * (self.T + 1) + cb) * self.n_probes + probe)

    def _radiance(self, corners, rb, cb, texel_w, active):
        """Σ_probes w Σ_texels w' L: four records (one cache line each), RGB of their four texels."""
        acc = mi.Spectrum(0.0)
        for i, j, wp in corners:
            k = self._block_index(j * self.ni + i, rb, cb) * 3
            q0 = dr.gather(mi.Vector4f, self.blocks, k, active)
            q1 = dr.gather(mi.Vector4f, self.blocks, k + 1, active)
            q2 = dr.gather(mi.Vector4f, self.blocks, k + 2, active)
            w0, w1, w2, w3 = (wp * w for w in texel_w)
            acc += mi.Spectrum(w0 * q0.x + w1 * q0.w + w2 * q1.z + w3 * q2.y,
                               w0 * q0.y + w1 * q1.x + w2 * q1.w + w3 * q2.z,
                               w0 * q0.z + w1 * q1.y + w2 * q2.x + w3 * q2.w)
        return acc

    def _eval_texels(self, u, v):
        """eval's texel block (record row, column) around (u, v), clamped to the tile, and its weights."""
        T = self.T
        c = dr.clip((u + 1.0) * (0.5 * T) - 0.5, 0.0, T - 1.0)
        r = dr.clip((1.0 - v) * (0.5 * T) - 0.5, 0.0, T - 1.0)
        c0 = dr.minimum(mi.Int32(c), max(T - 2, 0))
        r0 = dr.minimum(mi.Int32(r), max(T - 2, 0))
        fc, fr = c - mi.Float(c0), r - mi.Float(r0)
        return r0 + 1, c0 + 1, ((1 - fc) * (1 - fr), fc * (1 - fr), (1 - fc) * fr, fc * fr)

    def _occupied(self, rb, cb, active):
        return dr.gather(mi.Float, self.occupied, mi.UInt32(rb * (self.T + 1) + cb), active) > 0

    def _probe_position(self, i, j):
        return (self.O + self.Ai * ((mi.Float(i) - (self.ni - 1) * 0.5) * self.si)
                + self.Aj * ((mi.Float(j) - (self.nj - 1) * 0.5) * self.sj))

    def _aux_point(self, p, d, active):
        """Where p + t d meets the auxiliary geometry (the dome, or the proxy mesh), and whether it does."""
        if self.proxy_scene is not None:
            pi = self.proxy_scene.ray_intersect_preliminary(mi.Ray3f(p, d), coherent=False, active=active)
            return p + pi.t * d, active & pi.is_valid()
        return p + self._dome_hit(p, d, self.aux_radius) * d, mi.Bool(active)

    def _same_occlusion(self, p, X, foot, near, corners, active):
        """Weights kept only for probes whose ray toward the light (x_k + (X − q_L)) meets the captured
        geometry (a card: its shadow is in the recorded light) as p's own segment p → X does,
        renormalised (all four where none agrees): across a captured occluder's shadow edge the probes
        on the other side of it saw other light."""
        def blocked(o, target, act):
            if isinstance(self.captured_scene, list):
                return segment_hits(self.captured_scene, o, target, act)
            v = target - o
            dist = dr.norm(v)
            return self.captured_scene.ray_test(mi.Ray3f(o, v / dist, dist * 0.999), act)
        act = active & near
        hit_p = blocked(p, X, act)
        ws = []
        for i, j, w in corners:
            xk = self._probe_position(i, j)
            ws.append(dr.select(blocked(xk, X + (xk - foot), act) == hit_p, w, 0.0))
        tot = ws[0] + ws[1] + ws[2] + ws[3]
        keep = act & (tot > 0)
        inv = dr.rcp(dr.maximum(tot, 1e-12))
        return [(i, j, dr.select(keep, w * inv, w0)) for (i, j, w0), w in zip(corners, ws)]

    def _light_focus(self, p, d, active):
        """For rays passing within what the probes resolve of a triangulated light X_L (2.5 pixels, seen
        from p): where the ray meets the light's dome (radius |X_L − origin|, as sampling uses), whether
        it is near a light, and the foot on the plane of the line from X_L through p."""
        near, XLs, Rs = mi.Bool(False), mi.Vector3f(p + self.N), mi.Float(1.0)
        for XL, _, R in self.lights:
            XLv = mi.Vector3f(*(float(c) for c in XL))
            v = XLv - p
            r2 = dr.squared_norm(v)
            tc = dr.dot(v, d)
            here = active & ~near & (tc > 0) & (r2 - tc * tc < self.focus_tan2 * r2)
            XLs = dr.select(here, XLv, XLs)
            Rs = dr.select(here, R, Rs)
            near |= here
        m = dr.normalize(XLs - p)
        h = dr.dot(p - self.O, self.N) / dr.maximum(dr.dot(m, self.N), 1e-4)
        return p + self._dome_hit(p, d, Rs) * d, near, p - h * m

    def eval(self, p, d, camera_ray, active):
        dn = dr.dot(d, self.N)
        act = mi.Bool(active) & (dn > 1e-6)
        t = dr.dot(self.O - p, self.N) / dr.select(act, dn, 1.0)
        a, b = self._grid_coords(p + t * d)
        corners = self._corners(a, b)
        if self.aux is None and self.focus:
            # depth-corrected at a compact light the probes triangulated (its image spans fewer pixels
            # than the probes' parallax moves it): the ray meets the light's dome at X; the four probes
            # around the foot q_L of the line from the light through p are read along q_L → X, with
            # weights fixed at q_L across the light's image (the sampling's own geometry, below)
            X, near, foot = self._light_focus(p, d, act)
            fc = self._corners(*self._grid_coords(foot))
            fc = [(dr.select(near, fi, i), dr.select(near, fj, j), dr.select(near, fw, wp))
                  for (i, j, wp), (fi, fj, fw) in zip(corners, fc)]
            ell = dr.select(near, dr.normalize(X - foot), d)
            if self.captured_scene is not None:
                fc = self._same_occlusion(p, X, foot, near, fc, act)
            u, v, in_fov = self._to_uv(ell)
            act &= in_fov & (dr.dot(ell, self.N) > 0)
            rb, cb, tw = self._eval_texels(u, v)
            act &= self._occupied(rb, cb, act)
            acc = self._radiance(fc, rb, cb, tw, act)
        elif self.aux is None:
            # the plane lookup: every probe along the ray's own direction
            u, v, in_fov = self._to_uv(d)
            act &= in_fov
            rb, cb, tw = self._eval_texels(u, v)
            act &= self._occupied(rb, cb, act)
            acc = self._radiance(corners, rb, cb, tw, act)
        else:
            # mapped onto auxiliary geometry (the chapter's Fig. 6.27): the ray meets it at X, and each
            # of the four probes is read along its own direction to X (where the ray misses it: d)
            X, hit = self._aux_point(p, d, act)
            acc = mi.Spectrum(0.0)
            for i, j, wp in corners:
                ell = dr.select(hit, dr.normalize(X - self._probe_position(i, j)), d)
                u, v, ok = self._to_uv(ell)
                ok &= act & (dr.dot(ell, self.N) > 0)
                rb, cb, tw = self._eval_texels(u, v)
                ok &= self._occupied(rb, cb, ok)
                acc += dr.select(ok, self._radiance([(i, j, wp)], rb, cb, tw, ok), 0.0)
        L = dr.select(act, acc, 0.0) * self.strength
        if self.outside == "clamp":
            return L
        e = dr.maximum(dr.maximum(dr.maximum(-a, a - (self.ni - 1)), dr.maximum(-b, b - (self.nj - 1))), 0.0)
        if self.outside == "black":
            return dr.select(e <= 0.5, L, 0.0)
        # past the grid the map fades in; rays going down through the plane's side see only the map
        w_ilf = dr.select(dn > 1e-6, dr.clip(1.0 - e, 0.0, 1.0), 0.0)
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
            i0, j0 = corners[0][0], corners[0][1]
            lit = dr.gather(mi.Vector4f, self.has_light, mi.UInt32(j0 * self.ni + i0))
            ws = [w * h for (_, _, w), h in zip(corners, (lit.x, lit.y, lit.z, lit.w))]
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
        q = self.env_share
        if q <= 0.0:
            d, act, sets = self._sample_field(p, u1, u2, active)
            return d, dr.select(act, self._pdf(p, d, sets, act), 0.0)
        # outside = environment: a one-sample mixture of the field's sampling and the distant map's own
        # (Mitsuba's envmap importance sampling), pdf = (1 − q) pdf_field + q pdf_map
        use_env = u1 < q
        d_f, act_f, sets = self._sample_field(p, dr.clip((u1 - q) / (1.0 - q), 0.0, 0.99999994), u2,
                                              mi.Bool(active) & ~use_env)
        it = dr.zeros(mi.Interaction3f)
        it.p = p
        ds, _ = self.env.sample_direction(it, u2, mi.Bool(active) & use_env)
        d = dr.select(use_env, ds.d, d_f)
        act = mi.Bool(active) & dr.select(use_env, ds.pdf > 0, act_f)
        pdf = (1.0 - q) * self._pdf(p, d, sets, act) + q * self._env_pdf(d, act)
        return d, dr.select(act, pdf, 0.0)

    def _env_pdf(self, d, active):
        """The distant map's own sampling density (solid angle) along d."""
        it = dr.zeros(mi.Interaction3f)
        ds = dr.zeros(mi.DirectionSample3f)
        ds.d = d
        return self.env.pdf_direction(it, ds, active)

    def _sample_field(self, p, u1, u2, active):
        """A direction drawn from the probes' own distributions (module docstring): (d, valid, sets)."""
        T = self.T
        sets = self._probe_sets(p)
        act = mi.Bool(active) & (sum(st[1] for st in sets) > 0)
        # pick a set and a probe with u1; what is left of u1 picks the pixel
        cum = mi.Float(0.0)
        pick, which = mi.Int32(0), mi.Int32(-1)
        lo, width = mi.Float(0.0), mi.Float(1.0)
        for n_set, (probes, share, q, R) in enumerate(sets):
            for i, j, w in probes:
                ws = share * w
                here = (u1 >= cum) & (u1 < cum + ws) & (ws > 0)
                pick = dr.select(here, j * self.ni + i, pick)
                which = dr.select(here, n_set, which)
                lo = dr.select(here, cum, lo)
                width = dr.select(here, ws, width)
                cum += ws
        u_rest = (u1 - lo) / dr.maximum(width, 1e-12)
        foot = mi.Vector3f(p)
        radius = mi.Float(0.0)
        for n_set, (probes, share, q, R) in enumerate(sets):
            foot = dr.select(which == n_set, q, foot)
            if R is not None:
                radius = dr.select(which == n_set, R, radius)
        # the pixel: Walker's alias method on the probe's table (one record of (q, alias))
        n = T * T
        x = dr.clip(u_rest, 0.0, 0.99999994) * n
        k = dr.minimum(mi.UInt32(x), n - 1)
        qa = dr.gather(mi.Vector2f, self.alias, mi.UInt32(pick) * n + k, act)
        idx = dr.select(x - mi.Float(k) < qa.x, k, mi.UInt32(qa.y))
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
        return d, act, sets

    def pdf(self, p, d, active):
        if not self.importance:
            return mi.Float(0.0)
        pdf = self._pdf(p, d, self._probe_sets(p), mi.Bool(active))
        if self.env_share <= 0.0:
            return pdf
        q = self.env_share
        return (1.0 - q) * pdf + q * self._env_pdf(d, mi.Bool(active))

    def _pdf(self, p, d, sets, act):
        """The density of :meth:`sample` at p along d, for the probe sets of p (module docstring)."""
        T = self.T
        total = mi.Float(0.0)
        for probes, share, q, R in sets:
            if R is None:
                ell, jac = d, mi.Float(1.0)
            else:
                # d from p ↔ ℓ from the set's foot through the same dome point X (area measure on the dome)
                tp = self._dome_hit(p, d, R)
                X = p + tp * d
                nX = (X - self.O) * (1.0 / R)             # X lies on the dome
                v = X - q
                r2 = dr.squared_norm(v)
                ell = v * dr.rsqrt(r2)
                jac = dr.abs(dr.dot(ell, nX)) * (tp * tp) / (r2 * dr.maximum(dr.abs(dr.dot(d, nX)), 1e-8))
            u, vv, in_fov, inv_j = self._to_uv(ell, density=True)
            a_ = act & in_fov & (share > 0) & (u * u + vv * vv <= 1.0)
            rb, cb, tw = self._texels(u, vv)
            a_ &= dr.gather(mi.Float, self.occupied, mi.UInt32(rb * (T + 1) + cb), a_) > 0
            mix = mi.Float(0.0)
            for i, j, w in probes:
                pm = dr.gather(mi.Vector4f, self.block_pmf, self._block_index(j * self.ni + i, rb, cb), a_ & (w > 0))
                mix += w * (tw[0] * pm.x + tw[1] * pm.y + tw[2] * pm.z + tw[3] * pm.w)
            pdf_s = mix * (T * T / 4.0) * inv_j * jac
            total += dr.select(a_, share * pdf_s, 0.0)
        return total


def _tent(u):
    """A sample of the tent density 1 − |x| on [−1, 1] from u ∈ [0, 1)."""
    return dr.select(u < 0.5, dr.sqrt(2.0 * u) - 1.0, 1.0 - dr.sqrt(dr.maximum(2.0 - 2.0 * u, 0.0)))


def lookups(env: dict, spec: dict) -> list:
    """The factory named in :data:`iblkit.render.lookup.ENVIRONMENT_KINDS` for ``"ilf"`` environments."""
    from iblkit.ilf.manifest import read_ilf
    field = env["ilf"] if isinstance(env["ilf"], IncidentLightField) else read_ilf(env["ilf"])
    emitter, power = distant_map_emitter(env["map"]) if env.get("map") else (None, None)
    importance = (spec.get("render") or {}).get("env_sampling", "importance") == "importance"
    from iblkit.ilf.geometry import captured_scene, proxy_scene
    scene = proxy_scene(env["proxy"], field) if env.get("proxy") is not None else None
    return [IlfLookup(field, outside=env["outside"], strength=env["strength"], dome_radius=env.get("dome_radius"),
                      environment=emitter, importance=importance, proxy_scene=scene, environment_power=power,
                      captured_scene=captured_scene(spec.get("objects") or []))]
