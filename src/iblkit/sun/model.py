"""The sun as a disk light source (§6.2.1, Table 6.7).

The sun is a uniform disk of angular diameter ``diameter_deg`` (0.53° for the
real sun), i.e. a spherical cap of half-angle a = diameter/2 around the
direction s. All radiances are in the probe's units (plate DN/s once the
probe is calibrated).
"""
from __future__ import annotations

import numpy as np

#: The chapter's angular diameter of the sun (degrees).
SUN_DIAMETER_DEG = 0.53


def _half_angle(diameter_deg: float) -> float:
    a = np.radians(float(diameter_deg)) / 2.0
    if not (0.0 < a < np.pi / 4):
        raise ValueError(f"sun diameter must be in (0°, 90°), got {diameter_deg}°")
    return float(a)


def sun_solid_angle(diameter_deg: float = SUN_DIAMETER_DEG) -> float:
    """Solid angle (sr) of a disk of angular diameter 2a: Ω = 2π(1 − cos a)."""
    a = _half_angle(diameter_deg)
    return float(4.0 * np.pi * np.sin(a / 2.0) ** 2)  # = 2π(1 − cos a), without cancellation


def sun_unit_radiance(diameter_deg: float = SUN_DIAMETER_DEG) -> float:
    """Radiance of a disk sun that makes the sun-facing point of a white Lambertian sphere reflect 1.

    The chapter's derivation (rendering equation for Lambertian reflection):

        L_r = (ρ_d/π) ∫_disk L cos θ dω = (ρ_d/π) L ∫₀^{2π}∫₀^{a} cos θ sin θ dθ dφ = ρ_d L sin²a

    so with L_r = ρ_d = 1 the exact unit radiance is **L = 1/sin²a**. The chapter
    approximates sin a ≈ a and gets 1/a² = 46 747 (printed as 46 700) for
    0.53°; the exact value is 46 747.3, i.e. 7·10⁻⁶ higher (1/sin²a ≈ (1 + a²/3)/a²).
    The often-seen π/Ω (neglecting cos θ inside the disk) is 46 747.06.
    All three agree to 3 significant figures for the real sun; the exact one
    is used so that D_sun(s) = 1 holds to rounding for any disk size.
    """
    a = _half_angle(diameter_deg)
    return float(1.0 / np.sin(a) ** 2)


def sun_unit_radiance_chapter(diameter_deg: float = SUN_DIAMETER_DEG) -> float:
    """The chapter's small-angle approximation 1/r² (r = half-angle in radians): 46 747 for 0.53°."""
    a = _half_angle(diameter_deg)
    return float(1.0 / a ** 2)


def sun_radiance(alpha, unit_radiance: float) -> np.ndarray:
    """Full sun radiance from the solved multiplier: L = α · L_unit, shape (3,).

    The chapter: 46 700 × (1.166, 0.973, 0.701) = (54 500, 45 400, 32 700).
    """
    return np.asarray(alpha, dtype=np.float64) * float(unit_radiance)


def orthonormal_basis(s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit vector s (3,) → (s, t, b), a right-handed orthonormal frame with s as the third axis."""
    s = np.asarray(s, dtype=np.float64)
    s = s / np.linalg.norm(s)
    helper = np.array([0.0, 1.0, 0.0]) if abs(s[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    t = np.cross(helper, s)
    t /= np.linalg.norm(t)
    b = np.cross(s, t)
    return s, t, b


def sun_disk_samples(direction, diameter_deg: float = SUN_DIAMETER_DEG, *,
                     rings: int = 16, azimuths: int = 32) -> tuple[np.ndarray, np.ndarray]:
    """Stratified samples of the sun disk: directions (J, 3) and solid angles (J,), J = rings·azimuths.

    Strata are equal-area cells of the spherical cap (uniform in μ = cos θ
    from cos a to 1 and in φ); each sample sits at its cell's midpoint in μ
    and φ. Because the midpoint rule integrates the linear functions μ and
    cos φ exactly, Σ_j ω_j ΔΩ_j = π sin²a · s *exactly*: the irradiance of any
    normal that sees the whole disk is reproduced without error, and only
    the terminator (disk partly below the horizon) is approximated.
    """
    s, t, b = orthonormal_basis(direction)
    a = _half_angle(diameter_deg)
    one_minus_cos_a = 2.0 * np.sin(a / 2.0) ** 2
    mu = 1.0 - one_minus_cos_a * (np.arange(rings) + 0.5) / rings           # ring midpoints in cos θ
    phi = 2.0 * np.pi * (np.arange(azimuths) + 0.5) / azimuths
    phi = phi[None, :] + (np.pi / azimuths) * (np.arange(rings) % 2)[:, None]  # stagger rings
    sin_t = np.sqrt(np.maximum(0.0, 1.0 - mu * mu))[:, None]
    d = (mu[:, None, None] * s + (sin_t * np.cos(phi))[..., None] * t
         + (sin_t * np.sin(phi))[..., None] * b).reshape(-1, 3)
    w = np.full(d.shape[0], 2.0 * np.pi * one_minus_cos_a / (rings * azimuths))
    return d, w


def sun_diffuse_sphere(normals, direction, diameter_deg: float = SUN_DIAMETER_DEG, *,
                       radiance: float | None = None, rings: int = 16, azimuths: int = 32) -> np.ndarray:
    """D_sun: radiance of a white Lambertian surface with normals (…, 3) lit by the disk sun, (…).

    L_r(n) = (L/π) ∫_disk max(0, n·ω) dω, with L = ``radiance`` (default the
    unit radiance, so L_r(s) = 1). Where the whole disk is above the horizon
    (n·s ≥ sin a) this is exactly L sin²a (n·s); where it is wholly below
    (n·s ≤ −sin a) it is 0; in the terminator band in between the integral is
    taken over :func:`sun_disk_samples` (the partly-set sun).
    """
    n = np.asarray(normals, dtype=np.float64)
    shape = n.shape[:-1]
    n = n.reshape(-1, 3)
    s = np.asarray(direction, dtype=np.float64)
    s = s / np.linalg.norm(s)
    a = _half_angle(diameter_deg)
    L = sun_unit_radiance(diameter_deg) if radiance is None else float(radiance)
    cos_ns = n @ s
    out = np.where(cos_ns >= np.sin(a), L * np.sin(a) ** 2 * cos_ns, 0.0)
    band = np.abs(cos_ns) < np.sin(a)
    if band.any():
        d, w = sun_disk_samples(s, diameter_deg, rings=rings, azimuths=azimuths)
        out[band] = (L / np.pi) * (np.maximum(n[band] @ d.T, 0.0) @ w)
    return out.reshape(shape)
