"""The caustic pass: light from distant disk lights through specular chains, by photon tracing.

A path tracer reaches a 0.53° sun after a diffuse vertex and a chain of mirror or glass
vertices only when a BSDF sample happens to leave the chain inside the disk: sparse
fireflies. Traced from the light instead, these paths are easy (Jensen 2001, *Realistic
Image Synthesis Using Photon Mapping*, ch. 9 "caustics photon map"): the sun is one small,
distant disk, so every photon aimed at a specular object is useful.

**Emission.** For each photon a disk light k is picked with probability p_k ∝ its irradiance
and a direction d toward it uniformly in its cone (:meth:`DiskLights.sample`, pdf p(d)); then
one specular object j with probability A_j / ΣA, A_j = π R_j² the cross-section of its
bounding sphere, and a point uniform on the disk of radius R_j through the sphere's centre,
perpendicular to d. The photon starts beyond the scene and travels along −d through that
point. A line meeting m of the bounding spheres is produced with density m / ΣA per unit
area perpendicular to d, so the photon carries the flux

    Φ = L(d) · ΣA / (m · p(d) · N)          (W, per photon; N photons in all)

(radiance L, measured through the plane perpendicular to d: no cosine factor).

**Transport.** A photon whose first hit is not a specular object is dropped (the direct
sunlight is the path tracer's next-event estimate). Through specular objects — mirrors,
smooth dielectrics with Fresnel, and rough conductors or dielectrics whose GGX α is at most
:data:`NARROW_ALPHA` — it follows BSDF samples in importance transport (Veach 1997, §5.2),
and it is deposited at the first non-specular surface, if that is a *receiver*: a Lambertian
(``diffuse``) surface that is a triangle mesh or a rectangle, hit on its front side.

**Density estimation (receiver-space splatting).** Each receiver is cut into cells of edge
≈ h: a rectangle into a K_u × K_v grid of its (u, v) parameterisation, a mesh triangle of
longest edge ℓ into K² congruent sub-triangles, K = ⌈ℓ / h⌉ (the midpoint subdivision of
barycentric space: cell (i, j, upper) with i = ⌊b₁K⌋, j = ⌊b₂K⌋, upper = frac(b₁K) +
frac(b₂K) > 1), so every cell's area A_c = A_triangle / K² is known exactly and the cells
tile the surface whatever its UVs. The estimate of the mean irradiance over a cell is

    E_c = Σ_{photons in c} Φ_i / A_c           (W m⁻²)

and the radiance the path tracer adds at a receiver vertex x with reflectance ρ(x) is
ρ(x) E_c(x) / π. The cell edge shrinks with the photon count,
h = √(ΣA · 256 / N₀) · (N₀ / N)^{1/6} with N₀ = 2²², the rate that balances the blur bias
(∝ h²) against the variance (∝ 1 / (N h²)) as in progressive photon mapping (Hachisuka,
Ogaki & Jensen 2008; Knaus & Zwicker 2011), so the estimate is consistent. Focused
caustics are far denser than that average, so there are :data:`LEVELS` = 3 nested levels
(edges h, h/2, h/4, each cell split into four): a cell is replaced by its children where
it holds ≥ 4 · :data:`MIN_PHOTONS` photons. The parent decides for all its children, so
they integrate to the parent's estimate and the refinement moves no light.

Cells with photons are kept as a sorted table of 64-bit keys (receiver, level, triangle,
cell) with their E_c and photon counts, looked up by binary search (:func:`drjit.binary_search`).

**No double counting.** With the pass on, the integrator leaves out exactly the paths it
covers: a disk light found — by a BSDF sample leaving the chain or by a light sample at a
narrow rough vertex — after a receiver vertex followed by one or more specular vertices
(see :mod:`iblkit.render.integrator`). Other lights (the environment, area lights), other
first diffuse surfaces (plastic, wide rough lobes, spheres, anything not a receiver) keep
plain path tracing.
"""
from __future__ import annotations

import math
import numpy as np

#: a rough conductor or dielectric with GGX α up to this counts as specular for the pass
NARROW_ALPHA = 0.1
#: the photon count at which the cell edge is √(ΣA · 256 / N₀) (see the module docstring)
REFERENCE_PHOTONS = 1 << 22
#: cell levels: edge h, h/2, h/4 (each cell of a level split into four of the next)
LEVELS = 3
#: a finer cell is used where it holds at least this many photons (relative noise ≤ 1/√256 = 6 %)
MIN_PHOTONS = 256
#: photons traced per Dr.Jit launch
BATCH = 1 << 20
#: receivers a map holds (5 bits of the cell key)
MAX_RECEIVERS = 31
#: specular vertices a photon may pass before it is dropped
MAX_CHAIN = 12

SPECULAR_MATERIALS = ("mirror", "glass")


def is_specular_material(m) -> bool:
    """True for the scene materials the caustic pass carries photons through (a material table
    as the scene schema has it, defaults filled or not, or its type name)."""
    if isinstance(m, str):
        m = {"type": m}
    if not isinstance(m, dict):
        return False
    t = m.get("type")
    if t in SPECULAR_MATERIALS:
        return True
    if t in ("conductor", "dielectric"):
        return float(m.get("roughness", 0.0)) <= NARROW_ALPHA
    return False


def caustic_pass_applies(mode: str, has_disk_light: bool, materials) -> bool:
    """Whether ``render.caustics`` = *mode* runs the caustic pass: "photon", or "auto" with a disk
    light and a specular material among *materials* (the pass needs both to do anything)."""
    if mode not in ("auto", "photon"):
        return False
    return bool(has_disk_light) and any(is_specular_material(m) for m in materials)


def is_receiver_material(m: dict) -> bool:
    """True for the materials the pass deposits on (Lambertian: radiance = ρ E / π exactly)."""
    return m["type"] == "diffuse"


def cell_size(total_cross_section: float, n_photons: int) -> float:
    """Cell edge h (m) for *n_photons* over a beam of cross-section ΣA (m²); see the module docstring."""
    h0 = math.sqrt(total_cross_section * 256.0 / REFERENCE_PHOTONS)
    return h0 * (REFERENCE_PHOTONS / float(n_photons)) ** (1.0 / 6.0)


class Receiver:
    """One receiver shape and its cells: ``kind`` "rect" (Ku × Kv grid of uv) or "mesh"."""

    def __init__(self, shape, kind, area=0.0, ku=1, kv=1, k_tri=None, cell_area_tri=None):
        self.shape, self.kind = shape, kind
        self.area, self.ku, self.kv = float(area), int(ku), int(kv)      # rect: area (m²), grid
        self.k_tri, self.cell_area_tri = k_tri, cell_area_tri            # mesh: K and A_t/K² per triangle


class CausticMap:
    """The caustic pass's result: E_c per cell, looked up at receiver vertices.

    keys : sorted UInt64 cell keys (Dr.Jit); values : their irradiance E_c (RGB, W m⁻²).
    lookup : the :class:`DiskLights` whose caustics this map holds (the integrator skips
    exactly this lookup on covered paths). specular : the shapes photons pass through.
    power : the flux deposited (W, RGB); n_deposited : photons deposited.
    (A plain class, not a dataclass: Dr.Jit's loops would take a dataclass for loop state.)
    """

    def __init__(self, keys, values, receivers, specular, lookup, cell_size, n_photons):
        self.keys, self.values = keys, values
        self.receivers, self.specular, self.lookup = receivers, specular, lookup
        self.cell_size, self.n_photons = float(cell_size), int(n_photons)
        self.counts = None             # photons per cell (UInt32)
        self.n_deposited = 0
        self.power = np.zeros(3)
        self.seconds = 0.0

    # ---- keys (shared by the photon pass and the lookup): receiver 5 bits | level 2 | triangle 24 |
    # i 16 | j 16 | upper 1
    def cell_key(self, si, prim_uv, active, level: int = 0):
        """(key, cell area, is-a-receiver) of the level-*level* cell (edge h / 2^level) holding *si*."""
        mi, dr = _md()
        key = mi.UInt64(0)
        area = mi.Float(0.0)
        ok = mi.Bool(False)
        s = 1 << level
        for r, rec in enumerate(self.receivers):
            is_r = active & (si.shape == mi.ShapePtr(rec.shape))
            hi = (mi.UInt64(r + 1) << 59) | (mi.UInt64(level) << 57)
            if rec.kind == "rect":
                ku, kv = rec.ku * s, rec.kv * s
                i = mi.UInt32(dr.clip(mi.Int32(dr.floor(si.uv.x * ku)), 0, ku - 1))
                j = mi.UInt32(dr.clip(mi.Int32(dr.floor(si.uv.y * kv)), 0, kv - 1))
                k = hi | (mi.UInt64(i) << 17) | (mi.UInt64(j) << 1)
                a = mi.Float(rec.area / (ku * kv))
            else:
                prim = si.prim_index
                K = dr.gather(mi.UInt32, rec.k_tri, prim, is_r) * s
                Kf = mi.Float(K)
                fi, fj = prim_uv.x * Kf, prim_uv.y * Kf
                i = dr.minimum(mi.UInt32(dr.maximum(dr.floor(fi), 0.0)), K - 1)
                j = dr.minimum(mi.UInt32(dr.maximum(dr.floor(fj), 0.0)), K - 1)
                upper = (fi - mi.Float(i)) + (fj - mi.Float(j)) > 1.0
                k = hi | (mi.UInt64(prim) << 33) | (mi.UInt64(i) << 17) | (mi.UInt64(j) << 1) | \
                    dr.select(upper, mi.UInt64(1), mi.UInt64(0))
                a = dr.gather(mi.Float, rec.cell_area_tri, prim, is_r) / float(s * s)
            key = dr.select(is_r, k, key)
            area = dr.select(is_r, a, area)
            ok |= is_r
        return key, area, ok

    def is_receiver(self, shape):
        mi, _ = _md()
        hit = mi.Bool(False)
        for rec in self.receivers:
            hit |= shape == mi.ShapePtr(rec.shape)
        return hit

    def is_specular(self, shape):
        mi, _ = _md()
        hit = mi.Bool(False)
        for sh in self.specular:
            hit |= shape == mi.ShapePtr(sh)
        return hit

    def irradiance(self, si, prim_uv, active):
        """E_c at the receiver point *si* (0 off the receivers or where no photon came).

        A cell is split into its four children of the next level where it holds at least
        4 · :data:`MIN_PHOTONS` photons (so each child holds about ≥ MIN_PHOTONS). The decision
        is the parent's, shared by all its children, so the children's estimates integrate to
        the parent's: the refinement moves no light, it only sharpens where photons are dense.
        """
        mi, dr = _md()
        n = dr.width(self.keys)
        E = mi.Color3f(0.0)
        if n == 0:
            return E, mi.Bool(False)
        refine = mi.Bool(active)
        found0 = mi.Bool(False)
        parent = mi.UInt32(0)
        for level in range(LEVELS):
            if level > 0:
                refine &= parent >= 4 * MIN_PHOTONS
            key, _, ok = self.cell_key(si, prim_uv, refine, level)
            idx = dr.binary_search(0, n - 1, lambda i: dr.gather(mi.UInt64, self.keys, i, ok) < key)
            found = ok & (dr.gather(mi.UInt64, self.keys, idx, ok) == key)
            v = dr.gather(mi.Color3f, self.values, idx, found)
            E = dr.select(refine, dr.select(found, v, 0.0), E)
            parent = dr.select(found, dr.gather(mi.UInt32, self.counts, idx, found), 0)
            if level == 0:
                found0 = found
                refine &= found
        return E, found0

    def radiance(self, si, prim_uv, bsdf, active):
        """ρ(x) E_c(x) / π toward ``si.wi`` (the Lambertian receiver's reflected caustic light)."""
        mi, dr = _md()
        front = active & (mi.Frame3f.cos_theta(si.wi) > 0.0)
        E, found = self.irradiance(si, prim_uv, front)
        rho = bsdf.eval_diffuse_reflectance(si, found)
        return dr.select(found, mi.Spectrum(E) * rho * dr.inv_pi, 0.0)


def _md():
    from iblkit._mitsuba import mitsuba
    import drjit
    return mitsuba(), drjit


def _receiver(shape, h: float) -> Receiver | None:
    """The cells of one receiver shape (None for shapes with no exact cell areas: spheres, …)."""
    mi, dr = _md()
    st = shape.shape_type()
    if st == int(mi.ShapeType.Rectangle):
        M = np.array(mi.traverse(shape)["to_world"].matrix, dtype=np.float64).reshape(4, 4)
        du, dv = 2.0 * M[:3, 0], 2.0 * M[:3, 1]          # local [-1, 1]² ↔ uv ∈ [0, 1]²
        lu, lv = float(np.linalg.norm(du)), float(np.linalg.norm(dv))
        ku = int(min(max(math.ceil(lu / h), 1), 1 << 13))      # ≤ 2^15 cells a side at the finest level
        kv = int(min(max(math.ceil(lv / h), 1), 1 << 13))
        return Receiver(shape, "rect", area=float(np.linalg.norm(np.cross(du, dv))), ku=ku, kv=kv)
    if shape.is_mesh() and st == int(mi.ShapeType.Mesh):
        p = mi.traverse(shape)
        V = np.array(p["vertex_positions"], dtype=np.float64).reshape(-1, 3)
        F = np.array(p["faces"], dtype=np.int64).reshape(-1, 3)
        if len(F) >= (1 << 24):
            return None
        a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
        edge = np.max([np.linalg.norm(b - a, axis=1), np.linalg.norm(c - b, axis=1),
                       np.linalg.norm(a - c, axis=1)], axis=0)
        K = np.clip(np.ceil(edge / h), 1, 1 << 13).astype(np.uint32)
        area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
        return Receiver(shape, "mesh", k_tri=mi.UInt32(K), cell_area_tri=mi.Float(area / K.astype(np.float64) ** 2))
    return None


def _bounding_sphere(shape) -> tuple[np.ndarray, float]:
    bb = shape.bbox()
    lo, hi = np.array(bb.min, float), np.array(bb.max, float)
    return tuple(float(x) for x in (lo + hi) / 2), float(np.linalg.norm(hi - lo) / 2) * 1.0001


def build_caustic_map(scene, lookup, specular: list, receivers: list, n_photons: int, seed: int = 0,
                      max_chain: int = MAX_CHAIN) -> CausticMap:
    """Trace *n_photons* from the disk lights of *lookup* (a :class:`DiskLights`) through the
    *specular* shapes onto the *receivers* (shapes) of the Mitsuba *scene*; see the module docstring.
    """
    import time
    mi, dr = _md()
    t0 = time.perf_counter()
    spheres = [_bounding_sphere(s) for s in specular]
    cross = [math.pi * r * r for _, r in spheres]
    total = float(sum(cross))
    h = cell_size(total, n_photons)
    # the key has 5 bits for the receiver: beyond 31 receivers the rest stay plain path traced
    recs = [r for r in (_receiver(s, h) for s in receivers) if r is not None][:MAX_RECEIVERS]
    cmap = CausticMap(keys=mi.UInt64(), values=mi.Color3f(), receivers=recs, specular=list(specular),
                      lookup=lookup, cell_size=h, n_photons=int(n_photons))
    if not recs or not spheres:
        return cmap
    bb = scene.bbox()
    far = float(np.linalg.norm(np.array(bb.max) - np.array(bb.min))) + 1.0
    from iblkit import progress
    keys, vals = [], []
    with progress.bar(total=int(n_photons), desc="caustic photons", unit="photon") as bar:
        for b, done in enumerate(range(0, int(n_photons), BATCH)):
            n = min(BATCH, int(n_photons) - done)
            k, e, ok = _trace_batch(scene, cmap, spheres, total, far, n, n_photons, seed, b, max_chain)
            dr.eval(k, e, ok)          # one kernel for all outputs
            ok = np.array(ok, dtype=bool)
            e0 = np.stack([np.array(e.x, dtype=np.float64), np.array(e.y, dtype=np.float64),
                           np.array(e.z, dtype=np.float64)], axis=1)[ok]
            for level, kl in enumerate(k):       # a level-l cell has 1/4^l of the area
                keys.append(np.array(kl, dtype=np.uint64)[ok])
                vals.append(e0 * float(4 ** level))
            bar.update(n)
    K = np.concatenate(keys)
    Vv = np.concatenate(vals)
    uniq, inv = np.unique(K, return_inverse=True)
    sums = np.stack([np.bincount(inv, weights=Vv[:, c], minlength=len(uniq)) for c in range(3)], axis=1)
    cmap.keys = mi.UInt64(uniq)
    cmap.counts = mi.UInt32(np.bincount(inv, minlength=len(uniq)).astype(np.uint32))
    cmap.values = mi.Color3f(*(sums[:, c].astype(np.float32) for c in range(3)))
    level0 = ((K >> np.uint64(57)) & np.uint64(3)) == 0
    cmap.n_deposited = int(level0.sum())
    cmap.power = _deposited_power(cmap, K[level0], Vv[level0])
    cmap.seconds = time.perf_counter() - t0
    return cmap


def _deposited_power(cmap, K, V) -> np.ndarray:
    """Σ E_c A_c: the flux (W, RGB) the photons left on the receivers (for checks and reports)."""
    mi, _ = _md()
    rid = (K >> np.uint64(59)).astype(np.int64) - 1
    area = np.zeros(len(K))
    for r, rec in enumerate(cmap.receivers):
        sel = rid == r
        if rec.kind == "rect":
            area[sel] = rec.area / (rec.ku * rec.kv)
        else:
            prim = ((K[sel] >> np.uint64(33)) & np.uint64((1 << 24) - 1)).astype(np.int64)
            area[sel] = np.array(rec.cell_area_tri, dtype=np.float64)[prim]
    return (V * area[:, None]).sum(axis=0)


def _trace_batch(scene, cmap, spheres, total, far, n, n_all, seed, batch, max_chain):
    """One launch of *n* photons: (key, E contribution Φ/A_c, deposited?) per photon."""
    mi, dr = _md()
    # opaque: the batch and the seed do not become literals (one compiled kernel for all batches)
    idx = dr.arange(mi.UInt64, n) + dr.opaque(mi.UInt64, batch * BATCH)
    rng = mi.PCG32(n, dr.opaque(mi.UInt64, ((seed * 0x9E3779B97F4A7C15) + 0x632BE59BD9B4E019) % (1 << 64)), idx)
    lk = cmap.lookup
    u1 = rng.next_float32()
    u2 = mi.Point2f(rng.next_float32(), rng.next_float32())
    d, pdf = lk.sample(None, u1, u2, mi.Bool(True))          # toward the light
    Le = lk.eval(None, d, mi.Bool(False), mi.Bool(True))
    # one specular object ∝ its cross-section, a point on its disk ⊥ d
    uj = rng.next_float32()
    cdf = np.cumsum([math.pi * r * r for _, r in spheres]) / total
    c = mi.Point3f(*spheres[-1][0])
    rad = mi.Float(spheres[-1][1])
    for j in range(len(spheres) - 2, -1, -1):
        pick = uj < float(cdf[j])
        c = dr.select(pick, mi.Point3f(*spheres[j][0]), c)
        rad = dr.select(pick, spheres[j][1], rad)
    fr = mi.Frame3f(d)
    r = rad * dr.sqrt(rng.next_float32())
    s, co = dr.sincos(dr.two_pi * rng.next_float32())
    q = c + fr.s * (r * co) + fr.t * (r * s)
    m = mi.Float(0.0)                                     # bounding spheres the line meets
    for cj, rj in spheres:
        v = q - mi.Point3f(*cj)
        m += dr.select(dr.squared_norm(v - d * dr.dot(v, d)) <= rj * rj, 1.0, 0.0)
    w = Le * (total / (dr.maximum(m, 1.0) * pdf * float(n_all)))
    ray = mi.Ray3f(q + d * far, -d)
    return _transport(scene, cmap, ray, mi.Spectrum(w), (pdf > 0.0) & (m > 0.0), rng, max_chain)


def _transport(scene, cmap, ray, throughput, active, rng, max_chain):
    """Follow photons through the specular shapes to their first other surface; deposit there."""
    global mi, dr
    mi, dr = _md()
    return _transport_loop(scene, cmap, ray, throughput, active, rng, max_chain)


mi = None   # set by _transport (@dr.syntax functions see module globals, not closures)
dr = None


def _syntax(f):
    import drjit
    return drjit.syntax(f)


@_syntax
def _transport_loop(scene, cmap, ray, throughput, active, rng, max_chain):
    ctx = mi.BSDFContext(mi.TransportMode.Importance)
    ray = mi.Ray3f(ray)
    beta = mi.Spectrum(throughput)
    active = mi.Bool(active)
    chain = mi.UInt32(0)
    key = mi.UInt64(0)
    E = mi.Color3f(0.0)
    deposited = mi.Bool(False)
    key1 = mi.UInt64(0)        # the same point's cells at the finer levels (LEVELS = 3)
    key2 = mi.UInt64(0)
    while dr.hint(active, include=[rng], label="caustic photons"):
        pi = scene.ray_intersect_preliminary(ray, coherent=False, active=active)
        si = pi.compute_surface_interaction(ray, mi.RayFlags.All, active)
        valid = active & si.is_valid()
        spec = valid & cmap.is_specular(si.shape)
        # deposit at the first non-specular surface after a specular chain (front side only)
        land = valid & ~spec & (chain > 0) & (dr.dot(ray.d, si.n) < 0.0)
        k, area, is_rec = cmap.cell_key(si, pi.prim_uv, land)
        land &= is_rec & (area > 0.0)
        key = dr.select(land, k, key)
        E = dr.select(land, mi.Color3f(beta.x, beta.y, beta.z) / area, E)
        deposited |= land
        key1 = dr.select(land, cmap.cell_key(si, pi.prim_uv, land, 1)[0], key1)
        key2 = dr.select(land, cmap.cell_key(si, pi.prim_uv, land, 2)[0], key2)
        go = spec & (chain < max_chain)
        bsdf = si.bsdf(ray)
        bs, bw = bsdf.sample(ctx, si, rng.next_float32(), mi.Point2f(rng.next_float32(), rng.next_float32()), go)
        beta *= bw
        ray = si.spawn_ray(si.to_world(bs.wo))
        chain += 1
        active = go & (dr.max(bw) > 0.0)
    return [key, key1, key2], E, deposited


def irradiance_along(scene, cmap: CausticMap, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """E_c (N, 3) where the rays ``origins + t directions`` (N×3 arrays) first meet a receiver
    (0 where they meet none, or a cell no photon reached): the caustic map read back for checks."""
    mi, dr = _md()
    o = np.asarray(origins, np.float32)
    d = np.asarray(directions, np.float32)
    ray = mi.Ray3f(mi.Point3f(*o.T), mi.Vector3f(*d.T))
    pi = scene.ray_intersect_preliminary(ray)
    si = pi.compute_surface_interaction(ray, mi.RayFlags.All)
    E, _ = cmap.irradiance(si, pi.prim_uv, si.is_valid())
    return np.stack([np.array(E.x), np.array(E.y), np.array(E.z)], axis=1)
