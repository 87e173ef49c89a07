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
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import ndimage

from iblkit.errors import IblkitError
from iblkit.io.jsonio import to_jsonable
from iblkit.sun.detect import (angle_between_deg, detect_sun, disk_footprint_mask,
                               saturated_plateau, saturated_regions, solar_direction)
from iblkit.sun.fill import harmonic_fill
from iblkit.sun.irradiance import diffuse_sphere_from_probe, diffuse_sphere_normals, mirrorball_pixel_directions
from iblkit.sun.model import (SUN_DIAMETER_DEG, sun_diffuse_sphere, sun_radiance, sun_unit_radiance,
                              sun_unit_radiance_chapter)
from iblkit.sun.paint import sun_probe_image
from iblkit.sun.solve import (alpha_region_mean, alpha_weighted_least_squares, shading_direction,
                              sun_fit_pixels, verify_sun)

#: Verification RMS (relative to the mean, per pixel) above which the result is flagged: the chapter
#: reaches < 2 %; sensor noise of a well-exposed sphere adds about 1 %.
VERIFY_RMS_WARN = 0.05

#: Keys of sun.json, in order (the renderer, compositor and demo read them).
SUN_JSON_KEYS = ("direction", "diameter_deg", "radiance", "alpha", "unit_radiance", "rms_error", "method")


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
class SunResult:
    """What :func:`recover_sun` found. Directions (3,) unit vectors, RGB values (3,)."""
    found: bool
    direction: np.ndarray | None
    diameter_deg: float
    radiance: np.ndarray                   # α · unit_radiance, the disk's full radiance
    alpha: np.ndarray                      # the multiplier of the unit sun (α_wls or α_region_mean)
    unit_radiance: float                   # 1/sin²(a)
    rms_error: float | None                # verification: RMS(rendered − real)/mean, per pixel
    method: str                            # how direction and α were obtained, in words
    rms_error_block: float | None = None   # the same on 4×4-pixel block means
    rms_error_per_channel: np.ndarray | None = None
    verification_bias: np.ndarray | None = None
    alpha_wls: np.ndarray | None = None
    residual_wls: np.ndarray | None = None          # weighted RMS residual / mean(D_complete), per channel
    alpha_region_mean: np.ndarray | None = None
    residual_region_mean: np.ndarray | None = None  # RMS residual / mean(D_complete) over the region
    direction_source: str | None = None             # "detected", "given", "solar" or None
    direction_centroid: np.ndarray | None = None    # the chapter's centroid estimate
    direction_footprint: np.ndarray | None = None   # disk-footprint fit of the saturated region
    direction_shading: np.ndarray | None = None     # what the gray sphere's shading says
    detection: dict | None = None                   # regions considered and which was chosen
    solar: dict | None = None                       # solar-position cross-check
    fit_pixels: int = 0
    region_pixels: int = 0
    notes: list = field(default_factory=list)
    warnings: list = field(default_factory=list)    # signs that the result is wrong (the CLI prints them)
    truth_check: dict | None = None                 # set by recover_sun_from_shoot when truth is known
    rotation: np.ndarray | None = None              # probe → world, if applied
    # images (not in sun.json)
    probe_nosun: np.ndarray | None = field(default=None, repr=False)
    probe_complete: np.ndarray | None = field(default=None, repr=False)
    d_incomplete: np.ndarray | None = field(default=None, repr=False)
    d_sun: np.ndarray | None = field(default=None, repr=False)
    d_complete: np.ndarray | None = field(default=None, repr=False)
    rendered: np.ndarray | None = field(default=None, repr=False)
    verify_mask: np.ndarray | None = field(default=None, repr=False)

    def sun_json(self) -> dict:
        """The content of sun.json (exact keys :data:`SUN_JSON_KEYS`, plus ``solar`` when known)."""
        doc = {
            "direction": None if self.direction is None else [float(x) for x in self.direction],
            "diameter_deg": float(self.diameter_deg),
            "radiance": [float(x) for x in self.radiance],
            "alpha": [float(x) for x in self.alpha],
            "unit_radiance": float(self.unit_radiance),
            "rms_error": None if self.rms_error is None else float(self.rms_error),
            "method": self.method,
        }
        if self.solar is not None:
            doc["solar"] = to_jsonable(self.solar)
        if self.rotation is not None:
            # directions already in a world frame (--rotate): readers that rotate the probe frame into
            # the world must not rotate these again (probe-frame direction = rotationᵀ · direction)
            doc["frame"] = "world"
            doc["rotation"] = np.asarray(self.rotation, dtype=np.float64).tolist()
        return doc

    def report(self) -> dict:
        """Everything measured, JSON-ready (sun_report.json and ``iblkit sun --json``)."""
        doc = self.sun_json()
        doc.update({
            "found": self.found,
            "unit_radiance_chapter": sun_unit_radiance_chapter(self.diameter_deg),
            "frame": "probe" if self.rotation is None else "world (probe rotated by 'rotation')",
            "rotation": None if self.rotation is None else self.rotation.tolist(),
            "direction_source": self.direction_source,
            "direction_centroid": _list(self.direction_centroid),
            "direction_footprint": _list(self.direction_footprint),
            "direction_shading": _list(self.direction_shading),
            "alpha_wls": _list(self.alpha_wls), "residual_wls": _list(self.residual_wls),
            "alpha_region_mean": _list(self.alpha_region_mean),
            "residual_region_mean": _list(self.residual_region_mean),
            "rms_error_block4": self.rms_error_block,
            "rms_error_per_channel": _list(self.rms_error_per_channel),
            "verification_bias": _list(self.verification_bias),
            "fit_pixels": self.fit_pixels, "region_pixels": self.region_pixels,
            "detection": to_jsonable(self.detection), "notes": list(self.notes),
            "warnings": list(self.warnings),
            "truth_check": to_jsonable(self.truth_check),
        })
        return doc


def _list(v):
    return None if v is None else [float(x) for x in np.asarray(v).ravel()]




def _check_square(img, what: str, path=None) -> np.ndarray:
    a = np.asarray(img)
    if a.ndim != 3 or a.shape[0] != a.shape[1] or a.shape[2] < 3 or a.shape[0] < 8:
        raise IblkitError(f"{what} must be a square RGB image with the sphere as its inscribed circle, "
                          f"got shape {a.shape}", path=path,
                          hint="crop the image to the sphere's bounding square (same framing as the probe)")
    return a


def _check_mask(mask, shape, what: str) -> np.ndarray:
    m = np.asarray(mask, dtype=bool)
    if m.ndim == 3:
        m = m.any(axis=-1)
    if m.shape != tuple(shape):
        raise IblkitError(f"{what} has shape {m.shape}, its image {tuple(shape)}", path=what,
                          hint="the mask must come from the same assembly as the image")
    return m


def _unit(v, what="direction") -> np.ndarray:
    d = np.asarray(v, dtype=np.float64).reshape(-1)
    if d.size != 3 or not np.all(np.isfinite(d)) or np.linalg.norm(d) == 0:
        raise IblkitError(f"{what} must be three finite numbers, not all zero, got {d.tolist()}",
                          path=what, hint="e.g. --direction 0.748,0.199,0.633")
    return d / np.linalg.norm(d)


def _choose_by_gray_sphere(det, never_recorded, probe, on_ball, gray, verify_mask, normals, diameter_deg,
                           integration_size, *, max_candidates: int = 6, accept: float = 0.5):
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
    p_all = harmonic_fill(probe, never_recorded, valid=on_ball)
    d_inc = diffuse_sphere_from_probe(p_all, gray.shape[0], integration_size=integration_size, valid=on_ball)
    d_complete = gray.astype(np.float64)
    d_diff = d_complete - d_inc
    weights = 1.0 / np.maximum(d_complete, 1e-30 + 1e-6 * float(np.nanmax(d_complete)))
    scored = []
    for r in cands:
        dk = det if r["label"] == det.region_label else detect_sun(det.labels == r["label"], diameter_deg)
        if not dk.found:
            continue
        ds = sun_diffuse_sphere(normals, dk.direction, diameter_deg)
        fit = sun_fit_pixels(ds, d_complete, verify_mask)
        if fit.sum() < 64:
            r["gray_sphere_rms"] = None
            continue
        alpha, _ = alpha_weighted_least_squares(ds, d_diff, np.broadcast_to(weights, d_diff.shape), fit)
        rms = verify_sun(d_inc, ds, np.maximum(alpha, 0.0), d_complete, verify_mask).rms
        r["gray_sphere_rms"] = round(float(rms), 5)
        scored.append((rms, r, dk))
    if not scored:
        return det
    rms, best, dk = min(scored, key=lambda t: t[0])
    if dk is det:
        return det
    for r in det.regions:
        r["chosen"] = r is best
    reason = (f"{len(cands)} saturated regions fit a {diameter_deg}° disk; region at (row, col) "
              f"({best['pixel_rc'][0]:.2f}, {best['pixel_rc'][1]:.2f}) chosen: its sun explains the gray sphere "
              f"best (RMS {100 * rms:.2f} %, the footprint's first choice "
              f"{100 * next(t[0] for t in scored if t[2] is det):.2f} %)" if any(t[2] is det for t in scored)
              else f"region at ({best['pixel_rc'][0]:.2f}, {best['pixel_rc'][1]:.2f}) chosen by the gray sphere")
    labels = det.labels
    return dataclasses.replace(dk, labels=labels, region_label=best["label"], regions=det.regions, reason=reason)


def recover_sun(probe: np.ndarray, never_recorded: np.ndarray | None, gray: np.ndarray,
                gray_never_recorded: np.ndarray | None = None, *, diameter_deg: float = SUN_DIAMETER_DEG,
                direction=None, solar: dict | None = None, alpha_method: str = "wls",
                integration_size: int | None = 128, refine_direction: bool = True,
                require_sun: bool = False) -> SunResult:
    """§6.2.1: find the sun, solve its colour and intensity from the gray sphere, verify, build the probes.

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
    probe = _check_square(probe, "probe").astype(np.float32)[..., :3]
    gray = _check_square(gray, "gray sphere").astype(np.float32)[..., :3]
    n, m = probe.shape[0], gray.shape[0]
    if alpha_method not in ("wls", "region_mean"):
        raise IblkitError(f"unknown alpha method {alpha_method!r}", path="alpha_method",
                          hint="use 'wls' or 'region_mean'")
    if not (0.0 < float(diameter_deg) < 30.0):
        raise IblkitError(f"sun diameter {diameter_deg}° is not plausible", path="diameter_deg",
                          hint="the real sun is 0.53°; give the disk's full angular diameter in degrees")
    notes: list[str] = []
    if never_recorded is None:
        never_recorded = saturated_plateau(probe)
        notes.append(f"no never-recorded mask given: {int(never_recorded.sum())} clipped plateau pixels found")
    never_recorded = _check_mask(never_recorded, (n, n), "never_recorded mask")
    gray_rec = None if gray_never_recorded is None else ~_check_mask(gray_never_recorded, (m, m),
                                                                     "gray never_recorded mask")
    _, ball_sa = mirrorball_pixel_directions(n)
    on_ball = ball_sa > 0
    never_recorded = never_recorded & on_ball

    normals, gcov = diffuse_sphere_normals(m)
    interior = gcov >= 1.0
    verify_mask = interior & np.all(np.isfinite(gray), axis=-1)
    if gray_rec is not None:
        verify_mask &= gray_rec
    if verify_mask.sum() < 0.25 * interior.sum():
        raise IblkitError("the gray sphere image has too few recorded pixels inside its silhouette "
                          f"({int(verify_mask.sum())} of {int(interior.sum())})", path="gray sphere",
                          hint="check that the gray-sphere image is exposed and framed like the probe")
    lum_img = gray.mean(axis=-1)
    lum = lum_img[verify_mask]
    if not np.any(lum > 0):
        raise IblkitError("the gray sphere image is black inside its silhouette", path="gray sphere",
                          hint="check the file and its exposure")
    # the rim of a sphere that fills the frame is lit on most sides (sky, ground bounce); a rim black
    # nearly all round means the sphere is smaller than the inscribed circle (not framed as the probe)
    uu = (np.arange(m) + 0.5) * 2.0 / m - 1.0
    r2 = uu[None, :] ** 2 + uu[:, None] ** 2
    rim = verify_mask & (r2 > 0.85 ** 2) & (r2 < 0.97 ** 2)
    dark = float(np.mean(lum_img[rim] <= 1e-3 * np.median(lum[lum > 0]))) if rim.any() else 0.0
    if dark > 0.75:
        raise IblkitError(f"{100 * dark:.0f} % of the gray sphere's rim is black: the image is not "
                          "framed like the probe", path="gray sphere",
                          hint="crop the gray-sphere image to the sphere's bounding square (silhouette = "
                               "inscribed circle)")
    unit = sun_unit_radiance(diameter_deg)

    # --- direction ------------------------------------------------------------------------------
    det = detect_sun(never_recorded, diameter_deg)
    if direction is None and det.found:
        det = _choose_by_gray_sphere(det, never_recorded, probe, on_ball, gray, verify_mask, normals,
                                     diameter_deg, integration_size)
    detection = {"reason": det.reason, "regions": det.regions}
    s_solar, solar_info = (None, None)
    if solar is not None:
        try:
            s_solar, solar_info = solar_direction(solar["time"], float(solar["latitude"]),
                                                  float(solar["longitude"]),
                                                  float(solar.get("north_yaw_deg", 0.0)))
        except (KeyError, ValueError, TypeError) as e:
            raise IblkitError(f"cannot compute the solar position: {e}", path="solar",
                              hint="give --time ISO8601 --lat DEG --lon DEG [--north-yaw DEG]") from None
        solar_info = dict(solar_info, direction=[float(x) for x in s_solar])
    source, s, s_centroid, s_footprint = None, None, None, None
    if direction is not None:
        s, source = _unit(direction), "given"
    elif det.found:
        s, source = det.direction, "detected"
        s_centroid, s_footprint = det.centroid_direction, det.direction
    elif s_solar is not None:
        s, source = s_solar, "solar"
        notes.append("no sun region detected; using the solar position")
    if s is not None and s_solar is not None and source != "solar":
        solar_info["angle_to_used_direction_deg"] = angle_between_deg(s, s_solar)
    if source == "detected" and s_solar is not None:
        solar_info["angle_to_detected_deg"] = angle_between_deg(det.direction, s_solar)
    warn: list[str] = []
    if solar_info is not None and solar_info.get("angle_to_used_direction_deg", 0.0) > 5.0:
        warn.append(f"the solar position (time, place, north yaw) is {solar_info['angle_to_used_direction_deg']:.1f}° "
                    f"from the {source} sun direction: check the time zone, the coordinates and --north-yaw")
    if source in ("given", "solar") and det.found:
        off = angle_between_deg(s, det.direction)
        detection["angle_to_used_direction_deg"] = off
        if off > max(1.0, 2.0 * float(diameter_deg)):
            warn.append(f"the {source} sun direction is {off:.2f}° from the saturated region the probe shows "
                        f"({det.reason}); the probe's frame or the direction may be wrong")

    d_complete = gray.astype(np.float64)
    if s is None:
        if require_sun:
            raise IblkitError(f"no sun found: {det.reason}", path="probe", exit_code=3,
                              hint="give --direction x,y,z or --time/--lat/--lon, or drop --require-sun")
        d_inc = diffuse_sphere_from_probe(probe, m, integration_size=integration_size, valid=on_ball)
        zero = np.zeros(3)
        ver = verify_sun(d_inc, np.zeros((m, m)), zero, d_complete, verify_mask)
        return SunResult(found=False, direction=None, diameter_deg=float(diameter_deg), radiance=zero,
                         alpha=zero, unit_radiance=unit, rms_error=ver.rms,
                         method=f"no sun found ({det.reason}); probe unchanged",
                         rms_error_block=ver.rms_block, rms_error_per_channel=ver.rms_per_channel,
                         verification_bias=ver.mean_bias, detection=detection, solar=solar_info,
                         notes=notes, probe_nosun=probe, probe_complete=probe.copy(), d_incomplete=d_inc,
                         d_sun=np.zeros((m, m)), d_complete=d_complete, rendered=ver.rendered,
                         verify_mask=verify_mask)

    # --- P_nosun: the sun's pixels filled from their surroundings ---------------------------------
    labels, _ = saturated_regions(never_recorded)
    region = det.region_mask() if source == "detected" else np.zeros((n, n), bool)

    def sun_pixels(sd):
        # every pixel the disk touches, one more ring (the refined centre may move by a fraction of a
        # pixel), and any never-recorded region joined to them
        fp = ndimage.binary_dilation(disk_footprint_mask(sd, diameter_deg, n) | region,
                                     structure=np.ones((3, 3), bool)) & on_ball
        near = ndimage.binary_dilation(fp, structure=np.ones((3, 3), bool))
        touching = np.unique(labels[near & never_recorded])
        return fp | np.isin(labels, touching[touching > 0])

    fill = sun_pixels(s)
    p_nosun = harmonic_fill(probe, fill, valid=on_ball)
    other = never_recorded & ~fill
    if other.any():
        notes.append(f"{int(other.sum())} other never-recorded probe pixels kept at their clipped values "
                     "(a lower bound)")
    d_inc = diffuse_sphere_from_probe(p_nosun, m, integration_size=integration_size, valid=on_ball)
    d_diff = d_complete - d_inc
    weights = 1.0 / np.maximum(d_complete, 1e-30 + 1e-6 * float(np.nanmax(d_complete)))

    a = math.radians(diameter_deg) / 2.0
    min_fit = max(64, int(0.005 * interior.sum()))

    def fit_mask_for(sd):
        ds = sun_diffuse_sphere(normals, sd, diameter_deg)
        return ds, sun_fit_pixels(ds, d_complete, verify_mask)

    d_sun, fit = fit_mask_for(s)
    if fit.sum() < min_fit:
        raise IblkitError(f"the sun direction {np.round(s, 4).tolist()} ({source}) lights only "
                          f"{int(fit.sum())} well-exposed pixels of the camera-visible half of the gray sphere "
                          f"(need {min_fit})", path="direction", exit_code=2,
                          hint="the sun must be on the camera's side of the gray sphere (D_z > −0.5 or so); "
                               "check the direction's frame, or the probe's north yaw")

    # --- refine the detected centre by the sphere's shading, where the saturated pixels allow it ----
    s_shading = None
    if source == "detected" and refine_direction and det.fit is not None:
        clear = fit & (np.einsum("ijk,k->ij", normals, s) >= math.sin(a) + 0.1)
        if clear.sum() >= min_fit:
            s_shading, _ = shading_direction(normals, d_diff, weights, clear)
            # accept the shading's direction where the saturated pixels allow it: within 3 standard
            # deviations of the footprint fit's posterior (at least half a probe pixel)
            gate = max(3.0 * det.fit.uncertainty_deg, 0.5 * math.degrees(4.0 / n))
            off = angle_between_deg(s_shading, s)
            if off <= gate:
                s_new, how = s_shading, "the gray sphere's shading"
            else:
                s_new = s
                notes.append(f"the gray sphere's shading points {off:.3f}° from the saturated region's fit, "
                             f"more than its uncertainty allows ({gate:.3f}°): kept the fit")
            if s_new is not s:
                notes.append(f"direction refined by {how}: moved {angle_between_deg(s_new, s):.3f}° from the "
                             f"footprint fit, {angle_between_deg(s_new, det.centroid_direction):.3f}° from the "
                             "centroid")
                s = s_new
                d_sun, fit = fit_mask_for(s)
                if solar_info is not None:
                    solar_info["angle_to_used_direction_deg"] = angle_between_deg(s, s_solar)

    # --- α ------------------------------------------------------------------------------------------
    alpha_w, res_w = alpha_weighted_least_squares(d_sun, d_diff, np.broadcast_to(weights, d_diff.shape), fit)
    region_px = fit & (d_sun >= 0.5)
    if region_px.sum() < min_fit:
        region_px = fit
    alpha_r, res_r = alpha_region_mean(d_sun, d_diff, region_px)
    mean_c = d_complete[fit].mean(axis=0)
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
    radiance = sun_radiance(alpha, unit)

    ver = verify_sun(d_inc, d_sun, alpha, d_complete, verify_mask)
    if not ver.rms <= VERIFY_RMS_WARN:
        warn.append(f"verification RMS {100 * ver.rms:.1f} % exceeds {100 * VERIFY_RMS_WARN:.0f} %: incomplete probe + "
                    "recovered sun do not explain the gray sphere (wrong sun direction or frame, calibration, "
                    "or framing of the two spheres?)")
    p_complete = p_nosun + sun_probe_image(s, diameter_deg, n, radiance=radiance)

    how_dir = {"given": "direction given",
               "solar": "direction from the solar position (NREL SPA)",
               "detected": "direction from the disk footprint of the saturated region"}[source]
    if source == "detected" and s_shading is not None:
        how_dir += ", refined by the gray sphere's shading"
    how_alpha = ("alpha by weighted least squares over the sun-lit gray-sphere pixels" if alpha_method == "wls"
                 else "alpha by the chapter's region-mean method")
    return SunResult(
        found=True, direction=s, diameter_deg=float(diameter_deg), radiance=radiance, alpha=alpha,
        unit_radiance=unit, rms_error=ver.rms, method=f"{how_dir}; {how_alpha}",
        rms_error_block=ver.rms_block, rms_error_per_channel=ver.rms_per_channel,
        verification_bias=ver.mean_bias, alpha_wls=alpha_w, residual_wls=res_w / mean_c,
        alpha_region_mean=alpha_r, residual_region_mean=res_r / d_complete[region_px].mean(axis=0),
        direction_source=source, direction_centroid=s_centroid, direction_footprint=s_footprint,
        direction_shading=s_shading, detection=detection, solar=solar_info, fit_pixels=int(fit.sum()),
        region_pixels=int(fill.sum()), notes=notes, warnings=warn, probe_nosun=p_nosun,
        probe_complete=p_complete.astype(np.float32), d_incomplete=d_inc, d_sun=d_sun, d_complete=d_complete,
        rendered=ver.rendered, verify_mask=verify_mask)


def truth_check(result: SunResult, truth: dict | None) -> dict | None:
    """Compare a recovered sun with a shoot's truth.json (``sun_radiance_dn``, ``sun_direction``)."""
    if not truth or not result.found:
        return None
    out = {}
    if truth.get("sun_radiance_dn") is not None:
        t = np.asarray(truth["sun_radiance_dn"], dtype=np.float64)
        out["radiance_truth"] = t.tolist()
        out["radiance_ratio"] = (result.radiance / t).tolist()
    if truth.get("sun_direction") is not None:
        out["direction_truth"] = [float(x) for x in truth["sun_direction"]]
        out["direction_error_deg"] = angle_between_deg(result.direction, truth["sun_direction"])
        if result.direction_centroid is not None:
            out["centroid_error_deg"] = angle_between_deg(result.direction_centroid, truth["sun_direction"])
    return out or None


def recover_sun_from_shoot(folder: str | os.PathLike, **kwargs) -> SunResult:
    """:func:`recover_sun` on a shoot folder (layout of ../shared/data/README.md).

    Assembles the brackets with :func:`iblkit.capture.assemble_shoot`, applies
    the chapter's radiometry from the shoot's calibration
    (:func:`calibrate_sun_inputs`), uses its ``sun_diameter_deg`` unless
    ``diameter_deg`` is given, and, when the shoot has a truth.json, fills
    ``truth_check``. Other keyword arguments go to :func:`recover_sun`.
    """
    try:
        from iblkit.capture import assemble_shoot
    except ImportError:  # pragma: no cover - the capture stage not installed yet
        raise IblkitError("shoot assembly is not available (iblkit.capture.assemble_shoot)", path=folder,
                          hint="assemble the brackets and pass --probe/--probe-mask/--diffuse instead") from None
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
