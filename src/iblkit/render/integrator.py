"""``iblpath``: unidirectional path tracing with NEE + MIS for IBL and distant disk lights.

The integrator is a :class:`mitsuba.SamplingIntegrator` written in Dr.Jit
(``@dr.syntax`` loops), so Mitsuba compiles the whole path loop into one
kernel, like its built-in ``path``. At every non-delta vertex it takes

* one sample of Mitsuba's emitters (the importance-sampled ``envmap`` and any
  area lights) with the power heuristic against the BSDF (Veach 1997, ch. 9),
* one sample of each *light lookup* (:mod:`iblkit.render.lookup`: the distant
  disk lights or "suns", and positional light such as an incident light field),
  with the power heuristic against the BSDF. For the suns a light is picked with
  probability ∝ its irradiance luminance, then a direction uniformly inside its
  cone, so the shadow ray sees the true angular size (correct penumbrae),
* one BSDF sample, which continues the path; when it leaves the scene it picks
  up the environment and every lookup's radiance from the ray's origin along
  its direction (MIS-weighted, weight 1 after a delta lobe), so mirrors and
  glass show the sun's disk at its place with radiance × reflectivity
  (chapter §6.2.1).

Lights flagged ``illum`` (RADIANCE's term, chapter §6.2.3) light the scene but
are skipped by camera rays, which see the environment behind them.

The environment and the lookups are separate integrands (the environment is the
probe *without* the sun when an explicit sun is given), so each gets its own
two-strategy MIS and nothing is counted twice.

For the denoiser (render.denoise) the loop can also accumulate two parts of its estimate (the
``denoise_emission`` AOV): the light reached from the camera through delta lobes only, and the
disk lights' light at the first non-delta vertex (their next-event estimation and MIS hits, and the
caustic pass's light there); and ``delta_emission_only`` makes it return just the first of them.

Depth follows Mitsuba: ``max_depth`` = number of path vertices after the
camera, 2 = direct lighting only, −1 = unbounded; Cycles' ``max_bounces`` B
equals ``max_depth`` B + 2.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from iblkit._mitsuba import mitsuba
from iblkit.render.lookup import DiskLight, DiskLights, LightLookup  # noqa: F401  (DiskLight re-exported)

NAME = "iblpath"


@dataclass
class IntegratorConfig:
    max_depth: int = 10
    rr_depth: int = 5
    lookups: list = field(default_factory=list)          # LightLookup instances (suns, ILF, …)
    has_emitters: bool = True           # Mitsuba emitters (envmap / area lights) exist
    emitter_nee: bool = True            # sample them (False: found by BSDF rays only — a diagnostic)
    camera_hidden: list = field(default_factory=list)   # shapes camera rays pass through
    shadowless: list = field(default_factory=list)      # shapes shadow rays pass through
    see_through: list = field(default_factory=list)     # shapes only camera rays hit (captured in the light)
    absorbing: list = field(default_factory=list)       # (shape, sigma_a RGB) interiors
    mask_shapes: list = field(default_factory=list)     # (name, shape) for the mask AOV
    aovs: tuple = ()
    caustics: str = "path"            # "off": after a diffuse vertex, specular surfaces absorb the ray
    caustic_map: object = None        # "photon": a render.caustics.CausticMap (its paths are skipped here)
    delta_emission_only: bool = False  # the light seen through delta lobes only (render.denoise's AA pass)


_CONFIGS: dict[int, IntegratorConfig] = {}
_registered = False


def register() -> None:
    """Register ``iblpath`` with Mitsuba (idempotent)."""
    global _registered
    if _registered:
        return
    mi = mitsuba()
    cls = _make_class(mi)
    mi.register_integrator(NAME, lambda props: cls(props))
    _registered = True


_next_key = 0


def new_config(cfg: IntegratorConfig) -> int:
    """Store *cfg* and return the key the integrator's ``config`` property names."""
    global _next_key
    _next_key += 1
    _CONFIGS[_next_key] = cfg
    return _next_key


def drop_config(key: int) -> None:
    """Forget a stored config (the integrator built from it keeps its own reference)."""
    _CONFIGS.pop(key, None)


def mis_weight(pdf_a, pdf_b):
    """Power heuristic (β = 2) for strategy a against b (Veach 1997, eq. 9.13)."""
    a2 = pdf_a * pdf_a
    w = a2 / (a2 + pdf_b * pdf_b)
    return dr.detach(dr.select(dr.isfinite(w), w, 0.0))


mi = None   # the mitsuba module, set by _make_class (@dr.syntax functions see module globals)
dr = None


def _make_class(mi_module):
    global mi, dr
    import drjit
    mi, dr = mi_module, drjit

    class IblPathIntegrator(mi.SamplingIntegrator):
        def __init__(self, props):
            super().__init__(props)
            key = props.get("config", 0)
            self.cfg = _CONFIGS.get(key, IntegratorConfig(max_depth=props.get("max_depth", 10)))
            self.max_depth = int(self.cfg.max_depth) if self.cfg.max_depth >= 0 else 2 ** 31 - 1
            self.rr_depth = int(self.cfg.rr_depth)
            self._aov_names = _aov_channel_names(self.cfg)

        def aov_names(self):
            return self._aov_names

        def to_string(self):
            return f"IblPathIntegrator[max_depth={self.max_depth}, lookups={len(self.cfg.lookups)}]"

        @dr.syntax
        def _unoccluded(self, scene, ray, active):
            """Shadow test; shapes with casts_shadows = false are stepped through."""
            if dr.hint(len(self.cfg.shadowless) == 0, mode="scalar"):
                return active & ~scene.ray_test(ray, active)
            free = mi.Bool(active)
            act = mi.Bool(active)
            r = mi.Ray3f(ray)
            steps = mi.UInt32(0)
            while act:
                its = scene.ray_intersect(r, ray_flags=mi.RayFlags.Minimal, coherent=False, active=act)
                hit = act & its.is_valid()
                skip = hit & self._in(its.shape, self.cfg.shadowless)
                free &= ~(hit & ~skip)
                steps += 1
                act = skip & (steps < 32)
                if act:
                    r2 = its.spawn_ray(r.d)
                    r2.maxt = r.maxt - its.t
                    r = mi.Ray3f(r2)
            return free

        def _in(self, shape, shapes):
            hit = mi.Bool(False)
            for sh in shapes:
                hit |= shape == mi.ShapePtr(sh)
            return hit

        def _is_hidden(self, shape):
            hit = mi.Bool(False)
            for sh in self.cfg.camera_hidden:
                hit |= shape == mi.ShapePtr(sh)
            return hit

        @dr.syntax
        def sample(self, scene, sampler, ray, medium=None, active=True):
            cfg = self.cfg
            bsdf_ctx = mi.BSDFContext()
            ray = mi.Ray3f(ray)
            active = mi.Bool(active)
            L = mi.Spectrum(0.0)
            beta = mi.Spectrum(1.0)
            eta = mi.Float(1.0)
            depth = mi.UInt32(0)
            # loop state stays small (like the C++ `path`): a preliminary intersection and the
            # previous vertex as a plain Interaction3f, not two full SurfaceInteraction3f
            prev_si = dr.zeros(mi.Interaction3f)
            prev_pdf = mi.Float(1.0)
            prev_delta = mi.Bool(True)
            after_diffuse = mi.Bool(False)   # a non-delta vertex lies behind (for caustics = off)
            cm = cfg.caustic_map
            use_cm = cm is not None
            # caustics = photon: the last non-specular vertex was a receiver of the caustic map, and
            # the previous vertex is specular (the map holds the disk light found from there)
            from_receiver = mi.Bool(False)
            prev_spec = mi.Bool(False)
            # the split render.denoise takes apart (accumulated along the path): the light reached from
            # the camera through delta lobes only (emitters seen directly, in mirrors, through glass),
            # and the distant disk lights' light at the first non-delta vertex, direct (next-event
            # estimation, MIS hits) and through mirrors and glass (the caustic pass)
            split = "denoise_emission" in cfg.aovs
            n_first_hit = len(self._aov_names) - 6 * int(split)     # the split's 6 channels come last
            aov = []
            em_only = cfg.delta_emission_only
            spec_chain = mi.Bool(True)           # every vertex so far was a delta lobe
            first_rough = mi.Bool(True)          # no non-delta vertex lies behind this one
            em_acc = mi.Spectrum(0.0)
            sun_acc = mi.Spectrum(0.0)

            pi = scene.ray_intersect_preliminary(ray, coherent=True, active=active)
            if dr.hint(len(cfg.camera_hidden) > 0, mode="scalar"):
                # camera rays pass through hidden shapes (illum area lights, visible_to_camera=false)
                skips = mi.UInt32(0)
                while pi.is_valid() & self._is_hidden(pi.shape) & (skips < 16):
                    si_h = pi.compute_surface_interaction(ray, mi.RayFlags.Minimal)
                    ray = si_h.spawn_ray(ray.d)
                    pi = scene.ray_intersect_preliminary(ray, coherent=True, active=active)
                    skips += 1

            seg_o = mi.Point3f(ray.o)     # where the current segment starts (lookups see light from there)
            if dr.hint(n_first_hit > 0, mode="scalar"):
                si0 = pi.compute_surface_interaction(ray, ray_flags=mi.RayFlags.All, active=active)
                aov = self._first_hit_aovs(scene, si0, ray, active)

            while dr.hint(active, max_iterations=self.max_depth, label="iblpath"):
                si = pi.compute_surface_interaction(ray, ray_flags=mi.RayFlags.All, active=active)
                bsdf = si.bsdf(ray)
                camera_ray = depth == 0
                if dr.hint(len(cfg.absorbing) > 0, mode="scalar"):
                    # the segment that arrived here ran inside an absorbing interior: attenuate
                    # before anything found at this vertex (emission, NEE) is counted
                    beta *= self._absorption(si, ray)

                # ---- emission found by the previous BSDF sample (or the camera ray)
                if dr.hint(cfg.has_emitters, mode="scalar"):
                    ds = mi.DirectionSample3f(scene, si=si, ref=prev_si)
                    if dr.hint(cfg.emitter_nee, mode="scalar"):
                        em_pdf = scene.pdf_emitter_direction(prev_si, ds, ~prev_delta)
                        w_em = dr.select(prev_delta, 1.0, mis_weight(prev_pdf, em_pdf))
                    else:
                        w_em = mi.Float(1.0)
                    c_em = beta * w_em * ds.emitter.eval(si, active)
                    L += c_em
                    if dr.hint(split, mode="scalar"):
                        em_acc += dr.select(spec_chain, c_em, 0.0)
                escaped = active & ~si.is_valid()
                for lk in cfg.lookups:
                    # light from outside the geometry, seen from the ray's origin along its direction
                    if dr.hint(use_cm and lk is cm.lookup, mode="scalar"):
                        escaped_lk = escaped & ~(from_receiver & prev_spec)   # the caustic map's paths
                    else:
                        escaped_lk = escaped
                    Le = lk.eval(seg_o, ray.d, camera_ray, escaped_lk)
                    w_lk = dr.select(prev_delta, 1.0, mis_weight(prev_pdf, lk.pdf(seg_o, ray.d, escaped)))
                    c_lk = dr.select(escaped_lk, beta * w_lk * Le, 0.0)
                    L += c_lk
                    if dr.hint(split, mode="scalar"):
                        em_acc += dr.select(spec_chain, c_lk, 0.0)
                        if dr.hint(isinstance(lk, DiskLights), mode="scalar"):
                            # a BSDF sample from the first non-delta vertex that found a disk light
                            sun_acc += dr.select(~spec_chain & first_rough & ~prev_delta, c_lk, 0.0)

                if dr.hint(use_cm, mode="scalar"):
                    # the photon pass's caustic light, reflected at a receiver vertex
                    on_map = active & si.is_valid()
                    spec_here = on_map & cm.is_specular(si.shape)
                    recv_here = on_map & cm.is_receiver(si.shape)
                    c_cm = dr.select(recv_here, beta * cm.radiance(si, pi.prim_uv, bsdf, recv_here), 0.0)
                    L += c_cm
                    if dr.hint(split, mode="scalar"):
                        sun_acc += dr.select(spec_chain, c_cm, 0.0)   # the caustic pass's, at the first receiver
                    skip_nee = from_receiver & spec_here   # a narrow rough vertex in a covered chain
                    from_receiver = dr.select(spec_here, from_receiver, recv_here)
                    prev_spec = spec_here

                active_next = active & si.is_valid() & (depth + 1 < self.max_depth)
                if dr.hint(em_only, mode="scalar"):
                    # the delta-emission pass: the path ends at its first non-delta vertex
                    active_next &= mi.has_flag(bsdf.flags(), mi.BSDFFlags.Delta) & \
                        ~mi.has_flag(bsdf.flags(), mi.BSDFFlags.Smooth)
                if dr.hint(cfg.caustics == "off", mode="scalar"):
                    # Cycles' caustic filter, for comparisons with its *_nocaustics renders: a purely
                    # specular surface reached after a diffuse (or glossy) vertex absorbs the ray
                    delta_only = ~mi.has_flag(bsdf.flags(), mi.BSDFFlags.Smooth)
                    active_next &= ~(after_diffuse & delta_only)
                active_em = active_next & mi.has_flag(bsdf.flags(), mi.BSDFFlags.Smooth)
                if dr.hint(em_only, mode="scalar"):
                    active_em = mi.Bool(False)
                if dr.hint(split, mode="scalar"):
                    at_first_rough = active_em & spec_chain     # NEE here is the first vertex's direct light

                # ---- NEE: Mitsuba emitters (envmap, area lights)
                if dr.hint(cfg.has_emitters and cfg.emitter_nee, mode="scalar"):
                    test_vis = len(cfg.shadowless) == 0
                    ds, em_w = scene.sample_emitter_direction(si, sampler.next_2d(), test_vis, active_em)
                    act = active_em & (ds.pdf != 0.0)
                    if dr.hint(not test_vis, mode="scalar"):
                        act &= self._unoccluded(scene, si.spawn_ray_to(ds.p), act)
                    wo = si.to_local(ds.d)
                    bv, bp = bsdf.eval_pdf(bsdf_ctx, si, wo, act)
                    w = dr.select(ds.delta, 1.0, mis_weight(ds.pdf, bp))
                    L += dr.select(act, beta * w * bv * em_w, 0.0)

                # ---- NEE: each light lookup (suns, positional light)
                for lk in cfg.lookups:
                    d, lk_pdf = lk.sample(si.p, sampler.next_1d(), sampler.next_2d(), active_em)
                    act = active_em & (lk_pdf > 0.0)
                    if dr.hint(use_cm and lk is cm.lookup, mode="scalar"):
                        act &= ~skip_nee
                    Le = lk.eval(si.p, d, mi.Bool(False), act)
                    bv, bp = bsdf.eval_pdf(bsdf_ctx, si, si.to_local(d), act)
                    act &= dr.any(bv != 0.0) & dr.any(Le != 0.0)
                    vis = act & self._unoccluded(scene, si.spawn_ray(d), act)
                    w = mis_weight(lk_pdf, bp)
                    c_nl = dr.select(vis, beta * w * bv * Le / lk_pdf, 0.0)
                    L += c_nl
                    if dr.hint(split and isinstance(lk, DiskLights), mode="scalar"):
                        sun_acc += dr.select(at_first_rough, c_nl, 0.0)

                # ---- BSDF sample: continue the path
                bs, bw = bsdf.sample(bsdf_ctx, si, sampler.next_1d(), sampler.next_2d(), active_next)
                ray_next = si.spawn_ray(si.to_world(bs.wo))
                beta *= bw
                eta *= bs.eta
                prev_si = mi.Interaction3f(dr.detach(si, True))
                prev_pdf = bs.pdf
                prev_delta = mi.has_flag(bs.sampled_type, mi.BSDFFlags.Delta)
                if dr.hint(split, mode="scalar"):
                    first_rough = spec_chain      # true while the vertex just left is the first non-delta one
                    # a chain goes on through purely delta surfaces only (mirror, glass): a plastic's
                    # coat ends it, as it ends the delta-emission pass's paths
                    spec_chain &= prev_delta & mi.has_flag(bsdf.flags(), mi.BSDFFlags.Delta) & \
                        ~mi.has_flag(bsdf.flags(), mi.BSDFFlags.Smooth)
                after_diffuse |= active_next & ~prev_delta

                beta_max = dr.max(beta)
                active_next &= beta_max != 0.0
                rr_prob = dr.minimum(beta_max * eta * eta, 0.95)
                rr_active = depth >= self.rr_depth
                beta[rr_active] *= dr.rcp(rr_prob)
                active_next &= ~rr_active | (sampler.next_1d() < rr_prob)

                ray = ray_next
                seg_o = mi.Point3f(ray_next.o)
                pi = scene.ray_intersect_preliminary(ray, coherent=False, active=active_next)
                if dr.hint(len(cfg.see_through) > 0, mode="scalar"):
                    # geometry captured in the environment (its shadow and look are in the recorded
                    # light): only camera rays see it, the others continue through it
                    skips = mi.UInt32(0)
                    while active_next & pi.is_valid() & self._in(pi.shape, cfg.see_through) & (skips < 16):
                        si_c = pi.compute_surface_interaction(ray, mi.RayFlags.Minimal, active_next)
                        ray = si_c.spawn_ray(ray.d)
                        pi = scene.ray_intersect_preliminary(ray, coherent=False, active=active_next)
                        skips += 1
                depth[active] += 1
                active = active_next

            if dr.hint(split, mode="scalar"):
                aov += [em_acc.x, em_acc.y, em_acc.z, sun_acc.x, sun_acc.y, sun_acc.z]
            return L, mi.Bool(True), aov

        def _absorption(self, si, ray):
            """Beer–Lambert attenuation of a segment that ran inside an absorbing interior."""
            att = mi.Spectrum(1.0)
            inside = si.is_valid() & (dr.dot(ray.d, si.n) > 0.0)   # hit from the inside
            for sh, sigma in self.cfg.absorbing:
                hit = inside & (si.shape == mi.ShapePtr(sh))
                att = dr.select(hit, dr.exp(-mi.Spectrum(*sigma) * si.t), att)
            return att

        def _first_hit_aovs(self, scene, si, ray, active):
            out = []
            valid = active & si.is_valid()
            names = self.cfg.aovs
            if "albedo" in names:
                bsdf = si.bsdf(ray)
                alb = bsdf.eval_diffuse_reflectance(si, valid)
                ctx = mi.BSDFContext()
                # delta lobes have no diffuse reflectance: report their specular weight
                delta = mi.has_flag(bsdf.flags(), mi.BSDFFlags.Delta) & \
                    ~mi.has_flag(bsdf.flags(), mi.BSDFFlags.Smooth)
                bs, bw = bsdf.sample(ctx, si, 0.0, mi.Point2f(0.5, 0.5), valid & delta)
                alb = dr.select(delta, bw, alb)
                alb = dr.select(valid, alb, 0.0)
                out += [alb.x, alb.y, alb.z]
            if "normal" in names:
                n = dr.select(valid, si.sh_frame.n, 0.0)
                out += [n.x, n.y, n.z]
            if any(n in names for n in ("denoise_albedo", "denoise_normal", "denoise_weight", "denoise_specular")):
                g_alb, g_nrm, g_w, g_s = self._denoise_guides(scene, si, ray, valid)
                if "denoise_albedo" in names:
                    out += [g_alb.x, g_alb.y, g_alb.z]
                if "denoise_normal" in names:
                    out += [g_nrm.x, g_nrm.y, g_nrm.z]
                if "denoise_weight" in names:
                    out += [g_w]
                if "denoise_specular" in names:
                    out += [g_s]
            if "depth" in names:
                out += [dr.select(valid, si.t, 0.0)]
            if "mask" in names:
                for _, sh in self.cfg.mask_shapes:
                    out += [dr.select(valid & (si.shape == mi.ShapePtr(sh)), 1.0, 0.0)]
            return out

        def _denoise_guides(self, scene, si, ray, valid, max_chain=4):
            """OIDN's guides (its documentation: the albedo and normal of the first surface that is not
            a perfect mirror or glass, the albedo times the chain's specular weight): camera rays
            follow delta lobes (one deterministic sample each: the likelier lobe of a dielectric)
            to the first other surface, or out of the scene, where the guide albedo is the light
            seen there clipped to [0, 1] and the normal 0. Without this a mirror sphere's guides
            are flat and the denoiser blurs the reflected picture. The third value is 1 where the
            first hit is neither, the fourth 1 where it is a mirror or glass (where render.denoise
            re-estimates the light seen through them with more samples)."""
            ctx = mi.BSDFContext()
            w = mi.Spectrum(1.0)
            alb = mi.Spectrum(0.0)
            nrm = mi.Vector3f(0.0)
            act = mi.Bool(valid)
            weight = mi.Float(0.0)
            specular = mi.Float(0.0)
            for k in range(max_chain + 1):
                bsdf = si.bsdf(ray)
                delta = act & mi.has_flag(bsdf.flags(), mi.BSDFFlags.Delta) & \
                    ~mi.has_flag(bsdf.flags(), mi.BSDFFlags.Smooth)
                if k == 0:
                    weight = dr.select(act & ~delta, 1.0, 0.0)
                    specular = dr.select(delta, 1.0, 0.0)
                stop = act & ~delta if k < max_chain else act
                alb = dr.select(stop, w * bsdf.eval_diffuse_reflectance(si, stop), alb)
                nrm = dr.select(stop, si.sh_frame.n, nrm)
                if k == max_chain:
                    break
                bs, bw = bsdf.sample(ctx, si, 0.5, mi.Point2f(0.5, 0.5), delta)
                w = dr.select(delta, w * bw, w)
                ray = si.spawn_ray(si.to_world(bs.wo))
                si = scene.ray_intersect(ray, ray_flags=mi.RayFlags.All, coherent=False, active=delta)
                out_ = delta & ~si.is_valid()
                Le = mi.Spectrum(0.0)
                env = scene.environment()
                if env is not None:
                    Le += env.eval(si, out_)          # a miss: si.wi = −ray.d
                for lk in self.cfg.lookups:
                    Le += lk.eval(ray.o, ray.d, mi.Bool(False), out_)
                alb = dr.select(out_, w * dr.clip(Le, 0.0, 1.0), alb)
                act = delta & si.is_valid()
            return dr.clip(alb, 0.0, 1.0), nrm, weight, specular

    return IblPathIntegrator


def _aov_channel_names(cfg: IntegratorConfig) -> list[str]:
    names = []
    if "albedo" in cfg.aovs:
        names += ["albedo.R", "albedo.G", "albedo.B"]
    if "normal" in cfg.aovs:
        names += ["normal.X", "normal.Y", "normal.Z"]
    if "denoise_albedo" in cfg.aovs:
        names += ["denoise_albedo.R", "denoise_albedo.G", "denoise_albedo.B"]
    if "denoise_normal" in cfg.aovs:
        names += ["denoise_normal.X", "denoise_normal.Y", "denoise_normal.Z"]
    if "denoise_weight" in cfg.aovs:
        names += ["denoise_weight.W"]
    if "denoise_specular" in cfg.aovs:
        names += ["denoise_specular.W"]
    if "depth" in cfg.aovs:
        names += ["depth.T"]
    if "mask" in cfg.aovs:
        names += [f"mask.{i}" for i in range(len(cfg.mask_shapes))]
    if "denoise_emission" in cfg.aovs:      # accumulated along the path: after the first-hit AOVs
        names += ["denoise_emission.R", "denoise_emission.G", "denoise_emission.B",
                  "denoise_sun.R", "denoise_sun.G", "denoise_sun.B"]
    return names
