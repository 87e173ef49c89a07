"""Shoot folders (``../shared/data/README.md``): assemble the probe and gray-sphere brackets in one call.

Layout: ``shoot.json`` with ``exposures`` {file: seconds}, ``saturation_dn``,
``black_level_dn``, ``calibration`` {``mirror_reflectivity``,
``gray_reflectance``, ``lens_ratio``: 3 values each}, ``sun_diameter_deg``,
``plate``, ``scene``; the brackets ``probe_*.tif`` and ``gray_*.tif``; and,
for synthetic shoots, ``truth.json``.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from iblkit.capture.assemble import assemble_hdr
from iblkit.capture.calibration import apply_calibration, calibration_from_dict, calibration_scale
from iblkit.errors import IblkitError


@dataclass
class Shoot:
    """An assembled shoot.

    probe : float32 (H, W, 3), the mirror-ball probe in DN/s, *uncalibrated*
        (plate-unit environment radiance = probe × lens_ratio / mirror_reflectivity,
        see :meth:`probe_plate_units`).
    probe_never_recorded : bool (H, W), saturated in every probe frame (the sun).
    gray : float32 (H, W, 3) gray-sphere image in DN/s, uncalibrated (None without gray brackets);
        gray_never_recorded : bool (H, W) or None.
    calibration : {"mirror_reflectivity", "gray_reflectance", "lens_ratio", …: (3,) float64}.
    sun_diameter_deg : float or None. plate_path, scene_path : Path or None (absolute).
    truth : parsed truth.json, or None. folder : the shoot folder (Path).
    """

    probe: np.ndarray
    probe_never_recorded: np.ndarray
    gray: np.ndarray | None
    gray_never_recorded: np.ndarray | None
    calibration: dict
    sun_diameter_deg: float | None
    plate_path: Path | None
    scene_path: Path | None
    truth: dict | None
    folder: Path
    meta: dict = field(default_factory=dict, repr=False)

    def probe_plate_units(self) -> np.ndarray:
        """Environment radiance in plate units: probe × lens_ratio / mirror_reflectivity (new array)."""
        return apply_calibration(self.probe, calibration_scale(self.calibration, "probe"))

    def gray_white_plate_units(self) -> np.ndarray | None:
        """The gray sphere as a white (albedo 1) sphere in plate units: gray × lens_ratio / gray_reflectance."""
        if self.gray is None:
            return None
        return apply_calibration(self.gray, calibration_scale(self.calibration, "gray"))


#: Every key a shoot.json may hold (shared/data/README.md); any other is a typo and refused.
SHOOT_KEYS = {"exposures", "saturation_dn", "black_level_dn", "calibration", "sun_diameter_deg", "plate", "scene",
              "probe_frame", "probe_resolution", "gray_resolution", "probe_frames", "units", "notes",
              "description", "format", "version"}
SHOOT_CALIBRATION_KEYS = {"mirror_reflectivity", "gray_reflectance", "lens_ratio", "scale"}


def _unknown_key(key, allowed, where: str, path) -> IblkitError:
    from iblkit.validate import did_you_mean
    return IblkitError(f"unknown key {key!r} in {where}", path=path, hint=did_you_mean(key, allowed, listing="allowed"))


def _number(meta, key, path, *, lo=None, lo_open=False, hi=None):
    v = meta[key]
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v)
    if ok and lo is not None:
        ok = v > lo if lo_open else v >= lo
    if ok and hi is not None:
        ok = v <= hi
    if not ok:
        rule = ("a finite number" + (f" {'>' if lo_open else '≥'} {lo:g}" if lo is not None else "")
                + (f" and ≤ {hi:g}" if hi is not None else ""))
        raise IblkitError(f"{key} must be {rule}, got {v!r}", path=path)
    return float(v)


def validate_shoot(meta, path) -> dict:
    """Check a shoot.json document strictly: known keys only, each of the right type and range.

    Returns *meta*. Raises :class:`IblkitError` naming the file, the key and (for a typo) the key meant.
    """
    if not isinstance(meta, dict):
        raise IblkitError("shoot.json must hold a JSON object", path=path)
    for k in meta:
        if k not in SHOOT_KEYS:
            raise _unknown_key(k, SHOOT_KEYS, "shoot.json", path)
    exposures = meta.get("exposures")
    if not isinstance(exposures, dict) or not exposures:
        raise IblkitError("shoot.json has no 'exposures' {file: seconds}", path=path)
    for name, t in exposures.items():
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not np.isfinite(t) or t <= 0:
            raise IblkitError(f"exposure time of {name!r} must be a positive number of seconds, got {t!r}",
                              path=path)
        if Path(name).is_absolute() or ".." in Path(name).parts:
            raise IblkitError(f"exposure file {name!r} must be a file name inside the shoot folder", path=path)
    if "saturation_dn" in meta and meta["saturation_dn"] is not None:
        _number(meta, "saturation_dn", path, lo=0, lo_open=True)
    if "black_level_dn" in meta:
        black = _number(meta, "black_level_dn", path, lo=0)
        if meta.get("saturation_dn") is not None and black >= float(meta["saturation_dn"]):
            raise IblkitError(f"black_level_dn {black:g} must lie below saturation_dn {meta['saturation_dn']}",
                              path=path)
    if "sun_diameter_deg" in meta and meta["sun_diameter_deg"] is not None:
        _number(meta, "sun_diameter_deg", path, lo=0, lo_open=True, hi=20)
    for key in ("probe_resolution", "gray_resolution"):
        if key in meta and (isinstance(meta[key], bool) or not isinstance(meta[key], int) or meta[key] < 1):
            raise IblkitError(f"{key} must be a positive integer, got {meta[key]!r}", path=path)
    for key in ("plate", "scene"):
        if key in meta and (not isinstance(meta[key], str) or not meta[key]):
            raise IblkitError(f"{key} must be a file name in the shoot folder, got {meta[key]!r}", path=path)
    cal = meta.get("calibration")
    if cal is not None:
        if not isinstance(cal, dict):
            raise IblkitError("calibration must be an object {mirror_reflectivity, gray_reflectance, lens_ratio}",
                              path=path)
        for k in cal:
            if k not in SHOOT_CALIBRATION_KEYS:
                raise _unknown_key(k, SHOOT_CALIBRATION_KEYS, "shoot.json's calibration", path)
    return meta


def _load_json(path: Path) -> dict:
    from iblkit.io import read_json
    return read_json(path, f"{path.name} file")


def _stack(folder: Path, exposures: dict, prefix: str):
    items = sorted(((k, v) for k, v in exposures.items() if Path(k).name.startswith(prefix)),
                   key=lambda kv: -float(kv[1]))
    return [folder / k for k, _ in items], [float(v) for _, v in items]


def assemble_shoot(folder: str | os.PathLike, *, response: str = "linear", **kwargs) -> Shoot:
    """Assemble a shoot folder's probe and gray-sphere brackets (linear, streaming) into a :class:`Shoot`.

    Exposure times, saturation and black level come from ``shoot.json``;
    *kwargs* go to :func:`iblkit.capture.assemble_hdr` (e.g. ``gain``,
    ``read_noise``). Nothing is calibrated: apply ``shoot.calibration`` with
    :meth:`Shoot.probe_plate_units` or :func:`apply_calibration`.
    """
    folder = Path(folder).resolve()
    if not folder.is_dir():
        raise IblkitError("shoot folder not found", path=folder)
    meta = validate_shoot(_load_json(folder / "shoot.json"), folder / "shoot.json")
    exposures = meta["exposures"]
    sat = meta.get("saturation_dn")
    black = meta.get("black_level_dn", 0.0)
    kw = dict(response=response, saturation=sat, black=black, **kwargs)
    probe_files, probe_times = _stack(folder, exposures, "probe")
    if not probe_files:
        raise IblkitError("shoot.json lists no probe_* brackets", path=folder / "shoot.json")
    probe = assemble_hdr(probe_files, probe_times, **kw)
    gray_files, gray_times = _stack(folder, exposures, "gray")
    gray = assemble_hdr(gray_files, gray_times, **kw) if gray_files else None
    cal = calibration_from_dict(meta["calibration"], folder / "shoot.json") if "calibration" in meta else {}
    truth = _load_json(folder / "truth.json") if (folder / "truth.json").exists() else None

    def rel(key):
        v = meta.get(key)
        return (folder / v) if isinstance(v, str) and v else None

    sd = meta.get("sun_diameter_deg")
    return Shoot(probe=probe.radiance, probe_never_recorded=probe.never_recorded,
                 gray=None if gray is None else gray.radiance,
                 gray_never_recorded=None if gray is None else gray.never_recorded,
                 calibration=cal, sun_diameter_deg=None if sd is None else float(sd),
                 plate_path=rel("plate"), scene_path=rel("scene"), truth=truth, folder=folder, meta=meta)
