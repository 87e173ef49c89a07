"""The light of a composite: the recovered environment and the explicit sun, in the world frame.

The light comes from a validated scene (:func:`lighting_from_spec`: the scene
schema states the frames once) or from a shoot's capture and sun stages
(:func:`lighting_from_shoot`). Every render of a composite is lit through
:meth:`Lighting.scene_entries`, so the light ``iblkit composite`` uses is the
light ``iblkit render`` builds from the same scene file.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from iblkit.errors import IblkitError
from iblkit.probe.rotation import as_rotation


@dataclass
class Lighting:
    """The recovered light.

    probe : the distant environment without the sun, in plate units (H, W, 3), or a path;
        None for a positional environment (``environment``) or none at all.
    mapping, convention : its format for the renderer (``mirrorball``, ``latlong`` …).
    rotation_deg : probe frame → world, any form :func:`iblkit.probe.as_rotation` reads.
    sun : {direction (world frame), diameter_deg, radiance RGB[, illum]} or None.
    lights : more distant disk lights (extracted lights), the same form, world frame.
    environment : a scene entry passed to the renderer as it is: a positional environment (an ILF,
        probes on a proxy; positions in the world frame) or a constant one.
    strength : the distant map's multiplier.
    """

    probe: np.ndarray | str | None
    mapping: str = "mirrorball"
    rotation_deg: float | list = 0.0
    sun: dict | None = None
    warnings: list = field(default_factory=list)   # from the sun stage (reported with the composite's)
    lights: list = field(default_factory=list)
    environment: dict | None = None
    strength: float = 1.0
    convention: str | None = None

    _grid: np.ndarray | None = field(default=None, repr=False)

    @property
    def rotation(self) -> np.ndarray:
        return as_rotation(self.rotation_deg)

    def environment_grid(self) -> tuple[np.ndarray | str, str]:
        """The probe resampled once onto the renderer's environment grid (Mitsuba's lat-long).

        Every render of a composite uses the same light; resampling it once (the renderer's own
        :func:`iblkit.render.envmap.to_mitsuba_bitmap`) instead of per render saves time and
        guarantees the renders see identical texels — the texels ``iblkit render`` would make.
        """
        if self._grid is None:
            from iblkit.render.envmap import to_mitsuba_bitmap
            self._grid = to_mitsuba_bitmap(_probe_pixels(self.probe), self.mapping, self.convention,
                                           source=self.probe if isinstance(self.probe, str) else "environment")
        return self._grid, "mitsuba"

    def disk_lights(self) -> list[dict]:
        """The sun and the extra disk lights as scene-file sun tables (world frame)."""
        return ([self.sun] if self.sun is not None else []) + list(self.lights)

    def scene_entries(self) -> dict:
        """The ``environment`` and ``sun`` entries of a render scene lit by this light."""
        d = {}
        if self.environment is not None:
            d["environment"] = dict(self.environment)
        elif self.probe is not None:
            env, mapping = self.environment_grid()
            d["environment"] = {"file": env, "mapping": mapping, "strength": float(self.strength),
                                "rotation_deg": self.rotation.tolist()}
        disks = self.disk_lights()
        if disks:
            d["sun"] = [{"direction": [float(x) for x in s["direction"]], "diameter_deg": float(s["diameter_deg"]),
                         "radiance": [float(x) for x in s["radiance"]], "illum": bool(s.get("illum", False)),
                         "frame": "world"} for s in disks]
        return d


def _probe_pixels(probe) -> np.ndarray:
    if isinstance(probe, np.ndarray):
        return probe
    from iblkit.io import read_image
    return read_image(probe, channels=3)


def disk_diameter_deg(one_minus_cos: float) -> float:
    """Full apex angle (degrees) of the cone with 1 − cos α = *one_minus_cos* (α = 2 asin √(x/2))."""
    return math.degrees(4.0 * math.asin(math.sqrt(one_minus_cos / 2.0)))


def lighting_from_spec(spec: dict) -> Lighting:
    """The light of a validated scene (:func:`iblkit.render.schema.validate_scene`), in the world frame.

    Suns in the probe's frame (a sun.json, extracted lights) are turned by the environment's
    rotation; world-frame suns are used as they are — the rule the renderer applies.
    """
    env = spec.get("environment")
    R = np.asarray(env["rotation"]) if env is not None and env["kind"] == "map" else np.eye(3)
    disks = []
    for s in spec["suns"]:
        d = np.asarray(s["direction"], float)
        d = R @ d if s["frame"] == "probe" else d
        disks.append({"direction": (d / np.linalg.norm(d)).tolist(),
                      "diameter_deg": disk_diameter_deg(s["one_minus_cos"]),
                      "radiance": list(s["radiance"]), "illum": bool(s["illum"])})
    light = Lighting(probe=None, sun=disks[0] if disks else None, lights=disks[1:])
    if env is None:
        return light
    if env["kind"] != "map":
        light.environment = _positional_entry(env)
        return light
    light.rotation_deg = env["rotation"]
    light.strength = env["strength"]
    if "constant" in env:
        light.environment = {"constant": list(env["constant"]), "strength": env["strength"]}
        return light
    light.probe, light.mapping, light.convention = env["file"], env["mapping"], env.get("convention")
    if light.mapping == "auto":
        from iblkit.io import load_image
        from iblkit.probe import detect_format
        m = detect_format(load_image(env["file"], normalize=True))
        light.mapping, light.convention = m.fmt, m.convention
    return light


#: the raw scene keys of a positional environment, from its validated form
_POSITIONAL_KEYS = {"ilf": ("ilf", "outside", "strength", "dome_radius", "proxy"),
                    "probes": ("proxy", "blend", "strength")}


def _positional_entry(env: dict) -> dict:
    """A validated positional environment back as a scene entry (absolute paths, world frame)."""
    out = {k: env[k] for k in _POSITIONAL_KEYS[env["kind"]] if env.get(k) is not None}
    if env["kind"] == "ilf" and env.get("map") is not None:
        m = env["map"]
        out.update(file=m["file"], mapping=m["mapping"], rotation_deg=m["rotation"])
        if m.get("convention") is not None:
            out["convention"] = m["convention"]
    if env["kind"] == "probes":
        out["probes"] = [{"file": p["file"], "mapping": p["mapping"], "position": p["position"],
                          "rotation_deg": p["rotation"], "mirror_reflectivity": p["mirror_reflectivity"],
                          "scale": p["scale"], "name": p["name"],
                          **({"convention": p["convention"]} if p.get("convention") else {}),
                          **({"ball_radius_m": p["ball_radius_m"]} if p.get("ball_radius_m") else {})}
                         for p in env["probes"]]
    return out


def lighting_from_shoot(folder) -> Lighting:
    """The probe without the sun (plate units) and the explicit sun, from the capture and sun stages."""
    from iblkit.sun import recover_sun_from_shoot
    sr = recover_sun_from_shoot(folder)
    if sr.probe_nosun is None:
        raise IblkitError("the sun stage returned no sun-free probe", path=folder)
    sun = None
    if sr.found:
        sun = {"direction": np.asarray(sr.direction, float).tolist(), "diameter_deg": float(sr.diameter_deg),
               "radiance": np.asarray(sr.radiance, float).tolist()}
    return Lighting(probe=np.asarray(sr.probe_nosun, np.float32), mapping="mirrorball", rotation_deg=0.0, sun=sun,
                    warnings=[f"sun stage: {w}" for w in sr.warnings])


def sun_in_environment(lighting: Lighting, *, margin_deg: float = 1.5, n: int = 48) -> float | None:
    """Flux of the environment map around the explicit sun, as a fraction of the sun's own flux.

    With an explicit sun the environment must be the probe *without* it
    (``probe_nosun.exr``): a probe that still holds the sun (``probe_complete.exr``,
    or an unclipped HDR) lights the scene with the sun twice. The excess over
    the surrounding sky, ∫_cone (L − L_ring) dω with the cone of radius
    a + ``margin_deg`` about the sun (a its angular radius; the margin covers
    the probe's pixel blur) and L_ring the median over the annulus out to twice
    that radius, is compared with L_sun · 2π(1 − cos a) on the mean of the
    channels. Sampled bilinearly on an n×n grid across the cone. Returns None
    when there is no sun or no distant map.
    """
    if lighting.sun is None or lighting.probe is None:
        return None
    from iblkit.probe import sample
    img = np.maximum(np.nan_to_num(np.asarray(_probe_pixels(lighting.probe), np.float32)[..., :3]), 0.0)
    s = lighting.rotation.T @ np.asarray(lighting.sun["direction"], float)          # world → probe frame
    s /= np.linalg.norm(s)
    a = math.radians(float(lighting.sun["diameter_deg"])) / 2.0
    rho = a + math.radians(margin_deg)
    t1 = np.cross(s, [0.0, 1.0, 0.0] if abs(s[1]) < 0.9 else [1.0, 0.0, 0.0])
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(s, t1)

    def cone(r0, r1):
        # stratified polar grid, equal solid angle per sample
        cu = np.cos(r0) - (np.cos(r0) - np.cos(r1)) * (np.arange(n) + 0.5)[:, None] / n
        ph = 2 * np.pi * (np.arange(4 * n) + 0.5)[None, :] / (4 * n)
        st = np.sqrt(1 - cu * cu)
        d = (cu[..., None] * s + (st * np.cos(ph))[..., None] * t1 + (st * np.sin(ph))[..., None] * t2)
        L = np.asarray(sample(img, lighting.mapping, d.reshape(-1, 3), convention=lighting.convention),
                       np.float64).reshape(-1, 3)
        return L, 2 * np.pi * (np.cos(r0) - np.cos(r1))

    L_in, om_in = cone(0.0, rho)
    L_ring, _ = cone(rho, 2 * rho)
    excess = (L_in.mean(axis=0) - np.median(L_ring, axis=0)) * om_in
    sun_flux = np.asarray(lighting.sun["radiance"], float) * 2 * np.pi * (1 - math.cos(a))
    den = float(sun_flux.mean())
    return float(excess.mean() / den) if den > 0 else None


def check_sun_not_in_environment(lighting: Lighting, source=None, *, limit: float = 0.25) -> float | None:
    """Refuse an environment that still contains the explicit sun (it would light the scene twice)."""
    r = sun_in_environment(lighting)
    if r is not None and r > limit:
        raise IblkitError(f"the environment map already contains the sun: {r:.2f} × the explicit sun's flux lies "
                          "in the map around the sun's direction, so the sun would be counted twice",
                          path=source if source is not None else (lighting.probe if isinstance(lighting.probe, str)
                                                                 else "environment"),
                          hint="use the probe without the sun (probe_nosun.exr from `iblkit sun`) as the "
                               "environment, or drop the explicit sun and light with the complete probe")
    return r
