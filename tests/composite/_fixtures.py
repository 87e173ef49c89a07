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


def ground_points(shoot: Path, factor: int, S: int = 1):
    """Per plate pixel (1/*factor* size) and each of its S × S sub-samples: the camera ray's point on
    the ground y = 0 and whether the ray goes down (a pinhole of the shoot's scene.json camera, in
    numpy: the independent references' own camera). Yields (P (H, W, 3), down (H, W)) S² times."""
    from iblkit.render.xcheck import pinhole_directions
    cam = json.loads((shoot / "scene.json").read_text())["camera"]
    W, H = cam["width"] // factor, cam["height"] // factor
    cam = {**cam, "width": W, "height": H}
    pos = np.asarray(cam["position"], float)
    for k in range(S * S):
        cols, rows = np.meshgrid(np.arange(W) + (k % S + 0.5) / S, np.arange(H) + (k // S + 0.5) / S)
        d = pinhole_directions(cam, cols, rows)
        down = d[..., 1] < 0
        yield pos + d * (-pos[1] / np.where(down, d[..., 1], -1.0))[..., None], down


def footprint_mean(shoot: Path, factor: int, E_map: np.ndarray, centre, ext: float, S: int = 4) -> np.ndarray:
    """A map binned on the ground (bins² over [centre ± ext] in x and z) averaged over each plate
    pixel's footprint (S × S rays per pixel; 0 where a ray misses the map or the ground)."""
    bins = E_map.shape[0]
    E = 0.0
    for P, down in ground_points(shoot, factor, S):
        ix = np.floor((P[..., 0] - centre[0] + ext) / (2 * ext / bins)).astype(int)
        iz = np.floor((P[..., 2] - centre[2] + ext) / (2 * ext / bins)).astype(int)
        ok = down & (ix >= 0) & (ix < bins) & (iz >= 0) & (iz < bins)
        E = E + np.where(ok, E_map[np.clip(iz, 0, bins - 1), np.clip(ix, 0, bins - 1)], 0.0) / (S * S)
    return E
