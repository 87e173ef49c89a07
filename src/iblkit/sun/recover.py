"""Recovering a saturated sun from a diffuse gray sphere: the whole of §6.2.1 in one call.

Inputs are calibrated images (:func:`calibrate_sun_inputs`): the mirror-ball
probe as environment radiance (divided by the mirror's reflectivity) and the
gray sphere as a *white* sphere (divided by the paint's reflectance), both
multiplied by the 200 mm lens's transmission ratio, i.e. both in plate units.
Directions are in the probe's frame (for the shared shoots, the world frame).
"""
from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage

from iblkit.capture import assemble_shoot
from iblkit.errors import IblkitError
from iblkit.sun.detect import (SunDetection, angle_between_deg, detect_sun, disk_footprint_mask, saturated_regions,
                               solar_direction)
from iblkit.sun.fill import harmonic_fill
from iblkit.sun.inputs import Spheres, checked_spheres, unit_direction
from iblkit.sun.model import SUN_DIAMETER_DEG, sun_diffuse_sphere, sun_radiance, sun_unit_radiance
from iblkit.sun.paint import sun_probe_image
from iblkit.sun.result import SunResult, truth_check
from iblkit.sun.solve import (alpha_region_mean, alpha_weighted_least_squares, shading_direction,
                              sun_fit_pixels, verify_sun)

#: Verification RMS (relative to the mean, per pixel) above which the result is flagged: the chapter
#: reaches < 2 %; sensor noise of a well-exposed sphere adds about 1 %.
VERIFY_RMS_WARN = 0.05


def calibrate_sun_inputs(probe, gray, mirror_reflectivity, gray_reflectance, lens_ratio):
    """The chapter's radiometry: probe·lens/mirror_reflectivity and gray·lens/gray_reflectance (float32).

    Makes the mirror ball a perfect mirror and the gray sphere a perfect white
    one, both in the units of the plate (the 24 mm lens).
    """
    lens = np.asarray(lens_ratio, dtype=np.float64).reshape(-1)
    mir = np.asarray(mirror_reflectivity, dtype=np.float64).reshape(-1)
    refl = np.asarray(gray_reflectance, dtype=np.float64).reshape(-1)
    for name, v in (("lens_ratio", lens), ("mirror_reflectivity", mir), ("gray_reflectance", refl)):
        if v.size not in (1, 3) or not np.all(np.isfinite(v)) or np.any(v <= 0):
            raise IblkitError(f"calibration {name} must be one or three positive numbers, got {v.tolist()}",
                              path=name, hint="e.g. mirror_reflectivity 0.632,0.647,0.653")
    p = (np.asarray(probe, dtype=np.float64)[..., :3] * (lens / mir)).astype(np.float32)
    g = (np.asarray(gray, dtype=np.float64)[..., :3] * (lens / refl)).astype(np.float32)
    return p, g


@dataclass
class _SunDirection:
    """Step 1's answer: the direction used, where it came from, and what the other sources say."""
    det: SunDetection                   # the saturated regions' disk-footprint detection
    detection: dict                     # regions considered and which was chosen (SunResult.detection)
    solar: np.ndarray | None            # the solar position's direction
    solar_info: dict | None
    s: np.ndarray | None = None         # the direction used
    source: str | None = None           # "detected", "given", "solar" or None
    centroid: np.ndarray | None = None  # the chapter's centroid estimate (detected only)
    footprint: np.ndarray | None = None  # the footprint fit (detected only)


def _least_squares_weights(d_complete):
    """1 / D_complete (relative errors count alike), floored far below the sphere's brightest pixel."""
    return 1.0 / np.maximum(d_complete, 1e-30 + 1e-6 * float(np.nanmax(d_complete)))


def _choose_by_gray_sphere(det: SunDetection, sp: Spheres, *, max_candidates: int = 6, accept: float = 0.5):
    """Among saturated regions that a disk of ``diameter_deg`` could all have made (a small glint can
    have the sun's footprint exactly), pick the one whose sun best explains the gray sphere.

    Each candidate's D_sun is fitted (α by weighted least squares) to D_complete − D_incomplete, with
    D_incomplete from the probe with every never-recorded pixel filled; the candidate with the smallest
    verification RMS wins. With one candidate the detection is returned unchanged.
    """
    cands = [r for r in det.regions if r.get("footprint_pixels") is not None
             and r["relative_mismatch"] <= accept]
    cands = sorted(cands, key=lambda r: (r["relative_mismatch"], -r["pixels"]))[:max_candidates]
    if len(cands) < 2:
        return det
    d_inc = sp.diffuse(harmonic_fill(sp.probe, sp.never_recorded, valid=sp.on_ball))
    d_complete = sp.d_complete()
    d_diff = d_complete - d_inc
    weights = _least_squares_weights(d_complete)
    scored = []
    for r in cands:
        dk = det if r["label"] == det.region_label else detect_sun(det.labels == r["label"], sp.diameter_deg)
        if not dk.found:
            continue
        ds, fit = _sun_sphere(sp, dk.direction)
        if fit.sum() < 64:
            r["gray_sphere_rms"] = None
            continue
        alpha, _ = alpha_weighted_least_squares(ds, d_diff, np.broadcast_to(weights, d_diff.shape), fit)
        rms = verify_sun(d_inc, ds, np.maximum(alpha, 0.0), d_complete, sp.verify_mask).rms
        r["gray_sphere_rms"] = round(float(rms), 5)
        scored.append((rms, r, dk))
    if not scored:
        return det
    rms, best, dk = min(scored, key=lambda t: t[0])
    if dk is det:
        return det
    for r in det.regions:
        r["chosen"] = r is best
    reason = (f"{len(cands)} saturated regions fit a {sp.diameter_deg}° disk; region at (row, col) "
              f"({best['pixel_rc'][0]:.2f}, {best['pixel_rc'][1]:.2f}) chosen: its sun explains the gray sphere "
              f"best (RMS {100 * rms:.2f} %, the footprint's first choice "
              f"{100 * next(t[0] for t in scored if t[2] is det):.2f} %)" if any(t[2] is det for t in scored)
              else f"region at ({best['pixel_rc'][0]:.2f}, {best['pixel_rc'][1]:.2f}) chosen by the gray sphere")
    labels = det.labels
    return dataclasses.replace(dk, labels=labels, region_label=best["label"], regions=det.regions, reason=reason)


def _solar_position(solar):
    """(direction, info) of the sun at the shoot's time and place (NREL SPA), or (None, None)."""
    if solar is None:
        return None, None
    try:
        s_solar, info = solar_direction(solar["time"], float(solar["latitude"]), float(solar["longitude"]),
                                        float(solar.get("north_yaw_deg", 0.0)))
    except (KeyError, ValueError, TypeError) as e:
        raise IblkitError(f"cannot compute the solar position: {e}", path="solar",
                          hint="give --time ISO8601 --lat DEG --lon DEG [--north-yaw DEG]") from None
    return s_solar, dict(info, direction=[float(x) for x in s_solar])


def _detect_direction(sp: Spheres, direction, solar, notes) -> _SunDirection:
    """Step 1, the sun's direction: a given one, else the disk fit of the saturated region (the gray
    sphere choosing among regions that fit equally), else the solar position; each cross-checked."""
    det = detect_sun(sp.never_recorded, sp.diameter_deg)
    if direction is None and det.found:
        det = _choose_by_gray_sphere(det, sp)
    s_solar, solar_info = _solar_position(solar)
    found = _SunDirection(det=det, detection={"reason": det.reason, "regions": det.regions}, solar=s_solar,
                          solar_info=solar_info)
    if direction is not None:
        found.s, found.source = unit_direction(direction), "given"
    elif det.found:
        found.s, found.source = det.direction, "detected"
        found.centroid, found.footprint = det.centroid_direction, det.direction
    elif s_solar is not None:
        found.s, found.source = s_solar, "solar"
        notes.append("no sun region detected; using the solar position")
    if found.s is not None and s_solar is not None and found.source != "solar":
        solar_info["angle_to_used_direction_deg"] = angle_between_deg(found.s, s_solar)
    if found.source == "detected" and s_solar is not None:
        solar_info["angle_to_detected_deg"] = angle_between_deg(det.direction, s_solar)
    return found


def _direction_warnings(found: _SunDirection, diameter_deg) -> list[str]:
    """Signs that the direction used is wrong: far from the solar position or from the saturated region."""
    warn: list[str] = []
    info = found.solar_info
    if info is not None and info.get("angle_to_used_direction_deg", 0.0) > 5.0:
        warn.append(f"the solar position (time, place, north yaw) is {info['angle_to_used_direction_deg']:.1f}° "
                    f"from the {found.source} sun direction: check the time zone, the coordinates and --north-yaw")
    if found.source in ("given", "solar") and found.det.found:
        off = angle_between_deg(found.s, found.det.direction)
        found.detection["angle_to_used_direction_deg"] = off
        if off > max(1.0, 2.0 * float(diameter_deg)):
            warn.append(f"the {found.source} sun direction is {off:.2f}° from the saturated region the probe "
                        f"shows ({found.det.reason}); the probe's frame or the direction may be wrong")
    return warn


def _sunless_result(sp: Spheres, found: _SunDirection, unit: float, notes) -> SunResult:
    """No sun anywhere (overcast): the probe unchanged, verified as it is against the gray sphere."""
    m, zero = sp.m, np.zeros(3)
    d_complete, d_inc = sp.d_complete(), sp.diffuse(sp.probe)
    ver = verify_sun(d_inc, np.zeros((m, m)), zero, d_complete, sp.verify_mask)
    return SunResult(found=False, direction=None, diameter_deg=float(sp.diameter_deg), radiance=zero,
                     alpha=zero, unit_radiance=unit, rms_error=ver.rms,
                     method=f"no sun found ({found.det.reason}); probe unchanged",
                     rms_error_block=ver.rms_block, rms_error_per_channel=ver.rms_per_channel,
                     verification_bias=ver.mean_bias, detection=found.detection, solar=found.solar_info,
                     notes=notes, probe_nosun=sp.probe, probe_complete=sp.probe.copy(), d_incomplete=d_inc,
                     d_sun=np.zeros((m, m)), d_complete=d_complete, rendered=ver.rendered,
                     verify_mask=sp.verify_mask)


def _remove_sun(sp: Spheres, found: _SunDirection, notes):
    """Step 2, P_nosun: every pixel the disk touches (one ring more, as the refined centre may move by a
    fraction of a pixel, and any never-recorded region joined to them) filled from its surroundings.

    Returns (the filled pixels (N, N) bool, P_nosun (N, N, 3)).
    """
    n, never = sp.n, sp.never_recorded
    labels, _ = saturated_regions(never)
    region = found.det.region_mask() if found.source == "detected" else np.zeros((n, n), bool)
    ring = np.ones((3, 3), bool)
    fp = ndimage.binary_dilation(disk_footprint_mask(found.s, sp.diameter_deg, n) | region,
                                 structure=ring) & sp.on_ball
    touching = np.unique(labels[ndimage.binary_dilation(fp, structure=ring) & never])
    fill = fp | np.isin(labels, touching[touching > 0])
    p_nosun = harmonic_fill(sp.probe, fill, valid=sp.on_ball)
    other = never & ~fill
    if other.any():
        notes.append(f"{int(other.sum())} other never-recorded probe pixels kept at their clipped values "
                     "(a lower bound)")
    return fill, p_nosun


def _sun_sphere(sp: Spheres, s):
    """D_sun of the unit sun in direction *s* and the gray-sphere pixels it lights well enough to fit."""
    d_sun = sun_diffuse_sphere(sp.normals, s, sp.diameter_deg)
    return d_sun, sun_fit_pixels(d_sun, sp.d_complete(), sp.verify_mask)


def _refine_by_shading(sp: Spheres, found: _SunDirection, fit, d_diff, weights, min_fit, notes):
    """The direction the gray sphere's shading points to (None where too few pixels are clear
    of the disk's penumbra), and the direction to use: the shading's where it lies within 3 standard
    deviations of the footprint fit's posterior (at least half a probe pixel), else the fit's."""
    s = found.s
    clear = fit & (np.einsum("ijk,k->ij", sp.normals, s) >= math.sin(math.radians(sp.diameter_deg) / 2.0) + 0.1)
    if clear.sum() < min_fit:
        return None, s
    s_shading, _ = shading_direction(sp.normals, d_diff, weights, clear)
    gate = max(3.0 * found.det.fit.uncertainty_deg, 0.5 * math.degrees(4.0 / sp.n))
    off = angle_between_deg(s_shading, s)
    if not off <= gate:
        notes.append(f"the gray sphere's shading points {off:.3f}° from the saturated region's fit, "
                     f"more than its uncertainty allows ({gate:.3f}°): kept the fit")
        return s_shading, s
    notes.append(f"direction refined by the gray sphere's shading: moved {angle_between_deg(s_shading, s):.3f}° "
                 f"from the footprint fit, {angle_between_deg(s_shading, found.det.centroid_direction):.3f}° "
                 "from the centroid")
    return s_shading, s_shading


def _fit_sun_disk(sp: Spheres, found: _SunDirection, d_diff, weights, min_fit, refine: bool, notes):
    """Step 3, the unit sun on the gray sphere: D_sun and the pixels it lights, for the direction found
    or, where *refine*, the one the sphere's shading gives (:func:`_refine_by_shading`).

    Returns (direction, the shading's direction or None, D_sun (M, M), fit pixels (M, M) bool).
    """
    d_sun, fit = _sun_sphere(sp, found.s)
    if fit.sum() < min_fit:
        raise IblkitError(f"the sun direction {np.round(found.s, 4).tolist()} ({found.source}) lights only "
                          f"{int(fit.sum())} well-exposed pixels of the camera-visible half of the gray sphere "
                          f"(need {min_fit})", path="direction", exit_code=2,
                          hint="the sun must be on the camera's side of the gray sphere (D_z > −0.5 or so); "
                               "check the direction's frame, or the probe's north yaw")
    if not (found.source == "detected" and refine and found.det.fit is not None):
        return found.s, None, d_sun, fit
    s_shading, s = _refine_by_shading(sp, found, fit, d_diff, weights, min_fit, notes)
    if s is not found.s:
        d_sun, fit = _sun_sphere(sp, s)
        if found.solar_info is not None:
            found.solar_info["angle_to_used_direction_deg"] = angle_between_deg(s, found.solar)
    return s, s_shading, d_sun, fit


def _solve_alpha(d_sun, d_diff, weights, fit, min_fit, alpha_method, source):
    """Step 4, α of α·D_sun = D_complete − D_incomplete: by weighted least squares over the fit pixels,
    and by the chapter's region mean over the pixels the sun lights at least half (else all fit pixels).

    Returns (α used, α_wls, residual_wls, α_region_mean, residual_region_mean, region pixels).
    """
    alpha_w, res_w = alpha_weighted_least_squares(d_sun, d_diff, np.broadcast_to(weights, d_diff.shape), fit)
    region_px = fit & (d_sun >= 0.5)
    if region_px.sum() < min_fit:
        region_px = fit
    alpha_r, res_r = alpha_region_mean(d_sun, d_diff, region_px)
    alpha = alpha_w if alpha_method == "wls" else alpha_r
    if np.any(alpha <= 0):
        # a negative sun is no result: the gray sphere contradicts the probe (framing, calibration, frame)
        raise IblkitError(f"the solved sun intensity alpha {np.format_float_scientific(alpha[0], 3)}, "
                          f"{np.format_float_scientific(alpha[1], 3)}, {np.format_float_scientific(alpha[2], 3)} "
                          f"is not positive in every channel: the gray sphere is not brighter where the "
                          f"{source} sun lights it than the incomplete probe explains", path="gray sphere",
                          exit_code=3,
                          hint="check that the gray sphere is framed like the probe (same inscribed circle), the "
                               "calibration (--reflectance, --mirror-reflectivity, --lens-ratio) and the direction")
    return alpha, alpha_w, res_w, alpha_r, res_r, region_px


def _method(source, refined: bool, alpha_method) -> str:
    how_dir = {"given": "direction given",
               "solar": "direction from the solar position (NREL SPA)",
               "detected": "direction from the disk footprint of the saturated region"}[source]
    if refined:
        how_dir += ", refined by the gray sphere's shading"
    how_alpha = ("alpha by weighted least squares over the sun-lit gray-sphere pixels" if alpha_method == "wls"
                 else "alpha by the chapter's region-mean method")
    return f"{how_dir}; {how_alpha}"


def recover_sun(probe: np.ndarray, never_recorded: np.ndarray | None, gray: np.ndarray,
                gray_never_recorded: np.ndarray | None = None, *, diameter_deg: float = SUN_DIAMETER_DEG,
                direction=None, solar: dict | None = None, alpha_method: str = "wls",
                integration_size: int | None = 128, refine_direction: bool = True,
                require_sun: bool = False) -> SunResult:
    """§6.2.1: find the sun, solve its colour and intensity from the gray sphere, verify, build the probes.

    The chapter's steps, each a function here: detect the sun's direction (the disk fit of the saturated
    region, :func:`_detect_direction`); fill its pixels to get P_nosun and light a white sphere with it,
    D_incomplete (:func:`_remove_sun`); fit the disk: D_sun of the unit sun and the gray-sphere pixels it
    lights, its direction refined by the sphere's shading (:func:`_fit_sun_disk`); α by least
    squares from α·D_sun = D_complete − D_incomplete (:func:`_solve_alpha`); verify the RMS of
    D_incomplete + α·D_sun against D_complete (Fig. 6.18, :func:`iblkit.sun.solve.verify_sun`); and the
    complete probe P_complete = P_nosun + α·P_sun.

    Parameters
    ----------
    probe : (N, N, 3) float — calibrated mirror-ball probe (environment radiance, plate units), sun clipped.
    never_recorded : (N, N) bool or None — pixels saturated in every bracket; None: find the clipped
        plateau (:func:`iblkit.sun.detect.saturated_plateau`).
    gray : (M, M, 3) float — calibrated white-scaled diffuse sphere, same framing (D_complete).
    gray_never_recorded : (M, M) bool or None — gray pixels that were never recorded.
    diameter_deg : the sun's angular diameter (0.53° for the real sun).
    direction : (3,) or None — use this sun direction instead of detecting it.
    solar : dict(time=ISO 8601, latitude=…, longitude=…, north_yaw_deg=…) or None — solar position:
        cross-checked against the detected direction, used when none is detected or given.
    alpha_method : "wls" (weighted least squares, default) or "region_mean" (the chapter's shortcut).
    integration_size : the probe is merged into at most this many blocks across for the exact
        irradiance sum (None: every pixel); see :func:`iblkit.sun.irradiance.probe_flux_elements`.
    refine_direction : refine the detected centre by the gray sphere's shading
        (:func:`iblkit.sun.solve.shading_direction`) where it lies within 3σ of the footprint fit.
    require_sun : raise instead of returning a sun-less result.

    Returns a :class:`SunResult`; images in it are float32 in the probe's / gray sphere's grids.
    """
    notes: list[str] = []
    sp = checked_spheres(probe, never_recorded, gray, gray_never_recorded, diameter_deg, alpha_method,
                          integration_size, notes)
    unit = sun_unit_radiance(diameter_deg)
    found = _detect_direction(sp, direction, solar, notes)
    warn = _direction_warnings(found, diameter_deg)
    if found.s is None:
        if require_sun:
            raise IblkitError(f"no sun found: {found.det.reason}", path="probe", exit_code=3,
                              hint="give --direction x,y,z or --time/--lat/--lon, or drop --require-sun")
        return _sunless_result(sp, found, unit, notes)

    fill, p_nosun = _remove_sun(sp, found, notes)
    d_complete = sp.d_complete()
    d_inc = sp.diffuse(p_nosun)
    d_diff = d_complete - d_inc
    weights = _least_squares_weights(d_complete)
    min_fit = max(64, int(0.005 * sp.interior.sum()))
    s, s_shading, d_sun, fit = _fit_sun_disk(sp, found, d_diff, weights, min_fit, refine_direction, notes)
    alpha, alpha_w, res_w, alpha_r, res_r, region_px = _solve_alpha(d_sun, d_diff, weights, fit, min_fit,
                                                                    alpha_method, found.source)
    radiance = sun_radiance(alpha, unit)
    ver = verify_sun(d_inc, d_sun, alpha, d_complete, sp.verify_mask)
    if not ver.rms <= VERIFY_RMS_WARN:
        warn.append(f"verification RMS {100 * ver.rms:.1f} % exceeds {100 * VERIFY_RMS_WARN:.0f} %: incomplete probe + "
                    "recovered sun do not explain the gray sphere (wrong sun direction or frame, calibration, "
                    "or framing of the two spheres?)")
    p_complete = p_nosun + sun_probe_image(s, sp.diameter_deg, sp.n, radiance=radiance)
    return SunResult(
        found=True, direction=s, diameter_deg=float(diameter_deg), radiance=radiance, alpha=alpha,
        unit_radiance=unit, rms_error=ver.rms, method=_method(found.source, s_shading is not None, alpha_method),
        rms_error_block=ver.rms_block, rms_error_per_channel=ver.rms_per_channel,
        verification_bias=ver.mean_bias, alpha_wls=alpha_w, residual_wls=res_w / d_complete[fit].mean(axis=0),
        alpha_region_mean=alpha_r, residual_region_mean=res_r / d_complete[region_px].mean(axis=0),
        direction_source=found.source, direction_centroid=found.centroid, direction_footprint=found.footprint,
        direction_shading=s_shading, detection=found.detection, solar=found.solar_info, fit_pixels=int(fit.sum()),
        region_pixels=int(fill.sum()), notes=notes, warnings=warn, probe_nosun=p_nosun,
        probe_complete=p_complete.astype(np.float32), d_incomplete=d_inc, d_sun=d_sun, d_complete=d_complete,
        rendered=ver.rendered, verify_mask=sp.verify_mask)


def recover_sun_from_shoot(folder: str | os.PathLike, **kwargs) -> SunResult:
    """:func:`recover_sun` on a shoot folder (layout of ../shared/data/README.md).

    Assembles the brackets with :func:`iblkit.capture.assemble_shoot`, applies
    the chapter's radiometry from the shoot's calibration
    (:func:`calibrate_sun_inputs`), uses its ``sun_diameter_deg`` unless
    ``diameter_deg`` is given, and, when the shoot has a truth.json, fills
    ``truth_check``. Other keyword arguments go to :func:`recover_sun`.
    """
    shoot = assemble_shoot(folder)
    cal = shoot.calibration or {}
    try:
        p, g = calibrate_sun_inputs(shoot.probe, shoot.gray, cal["mirror_reflectivity"],
                                    cal["gray_reflectance"], cal["lens_ratio"])
    except KeyError as e:
        raise IblkitError(f"shoot calibration lacks {e.args[0]}", path=Path(folder) / "shoot.json",
                          hint="shoot.json needs calibration.mirror_reflectivity, gray_reflectance, lens_ratio") \
            from None
    kwargs.setdefault("diameter_deg", float(getattr(shoot, "sun_diameter_deg", None) or SUN_DIAMETER_DEG))
    res = recover_sun(p, shoot.probe_never_recorded, g, getattr(shoot, "gray_never_recorded", None), **kwargs)
    res.truth_check = truth_check(res, getattr(shoot, "truth", None))
    return res
