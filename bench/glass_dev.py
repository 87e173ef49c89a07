"""Make the glass-dev shoot: a glass sphere (IOR 1.5) on the ground under a high sun, by Cycles.

The shoot has sun-dev's layout (/work/shared/data/synthetic/sun-dev, its README): mirror-ball
brackets, gray-sphere brackets, plate, ``scene.json``, ``shoot.json`` and the truth
(``truth.json``, ``probe_float.exr``, ``gray_float.exr``, ``truth_composite.exr`` with
``truth_composite_relnoise.exr``, ``ground_albedo.exr``, ``object_mask.exr``), at a size that
can be committed (plate 320×180, probe 256², gray 128²). What is in it and every convention:
``bench/shoots/glass-dev/README.md``.

Two stages, one command:

1. Cycles (Blender 5.0.1's ``bpy``, run in its own interpreter: ``--bpy-python``, default
   ``/work/bpyenv/bin/python``): the scene is built in an empty Blender scene and rendered to
   float32 EXRs in a work folder (``--work``): probe, gray sphere, plate and composite (two
   seeds each), ground albedo and object coverage.
2. Packaging (this interpreter, with iblkit): the sensor model turns the ideal probe and gray
   sphere into 16-bit brackets; the plate and truth are written as the shoot files.

Cycles' sun caustics are fireflies (sun-dev's README); the glass sphere's focused caustic is
therefore *not* in this truth as a reference: tests/composite/test_glass_dev.py checks it
against the independent numpy tracer (tests/render/_numpy_caustics.py) instead.

Run: ``python bench/glass_dev.py [--out bench/shoots/glass-dev] [--spp 512]``.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from render_cycles import node_material  # noqa: E402  (standard library only at import)

# ------------------------------------------------------------------------------------------
# The shoot (toolkit world frame W: right-handed, +Y up, metres)
# ------------------------------------------------------------------------------------------
SUN_ELEVATION, SUN_AZIMUTH = 55.0, 200.0        # d = (cos el sin az, sin el, cos el cos az)
SUN_STRENGTH, SUN_COLOR, SUN_ANGLE = 20.0, (1.0, 0.95, 0.85), 0.53
GAIN = 1000.0                                    # plate DN/s per Blender radiance unit
CAPTURE, BALL = (-0.25, 0.25, 0.0), 0.05
GLASS = {"name": "glass_sphere", "center": (0.1, 0.3, 0.0), "radius": 0.3, "ior": 1.5}
DIFFUSE = {"name": "diffuse_sphere", "center": (-0.8, 0.2, 0.0), "radius": 0.2, "reflectance": (0.7, 0.7, 0.7)}
CAMERA = {"position": [0.0, 1.5, 2.2], "look_at": [0.0, 0.2, 0.2], "up": [0.0, 1.0, 0.0],
          "vfov_deg": 40.0, "width": 320, "height": 180}
PROBE_RES, GRAY_RES = 256, 128
GROUND_HALF = 100.0                              # the ground: y = 0, x, z ∈ [−100, 100] m
TILE = 8.0                                       # the texture repeats every 8 m
CALIBRATION = {"mirror_reflectivity": [0.632, 0.647, 0.653], "gray_reflectance": [0.32, 0.333, 0.346],
               "lens_ratio": [1.42, 1.4, 1.38]}
PROBE_TIMES = {"probe_t0004.tif": 1 / 4, "probe_t0016.tif": 1 / 16, "probe_t0064.tif": 1 / 64}
GRAY_TIMES = {"gray_t0001.tif": 1.0, "gray_t0004.tif": 1 / 4}
SENSOR = {"k_e_electrons_per_dn": 0.6, "read_noise_dn": 2.0, "full_well_dn": 65535, "seed": 1001}


def sun_direction():
    el, az = math.radians(SUN_ELEVATION), math.radians(SUN_AZIMUTH)
    return [math.cos(el) * math.sin(az), math.sin(el), math.cos(el) * math.cos(az)]


# ------------------------------------------------------------------------------------------
# Stage 1: Cycles (runs inside the bpy interpreter; standard library + bpy only)
# ------------------------------------------------------------------------------------------

def _sphere(bpy, name, center, radius, mat):
    """An exact sphere: one point of a point cloud (Cycles' sphere primitive), via Mesh to Points."""
    from render_cycles import w_to_blender
    me = bpy.data.meshes.new(name)
    me.from_pydata([w_to_blender(center)], [], [])
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    ng = bpy.data.node_groups.new(name + "_points", "GeometryNodeTree")
    ng.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    ng.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    gi, go = ng.nodes.new("NodeGroupInput"), ng.nodes.new("NodeGroupOutput")
    m2p = ng.nodes.new("GeometryNodeMeshToPoints")
    m2p.inputs["Radius"].default_value = float(radius)
    sm = ng.nodes.new("GeometryNodeSetMaterial")
    sm.inputs["Material"].default_value = mat
    ng.links.new(gi.outputs[0], m2p.inputs["Mesh"])
    ng.links.new(m2p.outputs["Points"], sm.inputs["Geometry"])
    ng.links.new(sm.outputs["Geometry"], go.inputs[0])
    ob.modifiers.new("points", "NODES").node_group = ng
    me.materials.append(mat)
    return ob


def _glass_sphere(bpy, name, center, radius, mat, segments=512, rings=256):
    """A glass sphere as a smooth-shaded UV-sphere mesh (512 × 256: silhouette within 6 µm of r 0.3 m).

    Not the point-cloud sphere that :func:`_sphere` makes: with that primitive Cycles 5.0.1 gets
    light through a dielectric wrong (measured on this shoot: the environment light the glass adds
    on the ground next to it is +0.07 to +0.15 of the plate, where an independent numpy tracer, the
    mesh sphere and iblkit agree on 0.00 to 0.05; docs/design.md, "glass-dev"): its values are those
    of a sphere whose refracted ray never meets the sphere again (the numpy tracer cut to the entry
    interface gives them to 0.004). Opaque spheres (diffuse, the probe's mirror) keep the point."""
    from render_cycles import w_to_blender
    me = bpy.data.meshes.new(name)
    verts = [w_to_blender((center[0] + radius * math.sin(math.pi * i / rings) * math.cos(2 * math.pi * j / segments),
                           center[1] + radius * math.cos(math.pi * i / rings),
                           center[2] + radius * math.sin(math.pi * i / rings) * math.sin(2 * math.pi * j / segments)))
             for i in range(1, rings) for j in range(segments)]
    top, bottom = len(verts), len(verts) + 1
    verts += [w_to_blender((center[0], center[1] + radius, center[2])),
              w_to_blender((center[0], center[1] - radius, center[2]))]
    idx = lambda i, j: (i - 1) * segments + j % segments  # noqa: E731  (ring i = 1 … rings − 1)
    faces = [(top, idx(1, j + 1), idx(1, j)) for j in range(segments)]
    faces += [(idx(i, j), idx(i, j + 1), idx(i + 1, j + 1), idx(i + 1, j))
              for i in range(1, rings - 1) for j in range(segments)]
    faces += [(bottom, idx(rings - 1, j), idx(rings - 1, j + 1)) for j in range(segments)]
    me.from_pydata(verts, [], faces)
    me.shade_smooth()
    me.materials.append(mat)
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    return ob


def _diffuse(color):
    def build(nt):
        b = nt.nodes.new("ShaderNodeBsdfDiffuse")
        b.inputs["Roughness"].default_value = 0.0
        b.inputs["Color"].default_value = (*color, 1.0)
        return b.outputs["BSDF"]
    return build


def _emission(color):
    def build(nt):
        e = nt.nodes.new("ShaderNodeEmission")
        e.inputs["Color"].default_value = (*color, 1.0)
        e.inputs["Strength"].default_value = 1.0
        return e.outputs["Emission"]
    return build


def _ground_texture(nt, texture):
    tex = nt.nodes.new("ShaderNodeTexImage")
    img = texture if not isinstance(texture, str) else None
    tex.image = img
    tex.interpolation = "Closest"
    tex.extension = "REPEAT"
    return tex


def build_world(bpy, texture_path, env_path):
    """Ground, environment and sun (no objects, no cameras); returns the ground object."""
    from mathutils import Vector
    from render_cycles import environment_world, w_to_blender
    sc = bpy.context.scene
    img = bpy.data.images.load(str(texture_path))
    img.colorspace_settings.name = "Non-Color"
    h, s = GROUND_HALF, TILE
    corners = [(-h, 0.0, -h), (h, 0.0, -h), (h, 0.0, h), (-h, 0.0, h)]
    me = bpy.data.meshes.new("ground")
    me.from_pydata([w_to_blender(c) for c in corners], [], [[0, 3, 2], [0, 2, 1]])   # normal +Y_W
    uv = me.uv_layers.new(name="UVMap")
    # texel column = ⌊(x + 4)·64⌋ and PNG row from the top = ⌊(z + 4)·64⌋ (render-xcheck's texture)
    uvs = {i: ((c[0] + s / 2) / s, (s / 2 - c[2]) / s) for i, c in enumerate(corners)}
    uv.data.foreach_set("uv", [x for f in ([0, 3, 2], [0, 2, 1]) for i in f for x in uvs[i]])
    me.shade_flat()
    ground = bpy.data.objects.new("ground", me)
    sc.collection.objects.link(ground)

    def ground_bsdf(nt):
        tex = _ground_texture(nt, img)
        b = nt.nodes.new("ShaderNodeBsdfDiffuse")
        b.inputs["Roughness"].default_value = 0.0
        nt.links.new(tex.outputs["Color"], b.inputs["Color"])
        return b.outputs["BSDF"]
    me.materials.append(node_material(bpy, "ground", ground_bsdf))
    environment_world(bpy, sc, env_path, 1.0)
    lamp = bpy.data.lights.new("sun", "SUN")
    lamp.energy, lamp.color, lamp.angle = SUN_STRENGTH, SUN_COLOR, math.radians(SUN_ANGLE)
    sun = bpy.data.objects.new("sun", lamp)
    sc.collection.objects.link(sun)
    sun.rotation_euler = Vector(w_to_blender(sun_direction())).normalized().to_track_quat("Z", "Y").to_euler()
    return ground, img


def _camera(bpy, pos, look, up, ortho_scale=None, vfov_deg=None):
    from mathutils import Matrix, Vector
    from render_cycles import w_to_blender
    cam = bpy.data.cameras.new("cam")
    if ortho_scale is not None:
        cam.type, cam.ortho_scale = "ORTHO", ortho_scale
    else:
        cam.type, cam.sensor_fit, cam.angle_y = "PERSP", "VERTICAL", math.radians(vfov_deg)
    cam.shift_x = cam.shift_y = 0.0
    cam.clip_start, cam.clip_end = 1e-3, 1e4
    cam.dof.use_dof = False
    co = bpy.data.objects.new("cam", cam)
    bpy.context.scene.collection.objects.link(co)
    p, l, u = (Vector(w_to_blender(v)) for v in (pos, look, up))
    f = (l - p).normalized()
    r = f.cross(u).normalized()
    uu = r.cross(f)
    co.matrix_world = Matrix.Translation(p) @ Matrix((r, uu, -f)).transposed().to_4x4()
    bpy.context.scene.camera = co
    return co


def _settings(bpy, width, height, bounces=8, transparent=False):
    from render_cycles import _set
    sc = bpy.context.scene
    rd = sc.render
    rd.engine = "CYCLES"
    rd.resolution_x, rd.resolution_y, rd.resolution_percentage = width, height, 100
    rd.threads_mode, rd.threads = "FIXED", 2
    rd.use_compositing = rd.use_sequencer = False
    rd.film_transparent = transparent
    rd.dither_intensity = 0.0
    ims = rd.image_settings
    ims.file_format, ims.color_mode, ims.color_depth, ims.exr_codec = "OPEN_EXR", "RGBA", "32", "ZIP"
    sc.view_settings.view_transform, sc.view_settings.look = "Standard", "None"
    _set(sc.cycles, device="CPU", use_adaptive_sampling=False, use_denoising=False, blur_glossy=0.0,
         sample_clamp_direct=0.0, sample_clamp_indirect=0.0, caustics_reflective=True,
         caustics_refractive=True, use_light_tree=True, light_sampling_threshold=0.0, use_guiding=False,
         max_bounces=bounces, diffuse_bounces=bounces, glossy_bounces=bounces, transmission_bounces=bounces,
         transparent_max_bounces=8, volume_bounces=0, pixel_filter_type="BOX", filter_width=1.0,
         film_exposure=1.0, use_animated_seed=False)


def _render(bpy, spp, seed, path, log):
    sc = bpy.context.scene
    sc.cycles.samples, sc.cycles.seed = int(spp), int(seed)
    sc.render.filepath = str(path)
    t, c = time.perf_counter(), time.process_time()
    bpy.ops.render.render(write_still=True)
    log[Path(path).stem] = {"wall_s": time.perf_counter() - t, "cpu_s": time.process_time() - c,
                            "spp": int(spp), "seed": int(seed)}
    print(f"@@ {Path(path).name}: {log[Path(path).stem]['wall_s']:.0f} s", flush=True)


def _backdrop(bpy):
    """A black square behind the ball seen by camera rays only (sun-dev: 0 outside the disk)."""
    from render_cycles import w_to_blender
    cx, cy, cz = CAPTURE
    h = 3 * BALL
    me = bpy.data.meshes.new("backdrop")
    me.from_pydata([w_to_blender((cx + x, cy + y, cz - 2 * BALL)) for x, y in ((-h, -h), (h, -h), (h, h), (-h, h))],
                   [], [[0, 1, 2, 3]])
    me.materials.append(node_material(bpy, "black", _emission((0.0, 0.0, 0.0))))
    ob = bpy.data.objects.new("backdrop", me)
    bpy.context.scene.collection.objects.link(ob)
    for k in ("visible_diffuse", "visible_glossy", "visible_transmission", "visible_volume_scatter", "visible_shadow"):
        setattr(ob, k, False)


def cycles_stage(work: Path, texture: Path, env: Path, spp: int):
    import bpy
    work.mkdir(parents=True, exist_ok=True)
    log = {"blender": bpy.app.version_string}

    def fresh():
        bpy.ops.wm.read_factory_settings(use_empty=True)
        return build_world(bpy, texture, env)

    # probe: an ideal mirror ball (reflectivity 1; the brackets apply the calibration) at the capture point
    fresh()
    mirror = node_material(bpy, "mirror", lambda nt: _glossy(nt))
    _sphere(bpy, "ball", CAPTURE, BALL, mirror)
    _backdrop(bpy)
    cx, cy, cz = CAPTURE
    _camera(bpy, (cx, cy, cz + 1.0), CAPTURE, (0, 1, 0), ortho_scale=2 * BALL)
    _settings(bpy, PROBE_RES, PROBE_RES)
    _render(bpy, spp * 2, 0, work / "probe.exr", log)
    # gray sphere (Lambertian, the calibration's reflectance)
    fresh()
    _sphere(bpy, "gray", CAPTURE, BALL, node_material(bpy, "gray", _diffuse(CALIBRATION["gray_reflectance"])))
    _backdrop(bpy)
    _camera(bpy, (cx, cy, cz + 1.0), CAPTURE, (0, 1, 0), ortho_scale=2 * BALL)
    _settings(bpy, GRAY_RES, GRAY_RES)
    _render(bpy, spp, 0, work / "gray.exr", log)
    # plate and composite, two seeds each (same seeds: pixels whose paths miss the objects agree bit for bit)
    ground, _ = fresh()
    cam = CAMERA
    _camera(bpy, cam["position"], cam["look_at"], cam["up"], vfov_deg=cam["vfov_deg"])
    _settings(bpy, cam["width"], cam["height"])
    for s in (0, 1):
        _render(bpy, spp, s, work / f"plate_{s}.exr", log)
    glass = node_material(bpy, "glass", lambda nt: _glass(nt, GLASS["ior"]))
    diff = node_material(bpy, "diffuse", _diffuse(DIFFUSE["reflectance"]))
    objs = [_glass_sphere(bpy, GLASS["name"], GLASS["center"], GLASS["radius"], glass),
            _sphere(bpy, DIFFUSE["name"], DIFFUSE["center"], DIFFUSE["radius"], diff)]
    for s in (0, 1):
        _render(bpy, spp, s, work / f"composite_{s}.exr", log)
    # object coverage: the objects emit 1, nothing else is seen, no bounces
    white = node_material(bpy, "white", _emission((1.0, 1.0, 1.0)))
    for o in objs:
        if "points" in o.modifiers:
            o.modifiers["points"].node_group.nodes["Set Material"].inputs["Material"].default_value = white
        else:
            o.data.materials[0] = white
    ground.visible_camera = False
    bpy.context.scene.world = None
    _settings(bpy, cam["width"], cam["height"], bounces=0)
    _render(bpy, 128, 0, work / "object_mask.exr", log)
    # ground albedo: the ground emits its albedo, objects hidden, alpha = ground coverage
    ground.visible_camera = True
    for o in objs:
        o.visible_camera = False
    img = bpy.data.images[Path(texture).name]

    def albedo_emission(nt):
        tex = _ground_texture(nt, img)
        e = nt.nodes.new("ShaderNodeEmission")
        e.inputs["Strength"].default_value = 1.0
        nt.links.new(tex.outputs["Color"], e.inputs["Color"])
        return e.outputs["Emission"]
    ground.data.materials[0] = node_material(bpy, "albedo", albedo_emission)
    _settings(bpy, cam["width"], cam["height"], bounces=0, transparent=True)
    _render(bpy, 128, 0, work / "ground_albedo.exr", log)
    (work / "cycles.json").write_text(json.dumps(log, indent=2))


def _glossy(nt):
    b = nt.nodes.new("ShaderNodeBsdfGlossy")
    b.distribution = "GGX"
    b.inputs["Roughness"].default_value = 0.0
    b.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    return b.outputs["BSDF"]


def _glass(nt, ior):
    b = nt.nodes.new("ShaderNodeBsdfGlass")
    b.distribution = "GGX"
    b.inputs["Roughness"].default_value = 0.0
    b.inputs["IOR"].default_value = float(ior)
    b.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    return b.outputs["BSDF"]


# ------------------------------------------------------------------------------------------
# Stage 2: packaging (iblkit's interpreter)
# ------------------------------------------------------------------------------------------

def _brackets(ideal_dn_s, times, lens, rng, scale=1.0):
    """Sun-dev's sensor model: DN = clip(round(Poisson(L t k_e)/k_e + N(0, 2)), 0, 65535)."""
    import numpy as np
    k, rn, sat = SENSOR["k_e_electrons_per_dn"], SENSOR["read_noise_dn"], SENSOR["full_well_dn"]
    out = {}
    for name, t in times.items():
        mean = np.clip(ideal_dn_s * scale / np.asarray(lens) * t * k, 0, 1e15)
        dn = rng.poisson(mean) / k + rng.normal(0.0, rn, mean.shape)
        out[name] = np.clip(np.round(dn), 0, sat) / sat
    return out


def package(work: Path, out: Path, texture: Path, env: Path, spp: int):
    import numpy as np

    from iblkit.io import load_image, read_image, write_image
    out.mkdir(parents=True, exist_ok=True)
    rd = lambda n, c=3: read_image(work / n, channels=c).astype(np.float64)  # noqa: E731
    cal = CALIBRATION
    # the ideal probe and gray sphere in plate units (DN/s); outside the disk 0 (no backdrop there)
    probe, gray = rd("probe.exr") * GAIN, rd("gray.exr") * GAIN
    rng = np.random.default_rng(SENSOR["seed"])
    for name, img in _brackets(probe, PROBE_TIMES, cal["lens_ratio"], rng, np.asarray(cal["mirror_reflectivity"])).items():
        write_image(out / name, img, bits=16)
    for name, img in _brackets(gray, GRAY_TIMES, cal["lens_ratio"], rng).items():
        write_image(out / name, img, bits=16)
    write_image(out / "probe_float.exr", probe)
    write_image(out / "gray_float.exr", gray, half=True)
    plates = [rd(f"plate_{s}.exr") * GAIN for s in (0, 1)]
    comps = [rd(f"composite_{s}.exr") * GAIN for s in (0, 1)]
    write_image(out / "plate.exr", (plates[0] + plates[1]) / 2)
    write_image(out / "truth_composite.exr", (comps[0] + comps[1]) / 2)
    a, b = comps
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(np.abs(a + b) > 0, (a - b) / (a + b), 0.0)
    write_image(out / "truth_composite_relnoise.exr", rel, half=True)
    mask = rd("object_mask.exr", 1)
    write_image(out / "object_mask.exr", np.clip(mask, 0, 1), half=True)
    alb = load_image(work / "ground_albedo.exr").pixels.astype(np.float64)
    A = np.clip(alb[..., 3:], 0, 1)
    rgb = np.where(A > 0, alb[..., :3] / np.maximum(A, 1e-12), 0.0)
    write_image(out / "ground_albedo.exr", np.concatenate([rgb, A], -1), half=True)
    sun = sun_direction()
    half = math.radians(SUN_ANGLE) / 2
    E = [SUN_STRENGTH * c for c in SUN_COLOR]
    L_blender = [e / (math.pi * math.sin(half) ** 2) for e in E]     # Cycles' normalised sun lamp
    scene = {"camera": CAMERA, "ground_plane": {"point": [0.0, 0.0, 0.0], "normal": [0.0, 1.0, 0.0]},
             "objects": [{"name": GLASS["name"], "sphere": {"center": list(GLASS["center"]), "radius": GLASS["radius"]},
                          "material": {"type": "glass", "ior": GLASS["ior"]}},
                         {"name": DIFFUSE["name"], "sphere": {"center": list(DIFFUSE["center"]),
                                                                 "radius": DIFFUSE["radius"]},
                          "material": {"type": "diffuse", "reflectance": list(DIFFUSE["reflectance"])}}]}
    (out / "scene.json").write_text(json.dumps(scene, indent=2) + "\n")
    shoot = {"exposures": {**PROBE_TIMES, **GRAY_TIMES}, "saturation_dn": SENSOR["full_well_dn"],
             "black_level_dn": 0, "calibration": cal, "sun_diameter_deg": SUN_ANGLE, "probe_frame": "see README",
             "probe_resolution": PROBE_RES, "gray_resolution": GRAY_RES,
             "units": "brackets: 16-bit RGB TIFF, linear DN, black level 0; DN/t * lens_ratio = plate units (DN per second)",
             "plate": "plate.exr", "scene": "scene.json"}
    (out / "shoot.json").write_text(json.dumps(shoot, indent=2) + "\n")
    cyc = json.loads((work / "cycles.json").read_text())
    truth = {"sun_direction": sun, "sun_elevation_deg": SUN_ELEVATION, "sun_azimuth_deg": SUN_AZIMUTH,
             "sun_azimuth_convention": "d = (cos el sin az, sin el, cos el cos az): azimuth from +Z_W toward +X_W",
             "sun_radiance_dn": [GAIN * x for x in L_blender], "sun_radiance_blender": L_blender,
             "sun_irradiance_normal_blender": E, "sun_irradiance_normal_dn": [GAIN * e for e in E],
             "sun_radiance_note": "Cycles' normalised sun lamp: radiance E/(pi sin^2 a) inside the cone of "
                                  "half-angle a, so the irradiance normal to the sun is exactly E",
             "sun_strength": SUN_STRENGTH, "sun_color": list(SUN_COLOR), "sun_angle_deg": SUN_ANGLE,
             "gain": GAIN, "gain_definition": "DN/s = gain * L_blender (plate units); bracket DN = gain * L/lens_ratio * t",
             "capture_point": list(CAPTURE), "ball_radius": BALL,
             "environment": {"world_file": Path(env).name, "world_sha256": _sha256(env), "world_strength": 1.0,
                             "world_rotation_deg": 0.0,
                             "ground": {"half_size": GROUND_HALF, "texture": Path(texture).name,
                                        "texture_sha256": _sha256(texture), "tile_m": TILE,
                                        "mapping": "texel column = floor(((x + 4) mod 8) * 64), PNG row from the top = "
                                                   "floor(((z + 4) mod 8) * 64), nearest texel (Closest), "
                                                   "albedo = value / 255 (linear)"}},
             "sensor": SENSOR, "render": {"engine": f"Cycles CPU (bpy {cyc.get('blender')})", "pixel_filter": "box, 1 px",
                                          "max_bounces": 8, "caustics": True, "denoise": False,
                                          "adaptive_sampling": False,
                                          # the counts the renders used (cycles.json), not --spp of this call
                                          "composite_spp": 2 * cyc["composite_0"]["spp"],
                                          "probe_spp": cyc["probe"]["spp"], "gray_spp": cyc["gray"]["spp"]},
             "composite_seeds": [0, 1], "timings": {k: v for k, v in cyc.items() if k != "blender"},
             "objects": scene["objects"],
             "truth_composite_relnoise": "(A-B)/(A+B) of the two seeds' renders; truth_composite = (A+B)/2",
             "ground_albedo_texture_note": "per plate pixel: RGB = mean albedo of the ground inside the pixel, "
                                           "A = fraction of the pixel covered by ground",
             "object_mask": "fraction of each plate pixel covered by an object"}
    (out / "truth.json").write_text(json.dumps(truth, indent=2) + "\n")


def _sha256(p):
    return hashlib.sha256(Path(p).read_bytes()).hexdigest()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=HERE / "shoots" / "glass-dev")
    ap.add_argument("--work", type=Path, default=Path("/tmp/glass-dev-work"))
    ap.add_argument("--spp", type=int, default=512, help="samples per seed (plate, composite; the probe takes 2×)")
    ap.add_argument("--bpy-python", default=os.environ.get("IBLKIT_BPY_PYTHON", "/work/bpyenv/bin/python"))
    ap.add_argument("--texture", type=Path,
                    default=HERE.parent / ".." / "shared" / "data" / "synthetic" / "render-xcheck" / "ground_albedo.png")
    ap.add_argument("--env", type=Path, default=None, help="the environment (default: Blender's bundled courtyard.exr)")
    ap.add_argument("--cycles-stage", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--package-only", action="store_true")
    a = ap.parse_args(argv)
    if a.cycles_stage:
        cycles_stage(a.work, a.texture.resolve(), a.env, a.spp)
        return 0
    env = a.env
    if env is None:
        r = subprocess.run([a.bpy_python, "-c", "import bpy, sys; sys.stdout.write('@@' + bpy.utils.system_resource"
                            "('DATAFILES'))"],
                           capture_output=True, text=True, check=True)
        env = Path([ln for ln in r.stdout.splitlines() if ln.startswith("@@")][-1][2:]) / \
            "studiolights" / "world" / "courtyard.exr"
    if not Path(env).is_file():
        raise SystemExit(f"glass_dev: no environment file {env}")
    if not a.package_only:
        subprocess.run([a.bpy_python, str(Path(__file__).resolve()), "--cycles-stage", "--work", str(a.work),
                        "--spp", str(a.spp), "--texture", str(a.texture.resolve()), "--env", str(env)], check=True)
    package(a.work, a.out, a.texture.resolve(), env, a.spp)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
