"""The composite's renders: the local scene tessellated, its albedo recovered, the final renders (§6.2.2).

Common random numbers: the irradiance render, the render without the objects
and the render with them use the same seed and sample count, so a path that
never meets an object is computed identically in all three. Hence the
differential composite equals the plate bit for bit wherever the objects
have no effect, and the noise of the object-induced change (shadow,
interreflection) is the noise of that change alone.

:func:`render_scene_dict` is the render scene of a composite as an ordinary
scene dict (and :func:`export_render_scene` as a scene file), so ``iblkit
render`` reproduces the composite's own renders.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from iblkit.composite.camera import Camera
from iblkit.composite.differential import albedo_from_irradiance, irradiance_from_stand_in
from iblkit.composite.lighting import Lighting
from iblkit.composite.local_scene import (LocalSurface, SurfaceMesh, default_ground_extent, drop_hidden_cells,
                                          planar_surface_mesh, subdivided_mesh)
from iblkit.composite.objects import ObjectGeometry, read_obj
from iblkit.errors import IblkitError

STAND_IN_ALBEDO = 0.5  # the chapter's 50 % gray stand-in (Fig. 6.21a)
MAX_SEED = 32767  # the renderer seeds pass k with seed·65536 + k in 32 bits, and we use 2s + 1
@dataclass
class RenderSettings:
    """How every render of one composite is taken (the same for all, so they share their samples)."""

    spp: int
    seed: int = 0
    max_depth: int = 10
    version: int = 1                  # the scene-file version the objects are written in
    caustics: str = "auto"
    caustic_photons: int = 1 << 22    # render.caustic_photons (the scene model's default)
    area_lights: tuple = ()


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
    """Scene-file object entries (the scene schema's mesh arrays) for the local surfaces.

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


def render_scene_dict(camera: Camera, lighting: Lighting, local_objects: list[dict], objects: list[dict],
                      settings: RenderSettings) -> dict:
    """The render scene of a composite pass as a scene dict (any ``iblkit render`` reads the same way)."""
    scene = {"version": int(settings.version), "camera": camera.to_dict(), **lighting.scene_entries(),
             "objects": list(local_objects) + list(objects),
             "render": {"max_depth": int(settings.max_depth), "spp": int(settings.spp), "seed": int(settings.seed),
                        "caustics": settings.caustics, "caustic_photons": int(settings.caustic_photons)}}
    if settings.area_lights:
        scene["area_lights"] = list(settings.area_lights)
    env = scene.get("environment") or {}
    if "ilf" in env:
        # local geometry above an ILF's plane was there when the field was captured: its shadow and its
        # look are in the recorded light (docs/ilf.md), so only camera rays see it
        from iblkit.ilf import captured_in
        scene["objects"] = [dict(o, captured=True) if captured_in(env["ilf"], o) else o
                            for o in local_objects] + list(objects)
    return scene


def render_local_scene(camera: Camera, lighting: Lighting, local_objects: list[dict], objects: list[dict],
                       settings: RenderSettings, aovs=("mask",)) -> HalfRenders:
    """Render the local scene (and the objects) from the plate camera with iblkit's renderer.

    Two halves of ⌈spp/2⌉ and ⌊spp/2⌋ samples with renderer seeds 2·seed
    and 2·seed + 1 (every render of a composite uses the same two seeds, so
    they keep sharing their random numbers; different seeds give disjoint
    sample sets), averaged.
    """
    seed, spp = int(settings.seed), int(settings.spp)
    if not 0 <= seed <= MAX_SEED:
        raise IblkitError(f"seed must be in [0, {MAX_SEED}], got {seed}")
    from iblkit.render import render
    scene = render_scene_dict(camera, lighting, local_objects, objects, settings)
    na, nb = (spp + 1) // 2, spp // 2
    a = render(scene, spp=na, seed=2 * seed, aovs=tuple(aovs))
    if nb == 0:
        return HalfRenders(a.image, a.image, a.image, a.aovs, a.object_names, a.seconds)
    b = render(scene, spp=nb, seed=2 * seed + 1, aovs=tuple(aovs))
    wa, wb = na / (na + nb), nb / (na + nb)
    mean = lambda x, y: (wa * x.astype(np.float64) + wb * y.astype(np.float64)).astype(np.float32)  # noqa: E731
    aov = {k: mean(a.aovs[k], b.aovs[k]) for k in a.aovs}
    return HalfRenders(mean(a.image, b.image), a.image, b.image, aov, a.object_names, a.seconds + b.seconds)


def local_delta_emission(camera: Camera, lighting: Lighting, local_objects: list[dict], objects: list[dict],
                         settings: RenderSettings, aovs: dict, spp: int) -> np.ndarray:
    """The light seen through the objects' mirrors and glass, re-estimated with *spp* samples per
    pixel where they are the first hit (render.denoise.delta_emission_pass) for the render of
    :func:`render_local_scene` whose AOVs (with render.denoise.GUIDE_AOVS) are *aovs*."""
    from iblkit.render.denoise import delta_emission_pass
    scene = render_scene_dict(camera, lighting, local_objects, objects, settings)
    E, _ = delta_emission_pass(scene, aovs, int(spp), seed=int(settings.seed))
    return E


def export_render_scene(path, scene: dict) -> Path:
    """Write a render scene dict (:func:`render_scene_dict`) as a scene file beside its data.

    Arrays (meshes, textures, the environment grid) go into ``<name>_data/`` as OBJ meshes and
    EXR images, referenced by relative paths; the scene itself is JSON. Written atomically.
    """
    from iblkit.io import write_image, write_json
    path = Path(path)
    data = path.parent / f"{path.stem}_data"
    data.mkdir(parents=True, exist_ok=True)
    out = {k: v for k, v in scene.items() if k not in ("objects", "environment")}
    if "environment" in scene:
        env = dict(scene["environment"])
        if isinstance(env.get("file"), np.ndarray):
            write_image(data / "environment.exr", env["file"])
            env["file"] = f"{data.name}/environment.exr"
        out["environment"] = env
    objs = []
    for i, o in enumerate(scene["objects"]):
        o = dict(o)
        if isinstance(o.get("mesh"), dict):
            name = f"mesh_{i}.obj"
            write_obj(data / name, o["mesh"])
            o["mesh"] = f"{data.name}/{name}"
        m = dict(o.get("material", {}))
        if isinstance(m.get("texture"), np.ndarray):
            name = f"texture_{i}.exr"
            write_image(data / name, m["texture"])
            m["texture"] = f"{data.name}/{name}"
        o["material"] = m
        objs.append(o)
    out["objects"] = objs
    return write_json(path, out)


def write_obj(path, mesh: dict) -> None:
    """A triangle mesh {vertices, faces, uv?, normals?} as a Wavefront OBJ (uv as the mesh arrays
    give them: the scene schema's array convention is OBJ's), written atomically."""
    from iblkit.io import atomic_output
    V = np.asarray(mesh["vertices"], np.float64)
    F = np.asarray(mesh["faces"], np.int64) + 1
    uv, N = mesh.get("uv"), mesh.get("normals")
    lines = [np.char.add("v ", _rows(V))]
    if uv is not None:
        lines.append(np.char.add("vt ", _rows(np.asarray(uv, np.float64))))
    if N is not None:
        lines.append(np.char.add("vn ", _rows(np.asarray(N, np.float64))))
    if uv is not None and N is not None:
        corner = np.char.add(np.char.add(np.char.add(np.char.add(F.astype(str), "/"), F.astype(str)), "/"),
                             F.astype(str))
    elif uv is not None:
        corner = np.char.add(np.char.add(F.astype(str), "/"), F.astype(str))
    elif N is not None:
        corner = np.char.add(np.char.add(F.astype(str), "//"), F.astype(str))
    else:
        corner = F.astype(str)
    lines.append(np.char.add("f ", np.char.add(np.char.add(np.char.add(np.char.add(corner[:, 0], " "),
                                                                       corner[:, 1]), " "), corner[:, 2])))
    with atomic_output(path) as tmp:
        with open(tmp, "w") as f:
            for block in lines:
                f.write("\n".join(block.tolist()) + "\n")


def _rows(A: np.ndarray) -> np.ndarray:
    """Each row of A as one line of space-separated numbers (9 significant digits: exact for float32)."""
    cols = [np.char.mod("%.9g", A[:, k]) for k in range(A.shape[1])]
    out = cols[0]
    for c in cols[1:]:
        out = np.char.add(np.char.add(out, " "), c)
    return out


def recover_albedo(plate: np.ndarray, camera: Camera, meshes: list[SurfaceMesh], lighting: Lighting,
                   settings: RenderSettings, iterations: int = 0):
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
        res = render_local_scene(camera, lighting, objs, [], settings)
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


