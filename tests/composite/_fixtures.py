"""Helpers shared by the composite tests (not part of the package)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def truth_lighting(shoot: Path):
    """The shoot's *truth* light: the ideal probe (plate units) with its sun pixels filled, plus the
    truth sun. Isolates the composite stage from the sun stage's own errors."""
    from iblkit.composite import Lighting
    from iblkit.io import read_image
    from iblkit.probe import mirrorball_directions
    t = json.loads((shoot / "truth.json").read_text())
    probe = read_image(shoot / "probe_float.exr").astype(np.float32)
    n = probe.shape[0]
    d, valid = mirrorball_directions(n)
    s = np.asarray(t["sun_direction"], float)
    cosang = np.clip(np.nan_to_num(d) @ s, -1, 1)
    ang = np.degrees(np.arccos(cosang))
    ring = valid & (ang > 2.0) & (ang < 4.0)
    med = np.median(probe[ring], axis=0)
    fill = valid & (ang < 2.0) & (probe.max(-1) > 5 * med.max())
    probe[fill] = med
    sun = {"direction": s.tolist(), "diameter_deg": t["sun_angle_deg"], "radiance": t["sun_radiance_dn"]}
    return Lighting(probe=probe, mapping="mirrorball", rotation_deg=0.0, sun=sun)


def downsampled_scene(shoot: Path, factor: int, lighting=None):
    """sun-dev's composite scene at 1/factor resolution (plate box-downsampled, camera resized)."""
    from iblkit.composite import scene_from_dict
    from iblkit.composite.metrics import box_downsample
    d = json.loads((shoot / "scene.json").read_text())
    cam = dict(d["camera"])
    cam["width"] //= factor
    cam["height"] //= factor
    d["camera"] = cam
    cs = scene_from_dict({**d, "plate": "plate.exr"}, base=shoot, lighting=lighting or truth_lighting(shoot),
                         plate_path=shoot / "plate.exr")
    cs.plate = box_downsample(cs.plate, factor)
    return cs
