"""An independent reference for sun caustics: a small numpy ray tracer (no Mitsuba, no Dr.Jit).

A sphere (a smooth dielectric with exact Fresnel, or a mirror of constant reflectivity)
rests above the plane y = 0 and is lit by a distant disk light (uniform radiance over a
cone). Parallel bundles of rays, directions uniform in the cone and positions uniform on
the disk of radius R perpendicular to each direction through the sphere's centre, are
followed analytically (ray–sphere intersection, Snell's law, Fresnel's equations for
unpolarised light) with *deterministic* splitting at every dielectric interface (the
reflected and the transmitted ray both go on, weighted F and 1 − F), up to ``max_bounces``
interactions. Whatever leaves the sphere downward is binned where it meets the plane.

The flux through the disk is E_⊥ π R² (E_⊥: the light's irradiance on a surface facing it),
shared equally among the rays, so a bin of area a receives E = Σ w / a.
"""
from __future__ import annotations

import numpy as np


def fresnel_dielectric(cos_i: np.ndarray, eta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unpolarised Fresnel reflectance and cos θ_t for a ray arriving with cos θ_i > 0 at an
    interface of relative index η = n_t / n_i (Born & Wolf §1.5). TIR gives F = 1."""
    sin2_t = (1.0 - cos_i ** 2) / eta ** 2
    tir = sin2_t >= 1.0
    cos_t = np.sqrt(np.clip(1.0 - sin2_t, 0.0, 1.0))
    rs = (cos_i - eta * cos_t) / (cos_i + eta * cos_t)
    rp = (eta * cos_i - cos_t) / (eta * cos_i + cos_t)
    F = np.where(tir, 1.0, 0.5 * (rs ** 2 + rp ** 2))
    return F, cos_t


def _cone_directions(rng, n, axis, half_angle):
    """n unit vectors uniform in the cone of half-angle *half_angle* (rad) around *axis*."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    one_minus_cos = 1.0 - np.cos(half_angle)
    s = rng.random(n) * one_minus_cos
    cos_t = 1.0 - s
    sin_t = np.sqrt(np.clip(s * (2.0 - s), 0.0, None))
    phi = 2 * np.pi * rng.random(n)
    a = np.array([1.0, 0, 0]) if abs(axis[0]) < 0.9 else np.array([0, 1.0, 0])
    t1 = np.cross(axis, a)
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(axis, t1)
    return (np.outer(sin_t * np.cos(phi), t1) + np.outer(sin_t * np.sin(phi), t2) + np.outer(cos_t, axis))


def _orthonormal(d):
    a = np.where(np.abs(d[:, :1]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
    t1 = np.cross(d, a)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    return t1, np.cross(d, t1)


def _hit_sphere(o, d, c, r, inside):
    """Distance to the sphere along unit d: the near root from outside, the far one from inside."""
    oc = o - c
    b = np.einsum("ij,ij->i", oc, d)
    cc = np.einsum("ij,ij->i", oc, oc) - r * r
    disc = b * b - cc
    ok = disc > 0
    sq = np.sqrt(np.where(ok, disc, 0.0))
    t = np.where(inside, -b + sq, -b - sq)
    ok &= t > 1e-9
    return t, ok


def sphere_caustic(center, radius, material, sun_dir, half_angle, irradiance=1.0, *, extent=2.0,
                   bins=200, n_rays=10_000_000, chunk=1_000_000, max_bounces=8, seed=0):
    """Caustic irradiance on y = 0 (W m⁻², shape (bins, bins): rows z, columns x, over
    [−extent, extent]² around the origin) from light that met the sphere at least once.

    material : ("glass", ior) or ("mirror", reflectivity). sun_dir: unit vector toward the light.
    Returns (E, edges, power): power is the flux (W) that reached the plane inside the extent.
    """
    rng = np.random.default_rng(seed)
    c = np.asarray(center, float)
    hist = np.zeros((bins, bins))
    edges = np.linspace(-extent, extent, bins + 1)
    flux_per_ray = irradiance * np.pi * radius ** 2 / n_rays
    kind, param = material
    done = 0
    while done < n_rays:
        n = min(chunk, n_rays - done)
        done += n
        toward = _cone_directions(rng, n, sun_dir, half_angle)
        d = -toward
        t1, t2 = _orthonormal(d)
        rr = radius * np.sqrt(rng.random(n))
        ph = 2 * np.pi * rng.random(n)
        o = c + t1 * (rr * np.cos(ph))[:, None] + t2 * (rr * np.sin(ph))[:, None] - d * (10.0 * radius + 10.0)
        w = np.full(n, flux_per_ray)
        inside = np.zeros(n, bool)
        for bounce in range(max_bounces + 1):
            t, ok = _hit_sphere(o, d, c, radius, inside)
            # rays that left the sphere: bin where they meet the plane (or leave upward); a ray
            # that missed it altogether (bounce 0) is direct light, not a caustic
            gone = ~ok
            if bounce > 0:
                _bin(hist, o[gone], d[gone], w[gone], edges)
            if bounce == max_bounces:
                break
            o, d, w, inside, t = o[ok], d[ok], w[ok], inside[ok], t[ok]
            if len(o) == 0:
                break
            p = o + d * t[:, None]
            nrm = (p - c) / radius
            cos_i = -np.einsum("ij,ij->i", d, nrm)           # > 0 from outside, < 0 from inside
            refl_d = d + 2 * cos_i[:, None] * nrm
            if kind == "mirror":
                o, d, w = p + nrm * 1e-9, refl_d, w * param
                inside = np.zeros(len(o), bool)
                continue
            eta = np.where(inside, 1.0 / param, param)
            ci = np.abs(cos_i)
            F, cos_t = fresnel_dielectric(ci, eta)
            n_side = np.where(inside[:, None], -nrm, nrm)     # normal on the incident side
            trans_d = d / eta[:, None] + (ci / eta - cos_t)[:, None] * n_side
            eps = 1e-9
            # reflected branch stays on its side; transmitted crosses
            o = np.concatenate([p + n_side * eps, p - n_side * eps])
            d = np.concatenate([refl_d, trans_d])
            w = np.concatenate([w * F, w * (1 - F)])
            inside = np.concatenate([inside, ~inside])
            keep = w > 1e-6 * flux_per_ray          # branches below 1e-6 of a ray: ≲ 1e-6 of the flux
            o, d, w, inside = o[keep], d[keep], w[keep], inside[keep]
        # what is left after max_bounces (≲ 1e-4 of the flux) is dropped
    area = (edges[1] - edges[0]) ** 2
    return hist / area, edges, float(hist.sum())


def _bin(hist, o, d, w, edges):
    down = d[:, 1] < 0
    o, d, w = o[down], d[down], w[down]
    t = -o[:, 1] / d[:, 1]
    n = len(edges) - 1
    step = edges[1] - edges[0]
    ix = np.floor((o[:, 0] + t * d[:, 0] - edges[0]) / step).astype(np.int64)
    iz = np.floor((o[:, 2] + t * d[:, 2] - edges[0]) / step).astype(np.int64)
    ok = (ix >= 0) & (ix < n) & (iz >= 0) & (iz < n)
    hist += np.bincount(iz[ok] * n + ix[ok], weights=w[ok], minlength=n * n).reshape(n, n)
