"""Albedo recovery and compositing arithmetic (§6.2.2; Debevec 1998).

All functions are plain numpy over plate-grid images: (H, W, 3) float32
radiance in plate units, (H, W) coverage masks in [0, 1].
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iblkit.errors import IblkitError


def irradiance_from_stand_in(render: np.ndarray, stand_in_albedo: np.ndarray | float) -> np.ndarray:
    """Irradiance E from a render of a Lambertian stand-in of known albedo ρ₀.

    A Lambertian surface of albedo ρ under irradiance E has radiance
    L = ρ E / π (the render returns radiance, not irradiance), hence
    E = π L / ρ₀ (the chapter renders ρ₀ = 0.5 gray; Fig. 6.21a). Pixels with
    ρ₀ ≤ 0 give NaN.
    """
    rho = np.asarray(stand_in_albedo, np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        E = np.pi * np.asarray(render, np.float64) / np.where(rho > 0, rho, np.nan)
    return E.astype(np.float32)


def albedo_from_irradiance(plate: np.ndarray, irradiance: np.ndarray, coverage: np.ndarray) -> np.ndarray:
    """The chapter's reflectance = radiance / irradiance, for a Lambertian surface: ρ = π L_plate / E.

    Only where the local scene covers the whole pixel (coverage = 1): there the
    plate pixel is the box mean of ρE/π over a footprint with one texel.
    Elsewhere the result is 0. Values are *not* clamped to [0, 1]: see
    :func:`albedo_out_of_range`.
    """
    cov = np.asarray(coverage) >= 1.0 - 1e-6
    with np.errstate(divide="ignore", invalid="ignore"):
        rho = np.pi * np.asarray(plate, np.float64) / np.asarray(irradiance, np.float64)
    rho = np.where(cov[..., None] & np.isfinite(rho), rho, 0.0)
    return rho.astype(np.float32)


@dataclass
class AlbedoRange:
    """Pixels whose recovered albedo leaves [0, 1] (a sign of wrong lighting or geometry).

    count_above, count_below : pixels with any channel > 1 + tol / < 0 − tol.
    fraction_above : count_above / covered pixels.
    mask : (H, W) bool, the offending pixels.
    median : median albedo over the covered pixels (per channel).
    """

    count_above: int
    count_below: int
    covered: int
    fraction_above: float
    fraction_below: float
    mask: np.ndarray
    median: np.ndarray

    def summary(self) -> dict:
        return {"out_of_range_above_1": self.count_above, "out_of_range_below_0": self.count_below,
                "covered_pixels": self.covered, "fraction_above_1": self.fraction_above,
                "fraction_below_0": self.fraction_below, "median_albedo": self.median.tolist()}


def albedo_out_of_range(albedo: np.ndarray, coverage: np.ndarray, *, tol: float = 0.0) -> AlbedoRange:
    """Count and mask of covered pixels whose albedo is outside [0, 1] in any channel."""
    cov = np.asarray(coverage) >= 1.0 - 1e-6
    a = np.asarray(albedo)
    above = cov & (a > 1.0 + tol).any(-1)
    below = cov & (a < 0.0 - tol).any(-1)
    n = int(cov.sum())
    med = np.median(a[cov], axis=0) if n else np.full(3, np.nan)
    return AlbedoRange(int(above.sum()), int(below.sum()), n, above.sum() / max(n, 1), below.sum() / max(n, 1),
                       above | below, med)


def check_albedo_range(r: AlbedoRange, *, max_fraction: float = 0.2) -> str | None:
    """Raise (exit 3) when albedo > 1 over more than ``max_fraction`` of the local scene; else a warning or None.

    Physically a reflectance cannot exceed 1; a large region above 1 means the
    recovered light is too weak for what the plate shows — typically a sunny
    plate with a probe that lacks the sun (saturated and not recovered), or a
    wrong calibration, camera or ground plane. Smaller regions (a sunlit wall
    that stands inside the ground patch, a specular patch, noise on white
    paint) are reported with their count and mask but do not stop the
    composite.
    """
    if r.covered == 0:
        return None
    if r.fraction_above > max_fraction:
        raise IblkitError(
            f"the recovered albedo exceeds 1 on {r.count_above} of {r.covered} local-scene pixels "
            f"({100 * r.fraction_above:.1f} %, median albedo {np.round(r.median, 3).tolist()}): the light "
            "recovered from the probe is far too weak for the plate",
            hint="is the sun missing from the probe (saturated and not recovered)? run `iblkit sun` or give "
                 "the sun explicitly; else check the calibration, the camera and the ground plane "
                 "(--max-albedo-violation 1 writes albedo.exr and albedo_out_of_range.png anyway)", exit_code=3)
    if r.count_above or r.count_below:
        return (f"albedo outside [0, 1] on {r.count_above} pixels above 1 and {r.count_below} below 0 "
                f"of {r.covered} (mask in albedo_out_of_range.png); not clamped")
    return None


def differential_composite(plate: np.ndarray, with_objects: np.ndarray, without_objects: np.ndarray,
                           object_mask: np.ndarray) -> np.ndarray:
    """Debevec 1998's differential rendering.

    C = M·R_obj + (1 − M)·(P + R_with − R_without) per pixel, with M the
    objects' coverage. A render with objects mixes, in a pixel of coverage
    M, the objects and the local scene: R_with = M·O + (1 − M)·G_with, so
    the same composite is C = P + (R_with − R_without) + M·(R_without − P),
    evaluated in this form so that where the objects have no effect
    (R_with = R_without bit for bit, M = 0) C is the plate *exactly*.
    """
    P = np.asarray(plate, np.float32)
    Rw = np.asarray(with_objects, np.float32)
    R0 = np.asarray(without_objects, np.float32)
    M = np.asarray(object_mask, np.float32)[..., None]
    return P + render_difference(Rw, R0) + M * (R0 - P)


def render_difference(with_objects: np.ndarray, without_objects: np.ndarray, *, ulps: float = 64.0) -> np.ndarray:
    """R_with − R_without, with differences at float32 rounding level set to exactly 0.

    Two renders of different scenes run different compiled kernels, which may
    round a path's value differently (operation order, fused multiply-adds)
    even when the path never meets an object: an ulp or so per sample, which
    the film's float32 sums of hundreds of samples grow to ~10 ulps (measured
    up to 9 on sun-dev's sky at 256 spp). A difference within ``ulps`` × 2⁻²³
    × |R| (64 ulps: 8·10⁻⁶ relative, far below any visible effect) is no
    effect of the objects, and treating it as 0 lets the plate through bit
    for bit.
    """
    Rw = np.asarray(with_objects, np.float32)
    R0 = np.asarray(without_objects, np.float32)
    d = Rw - R0
    tol = np.float32(ulps * 2.0 ** -23) * np.maximum(np.abs(Rw), np.abs(R0))
    return np.where(np.abs(d) <= tol, np.float32(0.0), d)


def full_composite(plate: np.ndarray, with_objects: np.ndarray, without_objects: np.ndarray,
                   object_mask: np.ndarray, local_coverage: np.ndarray) -> np.ndarray:
    """The chapter's composite: the render itself wherever the local scene is modelled.

    On pixels covered by local surfaces (coverage L) the render with the
    objects is used as it is (so the plate is reproduced to the render's
    noise); the rest of the frame (sky, distant scenery, left to the probe)
    is the plate with the objects over it, by the differential formula.
    C = L·R_with + (1 − L)·C_differential.
    """
    L = np.clip(np.asarray(local_coverage, np.float32), 0.0, 1.0)[..., None]
    D = differential_composite(plate, with_objects, without_objects, object_mask)
    return L * np.asarray(with_objects, np.float32) + (1.0 - L) * D


def check_plate_size(plate: np.ndarray, width: int, height: int, path=None) -> None:
    """The plate and the camera must have the same pixel grid."""
    h, w = plate.shape[:2]
    if (w, h) != (int(width), int(height)):
        raise IblkitError(f"the plate is {w}×{h} pixels but the camera is {width}×{height}", path=path,
                          hint="give the camera the plate's size (width, height), or resize/crop the plate "
                               "consistently (a crop moves the principal point)")
