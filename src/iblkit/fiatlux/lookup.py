"""The proxy lookup: a ray leaving the local scene takes the baked radiance of the proxy point it hits.

Implements :class:`iblkit.render.lookup.LightLookup` for the ``probes``
environment kind (registered in :data:`iblkit.render.lookup.ENVIRONMENT_KINDS`).

* ``eval(p, d)``: intersect ``p + t d`` with the proxy (its own small Mitsuba
  scene, so it never occludes the local scene), find the atlas cell from the
  hit's barycentrics and gather its radiance — the full bake for camera rays,
  the bake without the concentrated sources for all others (the sources are
  ``illum`` area lights, chapter §6.2.3).
* ``sample(p, u1, u2)``: pick a cell ∝ its power (luminance × area) from a
  discrete distribution, a uniform point x in it, d = (x − p)/|x − p|; the
  solid-angle density is pmf / A_cell · |x − p|² / |cos θ_x| (Pharr et al.,
  PBRT 3rd ed. §14.2). A sample whose point is hidden by another part of the
  proxy (a non-convex room) or seen from behind gets density 0, so the
  estimator stays unbiased for any closed proxy.
* ``pdf(p, d)``: the same density for the cell the ray hits.
"""
from __future__ import annotations

import numpy as np

from iblkit.fiatlux.bake import Bake
from iblkit.fiatlux.proxy import Proxy
from iblkit.render.lookup import LightLookup, luminance


class ProxyLookup(LightLookup):
    """Baked probes on a proxy mesh, looked up and importance-sampled inside the render kernel."""

    def __init__(self, proxy: Proxy, bake: Bake, strength: float = 1.0, spheres: list | None = None):
        from iblkit._mitsuba import mitsuba
        from iblkit.fiatlux.raycast import proxy_scene
        import drjit as dr
        mi = self.mi = mitsuba()
        self.dr = dr
        self.scene = proxy_scene(proxy)
        A = bake.atlas
        s = float(strength)
        self.res = mi.UInt32(A.res.astype(np.uint32))
        self.offset = mi.UInt32(A.offset.astype(np.uint32))
        C = proxy.corners
        self.p0 = mi.Point3f(*(C[:, 0, k].astype(np.float32) for k in range(3)))
        self.e1 = mi.Vector3f(*((C[:, 1, k] - C[:, 0, k]).astype(np.float32) for k in range(3)))
        self.e2 = mi.Vector3f(*((C[:, 2, k] - C[:, 0, k]).astype(np.float32) for k in range(3)))
        N = proxy.normals
        self.n = mi.Vector3f(*(N[:, k].astype(np.float32) for k in range(3)))
        self.cam = mi.Float(np.ascontiguousarray(bake.radiance * s, np.float32).ravel())
        self.light = mi.Float(np.ascontiguousarray(bake.lighting * s, np.float32).ravel())
        Y = np.maximum(bake.lighting @ np.array([0.2126, 0.7152, 0.0722]), 0.0) * s
        w = np.where(A.valid, Y * A.area, 0.0)
        if w.sum() <= 0:
            w = A.area.copy()
        pmf = w / w.sum()
        self.dist = mi.DiscreteDistribution(mi.Float(pmf.astype(np.float32)))
        # density per unit area of each cell (0 for unused cells)
        self.pdf_area = mi.Float(np.where(A.area > 0, pmf / np.maximum(A.area, 1e-30), 0.0).astype(np.float32))
        self.tri = mi.UInt32(A.triangle.astype(np.uint32))
        self.row = mi.UInt32(A.row.astype(np.uint32))
        self.col = mi.UInt32(A.col.astype(np.uint32))
        self.half = mi.Bool(A.half)
        self.select_weight = float(luminance((bake.lighting * A.area[:, None]).sum(0) * s))
        self._memo = None
        # sources hanging in the room (not on the proxy): analytic spheres, illum, sampled by cone
        self.spheres = [(tuple(float(x) for x in a["center"]), float(a["radius"]),
                         tuple(float(x) * s for x in a["radiance"])) for a in (spheres or [])]
        if self.spheres:
            pw = np.array([luminance(L) * r * r for _, r, L in self.spheres])
            cells = float(luminance((bake.lighting * A.area[:, None]).sum(0) * s)) / np.pi
            # probability of sampling a sphere rather than a cell: by power (π r² L vs Σ A L, both /π)
            self.q_sphere = float(np.clip(pw.sum() * np.pi / (pw.sum() * np.pi + cells * np.pi), 0.05, 0.95))
            self.sphere_sel = (pw / pw.sum()).tolist()

    # -- helpers (Dr.Jit) ------------------------------------------------------------------------
    def _hit_memo(self, p, d, active, from_sample=False):
        """:meth:`_hit`, reusing the last one for the very same (p, d) arrays: the integrator asks
        ``eval`` and ``pdf`` of one escaped ray, and ``eval`` of the direction ``sample`` returned.

        Reuse needs the same mask object too, except for a direction ``sample`` produced (its
        inactive lanes hold no direction, so no caller can use them)."""
        m = self._memo
        if m is not None and m[0] is p and m[1] is d and (m[2] is active or m[3]):
            ok, t, prim, cell = m[4]
            return ok & active, t, prim, cell
        hit = self._hit(p, d, active)
        self._memo = (p, d, active, from_sample, hit)
        return hit

    def _hit(self, p, d, active):
        mi, dr = self.mi, self.dr
        pi = self.scene.ray_intersect_preliminary(mi.Ray3f(p, d), coherent=False, active=active)
        ok = active & pi.is_valid()
        prim = dr.select(ok, pi.prim_index, 0)
        n = mi.Float(dr.gather(mi.UInt32, self.res, prim, ok))
        i = dr.clip(dr.floor(pi.prim_uv.x * n), 0.0, n - 1.0)
        j = dr.clip(dr.floor(pi.prim_uv.y * n), 0.0, n - 1.0)
        j = dr.minimum(j, n - 1.0 - i)
        iu, nu = mi.UInt32(i), mi.UInt32(n)
        # row-by-row storage of the cells touching the triangle (iblkit.fiatlux.bake.proxy_atlas)
        cell = dr.gather(mi.UInt32, self.offset, prim, ok) + iu * nu - (iu * (iu - 1)) // 2 + mi.UInt32(j)
        return ok, pi.t, prim, cell

    def _rgb(self, tex, cell, ok):
        mi, dr = self.mi, self.dr
        return mi.Spectrum(dr.gather(mi.Float, tex, cell * 3, ok), dr.gather(mi.Float, tex, cell * 3 + 1, ok),
                           dr.gather(mi.Float, tex, cell * 3 + 2, ok))

    def _density(self, d, t, prim, cell, ok):
        mi, dr = self.mi, self.dr
        nrm = dr.gather(mi.Vector3f, self.n, prim, ok)
        cos = -dr.dot(nrm, d)                       # proxy normals face in, toward p
        pa = dr.gather(mi.Float, self.pdf_area, cell, ok)
        return dr.select(ok & (cos > 1e-6), pa * t * t / dr.maximum(cos, 1e-6), 0.0)

    # -- the interface ---------------------------------------------------------------------------
    def eval(self, p, d, camera_ray, active):
        mi, dr = self.mi, self.dr
        ok, t, _, cell = self._hit_memo(p, d, active)
        L = dr.select(camera_ray, self._rgb(self.cam, cell, ok), self._rgb(self.light, cell, ok))
        t_best = dr.select(ok, t, dr.inf)
        for c, r, Ls in self.spheres:
            ts = self._sphere_t(p, d, c, r)
            hit = ~camera_ray & (ts < t_best)          # illum: camera rays see the photographed detail
            L = dr.select(hit, mi.Spectrum(*Ls), L)
            t_best = dr.select(hit, ts, t_best)
        return L

    def pdf(self, p, d, active):
        ok, t, prim, cell = self._hit_memo(p, d, active)
        pc = self._density(d, t, prim, cell, ok)
        if not self.spheres:
            return pc
        return (1.0 - self.q_sphere) * pc + self.q_sphere * self._sphere_pdf(p, d)

    # -- spheres -----------------------------------------------------------------------------------
    def _sphere_t(self, p, d, c, r):
        mi, dr = self.mi, self.dr
        oc = p - mi.Point3f(*c)
        b = dr.dot(oc, d)
        disc = b * b - (dr.squared_norm(oc) - r * r)
        t = -b - dr.safe_sqrt(disc)
        return dr.select((disc > 0) & (t > 0), t, dr.inf)

    def _cone(self, p, c, r):
        """Axis, 1 − cos α of the cone the sphere subtends from p (0 when p is inside)."""
        mi, dr = self.mi, self.dr
        v = mi.Point3f(*c) - p
        d2 = dr.squared_norm(v)
        s = dr.minimum(r * r / d2, 1.0)
        omc = s / (1.0 + dr.safe_sqrt(1.0 - s))           # 1 − √(1 − s) without cancellation
        return v * dr.rsqrt(d2), dr.select(d2 > r * r, omc, 0.0)

    def _sphere_pdf(self, p, d):
        mi, dr = self.mi, self.dr
        pdf = mi.Float(0.0)
        for k, (c, r, _) in enumerate(self.spheres):
            axis, omc = self._cone(p, c, r)
            inside = (omc > 0) & (dr.squared_norm(d - axis) <= 2.0 * omc)
            pdf += dr.select(inside, self.sphere_sel[k] / (dr.two_pi * dr.maximum(omc, 1e-30)), 0.0)
        return pdf

    def _sample_sphere(self, p, u1, u2):
        mi, dr = self.mi, self.dr
        cdf = np.cumsum(self.sphere_sel)
        c0, r0, _ = self.spheres[-1]
        axis, omc = self._cone(p, c0, r0)
        for k in range(len(self.spheres) - 2, -1, -1):
            a, o = self._cone(p, *self.spheres[k][:2])
            pick = u1 < float(cdf[k])
            axis, omc = dr.select(pick, a, axis), dr.select(pick, o, omc)
        x = u2.x * omc                                     # 1 − cos θ, uniform in the cone
        sin_t = dr.safe_sqrt(x * (2.0 - x))
        sp, cp = dr.sincos(dr.two_pi * u2.y)
        return dr.normalize(mi.Frame3f(axis).to_world(mi.Vector3f(sin_t * cp, sin_t * sp, 1.0 - x)))

    def sample(self, p, u1, u2, active):
        dr = self.dr
        if not self.spheres:
            d, pdf = self._sample_cell(p, u1, u2, active)
            return d, pdf
        q = self.q_sphere
        take = u1 < q
        ds = self._sample_sphere(p, u1 / q, u2)
        dc, dist = self._cell_direction(p, dr.clip((u1 - q) / (1.0 - q), 0.0, 0.99999994), u2, active & ~take)
        d = dr.select(take, ds, dc)
        # one proxy intersection for both strategies' densities (the mixture's, for MIS)
        ok, t, prim, hit_cell = self._hit_memo(p, d, active, from_sample=True)
        pc = self._density(d, t, prim, hit_cell, ok)
        pdf = (1.0 - q) * pc + q * self._sphere_pdf(p, d)
        # a cell sample hidden by another part of the proxy is dropped (density 0), as without spheres
        hidden = ~take & (t < dist * (1.0 - 1e-4) - 1e-4)
        return d, dr.select(hidden | (~take & (pc <= 0.0)), 0.0, pdf)

    def _sample_cell(self, p, u1, u2, active):
        d, dist = self._cell_direction(p, u1, u2, active)
        ok, t, prim, hit_cell = self._hit_memo(p, d, active, from_sample=True)
        # the ray must reach the sampled point (not another part of the proxy first)
        ok &= t >= dist * (1.0 - 1e-4) - 1e-4
        return d, self._density(d, t, prim, hit_cell, ok)

    def _cell_direction(self, p, u1, u2, active):
        """A cell ∝ power, a uniform point x in it → (direction toward x, distance)."""
        mi, dr = self.mi, self.dr
        cell = self.dist.sample(u1, active)
        tri = dr.gather(mi.UInt32, self.tri, cell, active)
        n = dr.gather(mi.UInt32, self.res, tri, active)
        i = mi.Float(dr.gather(mi.UInt32, self.row, cell, active))
        j = mi.Float(dr.gather(mi.UInt32, self.col, cell, active))
        half = dr.gather(mi.Bool, self.half, cell, active)
        fold = half & (u2.x + u2.y > 1.0)           # the lower half of a cell cut by the hypotenuse
        a = dr.select(fold, 1.0 - u2.x, u2.x)
        b = dr.select(fold, 1.0 - u2.y, u2.y)
        nf = mi.Float(n)
        b1, b2 = (i + a) / nf, (j + b) / nf
        x = dr.gather(mi.Point3f, self.p0, tri, active) + dr.gather(mi.Vector3f, self.e1, tri, active) * b1 \
            + dr.gather(mi.Vector3f, self.e2, tri, active) * b2
        v = x - p
        dist = dr.norm(v)
        return v / dr.maximum(dist, 1e-9), dist


def probes_environment(env: dict, spec: dict) -> list:
    """Factory of the ``probes`` environment kind: bake the probes onto the proxy, one lookup.

    The scene's ``illum`` area lights (the extracted sources) are left out of the lighting bake:
    each probe's pixels that see such a light are dropped. A scene without them gets its hanging
    sources found automatically (:mod:`iblkit.fiatlux.arealights`: seen by two or more probes,
    triangulated off the proxy): they become analytic ``illum`` spheres of this lookup, and their
    pixels leave the bake the same way; sources on the proxy (windows) stay in the bake, at
    their place, sampled by power.
    """
    given = [a for a in spec.get("area_lights", []) if a.get("illum")]
    key = _cache_key(env, given)
    if key in _CACHE:
        return [_CACHE[key]]
    from iblkit.fiatlux.bake import bake_probes, load_probe_image
    from iblkit.fiatlux.proxy import read_proxy
    proxy = read_proxy(env["proxy"])
    spheres = []
    images = [load_probe_image(p) for p in env["probes"]]
    if not given and len(env["probes"]) >= 2:
        from iblkit.fiatlux.arealights import probe_regions, source_lights
        found, _ = source_lights(env, probe_regions(env["probes"], images), proxy, images=images)
        spheres = [a for a in found if a["shape"] == "sphere"]
    bake = bake_probes(env, proxy, exclude_lights=given or spheres, images=images)
    lk = ProxyLookup(proxy, bake, env.get("strength", 1.0), spheres=spheres)
    if len(_CACHE) >= 2:
        _CACHE.pop(next(iter(_CACHE)))
    _CACHE[key] = lk
    return [lk]


#: the last few baked environments: a composite renders the same scene several times
_CACHE: dict = {}


def _cache_key(env: dict, lights: list) -> str:
    """What the bake depends on: the files (path, size, mtime), every probe setting, the lights."""
    import json
    import os

    def stamp(f):
        st = os.stat(f)
        return [str(f), st.st_size, st.st_mtime_ns]
    probes = [{**{k: v for k, v in p.items() if k != "file"}, "file": stamp(p["file"])} for p in env["probes"]]
    return json.dumps({"proxy": stamp(env["proxy"]), "probes": probes, "blend": env.get("blend"),
                       "strength": env.get("strength"), "lights": lights}, sort_keys=True, default=str)
