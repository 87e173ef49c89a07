"""What :func:`iblkit.sun.recover_sun` finds: the result record, sun.json's keys, and the check
against a shoot's truth."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from iblkit.io.jsonio import to_jsonable
from iblkit.sun.detect import angle_between_deg
from iblkit.sun.model import sun_unit_radiance_chapter

#: Keys of sun.json, in order (the renderer, compositor and demo read them).
SUN_JSON_KEYS = ("direction", "diameter_deg", "radiance", "alpha", "unit_radiance", "rms_error", "method")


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
