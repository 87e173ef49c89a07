"""Compositing synthetic objects into a plate with shadows: the whole of §6.2.2.

:func:`composite_scene` reads as the chapter's steps:

1. camera — given, or solved when the scene was read (:mod:`iblkit.composite.scene`);
2. local scene — tessellated and projectively texture-mapped from the plate
   (:func:`iblkit.composite.renders.build_local_meshes`);
3. albedo recovery — irradiance under the recovered light, albedo = π·plate / E
   (:func:`iblkit.composite.renders.recover_albedo`);
4. final renders — objects + local scene with the recovered albedo, and the
   local scene alone, with the same samples (common random numbers);
5. composite — ``differential`` (Debevec 1998, default) or ``full`` (the
   chapter's) (:mod:`iblkit.composite.differential`);
6. outputs and figure (:mod:`iblkit.composite.outputs`).

:func:`composite_shoot` and :func:`composite_scene_file` read a shoot folder
or a scene file and run it.
"""
from __future__ import annotations

import os
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from iblkit.composite.camera import Camera, CameraSolve
from iblkit.composite.differential import (AlbedoRange, albedo_out_of_range, check_albedo_range, check_plate_size,
                                           differential_composite, full_composite)
from iblkit.composite.lighting import check_sun_not_in_environment
from iblkit.composite.objects import check_objects, load_object_geometry
from iblkit.composite.outputs import write_composite_outputs
from iblkit.composite.renders import (HalfRenders, RenderSettings, build_local_meshes, firefly_free,
                                      local_delta_emission, local_scene_objects, recover_albedo,
                                      render_local_scene)
from iblkit.composite.scene import CompositeScene, downsample_scene, load_composite_scene, read_shoot
from iblkit.errors import IblkitError

MODES = ("differential", "full")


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


def composite_scene(cs: CompositeScene, out_dir: str | os.PathLike | None = None, *, spp: int = 256,
                    mode: str = "differential", albedo_iterations: int = 0, albedo_spp: int | None = None,
                    albedo_seed: int | None = None, max_albedo_violation: float = 0.2,
                    figure: bool = True, take_dimmer_half: bool | None = None,
                    denoise: bool = False) -> CompositeResult:
    """Composite the objects of *cs* into its plate; write the outputs to *out_dir* when given.

    spp : samples per pixel of the final renders (and of the albedo render
        unless ``albedo_spp``). mode : ``differential`` (default) or ``full``.
    albedo_iterations : extra albedo iterations (interreflection refinement).
    albedo_seed : seed of the albedo render; by default the final renders' seed,
        so that all renders share their random numbers (see :mod:`iblkit.composite.renders`).
    max_albedo_violation : largest fraction of local-scene pixels allowed to
        have albedo > 1 before the composite is refused (exit 3).
    take_dimmer_half : on the local scene, where a pixel's two sample halves differ by more
        than 3×, take the dimmer half (:func:`firefly_free`: biased, it removes caustics found
        by rare paths). Default (None): only when the render has no caustic pass (render.caustics
        resolves to other than "photon"); the pixels it changed are counted and warned about.
    denoise : denoise what the objects change with OIDN (render.denoise; see :func:`_denoised`):
        the objects and their shading of the ground; pixels the objects do not affect keep the
        plate exactly.
    """
    _check_options(mode, spp, albedo_iterations, albedo_spp)
    t0 = time.perf_counter()
    timings: dict = {}
    plate = _checked_plate(cs)
    warns = (list(cs.camera_solve.warnings) if cs.camera_solve is not None else []) + list(cs.lighting.warnings)
    settings = RenderSettings(spp=int(spp), seed=cs.seed, max_depth=cs.max_depth, version=cs.version,
                              caustics=cs.caustics, caustic_photons=cs.caustic_photons,
                              area_lights=tuple(cs.area_lights))

    # 2. the local scene, texture-mapped from the plate
    meshes, sun_in_env = _local_scene(cs, warns)
    timings["local_scene_s"] = time.perf_counter() - t0

    # 3. its albedo: π · plate / irradiance under the recovered light
    t = time.perf_counter()
    albedo_settings = RenderSettings(**{**settings.__dict__, "spp": int(albedo_spp or spp),
                                        "seed": cs.seed if albedo_seed is None else int(albedo_seed)})
    albedo, irradiance, cover = recover_albedo(plate, cs.camera, meshes, cs.lighting, albedo_settings,
                                               iterations=int(albedo_iterations))
    timings["albedo_s"] = time.perf_counter() - t
    # where the light gives a local-scene point no irradiance its albedo is undefined: it stays 0, so the
    # differential composite keeps the plate there; the count is reported
    no_light = int(((cover > 0) & ~(irradiance.max(axis=-1) > 0)).sum())
    rng = albedo_out_of_range(albedo, cover)
    msg = check_albedo_range(rng, max_fraction=max_albedo_violation)
    if msg:
        warns.append(msg)

    # 4. the local scene rendered alone and with the objects, with the same samples
    rho_tex = np.where(cover[..., None] > 0, np.maximum(albedo, 0.0), 0.0).astype(np.float32)
    local_objs = local_scene_objects(meshes, rho_tex, plate)
    t = time.perf_counter()
    from iblkit.render.denoise import GUIDE_AOVS
    # the denoiser's split of both renders, its guides of the with-objects one (render.denoise)
    aovs_without = ("mask",) + (("denoise_emission",) if denoise else ())
    without = render_local_scene(cs.camera, cs.lighting, local_objs, [], settings, aovs=aovs_without)
    timings["render_without_s"] = time.perf_counter() - t
    t = time.perf_counter()
    with_ = render_local_scene(cs.camera, cs.lighting, local_objs, cs.objects, settings,
                               aovs=("mask",) + (GUIDE_AOVS if denoise else ()))
    timings["render_with_s"] = time.perf_counter() - t
    object_mask, local_cov = _coverages(with_, without, len(local_objs), plate.shape[:2])

    # 5. the composite, and its own noise estimate from the two sample halves
    if take_dimmer_half is None:
        take_dimmer_half = not _caustic_pass_on(cs)
    R1, R0, n_fire = _fireflies_out(with_, without, object_mask) if take_dimmer_half else \
        (with_.image, without.image, 0)
    comp, relnoise = _composite(mode, plate, with_, without, R1, R0, object_mask, local_cov)
    if n_fire:
        warns.append(f"the dimmer-half rule changed {n_fire} local-scene pixels (biased: it takes out caustics "
                     "found by rare paths)")
    if denoise:
        from iblkit.render.denoise import emission_spp
        t = time.perf_counter()
        E1 = local_delta_emission(cs.camera, cs.lighting, local_objs, cs.objects, settings, with_.aovs,
                                  emission_spp(settings.spp))
        comp = _denoised(mode, plate, with_, without, R1, R0, object_mask, local_cov, comp, E1)
        timings["denoise_s"] = time.perf_counter() - t

    stats = _stats(cs, comp, plate, R0, cover, albedo, object_mask, relnoise, timings, n_fire, sun_in_env)
    stats["no_light_pixels"] = no_light
    stats["dimmer_half"], stats["dimmer_half_pixels"] = bool(take_dimmer_half), int(n_fire)
    stats["denoised"] = bool(denoise)
    timings["total_s"] = time.perf_counter() - t0
    res = CompositeResult(comp, mode, plate, albedo, irradiance, cover, local_cov, object_mask, R1, R0, rng,
                          cs.camera, cs.camera_solve, int(spp), int(albedo_iterations), stats, warns,
                          relnoise=relnoise)
    for w in warns:
        warnings.warn(w, stacklevel=2)
    # 6. outputs
    if out_dir is not None:
        write_composite_outputs(res, out_dir, figure=figure)
    return res


def _check_options(mode, spp, albedo_iterations, albedo_spp) -> None:
    if mode not in MODES:
        raise IblkitError(f"unknown compositing mode {mode!r}", hint="use 'differential' or 'full'")
    for name, v, lo in (("spp", spp, 1), ("albedo spp", albedo_spp, 1)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo):
            raise IblkitError(f"{name} must be a positive integer, got {v!r}")
    if isinstance(albedo_iterations, bool) or not isinstance(albedo_iterations, (int, np.integer)) or \
            not 0 <= albedo_iterations <= 20:
        raise IblkitError(f"albedo iterations must be an integer in [0, 20], got {albedo_iterations!r}")


def _checked_plate(cs: CompositeScene) -> np.ndarray:
    plate = np.ascontiguousarray(cs.plate[..., :3], np.float32)
    check_plate_size(plate, cs.camera.width, cs.camera.height, cs.plate_path)
    if not np.isfinite(plate).all():
        raise IblkitError("the plate has NaN or infinite pixels", path=cs.plate_path)
    return plate


def _local_scene(cs: CompositeScene, warns: list):
    """The objects' geometry checked against the camera and ground, the local surfaces tessellated."""
    geoms = [load_object_geometry(o, None, f"objects[{i}]") for i, o in enumerate(cs.objects)]
    ground = next((s for s in cs.local if s.kind == "plane"), None)
    warns += check_objects(geoms, cs.camera, ground.point if ground is not None else None,
                           ground.normal if ground is not None else None)
    sun_dir = cs.lighting.sun["direction"] if cs.lighting.sun is not None else None
    sun_in_env = check_sun_not_in_environment(cs.lighting)
    meshes = build_local_meshes(cs.camera, cs.local, geoms, sun_dir)
    env = cs.lighting.environment if isinstance(cs.lighting.environment, dict) else {}
    if env.get("probes") and env.get("proxy"):
        # indoors the ground patch stops at the walls of the proxy (iblkit.fiatlux.local)
        from iblkit.fiatlux.local import clip_to_proxy
        meshes = clip_to_proxy(meshes, env["proxy"])
    return meshes, sun_in_env


def _coverages(with_: HalfRenders, without: HalfRenders, nloc: int, hw) -> tuple[np.ndarray, np.ndarray]:
    """(object mask, local-scene coverage) per plate pixel from the renders' mask AOVs."""
    mask_w = with_.aovs["mask"]
    object_mask = np.clip(mask_w[..., nloc:].sum(-1), 0.0, 1.0).astype(np.float32) if mask_w.shape[-1] > nloc \
        else np.zeros(hw, np.float32)
    local_cov = np.clip(without.aovs["mask"][..., :nloc].sum(-1), 0.0, 1.0).astype(np.float32)
    return object_mask, local_cov


def _caustics_choice(mode: str) -> str:
    from iblkit.render.schema.keys import CAUSTICS
    if mode not in CAUSTICS:
        raise IblkitError(f"unknown caustics mode {mode!r}", hint=f"use one of {', '.join(CAUSTICS)}")
    return mode


def _caustic_pass_on(cs: CompositeScene) -> bool:
    """True when the with-objects render has the caustic pass (render.caustics.caustic_pass_applies)."""
    from iblkit.render.caustics import caustic_pass_applies
    has_disk = cs.lighting.sun is not None or bool(cs.lighting.lights)
    return caustic_pass_applies(cs.caustics, has_disk, [o.get("material") for o in cs.objects])


def _denoised(mode, plate, with_, without, R1, R0, object_mask, local_cov, comp, E1):
    """The composite with what the objects change denoised by OIDN (render.denoise), taken only where
    the objects change the render: elsewhere (:func:`render_difference` = 0, no coverage) it stays the
    plate, exactly as without.

    Both renders are split as render.denoise does, R = E + S + N (light seen through delta lobes, the
    sun's direct light at the first non-delta vertex, the rest), and only N is denoised:

    * where the objects cover a pixel, R1 → OIDN(N1) + S1 + E1, with E1 re-estimated on the mirror
      and glass pixels by the delta-emission pass (render.denoise.denoise_split);
    * on the ground, R1 → S1 + OIDN(N1 / N0) · N0. The ratio N1 / N0 holds the objects' soft
      shadows, interreflections and caustics but not the ground's texture (it cancels), and it keeps
      the two renders' shared random numbers, which make it far less noisy than either. The sun's
      shadow S1 is sharp and noise-free already, and no guide would keep a denoiser from blurring
      it, so it is not denoised.
    """
    from scipy import ndimage

    from iblkit.composite.differential import render_difference
    from iblkit.render.denoise import denoise_oidn, denoise_split, noisy_part
    affected = (render_difference(R1, R0) != 0).any(-1) | (object_mask > 0)
    a1, a0 = with_.aovs, without.aovs
    S1 = a1["denoise_sun"].astype(np.float64)
    N1, N0 = noisy_part(R1, a1), noisy_part(R0, a0)
    lit = (N0 > 0).all(-1)
    ratio = np.where(lit[..., None], N1 / np.where(lit[..., None], N0, 1.0), 1.0)
    # under the objects the ratio means nothing: it takes the nearest ground pixel's, so that the
    # denoiser sees no edge there, and the guides mark the objects' outline (their own albedo and
    # normals beside a flat mid-gray ground) so that contact shadows keep their edge
    on_obj = object_mask > 0
    if on_obj.any() and not on_obj.all():
        near = ndimage.distance_transform_edt(on_obj, return_distances=False, return_indices=True)
        ratio = ratio[near[0], near[1]]
    guide = np.where(on_obj[..., None], a1["denoise_albedo"], np.float32(0.5)).astype(np.float32)
    ratio_dn = denoise_oidn(ratio.astype(np.float32), guide, a1["denoise_normal"])
    ground_dn = S1 + ratio_dn * N0 + a1["denoise_emission"]
    objects_dn = denoise_split(R1, a1, E1)
    ground = ~on_obj & lit
    R1_dn = np.where(on_obj[..., None], objects_dn, np.where(ground[..., None], ground_dn, R1))
    dn, _ = _composite(mode, plate, with_, without, R1_dn.astype(np.float32), R0, object_mask, local_cov)
    return np.where(affected[..., None], dn, comp).astype(np.float32)


def _fireflies_out(with_: HalfRenders, without: HalfRenders, object_mask: np.ndarray):
    """Both renders with unconverged fireflies taken out of the local scene (the objects' own pixels
    keep everything: a sun glint is real); returns (R1, R0, pixels changed)."""
    ground = object_mask <= 0
    R1, fire1 = firefly_free(with_, ground)
    R0, fire0 = firefly_free(without, ground)
    return R1, R0, int((fire1 | fire0).sum())


def _composite(mode, plate, with_, without, R1, R0, object_mask, local_cov):
    """The composite of the chosen mode, and relnoise (A − B)/(A + B) from the sample halves."""
    def comp_of(rw, r0):
        if mode == "differential":
            return differential_composite(plate, rw, r0, object_mask)
        return full_composite(plate, rw, r0, object_mask, local_cov)

    comp = comp_of(R1, R0)
    ca, cb = comp_of(with_.half_a, without.half_a), comp_of(with_.half_b, without.half_b)
    with np.errstate(divide="ignore", invalid="ignore"):
        relnoise = np.where(np.abs(ca + cb) > 0, (ca - cb) / (ca + cb), 0.0).astype(np.float32)
    return comp, relnoise


def _stats(cs, comp, plate, R0, cover, albedo, object_mask, relnoise, timings, n_fire, sun_in_env) -> dict:
    covered = cover > 0
    stats = {"timings": timings, "local_pixels": int(covered.sum()), "object_pixels": float(object_mask.sum()),
             "unchanged_pixels": int((comp == plate).all(-1).sum())}
    if covered.any():
        rel = np.abs(R0[covered] - plate[covered]) / np.maximum(np.abs(plate[covered]), 1e-30)
        stats["plate_reproduction_median_rel"] = float(np.median(rel))
        stats["plate_reproduction_p99_rel"] = float(np.quantile(rel, 0.99))
    stats["firefly_pixels"] = int((np.abs(relnoise).max(-1) > 0.5).sum())
    stats["fireflies_suppressed"] = n_fire
    if sun_in_env is not None:
        stats["sun_flux_in_environment"] = sun_in_env   # ≈ 0 for a probe without the sun
    if cs.truth.get("layout") == "sun":            # the sun shoots' truth metrics (docs: shared/data)
        from iblkit.composite.metrics import truth_metrics
        stats["truth"] = truth_metrics(comp, albedo, cover, plate, cs.truth, relnoise=relnoise)
    return stats


def composite_shoot(folder: str | os.PathLike, out_dir: str | os.PathLike | None = None, *, spp: int = 256,
                    mode: str = "differential", albedo_iterations: int = 0, points=None,
                    albedo_spp: int | None = None, figure: bool = True, seed: int = 0,
                    max_depth: int | None = None, downsample: int = 1, vanishing=None,
                    albedo_seed: int | None = None, max_albedo_violation: float = 0.2,
                    take_dimmer_half: bool | None = None, denoise: bool = False,
                    caustics: str | None = None) -> CompositeResult:
    """Everything from a shoot folder (layouts in ``shared/data/README.md``).

    A captured shoot (``shoot.json``) has its probe assembled and its sun recovered; a
    scene-only shoot (``scene.json`` only) gives its light. ``points``: a CSV of
    correspondences to solve the camera from instead of the scene's camera. With the
    shoot's truth files present the result's ``stats['truth']`` holds the comparison.
    """
    folder = Path(folder)
    if out_dir is not None and Path(out_dir).resolve() == folder.resolve():
        raise IblkitError("the output folder is the shoot folder: the composite's files (object_mask.exr …) "
                          "would overwrite the shoot's own", path=out_dir, hint="give --out a folder of its own")
    cs = read_shoot(folder, points=points, vanishing=vanishing)
    cs.seed = int(seed)
    if max_depth is not None:
        cs.max_depth = int(max_depth)
    cs = downsample_scene(cs, downsample)
    if caustics is not None:
        cs.caustics = _caustics_choice(caustics)
    return composite_scene(cs, out_dir, spp=spp, mode=mode, albedo_iterations=albedo_iterations,
                           albedo_spp=albedo_spp, figure=figure, albedo_seed=albedo_seed,
                           max_albedo_violation=max_albedo_violation, take_dimmer_half=take_dimmer_half,
                           denoise=denoise)


def composite_scene_file(path, out_dir=None, *, spp: int | None = None, mode: str | None = None,
                         albedo_iterations: int | None = None, points=None, figure: bool = True,
                         downsample: int = 1, vanishing=None, max_albedo_violation: float = 0.2,
                         take_dimmer_half: bool | None = None, denoise: bool = False,
                         caustics: str | None = None, seed: int | None = None,
                         max_depth: int | None = None,
                         albedo_spp: int | None = None) -> CompositeResult:
    """``iblkit composite scene.toml``: a scene file that names the plate, the light and the local scene.

    Arguments given here override the file's ``composite`` and ``render`` tables.
    """
    path = Path(path)
    cs = load_composite_scene(path, points=points, vanishing=vanishing)
    if seed is not None:
        cs.seed = int(seed)
    if max_depth is not None:
        cs.max_depth = int(max_depth)
    o = cs.options
    cs = downsample_scene(cs, downsample)
    if caustics is not None:
        cs.caustics = _caustics_choice(caustics)
    return composite_scene(cs, out_dir, spp=int(spp or o["spp"] or 256), mode=mode or o["mode"] or "differential",
                           albedo_iterations=int(albedo_iterations if albedo_iterations is not None
                                                 else (o["albedo_iterations"] or 0)),
                           albedo_spp=albedo_spp or o["albedo_spp"], figure=figure,
                           max_albedo_violation=max_albedo_violation, take_dimmer_half=take_dimmer_half,
                           denoise=denoise)
