"""Compositing synthetic objects into a plate with shadows: the whole of §6.2.2.

Steps (each a public function):

1. camera — given, or solved (:mod:`iblkit.composite.camera`);
2. local scene — tessellated and projectively texture-mapped
   (:func:`build_local_meshes`);
3. albedo recovery — irradiance under probe-without-sun + explicit sun +
   interreflection, albedo = π·plate / E (:func:`recover_albedo`);
4. final renders — objects + local scene with the recovered albedo, and the
   local scene alone, with the same samples (:func:`render_local_scene`);
5. composite — ``differential`` (Debevec 1998, default) or ``full`` (the
   chapter's) (:mod:`iblkit.composite.differential`);
6. outputs and figure (:func:`write_composite_outputs`).

Common random numbers: the irradiance render, the render without the objects
and the render with them use the same seed and sample count, so a path that
never meets an object is computed identically in all three. Hence the
differential composite equals the plate bit for bit wherever the objects
have no effect, and the noise of the object-induced change (shadow,
interreflection) is the noise of that change alone.
"""
from __future__ import annotations

import copy
import json
import math
import os
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from iblkit.composite.camera import Camera, CameraSolve, camera_from_dict, read_points_csv, solve_camera_pnp
from iblkit.composite.differential import (AlbedoRange, albedo_from_irradiance, albedo_out_of_range,
                                           check_albedo_range, check_plate_size, differential_composite,
                                           full_composite, irradiance_from_stand_in)
from iblkit.composite.local_scene import (LocalSurface, SurfaceMesh, default_ground_extent, drop_hidden_cells,
                                          ground_surface_from_scene, parse_local_surface, planar_surface_mesh,
                                          subdivided_mesh)
from iblkit.composite.objects import ObjectGeometry, check_objects, load_object_geometry, read_obj
from iblkit.errors import IblkitError

MODES = ("differential", "full")
STAND_IN_ALBEDO = 0.5  # the chapter's 50 % gray stand-in (Fig. 6.21a)


@dataclass
class Lighting:
    """The recovered distant light.

    probe : the environment without the sun, in plate units (H, W, 3), or a path.
    mapping : its format for the renderer (``mirrorball``, ``latlong`` …).
    rotation_deg : rotation of the probe frame into the world frame.
    sun : {direction (probe→world frame applied), diameter_deg, radiance RGB} or None.
    """

    probe: np.ndarray | str
    mapping: str = "mirrorball"
    rotation_deg: float | list = 0.0
    sun: dict | None = None
    warnings: list = field(default_factory=list)   # from the sun stage (reported with the composite's)

    _grid: np.ndarray | None = field(default=None, repr=False)

    def environment_grid(self) -> tuple[np.ndarray | str, str]:
        """The probe resampled once onto the renderer's environment grid (Mitsuba's lat-long).

        Every render of a composite uses the same light; resampling it once
        (bilinear, :func:`iblkit.probe.sample`) instead of per render saves
        time and guarantees the renders see identical texels.
        """
        if self.mapping in ("iblkit", "blender", "mitsuba", "openexr", "pbrt", "latlong"):
            return self.probe, self.mapping
        if self._grid is None:
            from iblkit.probe import sample
            from iblkit.render import mitsuba_texel_directions
            img = self.probe
            if not isinstance(img, np.ndarray):
                from iblkit.io import read_image
                img = read_image(img, channels=3)
            img = np.maximum(np.nan_to_num(np.asarray(img, np.float32)), 0.0)
            h, w = img.shape[:2]
            n = max(64, min(4096, 2 * int(math.sqrt(h * w / 2))))
            dirs = mitsuba_texel_directions(n + 1, 2 * n)
            self._grid = np.asarray(sample(img, self.mapping, dirs.reshape(-1, 3)), np.float32).reshape(
                n + 1, 2 * n, 3)
        return self._grid, "mitsuba"

    def scene_entries(self) -> dict:
        env, mapping = self.environment_grid()
        d = {"environment": {"file": env, "mapping": mapping, "strength": 1.0,
                             "rotation_deg": self.rotation_deg}}
        if self.sun is not None:
            d["sun"] = {"direction": [float(x) for x in self.sun["direction"]],
                        "diameter_deg": float(self.sun["diameter_deg"]),
                        "radiance": [float(x) for x in self.sun["radiance"]]}
        return d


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
    when there is no sun or the map cannot be sampled.
    """
    if lighting.sun is None:
        return None
    from iblkit.probe import sample
    img = lighting.probe
    try:
        if not isinstance(img, np.ndarray):
            from iblkit.io import read_image
            img = read_image(img, channels=3)
        img = np.maximum(np.nan_to_num(np.asarray(img, np.float32)[..., :3]), 0.0)
        R = np.asarray(lighting.rotation_deg, float)
        if R.shape != (3, 3):
            R = np.asarray(probe_rotation(lighting.rotation_deg), float)
        s = R.T @ np.asarray(lighting.sun["direction"], float)          # world → probe frame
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
            L = np.asarray(sample(img, lighting.mapping, d.reshape(-1, 3)), np.float64).reshape(-1, 3)
            return L, 2 * np.pi * (np.cos(r0) - np.cos(r1))

        L_in, om_in = cone(0.0, rho)
        L_ring, _ = cone(rho, 2 * rho)
    except Exception:  # noqa: BLE001 - a check, never a reason to fail on a map it cannot read this way
        return None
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


@dataclass
class CompositeScene:
    """Everything a composite needs, in memory.

    plate : (H, W, 3) float32 radiance (plate units). camera : :class:`Camera`.
    local : local surfaces. objects : scene-file object entries (absolute mesh paths).
    lighting : :class:`Lighting`. max_depth, seed : render settings.
    area_lights : issue 4's ``area_lights`` (local light sources), rendered in every pass.
    """

    plate: np.ndarray
    camera: Camera
    local: list
    objects: list
    lighting: Lighting
    max_depth: int = 10
    seed: int = 0
    plate_path: str | None = None
    camera_solve: CameraSolve | None = None
    truth: dict = field(default_factory=dict)
    source: str | None = None
    area_lights: list = field(default_factory=list)


@dataclass
class CompositeResult:
    """What :func:`composite_scene` produced (all plate-grid arrays, float32).

    composite (H, W, 3); albedo (H, W, 3) and irradiance (H, W, 3) on the local
    scene (0 elsewhere), coverage (H, W) of the albedo-mapped local scene;
    object_mask (H, W); render_with / render_without the two final renders;
    relnoise (H, W, 3) the composite's own noise estimate (A − B)/(A + B) from
    the two halves of the samples (as the truth files define it);
    albedo_range the out-of-[0, 1] report; stats numbers for the report
    (timings, plate reproduction, metrics against truth when present);
    outputs written file paths by role.
    """

    composite: np.ndarray
    mode: str
    plate: np.ndarray
    albedo: np.ndarray
    irradiance: np.ndarray
    coverage: np.ndarray
    local_coverage: np.ndarray
    object_mask: np.ndarray
    render_with: np.ndarray
    render_without: np.ndarray
    albedo_range: AlbedoRange
    camera: Camera
    camera_solve: CameraSolve | None
    spp: int
    albedo_iterations: int
    stats: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)
    outputs: dict = field(default_factory=dict)
    relnoise: np.ndarray | None = None

    def summary(self) -> dict:
        s = {"mode": self.mode, "spp": self.spp, "albedo_iterations": self.albedo_iterations,
             "camera": self.camera.to_dict(), "albedo": self.albedo_range.summary(),
             "stats": self.stats, "warnings": list(self.warnings), "outputs": dict(self.outputs)}
        if self.camera_solve is not None:
            s["camera_solve"] = self.camera_solve.summary()
        return s


# --- 2. local scene -------------------------------------------------------------

def build_local_meshes(camera: Camera, surfaces: list[LocalSurface], objects: list[ObjectGeometry],
                       sun_direction=None) -> list[SurfaceMesh]:
    """Tessellate and projectively texture-map the ``albedo`` and ``radiance`` surfaces.

    A ground plane without a ``radius`` gets the patch of
    :func:`iblkit.composite.local_scene.default_ground_extent` around the
    objects. Raises when the camera sees none of the local scene.
    """
    meshes = []
    bounds = [o.bounds for o in objects]
    for s in surfaces:
        if s.mode == "distant":
            continue
        if s.kind in ("plane", "polygon"):
            c = r = None
            if s.kind == "plane" and s.radius is None and bounds:
                c, r = default_ground_extent(bounds, s.point, s.normal, sun_direction)
            meshes.append(planar_surface_mesh(camera, s, default_radius=r, default_center=c))
        else:
            if "mesh" in s.extra:
                V, F = read_obj(s.extra["mesh"])
            else:
                V, F = s.vertices, s.faces
            meshes.append(subdivided_mesh(camera, s, V, F))
    meshes = drop_hidden_cells(meshes)
    seen = 0
    for m in meshes:
        if m.pixel_cover is not None:
            seen += int(m.pixel_cover.sum())
        else:
            xy, z = camera.project(m.vertices)
            seen += int(((z > 0) & (xy[:, 0] >= 0) & (xy[:, 0] <= camera.width) & (xy[:, 1] >= 0) &
                         (xy[:, 1] <= camera.height)).sum())
    if meshes and seen == 0:
        raise IblkitError("the camera sees none of the local scene (no plate pixel falls on the ground plane "
                          "or the local surfaces)",
                          hint="check the camera (position, look_at, vfov_deg) and the ground plane's point and "
                               "normal; the ground must be in front of the camera")
    if not meshes:
        raise IblkitError("the local scene is empty: every surface is 'distant'",
                          hint="give at least one surface in 'albedo' (or 'radiance') mode, e.g. the ground plane")
    return meshes


def _uv_for_renderer(uv_img: np.ndarray) -> np.ndarray:
    """Image-convention (x/W, y/H) → the renderer's mesh-array convention (OBJ: v = 0 at the bottom)."""
    uv = np.asarray(uv_img, np.float32).copy()
    uv[:, 1] = 1.0 - uv[:, 1]
    return uv


def local_scene_objects(meshes: list[SurfaceMesh], albedo_texture: np.ndarray | None,
                        radiance_texture: np.ndarray) -> list[dict]:
    """Scene-file object entries (issue 4 schema, arrays) for the local surfaces.

    ``albedo`` surfaces: diffuse with the plate-grid albedo texture (nearest
    filtering: one texel per pixel footprint). ``radiance`` surfaces: emissive
    with the plate itself as texture (the billboard).
    """
    out = []
    for k, m in enumerate(meshes):
        if len(m.faces) == 0:
            continue
        arrays = {"vertices": m.vertices.astype(np.float32), "faces": m.faces.astype(np.uint32),
                  "uv": _uv_for_renderer(m.uv), "normals": m.normals.astype(np.float32)}
        if m.mode == "albedo":
            mat = {"type": "diffuse", "texture": np.ascontiguousarray(albedo_texture, np.float32),
                   "texture_encoding": "linear", "texture_filter": "nearest"}
        else:
            mat = {"type": "emissive", "texture": np.ascontiguousarray(radiance_texture, np.float32),
                   "texture_encoding": "linear", "texture_filter": "nearest"}
        out.append({"name": f"local_{k}_{m.name}", "mesh": arrays, "material": mat})
    return out


@dataclass
class HalfRenders:
    """A render taken as two independent halves of its samples (renderer seeds 2s and 2s + 1).

    image : the full estimate, (n_a·A + n_b·B)/(n_a + n_b); half_a, half_b : the halves; aovs : the
    same mean of the halves' AOVs; object_names : the renderer's object order.
    The halves give a per-pixel noise estimate, relnoise = (A − B)/(A + B), defined as the
    truth files' ``truth_composite_relnoise.exr``.
    """

    image: np.ndarray
    half_a: np.ndarray
    half_b: np.ndarray
    aovs: dict
    object_names: list
    seconds: float


def firefly_free(h: HalfRenders, where: np.ndarray, ratio: float = 3.0) -> tuple[np.ndarray, np.ndarray]:
    """The render's estimate with unconverged fireflies taken out, and the mask of pixels changed.

    A firefly is a rare, very bright path (sun light reaching a diffuse surface through a mirror
    or glass object): at a few hundred samples it lands in one half of the samples and not the
    other. Where (``where``) the brighter half's luminance exceeds *ratio* × the other's (plus a
    floor of 1e-3 of the image's median, so that dark pixels are not judged on noise), the
    pixel takes the dimmer half: the estimate without the rare event. Converged pixels
    (halves alike) are untouched, and two renders with identical halves make identical choices,
    so differential compositing still reproduces the plate exactly where objects have no effect.
    Pixels of the objects themselves should be left out of *where*: a sub-pixel sun glint in a
    mirror is such an event too, and real.
    """
    lum = lambda x: x[..., 0] * 0.2126 + x[..., 1] * 0.7152 + x[..., 2] * 0.0722  # noqa: E731
    ya, yb = lum(h.half_a), lum(h.half_b)
    floor = 1e-3 * float(np.median(lum(h.image)))
    hi, lo = np.maximum(ya, yb), np.minimum(ya, yb)
    fire = where & (hi > ratio * lo + floor)
    dimmer = np.where((ya <= yb)[..., None], h.half_a, h.half_b)
    return np.where(fire[..., None], dimmer, h.image).astype(np.float32), fire


MAX_SEED = 32767  # the renderer seeds pass k with seed·65536 + k in 32 bits, and we use 2s + 1


def render_local_scene(camera: Camera, lighting: Lighting, local_objects: list[dict], objects: list[dict], *,
                       spp: int, seed: int, max_depth: int, aovs=("mask",), area_lights=()) -> HalfRenders:
    """Render the local scene (and the objects) from the plate camera with iblkit's renderer.

    Two halves of ⌈spp/2⌉ and ⌊spp/2⌋ samples with renderer seeds 2·seed
    and 2·seed + 1 (every render of a composite uses the same two seeds, so
    they keep sharing their random numbers; different seeds give disjoint
    sample sets), averaged.
    """
    if not 0 <= int(seed) <= MAX_SEED:
        raise IblkitError(f"seed must be in [0, {MAX_SEED}], got {seed}")
    from iblkit.render import render
    scene = {"camera": camera.to_dict(), **lighting.scene_entries(),
             "objects": list(local_objects) + list(objects),
             "render": {"max_depth": int(max_depth), "spp": int(spp), "seed": int(seed)}}
    if area_lights:
        scene["area_lights"] = list(area_lights)
    na, nb = (int(spp) + 1) // 2, int(spp) // 2
    a = render(scene, spp=na, seed=2 * int(seed), aovs=tuple(aovs))
    if nb == 0:
        return HalfRenders(a.image, a.image, a.image, a.aovs, a.object_names, a.seconds)
    b = render(scene, spp=nb, seed=2 * int(seed) + 1, aovs=tuple(aovs))
    wa, wb = na / (na + nb), nb / (na + nb)
    mean = lambda x, y: (wa * x.astype(np.float64) + wb * y.astype(np.float64)).astype(np.float32)
    aov = {k: mean(a.aovs[k], b.aovs[k]) for k in a.aovs}
    return HalfRenders(mean(a.image, b.image), a.image, b.image, aov, a.object_names, a.seconds + b.seconds)


def recover_albedo(plate: np.ndarray, camera: Camera, meshes: list[SurfaceMesh], lighting: Lighting, *,
                   spp: int, seed: int, max_depth: int, iterations: int = 0, area_lights=()):
    """Albedo of the local scene = π · plate radiance / irradiance (the chapter's Fig. 6.21).

    Iteration 0 renders the local scene as a uniform 50 % gray Lambertian
    stand-in under the recovered light (probe without the sun + the explicit
    sun; radiance-mode surfaces glow with the plate), so that the render is
    L₀ = ρ₀ E₀/π at every covered pixel and E₀ = π L₀ / ρ₀. Interreflection
    among local surfaces is computed with ρ₀; each further iteration (the
    chapter's suggestion) re-renders with the last albedo ρₖ as texture and
    takes Eₖ = π Lₖ / ρₖ (valid per pixel because each pixel's footprint holds
    exactly one texel), ρₖ₊₁ = π P / Eₖ.

    Returns (albedo, irradiance, coverage): (H, W, 3), (H, W, 3), (H, W) with
    coverage 1 on pixels whose whole footprint is on an albedo surface.
    """
    H, W = plate.shape[:2]
    cover = np.zeros((H, W), np.float32)
    for m in meshes:
        if m.mode == "albedo" and m.pixel_cover is not None:
            cover = np.maximum(cover, m.pixel_cover.astype(np.float32))
    has_mesh = any(m.mode == "albedo" and m.pixel_cover is None for m in meshes)
    rho_render = np.full((H, W, 3), STAND_IN_ALBEDO, np.float32)
    E = None
    for k in range(iterations + 1):
        objs = local_scene_objects(meshes, rho_render, plate)
        res = render_local_scene(camera, lighting, objs, [], spp=spp, seed=seed, max_depth=max_depth,
                                 area_lights=area_lights)
        if has_mesh and k == 0 and "mask" in res.aovs:
            # non-planar surfaces: the pixels whose whole footprint the render sees on them
            kinds = {o["name"]: m for o, m in zip(objs, (m for m in meshes if len(m.faces)))}
            for i, nm in enumerate(res.object_names):
                m = kinds.get(nm)
                if m is not None and m.mode == "albedo" and m.pixel_cover is None:
                    full = res.aovs["mask"][..., i] >= 1.0 - 1e-6
                    cover = np.maximum(cover, full.astype(np.float32))
        E_new = irradiance_from_stand_in(res.image, rho_render)
        if E is None:
            E = E_new
        else:
            ok = np.isfinite(E_new) & (rho_render > 1e-4)
            E = np.where(ok, E_new, E)
        rho = albedo_from_irradiance(plate, E, cover)
        # render the next iteration with this albedo (negative noise values make no material)
        rho_render = np.where(cover[..., None] > 0, np.maximum(rho, 0.0), STAND_IN_ALBEDO).astype(np.float32)
    E = np.where(cover[..., None] > 0, np.nan_to_num(E), 0.0).astype(np.float32)
    return rho, E, cover


# --- 4–5. the composite -----------------------------------------------------------

def composite_scene(cs: CompositeScene, out_dir: str | os.PathLike | None = None, *, spp: int = 256,
                    mode: str = "differential", albedo_iterations: int = 0, albedo_spp: int | None = None,
                    albedo_seed: int | None = None, max_albedo_violation: float = 0.2,
                    figure: bool = True, suppress_fireflies: bool = True) -> CompositeResult:
    """Composite the objects of *cs* into its plate; write the outputs to *out_dir* when given.

    spp : samples per pixel of the final renders (and of the albedo render
        unless ``albedo_spp``). mode : ``differential`` (default) or ``full``.
    albedo_iterations : extra albedo iterations (interreflection refinement).
    albedo_seed : seed of the albedo render; by default the final renders' seed,
        so that all renders share their random numbers (see the module docstring).
    max_albedo_violation : largest fraction of local-scene pixels allowed to
        have albedo > 1 before the composite is refused (exit 3).
    suppress_fireflies : take unconverged caustic fireflies out of the local scene
        (:func:`firefly_free`); False keeps the plain unbiased estimate.
    """
    if mode not in MODES:
        raise IblkitError(f"unknown compositing mode {mode!r}", hint="use 'differential' or 'full'")
    if isinstance(spp, bool) or not isinstance(spp, (int, np.integer)) or spp < 1:
        raise IblkitError(f"spp must be a positive integer, got {spp!r}")
    if isinstance(albedo_iterations, bool) or not isinstance(albedo_iterations, (int, np.integer)) or \
            not 0 <= albedo_iterations <= 20:
        raise IblkitError(f"albedo iterations must be an integer in [0, 20], got {albedo_iterations!r}")
    t0 = time.perf_counter()
    timings = {}
    cam = cs.camera
    plate = np.ascontiguousarray(cs.plate[..., :3], np.float32)
    check_plate_size(plate, cam.width, cam.height, cs.plate_path)
    if not np.isfinite(plate).all():
        raise IblkitError("the plate has NaN or infinite pixels", path=cs.plate_path)
    warns = list(cs.camera_solve.warnings) if cs.camera_solve is not None else []
    warns += list(getattr(cs.lighting, "warnings", []) or [])
    geoms = [load_object_geometry(o, None, f"objects[{i}]") for i, o in enumerate(cs.objects)]
    ground = next((s for s in cs.local if s.kind == "plane"), None)
    warns += check_objects(geoms, cam, ground.point if ground is not None else None,
                           ground.normal if ground is not None else None)
    sun_dir = cs.lighting.sun["direction"] if cs.lighting.sun is not None else None
    sun_in_env = check_sun_not_in_environment(cs.lighting)
    meshes = build_local_meshes(cam, cs.local, geoms, sun_dir)
    timings["local_scene_s"] = time.perf_counter() - t0

    t = time.perf_counter()
    aspp = int(albedo_spp or spp)
    aseed = cs.seed if albedo_seed is None else int(albedo_seed)
    albedo, irradiance, cover = recover_albedo(plate, cam, meshes, cs.lighting, spp=aspp, seed=aseed,
                                               max_depth=cs.max_depth, iterations=int(albedo_iterations),
                                               area_lights=cs.area_lights)
    timings["albedo_s"] = time.perf_counter() - t
    rng = albedo_out_of_range(albedo, cover)
    msg = check_albedo_range(rng, max_fraction=max_albedo_violation)
    if msg:
        warns.append(msg)

    t = time.perf_counter()
    rho_tex = np.where(cover[..., None] > 0, np.maximum(albedo, 0.0), 0.0).astype(np.float32)
    local_objs = local_scene_objects(meshes, rho_tex, plate)
    without = render_local_scene(cam, cs.lighting, local_objs, [], spp=spp, seed=cs.seed, max_depth=cs.max_depth,
                                 area_lights=cs.area_lights)
    timings["render_without_s"] = time.perf_counter() - t
    t = time.perf_counter()
    with_ = render_local_scene(cam, cs.lighting, local_objs, cs.objects, spp=spp, seed=cs.seed,
                               max_depth=cs.max_depth, area_lights=cs.area_lights)
    timings["render_with_s"] = time.perf_counter() - t
    nloc = len(local_objs)
    mask_w = with_.aovs["mask"]
    object_mask = np.clip(mask_w[..., nloc:].sum(-1), 0.0, 1.0).astype(np.float32) if mask_w.shape[-1] > nloc \
        else np.zeros(plate.shape[:2], np.float32)
    local_cov = np.clip(without.aovs["mask"][..., :nloc].sum(-1), 0.0, 1.0).astype(np.float32)
    R1, R0 = with_.image, without.image
    if suppress_fireflies:
        # only on the local scene: the objects' own pixels keep everything (a sun glint is real)
        ground = object_mask <= 0
        R1, fire1 = firefly_free(with_, ground)
        R0, fire0 = firefly_free(without, ground)
        n_fire = int((fire1 | fire0).sum())
    else:
        n_fire = 0

    def comp_of(rw, r0):
        if mode == "differential":
            return differential_composite(plate, rw, r0, object_mask)
        return full_composite(plate, rw, r0, object_mask, local_cov)

    comp = comp_of(R1, R0)
    # per-pixel noise from the two halves (the truth files' definition): (A − B)/(A + B)
    ca, cb = comp_of(with_.half_a, without.half_a), comp_of(with_.half_b, without.half_b)
    with np.errstate(divide="ignore", invalid="ignore"):
        relnoise = np.where(np.abs(ca + cb) > 0, (ca - cb) / (ca + cb), 0.0).astype(np.float32)

    covered = cover > 0
    stats = {"timings": timings, "local_pixels": int(covered.sum()),
             "object_pixels": float(object_mask.sum()),
             "unchanged_pixels": int((comp == plate).all(-1).sum())}
    if covered.any():
        rel = np.abs(R0[covered] - plate[covered]) / np.maximum(np.abs(plate[covered]), 1e-30)
        stats["plate_reproduction_median_rel"] = float(np.median(rel))
        stats["plate_reproduction_p99_rel"] = float(np.quantile(rel, 0.99))
    stats["firefly_pixels"] = int((np.abs(relnoise).max(-1) > 0.5).sum())
    stats["fireflies_suppressed"] = n_fire
    if sun_in_env is not None:
        stats["sun_flux_in_environment"] = sun_in_env   # ≈ 0 for a probe without the sun
    if cs.truth:
        from iblkit.composite.metrics import truth_metrics
        stats["truth"] = truth_metrics(comp, albedo, cover, plate, cs.truth, relnoise=relnoise)
    timings["total_s"] = time.perf_counter() - t0
    res = CompositeResult(comp, mode, plate, albedo, irradiance, cover, local_cov, object_mask, R1, R0, rng,
                          cam, cs.camera_solve, int(spp), int(albedo_iterations), stats, warns, relnoise=relnoise)
    for w in warns:
        warnings.warn(w, stacklevel=2)
    if out_dir is not None:
        write_composite_outputs(res, out_dir, figure=figure)
    return res


# --- 6. outputs ---------------------------------------------------------------------

def write_composite_outputs(res: CompositeResult, out_dir: str | os.PathLike, *, figure: bool = True) -> dict:
    """Write composite.exr/.png, albedo.exr, irradiance.exr, object_mask.exr, the out-of-range mask,
    the two renders, composite.json and the figure plate | irradiance | albedo | composite."""
    from iblkit.io import tonemap_srgb, write_image, write_json
    from iblkit.io.preview import auto_exposure
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {}

    def put(role, name, arr, **kw):
        p = out / name
        write_image(p, arr, **kw)
        paths[role] = str(p)

    ev = auto_exposure(res.plate)
    put("composite", "composite.exr", res.composite)
    put("preview", "composite.png", tonemap_srgb(res.composite, ev))
    a = np.concatenate([res.albedo, res.coverage[..., None]], -1)
    put("albedo", "albedo.exr", a)
    put("irradiance", "irradiance.exr", np.concatenate([res.irradiance, res.coverage[..., None]], -1))
    put("object_mask", "object_mask.exr", res.object_mask[..., None])
    put("albedo_out_of_range", "albedo_out_of_range.png",
        np.repeat(res.albedo_range.mask[..., None].astype(np.float32), 3, -1))
    if res.relnoise is not None:
        put("relnoise", "composite_relnoise.exr", res.relnoise, half=True)
    put("render_with", "render_with_objects.exr", res.render_with)
    put("render_without", "render_without_objects.exr", res.render_without)
    if figure:
        p = out / "composite_figure.png"
        composite_figure(p, res.plate, res.irradiance, res.albedo, res.composite, res.coverage)
        paths["figure"] = str(p)
    res.outputs = paths
    write_json(out / "composite.json", res.summary())
    paths["summary"] = str(out / "composite.json")
    res.outputs = paths
    return paths


def composite_figure(path, plate, irradiance, albedo, composite, coverage) -> None:
    """Four panels side by side: plate | irradiance | albedo | composite (tone-mapped previews)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from iblkit.io import atomic_output, tonemap_srgb
    from iblkit.io.preview import auto_exposure, srgb_encode
    ev = auto_exposure(plate)
    cov = coverage > 0
    e_ev = auto_exposure(irradiance, mask=cov) if cov.any() else 0.0
    panels = [("plate", tonemap_srgb(plate, ev)), ("irradiance E (local scene)", tonemap_srgb(irradiance, e_ev)),
              ("albedo ρ = πL/E (magenta: outside [0, 1])", None), ("composite", tonemap_srgb(composite, ev))]
    alb = srgb_encode(np.clip(albedo, 0, 1))
    bad = cov & ((albedo > 1) | (albedo < 0)).any(-1)
    alb[bad] = (1.0, 0.0, 1.0)
    panels[2] = (panels[2][0], alb)
    h, w = plate.shape[:2]
    fig, axes = plt.subplots(1, 4, figsize=(16, 16 * h / w / 4 + 0.6), dpi=100)
    for ax, (title, img) in zip(axes, panels):
        ax.imshow(np.clip(img, 0, 1))
        ax.set_title(title, fontsize=9)
        ax.axis("off")
    fig.tight_layout()
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


# --- inputs ---------------------------------------------------------------------------

def _read_plate(path) -> np.ndarray:
    from iblkit.io import load_image
    img = load_image(path)
    if not img.is_float:
        raise IblkitError("the plate is an integer image, not linear radiance", path=path,
                          hint="give the plate as a linear HDR file (EXR/HDR/PFM) in the probe's units")
    px = img.pixels
    if px.shape[2] < 3:
        px = np.repeat(px[..., :1], 3, -1)
    return np.ascontiguousarray(px[..., :3], np.float32)


def _objects_absolute(objs: list, base: Path) -> list[dict]:
    out = []
    for i, o in enumerate(objs):
        if not isinstance(o, dict):
            raise IblkitError("must be a table", path=f"objects[{i}]")
        o = copy.deepcopy(o)
        if isinstance(o.get("mesh"), str) and not os.path.isabs(o["mesh"]):
            o["mesh"] = str((base / o["mesh"]).resolve())
        out.append(o)
    return out


def solve_camera_from_points(points_csv, width: int, height: int, *, vfov_deg: float | None = None) -> CameraSolve:
    """``--points``: solve the plate camera from a CSV of x_px, y_px, X, Y, Z.

    With ≥ 6 points the focal length is solved too (the points replace the
    scene's camera; a solved field of view more than 2 % from ``vfov_deg`` is
    warned about); with 4–5 points ``vfov_deg`` is required and kept.
    """
    xy, XYZ = read_points_csv(points_csv)
    if len(xy) < 6 and vfov_deg is None:
        raise IblkitError(f"{len(xy)} correspondences and no known focal length: solving the focal length "
                          "needs at least 6", path=points_csv,
                          hint="mark 6 or more points, or give the camera's vfov_deg in the scene")
    try:
        sol = solve_camera_pnp(xy, XYZ, width, height, vfov_deg=vfov_deg if len(xy) < 6 else None)
    except IblkitError as e:
        raise IblkitError(e.message, path=points_csv, hint=e.hint) from None
    if sol.focal_solved and vfov_deg is not None and abs(sol.camera.vfov_deg / float(vfov_deg) - 1) > 0.02:
        sol.warnings.append(f"camera solve: the correspondences give vfov {sol.camera.vfov_deg:.2f}° but the scene "
                            f"says {float(vfov_deg):.2f}°; using the solved one")
    return sol


def downsample_scene(cs: CompositeScene, factor: int) -> CompositeScene:
    """The same scene at 1/factor resolution: the plate box-downsampled (a box-filtered pixel of the
    small plate is the mean of the big one's), the camera's pixel grid divided, the field of view kept."""
    import dataclasses
    from iblkit.composite.metrics import box_downsample
    f = int(factor)
    if f == 1:
        return cs
    if f < 1 or cs.camera.width % f or cs.camera.height % f:
        raise IblkitError(f"downsample factor {factor} must divide the plate size "
                          f"{cs.camera.width}×{cs.camera.height}")
    cam = dataclasses.replace(cs.camera, width=cs.camera.width // f, height=cs.camera.height // f)
    return dataclasses.replace(cs, plate=box_downsample(cs.plate, f), camera=cam)


def composite_shoot(folder: str | os.PathLike, out_dir: str | os.PathLike | None = None, *, spp: int = 256,
                    mode: str = "differential", albedo_iterations: int = 0, points=None,
                    albedo_spp: int | None = None, figure: bool = True, seed: int = 0,
                    max_depth: int | None = None, downsample: int = 1, vanishing=None,
                    albedo_seed: int | None = None, max_albedo_violation: float = 0.2,
                    suppress_fireflies: bool = True) -> CompositeResult:
    """Everything from a shoot folder (layout in ``shared/data/README.md``).

    Assembles the probe (:func:`iblkit.capture.assemble_shoot`), recovers the
    sun and the sun-free probe (:func:`iblkit.sun.recover_sun_from_shoot`),
    reads the plate, camera, ground plane and objects from ``scene.json``,
    and composites. ``points``: a CSV of correspondences to solve the camera
    from instead of the scene's camera. With the shoot's truth files present
    the result's ``stats['truth']`` holds the comparison.
    """
    folder = Path(folder)
    shoot_json = folder / "shoot.json"
    if not shoot_json.is_file():
        raise IblkitError("not a shoot folder (no shoot.json)", path=folder)
    if out_dir is not None and Path(out_dir).resolve() == folder.resolve():
        raise IblkitError("the output folder is the shoot folder: the composite's files (object_mask.exr …) "
                          "would overwrite the shoot's own", path=out_dir, hint="give --out a folder of its own")
    cal = json.loads(shoot_json.read_text())
    scene_path = folder / cal.get("scene", "scene.json")
    plate_path = folder / cal.get("plate", "plate.exr")
    if not scene_path.is_file():
        raise IblkitError("the shoot has no scene file (camera, ground plane, objects)", path=scene_path)
    lighting = lighting_from_shoot(folder)
    cs = scene_from_dict(json.loads(scene_path.read_text()), base=folder, plate_path=plate_path,
                         lighting=lighting, points=points, source=str(scene_path), vanishing=vanishing)
    cs.seed = int(seed)
    if max_depth is not None:
        cs.max_depth = int(max_depth)
    cs.truth = truth_files(folder)
    cs = downsample_scene(cs, downsample)
    return composite_scene(cs, out_dir, spp=spp, mode=mode, albedo_iterations=albedo_iterations,
                           albedo_spp=albedo_spp, figure=figure, albedo_seed=albedo_seed,
                           max_albedo_violation=max_albedo_violation, suppress_fireflies=suppress_fireflies)


def truth_files(folder) -> dict:
    """Paths of a synthetic shoot's ground truth (empty for a real shoot)."""
    folder = Path(folder)
    t = {}
    for key, name in (("composite", "truth_composite.exr"), ("plate", "plate.exr"), ("albedo", "ground_albedo.exr"),
                      ("object_mask", "object_mask.exr"), ("relnoise", "truth_composite_relnoise.exr")):
        if (folder / name).is_file():
            t[key] = str(folder / name)
    return t if "composite" in t else {}


def lighting_from_shoot(folder) -> Lighting:
    """The probe without the sun (plate units) and the explicit sun, from the capture and sun stages."""
    try:
        from iblkit.sun import recover_sun_from_shoot
    except ImportError:
        raise IblkitError("the sun stage (iblkit.sun.recover_sun_from_shoot) is not available in this "
                          "installation", hint="composite from a scene file with an explicit probe and sun") from None
    sr = recover_sun_from_shoot(folder)
    probe = _sun_result_probe_nosun(sr)
    sun = None
    if getattr(sr, "found", True) and getattr(sr, "radiance", None) is not None:
        sun = {"direction": np.asarray(sr.direction, float).tolist(), "diameter_deg": float(sr.diameter_deg),
               "radiance": np.asarray(sr.radiance, float).tolist()}
    return Lighting(probe=probe, mapping="mirrorball", rotation_deg=0.0, sun=sun,
                    warnings=[f"sun stage: {w}" for w in getattr(sr, "warnings", [])])


def _sun_result_probe_nosun(sr) -> np.ndarray:
    for name in ("probe_nosun", "probe_no_sun"):
        p = getattr(sr, name, None)
        if p is not None:
            return np.asarray(p, np.float32)
    raise IblkitError("the sun stage returned no sun-free probe (probe_nosun)")


def camera_from_vanishing_file(path, width: int, height: int) -> Camera:
    """fSpy-style camera from a JSON file (see :func:`camera_from_vanishing_points`)::

        {"lines_a": [[[x1, y1], [x2, y2]], [[x1, y1], [x2, y2]]], "axis_a": "x",
         "lines_b": [[[x1, y1], [x2, y2]], [[x1, y1], [x2, y2]]], "axis_b": "z",
         "origin_px": [x, y], "length_point_px": [x, y], "length_m": 1.0, "length_axis": "x"}
    """
    from iblkit.composite.camera import camera_from_vanishing_points
    p = Path(path)
    from iblkit.io import read_json
    v = read_json(p, "vanishing-line file")
    keys = {"lines_a", "lines_b", "axis_a", "axis_b", "origin_px", "length_point_px", "length_m", "length_axis"}
    for k in v:
        if k not in keys:
            raise IblkitError(f"unknown key {k!r}", path=p, hint=f"allowed: {', '.join(sorted(keys))}")
    for k in ("lines_a", "lines_b", "origin_px", "length_point_px", "length_m"):
        if k not in v:
            raise IblkitError(f"missing key {k!r}", path=p)
    try:
        return camera_from_vanishing_points(v["lines_a"], v["lines_b"], width, height, axis_a=v.get("axis_a", "x"),
                                            axis_b=v.get("axis_b", "z"), origin_px=v["origin_px"],
                                            length_point_px=v["length_point_px"], length_m=float(v["length_m"]),
                                            length_axis=v.get("length_axis"))
    except IblkitError as e:
        raise IblkitError(e.message, path=p, hint=e.hint) from None


def scene_from_dict(d: dict, *, base, plate_path=None, lighting: Lighting | None = None, points=None,
                    source: str | None = None, vanishing=None) -> CompositeScene:
    """A composite scene from a dict: issue 4's scene schema plus the compositing keys.

    Keys: ``camera`` (or ``camera_points`` CSV), ``plate``, ``environment``
    (the probe *without* the sun, in plate units), ``sun`` (table or a
    sun.json path), ``ground_plane`` (an ``albedo`` plane), ``local_scene``
    (list of {type plane|polygon|mesh, mode albedo|radiance|distant, …}),
    ``objects``, ``area_lights``, ``render`` {max_depth, seed},
    ``composite`` {mode, spp, albedo_iterations, albedo_spp}. Relative paths
    resolve against *base* (the scene file's folder). An annotated example::

        plate = "plate.exr"              # linear HDR, in the probe's units (DN/s)
        sun = "sun/sun.json"             # from `iblkit sun` (probe frame), or a table:
        # [sun] direction = [0.6, 0.57, 0.56], diameter_deg = 0.53, radiance = [7.1e10, 6.8e10, 6.1e10]
        camera_points = "points.csv"     # optional: solve the camera (x_px, y_px, X, Y, Z)

        [camera]                         # the plate camera (pinhole, box pixels)
        position = [0.0, 1.2, 4.0]
        look_at = [0.0, 0.4, 0.0]
        up = [0.0, 1.0, 0.0]
        vfov_deg = 40.0
        width = 640
        height = 360

        [environment]                    # the probe WITHOUT the sun (sun/probe_nosun.exr)
        file = "sun/probe_nosun.exr"
        mapping = "mirrorball"           # or latlong / iblkit / blender / angular / cube …
        rotation_deg = 0.0               # probe frame → world (about +Y, or a 3×3 matrix); turns the sun too

        [ground_plane]                   # the local ground: albedo mode, patch around the objects
        point = [0.0, 0.0, 0.0]
        normal = [0.0, 1.0, 0.0]
        # radius = 12.0                  # optional patch radius (m); default from the objects and sun

        [[local_scene]]                  # more local surfaces
        type = "polygon"                 # plane | polygon | mesh
        mode = "radiance"                # albedo | radiance (billboard) | distant
        vertices = [[-6, 0, -9.5], [6, 0, -9.5], [6, 7, -9.5], [-6, 7, -9.5]]

        [[objects]]                      # issue 4's objects: mesh/sphere/rectangle/polygon + material
        name = "mirror_sphere"
        mesh = "objects/mirror_sphere.obj"
        material = { type = "mirror", reflectivity = [0.9, 0.9, 0.9] }

        [render]
        max_depth = 10                   # = Cycles' 8 bounces

        [composite]
        mode = "differential"            # or "full"
        spp = 256
        albedo_iterations = 0
    """
    import difflib
    base = Path(base)
    allowed = {"camera", "camera_points", "camera_vanishing", "plate", "environment", "sun", "ground_plane",
               "local_scene", "objects", "render", "composite", "area_lights"}
    for k in d:
        if k.startswith("_"):
            continue
        if k not in allowed:
            m = difflib.get_close_matches(k, allowed, n=1)
            raise IblkitError(f"unknown key {k!r}", path=source,
                              hint=f"did you mean {m[0]!r}?" if m else f"allowed: {', '.join(sorted(allowed))}")
    if plate_path is None:
        if "plate" not in d:
            raise IblkitError("missing key 'plate' (the background photograph, linear HDR)", path=source)
        plate_path = base / d["plate"]
    plate = _read_plate(plate_path)
    H, W = plate.shape[:2]
    solve = None
    pts = points or (base / d["camera_points"] if "camera_points" in d else None)
    vp = vanishing or (base / d["camera_vanishing"] if "camera_vanishing" in d else None)
    if vp is not None and pts is not None:
        raise IblkitError("give camera correspondences or vanishing lines, not both", path=source)
    if vp is not None:
        camera = camera_from_vanishing_file(vp, W, H)
    elif pts is not None:
        cam_d = d.get("camera", {}) or {}
        vfov = cam_d.get("vfov_deg")
        solve = solve_camera_from_points(pts, int(cam_d.get("width", W)), int(cam_d.get("height", H)),
                                         vfov_deg=vfov)
        camera = solve.camera
    else:
        if "camera" not in d:
            raise IblkitError("missing key 'camera'", path=source,
                              hint="give the camera, or correspondences with --points points.csv")
        camera = camera_from_dict(d["camera"], where=f"{source}: camera" if source else "camera")
    local = []
    if d.get("ground_plane") is not None:
        local.append(ground_surface_from_scene(d["ground_plane"]))
    for i, s in enumerate(d.get("local_scene", []) or []):
        local.append(parse_local_surface(s, f"local_scene[{i}]"))
    if not local:
        raise IblkitError("no local scene: give a 'ground_plane' or 'local_scene' surfaces", path=source)
    objects = _objects_absolute(d.get("objects", []) or [], base)
    if lighting is None:
        lighting = _lighting_from_dict(d, base, source)
    r = d.get("render", {}) or {}
    cs = CompositeScene(plate=plate, camera=camera, local=local, objects=objects, lighting=lighting,
                        max_depth=int(r.get("max_depth", 10)), seed=int(r.get("seed", 0)),
                        plate_path=str(plate_path), camera_solve=solve, source=source,
                        area_lights=list(d.get("area_lights", []) or []))
    return cs


def probe_rotation(rot, where: str = "environment.rotation_deg") -> np.ndarray:
    """``rotation_deg`` → the 3×3 rotation probe frame → world: an angle about +Y (right-handed, +X
    turns towards −Z, as issue 4's renderer reads a number) or a 3×3 matrix."""
    r = np.asarray(rot, float)
    if r.shape == ():
        a = math.radians(float(r))
        c, s_ = math.cos(a), math.sin(a)
        return np.array([[c, 0.0, s_], [0.0, 1.0, 0.0], [-s_, 0.0, c]])
    if r.shape == (3, 3) and np.all(np.isfinite(r)) and np.allclose(r @ r.T, np.eye(3), atol=1e-6) \
            and np.linalg.det(r) > 0:
        return r
    raise IblkitError("must be an angle about +Y in degrees or a 3×3 rotation matrix", path=where)


def _lighting_from_dict(d, base: Path, source) -> Lighting:
    """``environment`` (the probe without the sun, plate units) and ``sun`` (a table or a sun.json),
    both in the probe's frame (as the sun stage writes them); ``environment.rotation_deg`` turns both
    into the world frame, so the sun stays where the probe saw it."""
    env = d.get("environment")
    if not isinstance(env, dict) or "file" not in env:
        raise IblkitError("missing 'environment.file': the probe without the sun, in plate units", path=source)
    for k in env:
        if k not in ("file", "mapping", "rotation_deg"):
            raise IblkitError(f"unknown key {k!r}", path=f"{source}: environment",
                              hint="environment takes file, mapping, rotation_deg")
    f = env["file"]
    if isinstance(f, str):
        f = str((base / f).resolve())
        if not os.path.isfile(f):
            raise IblkitError("probe file not found", path=f)
    R = probe_rotation(env.get("rotation_deg", 0.0))
    sun = d.get("sun")
    if isinstance(sun, str):
        p = (base / sun)
        from iblkit.io import read_json
        sun = read_json(p, "sun file")
    sun_src = str(base / d["sun"]) if isinstance(d.get("sun"), str) else source
    if sun is not None and not isinstance(sun, dict):
        raise IblkitError("the sun must be a table (direction, diameter_deg, radiance) or a sun.json path",
                          path=source)
    if sun is not None and sun.get("direction", 0) is None:
        # `iblkit sun` found no sun (overcast): the probe is the whole light
        sun = None
    if sun is not None:
        for k in ("direction", "diameter_deg", "radiance"):
            if k not in sun:
                raise IblkitError(f"the sun needs {k!r}", path=sun_src)
        try:
            dvec = np.asarray(sun["direction"], float).reshape(3)
            rad = np.broadcast_to(np.asarray(sun["radiance"], float), (3,))
            diam = float(sun["diameter_deg"])
        except (TypeError, ValueError):
            raise IblkitError("the sun's direction must be 3 numbers, radiance 1 or 3, diameter_deg 1",
                              path=sun_src) from None
        if not (np.all(np.isfinite(dvec)) and np.linalg.norm(dvec) > 0 and np.all(np.isfinite(rad))
                and np.all(rad >= 0) and 0 < diam < 30):
            raise IblkitError(f"implausible sun: direction {dvec.tolist()}, radiance {rad.tolist()}, "
                              f"diameter {diam}°", path=sun_src,
                              hint="a unit direction, radiance ≥ 0 in plate units, the full angular diameter in °")
        if sun.get("rotation") is not None:
            # a sun.json written with `iblkit sun --rotate` is in a world frame already: back to the probe's
            try:
                dvec = np.asarray(sun["rotation"], float).reshape(3, 3).T @ dvec
            except ValueError:
                raise IblkitError("the sun's 'rotation' must be a 3×3 matrix", path=sun_src) from None
        dvec = R @ dvec
        sun = {"direction": (dvec / np.linalg.norm(dvec)).tolist(), "diameter_deg": diam,
               "radiance": [float(x) for x in rad]}
    return Lighting(probe=f, mapping=env.get("mapping", "mirrorball"), rotation_deg=R.tolist(), sun=sun)


def _read_scene_file(path: Path) -> dict:
    if not path.is_file():
        raise IblkitError("scene file not found", path=path)
    try:
        if path.suffix.lower() == ".toml":
            import tomllib
            return tomllib.loads(path.read_text())
        return json.loads(path.read_text())
    except Exception as e:  # noqa: BLE001 - any parse error is the user's file
        raise IblkitError(f"cannot parse: {e}", path=path) from None


def load_composite_scene(path, points=None) -> CompositeScene:
    """Read a composite scene file (TOML or JSON) → :class:`CompositeScene`.

    The schema is issue 4's scene plus ``plate``, ``local_scene``,
    ``camera_points`` and a ``[composite]`` table (mode, spp,
    albedo_iterations, albedo_spp); see :func:`scene_from_dict`.
    """
    path = Path(path)
    return scene_from_dict(_read_scene_file(path), base=path.parent, points=points, source=str(path))


def composite_scene_file(path, out_dir=None, *, spp: int | None = None, mode: str | None = None,
                         albedo_iterations: int | None = None, points=None, figure: bool = True,
                         downsample: int = 1, vanishing=None, max_albedo_violation: float = 0.2,
                         suppress_fireflies: bool = True) -> CompositeResult:
    """``iblkit composite scene.toml``: a scene file that names the plate, probe, sun and local scene.

    Arguments given here override the file's ``[composite]`` table.
    """
    import difflib
    path = Path(path)
    d = _read_scene_file(path)
    c = d.get("composite", {}) or {}
    allowed = {"mode", "spp", "albedo_iterations", "albedo_spp"}
    for k in c:
        if k not in allowed:
            m = difflib.get_close_matches(k, allowed, n=1)
            raise IblkitError(f"unknown key {k!r}", path=f"{path}: composite",
                              hint=f"did you mean {m[0]!r}?" if m else f"allowed: {', '.join(sorted(allowed))}")
    cs = scene_from_dict(d, base=path.parent, points=points, source=str(path), vanishing=vanishing)
    cs = downsample_scene(cs, downsample)
    return composite_scene(cs, out_dir, spp=int(spp or c.get("spp", 256)), mode=mode or c.get("mode", "differential"),
                           albedo_iterations=int(albedo_iterations if albedo_iterations is not None
                                                 else c.get("albedo_iterations", 0)),
                           albedo_spp=c.get("albedo_spp"), figure=figure, max_albedo_violation=max_albedo_violation,
                           suppress_fireflies=suppress_fireflies)
