"""Time to a given RMSE on render-xcheck: iblkit's ``iblpath`` versus Blender Cycles (issue 4).

The render-xcheck scene is rebuilt in Cycles from the very files iblkit loads (``scene.json``,
the OBJs with their ``vt``/``vn``, ``ground_albedo.png`` as Non-Color with Closest
interpolation, ``env_latlong.exr`` with the data README's mapping, a 0.53° sun lamp whose
strength × colour is the irradiance E = L·Ω of ``scene.json``'s sun radiance, the README's
pinhole camera, a 1-px box filter, 8 bounces and every other setting of the README's
"Integrator (Cycles settings)"), on the CPU with 2 threads. Both renderers then render the
frame at a ladder of sample counts (alternating, so load on the shared machine hits both
alike), each rung as two independent halves; each image is scored against
``cycles_render.exr`` (Cycles, 4096 spp) with issue 4's metric (the block RMSE of
``iblkit.render.xcheck.compare_binned`` that ``bench/render.py`` reports, with its firefly rule
made relative to each render's own noise level: :func:`block_rmse_without_fireflies`):

    relative RMSE = sqrt(mean over blocks b, channels c of ((m_bc − r_bc) / r_bc)²)

on 4×4-pixel block means, over the blocks holding no pixel of ``sun_caustic_mask.png`` and
no firefly: blocks whose block-mean σ exceeds 5 % of the value in the reference (its σ map),
or max(5 %, 10× the median) in the render scored (|A − B|/2 of its halves), are left out
and counted (≤ 0.06 % of the blocks at every rung; a plain 5 % would drop half of them at
4 spp and bias the low rungs low). Fireflies are
sun caustics (diffuse → mirror/glass → the 0.53° disk) found by chance by BSDF sampling, in
both renderers; one of them lifts a block 10–70× and the plain RMS with it, so the plain
RMS ("incl. fireflies", printed alongside) is a lottery, not a convergence curve. At a
reduced resolution (``--scale k``) the reference, its σ and the mask are k×k
box-downsampled first: a pinhole camera with the same field of view and a 1-px box filter
makes each coarse pixel exactly the mean of its k×k fine ones.

Time to a target RMSE is interpolated log-log between the two rungs that bracket it for good
(noise ∝ 1/√t; from that rung on every later one stays below); a target below the last rung is extrapolated only if the last two rungs still fall
as t^−½ (marked '~'), else reported as not reached (the renderer's bias against the reference,
or the reference's own noise, is in the way). Times are wall seconds of the two whole render
calls of a rung (scene sync/build included; kernels compiled and files cached by a warm-up
render first); CPU seconds are printed alongside, as they are steadier on a shared machine.

Cycles runs in a child process (Blender's bundled libraries — OpenImageIO, Embree, TBB — stay
out of the process that holds Mitsuba), driven over a pipe and ended when the bench ends.

First check the rebuild: ``python bench/render_cycles.py --verify 2048 --verify-seed 0``
renders the Cycles rebuild with the reference's own seed 0 at 2048 spp: ``cycles_render.exr``
is (A + B)/2 of the seed-0 and seed-1 halves and ``cycles_render_sigma.exr`` is |A − B|/2, so
an exact rebuild gives |ours − reference| = σ in every pixel (measured: 99.990 % of the
pixels to half-float rounding; 13 of 129 600 differ, on sphere silhouettes). Any other
``--verify SPP`` (seed 7) compares against the noise the σ map predicts.

Run: ``python bench/render_cycles.py [--spp 4,16,64,256,1024] [--scale 1] [--targets 0.05,0.02,0.01]``.
Without ``bpy`` it prints one line and exits 0.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import sys as _sys

_sys.path.insert(0, str(Path(__file__).resolve().parent))   # bench/_table.py, also when imported
from _table import print_table  # noqa: E402

XCHECK = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "synthetic" / "render-xcheck"
THREADS = 2
_TAG = "@@CYCLES "      # prefix of the worker's replies on stdout (Blender prints there too)


# ---------------------------------------------------------------------------------------------
# The Cycles side (runs in the worker process; needs only bpy and the standard library)
# ---------------------------------------------------------------------------------------------

def w_to_blender(v):
    """Toolkit world W (x, y, z), +Y up → Blender (x, −z, y), +Z up (the data README's rotation)."""
    x, y, z = v
    return (x, -z, y)


def read_obj(path):
    """Triangulated OBJ → (vertices [(x,y,z)], uvs [(u,v)], normals [(x,y,z)], faces [[(vi, ti, ni)]*3]).

    Indices are 0-based, −1 where absent. Plain Python: the worker has no numpy guarantee.
    """
    vs, vts, vns, faces = [], [], [], []
    with open(path) as f:
        for line in f:
            if line.startswith("v "):
                vs.append(tuple(float(t) for t in line.split()[1:4]))
            elif line.startswith("vt "):
                vts.append(tuple(float(t) for t in line.split()[1:3]))
            elif line.startswith("vn "):
                vns.append(tuple(float(t) for t in line.split()[1:4]))
            elif line.startswith("f "):
                corners = []
                for tok in line.split()[1:]:
                    p = (tok.split("/") + ["", ""])[:3]
                    corners.append(tuple(int(q) - 1 if q else -1 for q in p))
                if len(corners) != 3:
                    raise ValueError(f"{path}: only triangles are supported, got a {len(corners)}-gon")
                faces.append(corners)
    return vs, vts, vns, faces


def _set(obj, **kw):
    """Set RNA properties, failing loudly when Blender renamed one (a silent default is a wrong render)."""
    for k, v in kw.items():
        if not hasattr(obj, k):
            raise AttributeError(f"{type(obj).__name__} has no property {k!r} in this Blender")
        setattr(obj, k, v)


def _set_normals(me, faces, vns, tol=1e-6):
    """Shade *me* with the OBJ's normals, in the form Cycles takes most exactly.

    Per-vertex normals that Blender's own smooth normals reproduce (the data's spheres and
    Suzanne: to 5e-10) → smooth shading; per-face normals equal to the face normals (boxes,
    ground) → flat; anything else → custom normals (stored compressed by Blender, ~2e-7).
    """
    def close(a, b):
        return max(abs(x - y) for x, y in zip(a, b)) <= tol
    loops = [c for f in faces for c in f]
    if all(c[2] == c[0] for c in loops):
        me.shade_smooth()
        vn = me.vertex_normals
        if all(close(vn[i].vector, vns[i]) for i in range(len(vns))):
            return "smooth"
    if all(f[0][2] == f[1][2] == f[2][2] for f in faces):
        me.shade_flat()
        if all(close(p.normal, vns[f[0][2]]) for p, f in zip(me.polygons, faces)):
            return "flat"
    me.shade_smooth()
    me.normals_split_custom_set([vns[c[2]] for c in loops])
    return "custom"


def _mesh_object(bpy, name, obj_path):
    vs, vts, vns, faces = read_obj(obj_path)
    me = bpy.data.meshes.new(name)
    me.from_pydata([w_to_blender(v) for v in vs], [], [[c[0] for c in f] for f in faces])
    me.validate(clean_customdata=False)
    if len(me.polygons) != len(faces):
        raise ValueError(f"{obj_path}: Blender dropped {len(faces) - len(me.polygons)} degenerate faces")
    loops = [c for f in faces for c in f]          # from_pydata keeps the face and corner order
    if vts and all(c[1] >= 0 for c in loops):
        uv = me.uv_layers.new(name="UVMap")
        uv.data.foreach_set("uv", [x for c in loops for x in vts[c[1]]])
    mode = "none"
    if vns and all(c[2] >= 0 for c in loops):
        mode = _set_normals(me, faces, [w_to_blender(n) for n in vns])
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    # no shadow-terminator tricks (README: set to 0 on every object)
    for attr in ("shadow_terminator_geometry_offset", "shadow_terminator_shading_offset"):
        if hasattr(ob, attr):
            setattr(ob, attr, 0.0)
    if hasattr(ob, "cycles") and hasattr(ob.cycles, "shadow_terminator_offset"):
        ob.cycles.shadow_terminator_offset = 0.0
    return ob, mode


def node_material(bpy, name, build):
    """A Cycles material *name* whose node tree is what *build*(node_tree) makes: it returns the
    shader output socket that feeds the material output."""
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    nt = mat.node_tree
    for n in list(nt.nodes):
        nt.nodes.remove(n)
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    nt.links.new(build(nt), out.inputs["Surface"])
    return mat


def _material(bpy, name, m, base):
    def build(nt):
        kind = m["type"]
        if kind == "diffuse":
            b = nt.nodes.new("ShaderNodeBsdfDiffuse")
            b.inputs["Roughness"].default_value = 0.0        # Lambert
            if "texture" in m:
                if m.get("texture_encoding", "linear") != "linear":
                    raise ValueError(f"{name}: only linear textures are rebuilt")
                tex = nt.nodes.new("ShaderNodeTexImage")
                img = bpy.data.images.load(str(base / m["texture"]), check_existing=True)
                img.colorspace_settings.name = "Non-Color"
                tex.image = img
                tex.interpolation = "Closest" if m.get("texture_filter", "bilinear") == "nearest" else "Linear"
                tex.extension = "EXTEND"
                nt.links.new(tex.outputs["Color"], b.inputs["Color"])
            else:
                b.inputs["Color"].default_value = (*m["reflectance"], 1.0)
        elif kind == "mirror":
            b = nt.nodes.new("ShaderNodeBsdfGlossy")     # no Fresnel: constant reflectivity
            b.distribution = "GGX"
            b.inputs["Roughness"].default_value = 0.0
            b.inputs["Color"].default_value = (*m["reflectivity"], 1.0)
        elif kind == "glass":
            b = nt.nodes.new("ShaderNodeBsdfGlass")      # smooth dielectric with Fresnel, white
            b.distribution = "GGX"
            b.inputs["Roughness"].default_value = 0.0
            b.inputs["IOR"].default_value = float(m["ior"])
            b.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
        else:
            raise ValueError(f"{name}: material {kind!r} is not rebuilt in Cycles by this bench")
        return b.outputs["BSDF"]
    return node_material(bpy, name, build)


def environment_world(bpy, sc, path, strength: float = 1.0):
    """The scene's world: the equirectangular map at *path* (file values = radiance, bilinear)
    as the background, importance-sampled (Cycles' automatic map resolution)."""
    world = bpy.data.worlds.new("world")
    sc.world = world
    world.use_nodes = True
    nt = world.node_tree
    for n in list(nt.nodes):
        nt.nodes.remove(n)
    tex = nt.nodes.new("ShaderNodeTexEnvironment")
    img = bpy.data.images.load(str(path))
    img.colorspace_settings.name = "Linear Rec.709"
    tex.image, tex.interpolation, tex.projection = img, "Linear", "EQUIRECTANGULAR"
    bg = nt.nodes.new("ShaderNodeBackground")
    bg.inputs["Strength"].default_value = float(strength)
    wo = nt.nodes.new("ShaderNodeOutputWorld")
    nt.links.new(tex.outputs["Color"], bg.inputs["Color"])
    nt.links.new(bg.outputs["Background"], wo.inputs["Surface"])
    world.cycles.sampling_method = "AUTOMATIC"
    return world


def build_cycles_scene(scene_path, width, height):
    """Rebuild render-xcheck in an empty Blender scene (README conventions); return the scene."""
    import bpy
    from mathutils import Vector
    scene_path = Path(scene_path).resolve()
    base = scene_path.parent
    spec = json.loads(scene_path.read_text())
    bpy.ops.wm.read_factory_settings(use_empty=True)
    sc = bpy.context.scene

    normals = {}
    for o in spec["objects"]:
        name = o.get("name") or Path(o["mesh"]).stem
        ob, normals[name] = _mesh_object(bpy, name, base / o["mesh"])
        ob.data.materials.append(_material(bpy, f"m_{name}", o["material"], base))

    # environment: equirectangular, bilinear, file values = radiance
    env = spec["environment"]
    if env.get("mapping") != "blender" or env.get("rotation_deg", 0.0) != 0.0:
        raise ValueError("the rebuild handles environment.mapping 'blender' with rotation 0 only")
    environment_world(bpy, sc, base / env["file"], float(env.get("strength", 1.0)))

    # sun: a disk of the given diameter; Cycles' strength is the irradiance E = L·Ω (W/m²)
    s = spec["sun"]
    half = math.radians(s["diameter_deg"]) / 2
    omega = 2 * math.pi * (1 - math.cos(half))
    e = [float(c) * omega for c in s["radiance"]]
    strength = max(e)
    lamp = bpy.data.lights.new("sun", "SUN")
    lamp.energy = strength
    lamp.color = tuple(c / strength for c in e)
    lamp.angle = math.radians(s["diameter_deg"])
    sun = bpy.data.objects.new("sun", lamp)
    sc.collection.objects.link(sun)
    # a Blender sun emits along its local −Z: point local +Z at the sun
    sun.rotation_euler = Vector(w_to_blender(s["direction"])).normalized().to_track_quat("Z", "Y").to_euler()

    # camera: pinhole, vertical fov, no shift / DOF
    c = spec["camera"]
    if c.get("pixel_filter", "box") != "box":
        raise ValueError("the rebuild handles the box pixel filter only")
    cam = bpy.data.cameras.new("cam")
    cam.type = "PERSP"
    cam.sensor_fit = "VERTICAL"
    cam.angle_y = math.radians(c["vfov_deg"])
    cam.shift_x = cam.shift_y = 0.0
    cam.clip_start, cam.clip_end = 1e-3, 1e4
    cam.dof.use_dof = False
    co = bpy.data.objects.new("cam", cam)
    sc.collection.objects.link(co)
    pos, look, up = (Vector(w_to_blender(c[k])) for k in ("position", "look_at", "up"))
    f = (look - pos).normalized()
    r = f.cross(up).normalized()
    u = r.cross(f)
    from mathutils import Matrix
    rot = Matrix((r, u, -f)).transposed()       # camera looks along local −Z, local +Y = up
    co.matrix_world = Matrix.Translation(pos) @ rot.to_4x4()
    sc.camera = co

    rd = sc.render
    rd.engine = "CYCLES"
    rd.resolution_x, rd.resolution_y, rd.resolution_percentage = width, height, 100
    rd.pixel_aspect_x = rd.pixel_aspect_y = 1.0
    rd.threads_mode, rd.threads = "FIXED", THREADS
    rd.use_compositing = False
    rd.use_sequencer = False
    rd.film_transparent = False
    rd.dither_intensity = 0.0
    rd.use_persistent_data = False
    ims = rd.image_settings
    ims.file_format = "OPEN_EXR"
    ims.color_mode = "RGB"
    ims.color_depth = "32"
    ims.exr_codec = "ZIP"
    sc.view_settings.view_transform = "Standard"
    sc.view_settings.look = "None"
    sc.view_settings.exposure = 0.0
    sc.view_settings.gamma = 1.0

    cy = sc.cycles
    _set(cy, device="CPU", use_adaptive_sampling=False, use_denoising=False,
         blur_glossy=0.0, sample_clamp_direct=0.0, sample_clamp_indirect=0.0,
         caustics_reflective=True, caustics_refractive=True, use_light_tree=True,
         light_sampling_threshold=0.0, use_guiding=False,
         max_bounces=8, diffuse_bounces=8, glossy_bounces=8, transmission_bounces=8,
         transparent_max_bounces=8, volume_bounces=0, pixel_filter_type="BOX", filter_width=1.0,
         film_exposure=1.0, use_animated_seed=False)
    return sc, normals


def cycles_render(sc, spp, seed, out_path):
    """One Cycles render to a float32 EXR; returns (wall s, CPU s of this process)."""
    import bpy
    sc.cycles.samples = int(spp)
    sc.cycles.seed = int(seed)
    sc.render.filepath = str(out_path)
    t, c = time.perf_counter(), time.process_time()
    bpy.ops.render.render(write_still=True)
    return time.perf_counter() - t, time.process_time() - c


def worker_main(scene_path, width, height):
    """Line protocol: stdin '{"spp":…, "seed":…, "out":…}' → stdout '@@CYCLES {"wall":…, …}'."""
    def reply(d):
        sys.stdout.write(_TAG + json.dumps(d) + "\n")
        sys.stdout.flush()
    import resource
    try:
        import bpy
    except Exception as e:       # noqa: BLE001 — any failure to load Blender means "no bpy"
        reply({"error": f"bpy not importable: {type(e).__name__}: {e}"})
        return 0
    t = time.perf_counter()
    try:
        sc, normals = build_cycles_scene(scene_path, width, height)
    except Exception as e:       # noqa: BLE001 — a rebuild that fails is reported, not half-used
        reply({"error": f"scene rebuild failed: {type(e).__name__}: {e}"})
        return 1
    reply({"ready": True, "blender": bpy.app.version_string, "build_s": time.perf_counter() - t,
           "normals": normals, "sampling_pattern": sc.cycles.sampling_pattern})
    for line in sys.stdin:
        line = line.strip()
        if not line:
            continue
        req = json.loads(line)
        if req.get("quit"):
            break
        try:
            wall, cpu = cycles_render(sc, req["spp"], req["seed"], req["out"])
            reply({"wall": wall, "cpu": cpu, "maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024})
        except Exception as e:   # noqa: BLE001 — reported to the parent, which stops
            reply({"error": f"{type(e).__name__}: {e}"})
    return 0


class CyclesWorker:
    """The Cycles child process (``python bench/render_cycles.py --worker``)."""

    def __init__(self, python, scene_path, width, height, log_path):
        self.log = open(log_path, "w")      # noqa: SIM115 — lives as long as the worker
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.p = subprocess.Popen([python, str(Path(__file__).resolve()), "--worker", str(scene_path),
                                   str(width), str(height)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                  stderr=self.log, text=True, env=env)
        self.hello = self._read()

    def _read(self):
        for line in self.p.stdout:
            if line.startswith(_TAG):
                return json.loads(line[len(_TAG):])
            self.log.write(line)
        return {"error": f"Cycles worker exited (rc {self.p.wait()}); see {self.log.name}"}

    def render(self, spp, seed, out):
        self.p.stdin.write(json.dumps({"spp": spp, "seed": seed, "out": str(out)}) + "\n")
        self.p.stdin.flush()
        r = self._read()
        if "error" in r:
            raise RuntimeError(f"Cycles render failed: {r['error']}")
        return r

    def close(self):
        if self.p.poll() is None:
            try:
                self.p.stdin.write(json.dumps({"quit": True}) + "\n")
                self.p.stdin.close()
                self.p.wait(timeout=30)
            except (OSError, subprocess.TimeoutExpired):
                self.p.kill()
                self.p.wait()
        self.log.close()


def bpy_importable(python):
    """(ok, one-line reason) for ``import bpy`` in *python*, tried in a child process."""
    try:
        r = subprocess.run([python, "-c", "import bpy, sys; sys.stdout.write('BPY ' + bpy.app.version_string)"],
                           capture_output=True, text=True, timeout=180, check=False)
    except (OSError, subprocess.TimeoutExpired) as e:
        return False, str(e)
    for line in r.stdout.splitlines():
        if line.startswith("BPY "):
            return True, line[4:]
    tail = (r.stderr.strip().splitlines() or ["no output"])[-1]
    return False, tail


# ---------------------------------------------------------------------------------------------
# Scoring and the table (parent process)
# ---------------------------------------------------------------------------------------------

def downsample(img, k):
    """k×k box downsample (frame cropped to a multiple of k)."""
    if k == 1:
        return img
    h, w = img.shape[0] // k * k, img.shape[1] // k * k
    return img[:h, :w].reshape(h // k, k, w // k, k, *img.shape[2:]).mean(axis=(1, 3))


def block_rel_rmse(img, ref, bad_blocks, b=4):
    """Issue 4's metric: RMS over unmasked 4×4 blocks and channels of (m − r)/r of block means."""
    import numpy as np

    from iblkit.render.xcheck import block_means
    m = block_means(img.astype(np.float64), b)
    r = block_means(ref.astype(np.float64), b)
    rel = (m - r) / np.maximum(r, 1e-6)
    return float(np.sqrt(np.mean(rel[~bad_blocks] ** 2)))


def block_rmse_without_fireflies(img, sig, ref, ref_sig, bad, ref_thr=0.05, k=10.0, b=4):
    """Issue 4's block metric with firefly blocks left out, the same rule for both renderers.

    img, sig : the render (mean of two halves) and its σ = |A − B|/2, H×W×3.
    ref, ref_sig : cycles_render.exr and its σ map (same size); bad : H/b × W/b blocks to skip
        (the caustic mask).
    Block σ = sqrt(Σ σ_Y²)/b² over the block's pixels (luminance), relative to the block's
    luminance. A block is left out where the reference's relative σ exceeds *ref_thr* (as in
    ``compare_binned``: the reference's own fireflies, a fixed set), or where the render's
    exceeds max(ref_thr, k × its median over the blocks): the render's fireflies, judged against
    its own noise level, so that at low spp the ordinary noise does not get blocks dropped (a
    fixed 5 % would drop the noisiest blocks and bias the RMSE low exactly where it is large).
    Returns a dict: block_rel_rmse (kept blocks), block_rel_rmse_all (fireflies kept),
    ref_dropped, own_dropped (fractions of all blocks), own_threshold.
    """
    import numpy as np

    from iblkit.render.xcheck import block_means, luminance

    def rel_sigma(sg, val_blk):
        return np.sqrt(block_means(luminance(sg) ** 2, b) / b ** 2) / np.maximum(luminance(val_blk), 1e-9)

    m, r = block_means(img, b), block_means(ref, b)
    rel = (m - r) / np.maximum(r, 1e-6)
    ref_noisy = rel_sigma(ref_sig, r) > ref_thr
    own = rel_sigma(sig, m)
    thr = max(ref_thr, k * float(np.median(own[~bad])))
    own_noisy = own > thr
    keep = ~bad & ~ref_noisy & ~own_noisy
    return {"block_rel_rmse": float(np.sqrt(np.mean(rel[keep] ** 2))),
            "block_rel_rmse_all": float(np.sqrt(np.mean(rel[~bad] ** 2))),
            "ref_dropped": float(np.mean(ref_noisy & ~bad)),
            "own_dropped": float(np.mean(own_noisy & ~bad & ~ref_noisy)), "own_threshold": thr}


def time_to_rmse(times, errs, target):
    """Wall time at which the error reaches *target* for good, log-log between bracketing rungs.

    The crossing used is the last one: from the rung found on, every later rung is at or below
    the target (a lucky low rung followed by a firefly does not count). Returns (t, how): how
    '' (interpolated), '~' (extrapolated along t^−½ beyond the last rung, allowed only while the
    last two rungs still fall like noise, log-log slope ≤ −0.4), '<' (every rung is below the
    target: t ≤ the first rung's time), or (None, None) (not reached).
    """
    pts = sorted(zip(times, errs))
    below = [e <= target for _, e in pts]
    if all(below):
        return pts[0][0], "<"
    if below[-1]:
        k = max(i for i, b in enumerate(below) if not b)       # last rung above the target
        (t0, e0), (t1, e1) = pts[k], pts[k + 1]
        a = math.log(target / e0) / math.log(e1 / e0) if e1 < e0 else 1.0
        return math.exp(math.log(t0) + a * math.log(t1 / t0)), ""
    (t0, e0), (t1, e1) = pts[-2], pts[-1]
    slope = math.log(e1 / e0) / math.log(t1 / t0) if e1 > 0 and e0 > 0 and t1 > t0 else 0.0
    if slope <= -0.4:
        return t1 * (e1 / target) ** 2, "~"
    return None, None




def _reference(scale):
    import numpy as np

    from iblkit.io import read_image
    from iblkit.render.xcheck import block_means
    ref = read_image(XCHECK / "cycles_render.exr").astype(np.float64)
    sigma = read_image(XCHECK / "cycles_render_sigma.exr").astype(np.float64)
    mask = read_image(XCHECK / "sun_caustic_mask.png", channels=1)[..., 0] > 0.5
    ref_s = downsample(ref, scale)
    # σ of a k×k mean of independent pixels: sqrt(mean σ²)/k
    sig_s = np.sqrt(downsample(sigma ** 2, scale)) / scale
    bad = block_means(downsample(mask.astype(np.float64), scale), 4) > 0
    return ref, ref_s, sig_s, bad


def ref_noise_floor(ref_s, sig_s, bad):
    """RMS relative σ of the reference's block means: the error a perfect renderer still scores."""
    import numpy as np

    from iblkit.render.xcheck import block_means
    s_blk = np.sqrt(block_means(sig_s ** 2, 4) / 16)
    r_blk = block_means(ref_s, 4)
    rel = s_blk / np.maximum(r_blk, 1e-6)
    keep = ~bad & ~(rel.max(-1) > 0.05)          # as compare_binned: firefly blocks left out
    return float(np.sqrt(np.mean(rel[keep] ** 2)))


def verify(worker, spp, scale, tmp, seed=7):
    """The Cycles rebuild at *spp* vs cycles_render.exr, against the noise the σ maps predict."""
    import numpy as np

    from iblkit.io import read_image
    _, ref_s, sig_s, bad = _reference(scale)
    out = Path(tmp) / f"verify_{spp}.exr"
    r = worker.render(spp, seed, out)
    img = read_image(out).astype(np.float64)
    err = block_rel_rmse(img, ref_s, bad)
    floor = ref_noise_floor(ref_s, sig_s, bad)
    # expected: reference σ (4096 spp) plus ours (spp), noise ∝ 1/√spp
    expect = floor * math.sqrt(1 + 4096 / spp)
    print(f"\nnormals as rendered: {worker.hello['normals']}; sampling pattern {worker.hello['sampling_pattern']}")
    print(f"\n## Cycles rebuild check: {spp} spp (seed {seed}) vs cycles_render.exr (4096 spp, seeds 0+1), "
          f"{img.shape[1]}×{img.shape[0]}, {r['wall']:.1f} s")
    exact = scale == 1 and spp == 2048 and seed in (0, 1)
    print(f"plain block rel RMSE (4×4, outside mask, fireflies kept) {err:.4f}" +
          ("" if exact else f"; expected from independent noise ≈ {expect:.4f} "
           f"(reference σ floor {floor:.4f} × √(1 + 4096/{spp}))"))
    patches = {"ground front-left": ((235, 265), (20, 110)), "ground front-right": ((235, 265), (370, 460)),
               "ground mid-right": ((170, 200), (380, 460)), "diffuse sphere": ((135, 157), (137, 159)),
               "Suzanne": ((185, 205), (228, 252)), "red box": ((95, 125), (80, 110)),
               "blue box": ((70, 110), (345, 370)), "sky": ((0, 40), (0, 480)),
               "mirror sphere": ((128, 166), (208, 246)), "glass sphere": ((130, 170), (285, 325))}
    rows = []
    for k, ((a, b), (c, d)) in patches.items():
        a, b, c, d = (v // scale for v in (a, b, c, d))
        rr = img[a:b, c:d].mean((0, 1)) / ref_s[a:b, c:d].mean((0, 1))
        rows.append([k] + [f"{x:.4f}" for x in rr])
    m = img.reshape(-1, 3).mean(0) / ref_s.reshape(-1, 3).mean(0)
    rows.append(["whole frame"] + [f"{x:.4f}" for x in m])
    (a, b), (c, d) = patches["sky"]
    sky = img[a // scale:b // scale, c // scale:d // scale].mean((0, 1)) / \
        ref_s[a // scale:b // scale, c // scale:d // scale].mean((0, 1))
    # a wrong camera, environment mapping or world colour space is off by tens of per cent (data README)
    rebuilt = bool(np.all(np.abs(sky - 1) < 0.01) and np.all(np.abs(m - 1) < 0.03))
    print_table("Patch mean ratio, Cycles rebuild / cycles_render.exr", ["patch", "R", "G", "B"], rows)
    # per-pixel z-scores against the combined σ (σ_ours ≈ σ_ref·√(4096/spp))
    z = (img - ref_s) / np.maximum(sig_s * math.sqrt(1 + 4096 / spp), 1e-9)
    if not exact:
        print(f"per-pixel z = Δ/σ_expected: median |z| {np.median(np.abs(z)):.3f} (≈ 0.67 for Gaussian noise "
              f"of the predicted size; σ maps are |A−B|/2 estimates)")
    if exact:
        # cycles_render = (A + B)/2 and its σ map = |A − B|/2 (half float), with A, B the seeds-0/1
        # 2048-spp halves: an exact rebuild renders A (or B) again, so |ours − ref| = σ per pixel.
        d = np.abs(img - ref_s)
        sig = read_image(XCHECK / "cycles_render_sigma.exr").astype(np.float64)
        tol = 2e-3 * np.maximum(sig, d) + 1e-6 * np.maximum(np.abs(ref_s), 1)   # half-float rounding
        hit = np.abs(d - sig) <= tol
        print(f"exact-seed test: |ours − ref| = σ map (to half-float rounding) in {hit.all(-1).mean() * 100:.3f} % "
              f"of the pixels (all 3 channels); median |d − σ|/ref {np.median(np.abs(d - sig) / np.maximum(ref_s, 1e-6)):.2e}")
    print(f"rebuild {'OK' if rebuilt else 'WRONG'}: sky within 1 % and whole frame within 3 % of cycles_render.exr")
    return err, expect, rebuilt


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spp", default="4,16,64,256,1024", help="ladder of sample counts (comma-separated)")
    ap.add_argument("--scale", type=int, default=1, help="render at 1/scale resolution (e.g. 2: 240×135)")
    ap.add_argument("--targets", default="0.05,0.02,0.01", help="target relative RMSEs")
    ap.add_argument("--verify", type=int, default=0, metavar="SPP",
                    help="only check the Cycles rebuild against cycles_render.exr at SPP samples")
    ap.add_argument("--verify-seed", type=int, default=7, help="Cycles seed of the --verify render "
                    "(0 or 1 at 2048 spp, full size: the exact test against the reference's own halves)")
    ap.add_argument("--keep", default=None, metavar="DIR", help="keep the Cycles EXRs (and the log) in DIR")
    ap.add_argument("--bpy-python", default=os.environ.get("IBLKIT_BPY_PYTHON", sys.executable),
                    help="interpreter that has bpy (default: this one; env IBLKIT_BPY_PYTHON)")
    a = ap.parse_args(argv)
    if not XCHECK.is_dir():
        print(f"render-xcheck data not found at {XCHECK}: nothing to benchmark")
        return 0
    ok, why = bpy_importable(a.bpy_python)
    if not ok:
        print(f"Time to RMSE vs Cycles: skipped, bpy (Blender as a Python module) is not importable "
              f"by {a.bpy_python} ({why})")
        return 0
    import numpy as np

    from iblkit._mitsuba import mitsuba
    from iblkit.io import read_image, write_image
    from iblkit.render import load_scene, render
    mitsuba()                            # finds libLLVM before Dr.Jit is imported
    import drjit as dr
    dr.set_thread_count(THREADS)         # Cycles gets the same 2 threads
    t_start = time.perf_counter()
    spec = json.loads((XCHECK / "scene.json").read_text())
    W, H = spec["camera"]["width"] // a.scale, spec["camera"]["height"] // a.scale
    if (W * a.scale, H * a.scale) != (spec["camera"]["width"], spec["camera"]["height"]):
        print(f"--scale {a.scale} does not divide the {spec['camera']['width']}×{spec['camera']['height']} frame")
        return 2
    ladder = sorted({int(s) for s in a.spp.split(",")})
    if ladder[0] < 2:
        print("--spp: every rung needs ≥ 2 samples (it is rendered as two independent halves)")
        return 2
    targets = sorted((float(t) for t in a.targets.split(",")), reverse=True)
    with tempfile.TemporaryDirectory(prefix="render_cycles_") as tmp:
        if a.keep:
            tmp = a.keep
            Path(tmp).mkdir(parents=True, exist_ok=True)
        worker = CyclesWorker(a.bpy_python, XCHECK / "scene.json", W, H, Path(tmp) / "blender.log")
        try:
            if "error" in worker.hello:
                print(f"Time to RMSE vs Cycles: skipped, the Cycles worker failed: {worker.hello['error']}")
                return 0
            print(f"Cycles (Blender {worker.hello['blender']}, CPU, {THREADS} threads) vs iblkit iblpath "
                  f"(Mitsuba {mitsuba().__version__}, {mitsuba().variant()}) on render-xcheck, {W}×{H}")
            if a.verify:
                return 0 if verify(worker, a.verify, a.scale, tmp, a.verify_seed)[2] else 1
            _, ref_s, sig_s, bad = _reference(a.scale)
            floor = ref_noise_floor(ref_s, sig_s, bad)
            raw = dict(spec)
            raw["camera"] = dict(spec["camera"], width=W, height=H)
            raw["_base_dir"] = str(XCHECK.resolve())
            scene = load_scene(raw)
            max_depth = spec["render"]["max_depth"]
            # warm-up: Dr.Jit kernels compiled, files cached, Cycles' first-render costs paid
            render(scene, spp=1, seed=999, aovs=(), max_depth=max_depth)
            worker.render(1, 999, Path(tmp) / "warm.exr")

            def cycles_half(spp, seed):
                out = Path(tmp) / f"cycles_{spp}_{seed}.exr"
                r = worker.render(spp, seed, out)
                peak["Cycles"] = max(peak["Cycles"], r["maxrss_mb"])
                return read_image(out).astype(np.float64), r["wall"], r["cpu"]

            def iblkit_half(spp, seed):
                t, c = time.perf_counter(), time.process_time()
                img = render(scene, spp=spp, seed=seed, aovs=(), max_depth=max_depth).image
                return img.astype(np.float64), time.perf_counter() - t, time.process_time() - c

            res = {"Cycles": [], "iblkit": []}
            peak = {"Cycles": 0.0}
            for spp in ladder:
                for name, fn in (("Cycles", cycles_half), ("iblkit", iblkit_half)):
                    # two independent halves: their mean is the spp-sample image, |A − B|/2 its σ
                    (ia, wa, ca), (ib, wb, cb) = fn(spp // 2, 2 * spp + 1), fn(spp - spp // 2, 2 * spp + 2)
                    img, sig = (ia + ib) / 2, np.abs(ia - ib) / 2
                    m = block_rmse_without_fireflies(img, sig, ref_s, sig_s, bad)
                    res[name].append({"spp": spp, "wall": wa + wb, "cpu": ca + cb, **m})
                    if a.keep:
                        write_image(Path(tmp) / f"{name}_{spp}.exr", img.astype(np.float32))
                c, o = res["Cycles"][-1], res["iblkit"][-1]
                print(f"  {spp:5d} spp: Cycles {c['wall']:7.2f} s  {c['block_rel_rmse']:.4f}   "
                      f"iblkit {o['wall']:7.2f} s  {o['block_rel_rmse']:.4f}", flush=True)
        finally:
            worker.close()
    rows = []
    for c, o in zip(res["Cycles"], res["iblkit"]):
        rows.append([c["spp"], f"{c['wall']:.2f}", f"{c['cpu']:.2f}", f"{c['block_rel_rmse']:.4f}",
                     f"{c['block_rel_rmse_all']:.3f}", f"{c['own_dropped'] * 100:.2f} %",
                     f"{o['wall']:.2f}", f"{o['cpu']:.2f}", f"{o['block_rel_rmse']:.4f}",
                     f"{o['block_rel_rmse_all']:.3f}", f"{o['own_dropped'] * 100:.2f} %",
                     f"{o['wall'] / c['wall']:.2f}", f"{o['block_rel_rmse'] / c['block_rel_rmse']:.2f}"])
    c0 = res["Cycles"][0]
    print_table(f"Equal samples vs cycles_render.exr ({W}×{H}; 4×4-block rel RMSE outside sun_caustic_mask, "
           f"firefly blocks left out: the reference's ({c0['ref_dropped'] * 100:.2f} %, block σ > 5 %) and each "
           f"render's own (block σ from its two halves > max(5 %, 10× its median)); 'incl. fireflies' keeps them)",
           ["spp", "Cycles s", "CPU s", "Cycles RMSE", "incl. fireflies", "own firefly blocks",
            "iblkit s", "CPU s", "iblkit RMSE", "incl. fireflies", "own firefly blocks",
            "time iblkit/Cycles", "RMSE iblkit/Cycles"], rows)
    trows = []
    for tg in targets:
        got = {}
        for name in ("Cycles", "iblkit"):
            for clock in ("wall", "cpu"):
                got[name, clock] = time_to_rmse([x[clock] for x in res[name]],
                                                [x["block_rel_rmse"] for x in res[name]], tg)

        def fmt(g):
            return "not reached" if g[0] is None else f"{g[1]}{g[0]:.2f}"

        def ratio(clock, got=got):
            o, c = got["iblkit", clock], got["Cycles", clock]
            if o[0] is None or c[0] is None:
                return "—"
            return ("≤ " if o[1] == "<" else "") + f"{o[0] / c[0]:.2f}" + (" (bound)" if c[1] == "<" else "")

        trows.append([f"{tg:.3f}", fmt(got["Cycles", "wall"]), fmt(got["iblkit", "wall"]), ratio("wall"),
                      fmt(got["Cycles", "cpu"]), fmt(got["iblkit", "cpu"]), ratio("cpu")])
    print_table("Time to a given block rel RMSE (log-log interpolated between the rungs that bracket it for good; "
           "'~' extrapolated as t^−½; '<' below the target at the first rung already)",
           ["target RMSE", "Cycles wall s", "iblkit wall s", "ratio iblkit/Cycles (wall)",
            "Cycles CPU s", "iblkit CPU s", "ratio (CPU)"], trows)
    print(f"reference noise floor (RMS relative σ of its block means, over the blocks kept): {floor:.4f}")
    import resource
    print(f"\ntotal bench time {time.perf_counter() - t_start:.0f} s; peak memory: this process "
          f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB, the Cycles worker {peak['Cycles']:.0f} MB")
    return 0


if __name__ == "__main__":
    if len(sys.argv) >= 2 and sys.argv[1] == "--worker":
        raise SystemExit(worker_main(sys.argv[2], int(sys.argv[3]), int(sys.argv[4])))
    raise SystemExit(main())
