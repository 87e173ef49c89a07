"""The light-lookup interface: light that reaches the scene from outside its geometry.

Every kind of light the integrator does not find as a Mitsuba emitter goes
through one small interface, so a new kind of light adds a lookup, not a new
integrator. A lookup answers, for a wavefront of rays (all Dr.Jit arrays):

* ``eval(p, d, camera_ray, active) → Spectrum``: the radiance arriving at the
  point ``p`` from direction ``d`` (unit, pointing away from ``p``) when the
  ray ``p + t d`` leaves the scene's geometry. ``camera_ray`` is true on
  primary rays, so ``illum`` lights can hide from the camera.
* ``sample(p, u1, u2, active) → (d, pdf)``: a direction toward the light from
  ``p`` and its solid-angle density (0 where it cannot sample).
* ``pdf(p, d, active) → Float``: the density with which ``sample`` would have
  produced ``d`` at ``p`` (for multiple importance sampling, Veach 1997 ch. 9).
* ``select_weight``: a (scalar) power estimate; the integrator samples every
  lookup at every non-delta vertex, so it is informational.

A distant light (the sun, extracted disk lights, :class:`DiskLights`)
ignores ``p``; a positional one (an incident light field: intersect the line
``p + t d`` with the capture plane; probes projected onto a proxy) uses it.
The distant map itself stays a Mitsuba ``envmap`` emitter (its
importance sampling is Mitsuba's), as do area lights.

Kinds of ``environment`` in a scene file other than a map or a constant are
built by a factory named in :data:`ENVIRONMENT_KINDS` (``module:function``),
imported only when a scene uses that kind; the factory takes the validated
environment dict and the whole scene spec and returns a list of lookups.
"""
from __future__ import annotations

import importlib
import math
from dataclasses import dataclass

import numpy as np

from iblkit.errors import IblkitError

#: environment kind → "module:function" building its lookups (see module docstring)
ENVIRONMENT_KINDS: dict[str, str] = {"probes": "iblkit.fiatlux.lookup:probes_environment"}


def register_environment_kind(kind: str, factory: str) -> None:
    """Name the factory (``"package.module:function"``) that builds lookups for *kind*."""
    ENVIRONMENT_KINDS[kind] = factory


def lookups_for_environment(env: dict, spec: dict, source=None) -> list:
    """The lookups of a positional environment kind, or a clear refusal if none is known."""
    kind = env["kind"]
    target = ENVIRONMENT_KINDS.get(kind)
    if target is None:
        raise IblkitError(f"environment kind '{kind}' ({_KIND_WORDS.get(kind, kind)}) is read and validated, "
                          "but this version of iblkit cannot render it yet", path=source,
                          hint="use a distant map (environment.file) or a constant for now")
    mod, fn = target.split(":")
    return list(getattr(importlib.import_module(mod), fn)(env, spec))


_KIND_WORDS = {"ilf": "an incident light field", "probes": "light probes projected onto a proxy"}


class LightLookup:
    """Base of the light-lookup interface (see the module docstring); subclasses override all four."""

    select_weight: float = 1.0

    def eval(self, p, d, camera_ray, active):  # pragma: no cover - interface
        raise NotImplementedError

    def sample(self, p, u1, u2, active):  # pragma: no cover - interface
        raise NotImplementedError

    def pdf(self, p, d, active):  # pragma: no cover - interface
        raise NotImplementedError


@dataclass
class DiskLight:
    """A distant light of uniform radiance over a cone (the sun, or an extracted light).

    direction : unit vector toward the light (world frame).
    one_minus_cos : 1 − cos(half-angle), kept in float64 (≈1e-5 for the sun: cos α itself
        would lose 0.6 % of the solid angle in float32).
    radiance : RGB radiance inside the cone.
    illum : light the scene but stay invisible to camera rays.
    """

    direction: tuple
    one_minus_cos: float
    radiance: tuple
    illum: bool = False

    @property
    def solid_angle(self) -> float:
        return 2.0 * math.pi * self.one_minus_cos

    @property
    def irradiance(self) -> np.ndarray:
        return np.asarray(self.radiance, float) * self.solid_angle


def luminance(rgb) -> float:
    """Rec. 709 luminance of an RGB triple."""
    r, g, b = (float(x) for x in rgb)
    return 0.2126 * r + 0.7152 * g + 0.0722 * b


class DiskLights(LightLookup):
    """Distant disk lights: pick one ∝ its irradiance luminance, then a direction uniformly in its cone.

    pdf(d) = Σ_k p_k [d ∈ cone_k] / Ω_k with Ω_k = 2π(1 − cos α_k): the shadow ray sees the
    true angular size (correct penumbrae). Independent of the position ``p``.
    """

    def __init__(self, lights: list[DiskLight]):
        from iblkit._mitsuba import mitsuba
        import drjit
        self.mi, self.dr = mitsuba(), drjit
        self.lights = list(lights)
        w = np.array([max(luminance(s.irradiance), 1e-30) for s in self.lights])
        self.select = (w / w.sum()).tolist()
        self.select_weight = float(sum(luminance(s.irradiance) for s in self.lights))

    def eval(self, p, d, camera_ray, active):
        return self._eval_pdf(d, camera_ray)[0]

    def pdf(self, p, d, active):
        return self._eval_pdf(d, self.mi.Bool(False))[1]

    def _eval_pdf(self, d, camera_ray):
        mi, dr = self.mi, self.dr
        Ls = mi.Spectrum(0.0)
        pdf = mi.Float(0.0)
        for k, s in enumerate(self.lights):
            c = mi.Vector3f(*s.direction)
            # 1 − cos = |d − c|²/2 for unit vectors: robust where cos α ≈ 1 − 1e-5
            inside = dr.squared_norm(d - c) <= mi.Float(2.0 * s.one_minus_cos)
            seen = inside if not s.illum else inside & ~camera_ray
            Ls += dr.select(seen, mi.Spectrum(*s.radiance), 0.0)
            pdf += dr.select(inside, self.select[k] / s.solid_angle, 0.0)
        return Ls, pdf

    def sample(self, p, u1, u2, active):
        mi, dr = self.mi, self.dr
        cdf = np.cumsum(self.select)
        one_minus_cos = mi.Float(self.lights[-1].one_minus_cos)
        axis = mi.Vector3f(*self.lights[-1].direction)
        for k in range(len(self.lights) - 2, -1, -1):
            pick = u1 < float(cdf[k])
            one_minus_cos = dr.select(pick, self.lights[k].one_minus_cos, one_minus_cos)
            axis = dr.select(pick, mi.Vector3f(*self.lights[k].direction), axis)
        s = u2.x * one_minus_cos                       # 1 − cos θ, uniform in the cone
        sin_t = dr.safe_sqrt(s * (2.0 - s))
        sp, cp = dr.sincos(dr.two_pi * u2.y)
        local = mi.Vector3f(sin_t * cp, sin_t * sp, 1.0 - s)
        d = dr.normalize(mi.Frame3f(axis).to_world(local))
        return d, self.pdf(p, d, active)
