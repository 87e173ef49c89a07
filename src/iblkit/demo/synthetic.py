"""A procedural sunlit shoot, made in code, for the demo (and as a test fixture).

It writes a shoot folder in the layout of ``../shared/data/README.md``:
mirror-ball brackets and gray-sphere brackets as 16-bit linear TIFFs through a
simulated sensor (shot noise, read noise, clipping at full well), a
``shoot.json`` with what a photographer would know, and a ``truth.json`` with
what the pipeline should recover (sun direction and radiance in plate units).

The light is analytic, so every image is exact up to the sensor model:

* sky: a zenith-to-horizon gradient plus a circumsolar glow (radiance, arbitrary
  units ≈ 1);
* ground (below the horizon): a tiled Lambertian plane at the capture height,
  lit by the sky and the sun, seen to the horizon;
* sun: a uniform disk of angular diameter ``sun_diameter_deg``.

Sensor model (same as the shared Cycles shoots):
``DN = clip(round(Poisson(k·gain·L·ρ_mirror/lens_ratio·t)/k + N(0, σ_read)), 0, 65535)``.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from iblkit.probe.latlong import latlong_directions, latlong_solid_angles
from iblkit.probe.mirrorball import mirrorball_direction, mirrorball_pixel_uv


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


@dataclass
class SyntheticSky:
    """An analytic sunlit environment (iblkit world frame, +Y up).

    Radiance units are arbitrary ("scene units"); ``gain`` converts them to plate
    units (DN/s) in :func:`make_shoot`.
    """

    sun_elevation_deg: float = 40.0
    sun_azimuth_deg: float = 35.0   # from +Z toward +X (the shared shoots' convention)
    sun_diameter_deg: float = 0.53
    sun_irradiance: tuple = (20.0, 19.0, 17.0)   # irradiance normal to the sun
    zenith: tuple = (0.35, 0.55, 1.05)
    horizon: tuple = (1.3, 1.45, 1.6)
    glow: tuple = (2.0, 1.8, 1.4)
    ground_albedo: tuple = ((0.30, 0.27, 0.22), (0.16, 0.155, 0.15))
    tile_size_m: float = 0.5
    capture_height_m: float = 1.0
    _e_sky: np.ndarray | None = field(default=None, repr=False)

    @property
    def sun_direction(self) -> np.ndarray:
        el, az = np.radians(self.sun_elevation_deg), np.radians(self.sun_azimuth_deg)
        return np.array([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)])

    @property
    def sun_solid_angle(self) -> float:
        """Ω = 2π(1 − cos a), a = half the angular diameter."""
        return 2.0 * np.pi * (1.0 - np.cos(np.radians(self.sun_diameter_deg) / 2.0))

    @property
    def sun_radiance(self) -> np.ndarray:
        """Uniform disk radiance L = E / Ω."""
        return np.asarray(self.sun_irradiance) / self.sun_solid_angle

    def sky_radiance(self, d: np.ndarray) -> np.ndarray:
        """Sky radiance for directions d (…, 3) with d_y ≥ 0 (no sun disk)."""
        y = np.clip(d[..., 1], 0.0, 1.0)[..., None]
        t = (1.0 - y) ** 3
        base = np.asarray(self.zenith) * (1 - t) + np.asarray(self.horizon) * t
        cosg = np.clip(d @ self.sun_direction, -1.0, 1.0)
        gamma = np.arccos(cosg)[..., None]
        return base + np.asarray(self.glow) * np.exp(-gamma / 0.12)

    def sky_horizontal_irradiance(self) -> np.ndarray:
        """Irradiance of the sky alone on an upward horizontal surface, (3,)."""
        if self._e_sky is None:
            h, w = 256, 512
            d = latlong_directions(h, w)
            dom = latlong_solid_angles(h, w)
            up = d[..., 1] > 0
            L = self.sky_radiance(d)
            self._e_sky = np.einsum("ij,ijc->c", dom * np.where(up, d[..., 1], 0.0), L)
        return self._e_sky

    def ground_radiance(self, d: np.ndarray) -> np.ndarray:
        """Radiance of the tiled ground plane seen from the capture point along d (d_y < 0)."""
        e = self.sky_horizontal_irradiance() + np.asarray(self.sun_irradiance) * self.sun_direction[1]
        with np.errstate(divide="ignore", invalid="ignore"):
            dist = self.capture_height_m / np.maximum(-d[..., 1], 1e-6)
        x = d[..., 0] * dist
        z = d[..., 2] * dist
        checker = (np.floor(x / self.tile_size_m) + np.floor(z / self.tile_size_m)) % 2
        a0, a1 = (np.asarray(a) for a in self.ground_albedo)
        albedo = np.where(checker[..., None] > 0, a1, a0)
        # far away the tiles are smaller than a pixel: fade to their mean (what a camera sees)
        fade = np.clip((dist - 20.0) / 40.0, 0.0, 1.0)[..., None]
        albedo = albedo * (1 - fade) + 0.5 * (a0 + a1) * fade
        return albedo * e / np.pi

    def radiance(self, d: np.ndarray, include_sun: bool = True) -> np.ndarray:
        """Environment radiance along unit directions d (…, 3) → (…, 3)."""
        d = np.asarray(d, dtype=np.float64)
        L = np.where(d[..., 1:2] >= 0.0, self.sky_radiance(d), self.ground_radiance(d))
        if include_sun:
            cos_a = np.cos(np.radians(self.sun_diameter_deg) / 2.0)
            in_sun = (d @ self.sun_direction) >= cos_a
            L = L + in_sun[..., None] * self.sun_radiance
        return L


def render_mirrorball(sky: SyntheticSky, n: int, supersample: int = 3, sun_supersample: int = 64,
                      include_sun: bool = True) -> np.ndarray:
    """Box-filtered mirror-ball image (n, n, 3) of *sky* (reflectivity 1), 0 outside the ball.

    Pixels are averaged over ``supersample²`` sub-pixel directions; the few
    pixels near the sun get ``sun_supersample²`` so the tiny disk is integrated.
    """
    k = supersample
    u, v = mirrorball_pixel_uv(n)
    off = ((np.arange(k) + 0.5) / k - 0.5) * (2.0 / n)
    img = np.zeros((n, n, 3))
    for ou in off:
        for ov in off:
            uu, vv = u + ou, v + ov
            inside = uu * uu + vv * vv < 1.0
            d = mirrorball_direction(np.where(inside, uu, 0), np.where(inside, vv, 0))
            img += np.where(inside[..., None], sky.radiance(d, include_sun=False), 0.0)
    img /= k * k
    if not include_sun:
        return img
    # the sun disk: integrate it exactly-enough over the pixels it touches
    s = sky.sun_direction
    su, sv = s[0] / np.sqrt(2 * (1 + s[2])), s[1] / np.sqrt(2 * (1 + s[2]))
    col, row = (su + 1) * n / 2 - 0.5, (1 - sv) * n / 2 - 0.5
    r0, c0 = int(round(row)), int(round(col))
    m = sun_supersample
    sub = ((np.arange(m) + 0.5) / m - 0.5) * (2.0 / n)
    cos_a = np.cos(np.radians(sky.sun_diameter_deg) / 2.0)
    # the disk covers Ω/4 of (u, v) area; near the rim it is stretched, hence the generous margin
    half = int(np.ceil(4.0 * np.sqrt(sky.sun_solid_angle / (4.0 * np.pi)) * n / 2.0)) + 3
    for i in range(max(r0 - half, 0), min(r0 + half + 1, n)):
        for j in range(max(c0 - half, 0), min(c0 + half + 1, n)):
            uu = u[i, j] + sub[None, :]
            vv = v[i, j] + sub[:, None]
            inside = uu * uu + vv * vv < 1.0
            d = mirrorball_direction(np.where(inside, uu, 0), np.where(inside, vv, 0))
            frac = ((d @ s >= cos_a) & inside).mean()
            img[i, j] += frac * sky.sun_radiance
    return img


def render_diffuse_sphere(sky: SyntheticSky, n: int, reflectance=(1.0, 1.0, 1.0), env_res: int = 128) -> np.ndarray:
    """Orthographic image (n, n, 3) of a Lambertian sphere lit by *sky*, 0 outside.

    Irradiance E(n) = Σ L(ω) max(0, n·ω) Δω over a lat-long tabulation of the
    sky and ground, plus the sun as E_sun·max(0, n·s) (its 0.27° half-angle
    changes the terminator by a negligible amount for a demo).
    """
    u, v = mirrorball_pixel_uv(n)
    r2 = u * u + v * v
    inside = r2 < 1.0
    normals = np.stack([u, v, np.sqrt(np.clip(1 - r2, 0, 1))], axis=-1)[inside]
    h = env_res
    d = latlong_directions(h, 2 * h)
    # supersample the ground tiles a little so the tabulation is smooth
    L = sky.radiance(d, include_sun=False).reshape(-1, 3)
    w = (latlong_solid_angles(h, 2 * h)).reshape(-1)
    dirs = d.reshape(-1, 3)
    # float32 products (sums of 2·h² terms: ~1e-6 relative, far below the 16-bit frames' noise), 3× faster
    E = np.zeros((normals.shape[0], 3))
    dirs_t, Lw = dirs.T.astype(np.float32), (L * w[:, None]).astype(np.float32)
    for a in range(0, normals.shape[0], 4096):
        cos = normals[a:a + 4096].astype(np.float32) @ dirs_t
        np.maximum(cos, 0.0, out=cos)
        E[a:a + 4096] = cos @ Lw
    E += np.maximum(normals @ sky.sun_direction, 0.0)[:, None] * np.asarray(sky.sun_irradiance)[None, :]
    img = np.zeros((n, n, 3))
    img[inside] = np.asarray(reflectance) * E / np.pi
    return img


def simulate_sensor(radiance_dn_s: np.ndarray, t: float, rng: np.random.Generator, *,
                    electrons_per_dn: float = 0.6, read_noise_dn: float = 2.0, full_well: int = 65535) -> np.ndarray:
    """Linear sensor: Poisson shot noise, Gaussian read noise, clipping, 16-bit DN."""
    k = electrons_per_dn
    mean_e = np.clip(radiance_dn_s * t * k, 0, 1e12)
    big = mean_e > 1e7          # Poisson of huge means: a normal approximation is exact enough
    e = np.empty_like(mean_e)
    e[~big] = rng.poisson(mean_e[~big])
    e[big] = mean_e[big] + np.sqrt(mean_e[big]) * rng.standard_normal(big.sum())
    dn = e / k + rng.normal(0.0, read_noise_dn, size=e.shape)
    return np.clip(np.rint(dn), 0, full_well).astype(np.uint16)


def make_shoot(folder: str | os.PathLike, *, sky: SyntheticSky | None = None, probe_size: int = 256,
               gray_size: int = 128, seed: int = 7, gain: float = 180000.0,
               mirror_reflectivity=(0.632, 0.647, 0.653), gray_reflectance=(0.32, 0.333, 0.346),
               lens_ratio=(1.42, 1.40, 1.38), probe_times=(1 / 60, 1 / 250, 1 / 1000),
               gray_times=(1 / 8, 1 / 30)) -> Path:
    """Write a synthetic shoot folder (brackets, shoot.json, truth.json); return its path."""
    import tifffile

    from iblkit.io import write_image
    sky = sky or SyntheticSky()
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    lens = np.asarray(lens_ratio)
    probe_L = render_mirrorball(sky, probe_size)               # environment radiance (scene units)
    gray_L = render_diffuse_sphere(sky, gray_size, reflectance=gray_reflectance)
    exposures = {}
    probe_dn_s = gain * probe_L * np.asarray(mirror_reflectivity) / lens
    for t in probe_times:
        name = f"probe_t{int(round(1 / t)):04d}.tif"
        tifffile.imwrite(folder / name, simulate_sensor(probe_dn_s, t, rng), photometric="rgb")
        exposures[name] = t
    gray_dn_s = gain * gray_L / lens
    for t in gray_times:
        name = f"gray_t{int(round(1 / t)):04d}.tif"
        tifffile.imwrite(folder / name, simulate_sensor(gray_dn_s, t, rng), photometric="rgb")
        exposures[name] = t
    write_image(folder / "probe_float.exr", (gain * probe_L).astype(np.float32))
    write_image(folder / "gray_float.exr", (gain * gray_L / np.asarray(gray_reflectance)).astype(np.float32))
    shoot = {
        "exposures": exposures, "saturation_dn": 65535, "black_level_dn": 0,
        "calibration": {"mirror_reflectivity": list(mirror_reflectivity),
                        "gray_reflectance": list(gray_reflectance), "lens_ratio": list(lens_ratio)},
        "sun_diameter_deg": sky.sun_diameter_deg, "probe_frame": "mirror-ball frame = world frame",
        "probe_resolution": probe_size, "gray_resolution": gray_size,
        "units": "brackets: 16-bit RGB TIFF, linear DN, black level 0; DN/t * lens_ratio = plate units (DN per second)",
    }
    truth = {
        "generator": "iblkit.demo.synthetic", "seed": seed,
        "sun_direction": sky.sun_direction.tolist(),
        "sun_elevation_deg": sky.sun_elevation_deg, "sun_azimuth_deg": sky.sun_azimuth_deg,
        "sun_radiance_dn": (gain * sky.sun_radiance).tolist(),
        "sun_irradiance_normal_dn": (gain * np.asarray(sky.sun_irradiance)).tolist(),
        "sun_solid_angle_sr": sky.sun_solid_angle, "gain": gain,
        "probe_float": "probe_float.exr: environment radiance in plate units (DN/s), mirror-ball frame",
        "gray_float": "gray_float.exr: the gray sphere as a white (albedo 1) sphere, plate units",
    }
    for name, obj in (("shoot.json", shoot), ("truth.json", truth)):
        (folder / name).write_text(json.dumps(obj, indent=2))
    return folder


def write_uv_sphere_obj(path: str | os.PathLike, center, radius: float, n_lon: int = 64, n_lat: int = 32) -> Path:
    """Write a triangulated UV sphere with per-vertex normals as OBJ (world frame, outward winding)."""
    center = np.asarray(center, dtype=np.float64)
    th = np.linspace(0.0, np.pi, n_lat + 1)
    ph = np.linspace(0.0, 2 * np.pi, n_lon + 1)[:-1]
    T, P = np.meshgrid(th[1:-1], ph, indexing="ij")
    ring = np.stack([np.sin(T) * np.sin(P), np.cos(T), np.sin(T) * np.cos(P)], axis=-1).reshape(-1, 3)
    normals = np.concatenate([[[0, 1, 0]], ring, [[0, -1, 0]]])
    verts = center + radius * normals
    faces = []
    top, bottom = 0, len(normals) - 1

    def idx(i, j):
        return 1 + i * n_lon + (j % n_lon)
    for j in range(n_lon):
        faces.append((top, idx(0, j), idx(0, j + 1)))
        faces.append((bottom, idx(n_lat - 2, j + 1), idx(n_lat - 2, j)))
    for i in range(n_lat - 2):
        for j in range(n_lon):
            a, b, c, d = idx(i, j), idx(i, j + 1), idx(i + 1, j), idx(i + 1, j + 1)
            faces += [(a, c, b), (b, c, d)]
    lines = [f"v {x:.7f} {y:.7f} {z:.7f}" for x, y, z in verts]
    lines += [f"vn {x:.7f} {y:.7f} {z:.7f}" for x, y, z in normals]
    lines += [f"f {a + 1}//{a + 1} {b + 1}//{b + 1} {c + 1}//{c + 1}" for a, b, c in faces]
    from iblkit.io import atomic_output
    path = Path(path)
    with atomic_output(path) as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    return path


def sky_latlong(sky: SyntheticSky, height: int = 256, supersample: int = 2) -> np.ndarray:
    """The environment without the sun as an iblkit lat-long map (height × 2·height × 3), box-filtered."""
    from iblkit.probe.latlong import latlong_direction
    k = supersample
    h, w = height, 2 * height
    acc = np.zeros((h, w, 3))
    for a in range(k):
        for b in range(k):
            s = (np.arange(w) + (a + 0.5) / k) / w
            t = (np.arange(h) + (b + 0.5) / k) / h
            ss, tt = np.meshgrid(s, t)
            acc += sky.radiance(latlong_direction(ss, tt), include_sun=False)
    return acc / (k * k)


def make_local_scene(folder: str | os.PathLike, *, sky: SyntheticSky | None = None, gain: float = 180000.0,
                     width: int = 320, height: int = 180, spp: int = 256, seed: int = 7,
                     ground_half_size: float = 30.0) -> Path:
    """Add a plate and a local scene (scene.json + objects/) to a synthetic shoot folder.

    The plate is rendered by :mod:`iblkit.render` (the sky map + the sun disk, a
    ground plane y = 0 with the same tiles the probe sees), in plate units.
    The scene places a diffuse and a mirror sphere on that ground for the
    compositor.
    """
    from iblkit.io import write_image
    from iblkit.render import render

    sky = sky or SyntheticSky()
    folder = Path(folder)
    (folder / "objects").mkdir(parents=True, exist_ok=True)
    S, tile = ground_half_size, sky.tile_size_m
    n_tiles = int(round(2 * S / tile))
    i, j = np.meshgrid(np.arange(n_tiles), np.arange(n_tiles), indexing="ij")
    a0, a1 = (np.asarray(a, dtype=np.float32) for a in sky.ground_albedo)
    texture = np.where(((i + j) % 2 == 1)[..., None], a1, a0).astype(np.float32)
    # row from the top ↔ z increasing, column ↔ x increasing (the shared shoots' mapping)
    ground = {"vertices": np.array([[-S, 0, -S], [S, 0, -S], [S, 0, S], [-S, 0, S]], np.float32),
              "faces": np.array([[0, 2, 1], [0, 3, 2]], np.uint32),
              "uv": np.array([[0, 1], [1, 1], [1, 0], [0, 0]], np.float32)}
    camera = {"position": [0.0, 1.1, 3.4], "look_at": [0.0, 0.3, 0.0], "up": [0.0, 1.0, 0.0],
              "vfov_deg": 40.0, "width": width, "height": height, "pixel_filter": "box"}
    plate_scene = {
        "camera": camera,
        "environment": {"file": (gain * sky_latlong(sky)).astype(np.float32), "mapping": "latlong"},
        "sun": {"direction": sky.sun_direction.tolist(), "diameter_deg": sky.sun_diameter_deg,
                "radiance": (gain * sky.sun_radiance).tolist()},
        "objects": [{"name": "ground", "mesh": ground,
                     "material": {"type": "diffuse", "texture": texture, "texture_encoding": "linear",
                                  "texture_filter": "nearest"}}],
        "render": {"spp": spp, "max_depth": 4, "seed": seed},
    }
    plate = render(plate_scene, aovs=()).image
    write_image(folder / "plate.exr", plate)
    write_uv_sphere_obj(folder / "objects" / "diffuse_sphere.obj", (-0.45, 0.25, 0.1), 0.25)
    write_uv_sphere_obj(folder / "objects" / "mirror_sphere.obj", (0.35, 0.25, -0.3), 0.25)
    scene = {
        "camera": camera,
        "ground_plane": {"point": [0.0, 0.0, 0.0], "normal": [0.0, 1.0, 0.0]},
        "objects": [
            {"name": "diffuse_sphere", "mesh": "objects/diffuse_sphere.obj",
             "material": {"type": "diffuse", "reflectance": [0.8, 0.8, 0.8]}},
            {"name": "mirror_sphere", "mesh": "objects/mirror_sphere.obj",
             "material": {"type": "mirror", "reflectivity": [0.9, 0.9, 0.9]}},
        ],
    }
    (folder / "scene.json").write_text(json.dumps(scene, indent=2))
    shoot = json.loads((folder / "shoot.json").read_text())
    shoot.update(plate="plate.exr", scene="scene.json")
    (folder / "shoot.json").write_text(json.dumps(shoot, indent=2))
    truth_path = folder / "truth.json"
    if truth_path.exists():
        truth = json.loads(truth_path.read_text())
        truth["capture_point"] = [0.0, sky.capture_height_m, 0.0]
        truth_path.write_text(json.dumps(truth, indent=2))
    return folder
