"""The renderer's public API: ``load_scene``, ``render``, ``write_render``."""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from iblkit.errors import IblkitError
from iblkit.render.schema import read_scene_file, validate_scene

DEFAULT_AOVS = ("albedo", "normal", "depth", "mask")
COMPONENTS = (None, "delta_emission")
KNOWN_AOVS = ("albedo", "normal", "depth", "mask", "denoise_albedo", "denoise_normal", "denoise_weight",
              "denoise_specular", "denoise_emission")
DEFAULT_SPP = 64
MAX_BUDGET_SPP = 1 << 20


@dataclass
class Scene:
    """A validated scene: ``spec`` is the normalised dict (defaults filled, paths absolute)."""

    spec: dict
    source: str | None = None
    _env_cache: np.ndarray | None = field(default=None, repr=False)
    _bitmap_cache: dict = field(default_factory=dict, repr=False)
    _env_mapping: tuple | None = field(default=None, repr=False)

    @property
    def object_names(self) -> list[str]:
        return [o["name"] for o in self.spec["objects"]]

    def describe(self, key: str) -> str:
        """'file: key' for messages."""
        return f"{self.source}: {key}" if self.source else key

    def input_files(self) -> list[str]:
        """Every file the scene reads (probe, textures, meshes), absolute."""
        files = []
        env = self.spec.get("environment") or {}
        if isinstance(env.get("file"), str):
            files.append(env["file"])
        for o in self.spec["objects"]:
            if isinstance(o.get("mesh"), str):
                files.append(o["mesh"])
            if isinstance(o["material"].get("texture"), str):
                files.append(o["material"]["texture"])
        for a in self.spec["area_lights"]:
            if isinstance(a.get("mesh"), str):
                files.append(a["mesh"])
        if self.source:
            files.append(self.source)
        return [str(Path(f).resolve()) for f in files]

    def environment_image(self) -> np.ndarray:
        """The environment's pixels, float32 (H, W, 3)."""
        self._load_environment()
        return self._env_cache

    def environment_mapping(self) -> tuple[str, str | None]:
        """(mapping, convention) of the environment; ``"auto"`` is resolved from the file's
        tags (iblkit's, OpenEXR ``envmap``) or its aspect ratio (:func:`iblkit.probe.detect_format`)."""
        env = self.spec["environment"]
        if env["mapping"] != "auto":
            return env["mapping"], env.get("convention")
        self._load_environment()
        return self._env_mapping

    def _load_environment(self) -> None:
        env = self.spec["environment"]
        if self._env_cache is not None:
            return
        from iblkit import probe
        f = env["file"]
        if isinstance(f, np.ndarray):
            img, meta_src = np.asarray(f, np.float32), np.asarray(f)
        else:
            from iblkit.io import load_image
            try:
                im = load_image(f, normalize=True)
            except IblkitError as e:
                raise IblkitError(f"environment.file: the probe {f} cannot be loaded: {e.message}",
                                  path=self.source, hint=e.hint) from None
            px = im.pixels
            img = px[..., :3] if px.ndim == 3 and px.shape[2] >= 3 else \
                np.repeat((px if px.ndim == 3 else px[..., None])[..., :1], 3, axis=2)
            meta_src = im
        if env["mapping"] == "auto":
            try:
                m = probe.detect_format(meta_src)
            except IblkitError as e:
                raise IblkitError(f"environment.file: cannot tell the probe's format: {e.message}",
                                  path=self.source, hint="give environment.mapping (e.g. \"iblkit\", "
                                  "\"blender\", \"mirrorball\")") from None
            self._env_mapping = (m.fmt, m.convention)
        self._env_cache = np.ascontiguousarray(img, dtype=np.float32)


@dataclass
class RenderResult:
    """A render: ``image`` float32 (H, W, 3) radiance; ``aovs`` name → array.

    aovs: ``albedo`` (H, W, 3), ``normal`` (H, W, 3, world frame, first hit), ``depth``
    (H, W, distance along the camera ray in metres, 0 on the background), ``mask`` (H, W, K)
    per-object coverage in ``object_names`` order, ``mask.<name>`` (H, W) for each
    object, and ``index`` (H, W int32: the object covering most of the pixel, −1 = none). ``spp`` is the number of samples per pixel actually taken.
    """

    image: np.ndarray
    aovs: dict
    object_names: list
    spp: int
    seed: int
    passes: int
    seconds: float
    variant: str = ""
    inputs: list = field(default_factory=list)     # files the scene read (never overwritten)

    @property
    def samples_per_second(self) -> float:
        h, w = self.image.shape[:2]
        return h * w * self.spp / max(self.seconds, 1e-9)


def load_scene(scene) -> Scene:
    """Read and validate a scene file (TOML/JSON path) or dict; return a :class:`Scene`.

    Raises :class:`iblkit.IblkitError` naming the file and key for every problem.
    """
    if isinstance(scene, Scene):
        return scene
    if isinstance(scene, dict):
        raw = scene
        base, src = None, None
        if "_base_dir" in raw:
            base = Path(raw["_base_dir"])
    elif isinstance(scene, (str, os.PathLike)):
        src = str(scene)
        raw = read_scene_file(scene)
        base = Path(scene).resolve().parent
    else:
        raise IblkitError(f"load_scene: expected a path or a dict, got {type(scene).__name__}")
    return Scene(spec=validate_scene(raw, base, src), source=src)


def _with_overrides(scene: Scene, spp, seed, time_budget, max_depth, crop=None) -> Scene:
    spec = dict(scene.spec)
    if crop is not None:
        cam = dict(spec["camera"])
        try:
            r0, c0, h, w = (int(v) for v in crop)
        except (TypeError, ValueError):
            raise IblkitError(f"crop must be (row0, col0, height, width), got {crop!r}") from None
        if r0 < 0 or c0 < 0 or h < 1 or w < 1 or r0 + h > cam["height"] or c0 + w > cam["width"]:
            raise IblkitError(f"crop {crop!r} lies outside the {cam['width']}×{cam['height']} frame")
        cam["crop"] = (r0, c0, h, w)
        spec["camera"] = cam
    r = dict(spec["render"])
    if spp is not None:
        if isinstance(spp, bool) or not isinstance(spp, (int, np.integer)) or spp < 1 or spp > 2 ** 24:
            raise IblkitError(f"spp must be an integer in [1, 2**24], got {spp!r}",
                              hint="e.g. --spp 256")
        r["spp"] = int(spp)
    if seed is not None:
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise IblkitError(f"seed must be a non-negative integer, got {seed!r}")
        r["seed"] = int(seed)
    if time_budget is not None:
        if not isinstance(time_budget, (int, float)) or not np.isfinite(time_budget) or time_budget <= 0:
            raise IblkitError(f"time budget must be > 0 seconds, got {time_budget!r}")
        r["time_budget"] = float(time_budget)
    if max_depth is not None:
        if isinstance(max_depth, bool) or not isinstance(max_depth, (int, np.integer)) or \
                max_depth == 0 or max_depth < -1:
            raise IblkitError(f"max_depth must be −1 or ≥ 1, got {max_depth!r}")
        r["max_depth"] = int(max_depth)
    spec["render"] = r
    return Scene(spec=spec, source=scene.source, _env_cache=scene._env_cache,
                 _bitmap_cache=scene._bitmap_cache, _env_mapping=scene._env_mapping)


def render(scene, spp: int | None = None, seed: int | None = None, aovs=DEFAULT_AOVS,
           time_budget: float | None = None, max_depth: int | None = None,
           crop=None, passes: tuple[int, int] | None = None, on_pass=None,
           component: str | None = None) -> RenderResult:
    """Render *scene* (a :class:`Scene`, path or dict) with the ``iblpath`` integrator.

    spp : samples per pixel (default: the scene's ``render.spp``). With a time budget it is
        the most that will be taken.
    seed : base seed; pass k gets its own sampler seed (``_pass_seed``), so identical
        (spp, seed) give identical images, and a budget run is a prefix of the fixed-spp run.
    time_budget : seconds; passes (:func:`pass_schedule`) run while the next one fits at the
        last pass's rate, then one shorter power-of-two pass takes what is left (at least one
        pass). The N samples taken equal the fixed-spp run of N (same seed, same image).
    aovs : any of "albedo", "normal", "depth", "mask" (first camera hit; mask = coverage), and
        "denoise_albedo", "denoise_normal", "denoise_weight", "denoise_specular" (the denoiser's
        guides, through mirrors and glass) and "denoise_emission" (which also gives "denoise_sun":
        the parts of the image render.denoise keeps apart).
    max_depth : overrides ``render.max_depth`` (Mitsuba convention, 2 = direct only).
    crop : (row0, col0, height, width): render only this window of the frame (the pixels the
        full frame has there, up to noise: the random numbers differ).
    passes : (a, b): render only passes a … b−1 of the *spp*-sample schedule
        (:func:`render_pass_schedule`), each with the seed it has in the whole render; the image is
        their mean and ``spp`` the samples they took. Ranges that tile 0 … len(schedule) merged by
        their spp-weighted mean are the whole render (to float rounding): a render split into
        chunks across machines. Not with a time budget.
    on_pass : called after each pass as on_pass(rgb (H, W, 3) float32, spp so far, passes so far)
        with the mean so far (a progressive preview, e.g. :class:`iblkit.report.tev.TevClient`).
    component : None (the image), or "delta_emission": only the light reached from the camera
        through perfect mirrors and glass (emitters seen directly or in them; no lighting of a
        surface), which render.denoise re-estimates with more samples.
    """
    from iblkit._mitsuba import mitsuba
    from iblkit.render.build import build_mitsuba_scene
    base_scene = load_scene(scene)
    if base_scene.spec["camera"] is None:
        raise IblkitError("camera: missing — the composite solves it from camera_points/camera_vanishing, "
                          "but rendering needs it", path=base_scene.source,
                          hint="add the camera (position, look_at, vfov_deg, width, height), e.g. the solved one "
                               "from the composite's composite.json")
    sc = _with_overrides(base_scene, spp, seed, time_budget, max_depth, crop)
    aovs = tuple(aovs or ())
    if component not in COMPONENTS:
        raise IblkitError(f"unknown render component {component!r}", hint="use None or 'delta_emission'")
    for a in aovs:
        if a not in KNOWN_AOVS:
            from iblkit.validate import did_you_mean
            raise IblkitError(f"unknown AOV {a!r}", hint=did_you_mean(a, KNOWN_AOVS, listing="known"))
    r = sc.spec["render"]
    budget = r["time_budget"]
    # spp: given, else 64; with a time budget it is a cap (default: run until the budget is spent)
    schedule = render_pass_schedule(sc)
    first = 0
    if passes is not None:
        first, last = _pass_range(passes, len(schedule), budget, sc)
        schedule = schedule[first:last]
    mi = mitsuba()
    mscene, integ, names = build_mitsuba_scene(sc, aovs, delta_emission_only=component == "delta_emission")
    base_scene._env_cache = sc._env_cache          # a Scene reused across renders loads its probe once
    base_scene._env_mapping = sc._env_mapping
    acc, taken, k, seconds = _render_passes(mi, mscene, integ, schedule, r["seed"], budget, bar_total=(
        None if (budget is not None and r["spp"] is None) else sum(schedule)), first=first, on_pass=on_pass)
    image, res_aovs = _split_aovs((acc / taken).astype(np.float32), aovs, names)
    return RenderResult(image=image, aovs=res_aovs, object_names=list(names), spp=taken,
                        seed=r["seed"], passes=k, seconds=seconds, variant=mi.variant(),
                        inputs=sc.input_files())


def render_pass_schedule(scene, spp: int | None = None) -> list[int]:
    """The passes (spp of each, :func:`pass_schedule`) that :func:`render` takes for *scene* at *spp*
    (default: the scene's ``render.spp``, else 64; with a time budget, the most it may take)."""
    sc = load_scene(scene)
    r = sc.spec["render"]
    if spp is None:
        spp = r["spp"]
    total = spp if spp is not None else (MAX_BUDGET_SPP if r["time_budget"] is not None else DEFAULT_SPP)
    cam = sc.spec["camera"]
    npix = cam["crop"][2] * cam["crop"][3] if cam.get("crop") else cam["width"] * cam["height"]
    return pass_schedule(int(total), npix, r["pass_spp"])


def _pass_range(passes, n: int, budget, sc: Scene) -> tuple[int, int]:
    try:
        a, b = (int(v) for v in passes)
        if (a, b) != tuple(passes):
            raise ValueError
    except (TypeError, ValueError):
        raise IblkitError(f"passes must be (first, stop) integers, got {passes!r}") from None
    if not 0 <= a < b <= n:
        raise IblkitError(f"passes {passes!r}: the render has {n} pass(es), so 0 ≤ first < stop ≤ {n}",
                          path=sc.source, hint="see render_pass_schedule(scene, spp)")
    if budget is not None:
        raise IblkitError("passes and a time budget exclude each other (a budget run's passes depend on "
                          "its speed)", path=sc.source, hint="give spp instead of render.time_budget")
    return a, b


def _render_passes(mi, mscene, integ, schedule, seed, budget, bar_total, first: int = 0, on_pass=None):
    """Render the passes of *schedule* (each with its own seed; the first is pass *first* of the
    whole render) and sum them; with a time budget,
    stop when the next pass would not fit (a last, smaller power-of-four pass uses what is left, so
    a budget run that took N samples is the fixed run of N samples). Returns (Σ n·image, N, passes, s)."""
    from iblkit import progress
    acc = None
    taken = 0
    k = 0
    t0 = time.perf_counter()
    with progress.bar(total=bar_total, desc="render", unit="spp") as bar:
        rate, last = None, False
        for n in schedule:
            if budget is not None and rate is not None:
                left = budget - (time.perf_counter() - t0)
                if n / rate > left:
                    fit = int(0.9 * left * rate)
                    if fit < 1:
                        break
                    n, last = 1 << (2 * ((min(fit, n).bit_length() - 1) // 2)), True
            tp = time.perf_counter()
            img = mi.render(mscene, integrator=integ, spp=n, seed=_pass_seed(seed, first + k))
            arr = np.array(img, dtype=np.float64)
            acc = arr * n if acc is None else acc + arr * n
            taken += n
            k += 1
            bar.update(n)
            rate = n / max(time.perf_counter() - tp, 1e-9)
            if on_pass is not None:
                on_pass((acc[..., :3] / taken).astype(np.float32), taken, k)
            if last:
                break
    return acc, taken, k, time.perf_counter() - t0


def _split_aovs(out: np.ndarray, aovs: tuple, names: list) -> tuple[np.ndarray, dict]:
    """The film's channels → (RGB image, {aov name: array}) in the integrator's channel order."""
    image = np.ascontiguousarray(out[..., :3])
    res_aovs = {}
    c = 3
    if "albedo" in aovs:
        res_aovs["albedo"] = out[..., c:c + 3]
        c += 3
    if "normal" in aovs:
        nrm = out[..., c:c + 3]
        ln = np.linalg.norm(nrm, axis=-1, keepdims=True)
        res_aovs["normal"] = np.where(ln > 0, nrm / np.maximum(ln, 1e-12), 0).astype(np.float32)
        c += 3
    for g in ("denoise_albedo", "denoise_normal"):      # the denoiser's guides (render.denoise)
        if g in aovs:
            res_aovs[g] = np.ascontiguousarray(out[..., c:c + 3])
            c += 3
    for g in ("denoise_weight", "denoise_specular"):
        if g in aovs:
            res_aovs[g] = np.ascontiguousarray(out[..., c])
            c += 1
    if "depth" in aovs:
        res_aovs["depth"] = out[..., c]
        c += 1
    if "mask" in aovs:
        m = out[..., c:c + len(names)]
        res_aovs["mask"] = np.ascontiguousarray(m)
        for i, nm in enumerate(names):
            res_aovs[f"mask.{nm}"] = np.ascontiguousarray(m[..., i])
        # the object covering most of each pixel, as an index into object_names (−1: none)
        idx = np.argmax(m, axis=-1).astype(np.int32) if len(names) else np.zeros(m.shape[:2], np.int32)
        res_aovs["index"] = np.where(m.max(axis=-1, initial=0.0) > 0, idx, -1).astype(np.int32)
        c += len(names)
    if "denoise_emission" in aovs:      # accumulated along the path (render.denoise's split)
        res_aovs["denoise_emission"] = np.ascontiguousarray(out[..., c:c + 3])
        res_aovs["denoise_sun"] = np.ascontiguousarray(out[..., c + 3:c + 6])
        c += 6
    return image, res_aovs


#: Dr.Jit's LLVM backend splits a launch into blocks of 2^14 lanes run by different threads.
#: Mitsuba takes a pixel's samples as consecutive lanes and adds them to the film atomically,
#: so a pixel whose samples straddle two blocks sums them in a thread-dependent order (float
#: results then differ in the last bits). A pass of 2^j ≤ 2^14 samples per pixel keeps every
#: pixel inside one block: identical seeds give bit-identical images.
MAX_PASS_SPP = 1 << 14


def pass_schedule(total: int, npix: int, pass_spp: int = 16) -> list[int]:
    """Samples per pixel of each pass of a *total*-spp render of *npix* pixels.

    Full passes of P (a power of four: about 4M samples per pass, at least ``pass_spp``
    rounded down to a power of four, at most :data:`MAX_PASS_SPP`), then the remainder in
    base 4 (each digit d gives d passes of that power of four). Powers of two keep runs
    deterministic (see :data:`MAX_PASS_SPP`); powers of *four* are perfect squares, which the
    stratified ``multijitter`` sampler takes exactly (a √n × √n grid per pixel and per
    dimension) instead of rounding up. The schedule depends on (total, npix) only, so a
    time-budget run that stopped after N samples repeats as the fixed run of N samples.
    """
    target = max(int(pass_spp), (1 << 22) // max(int(npix), 1))
    # up to twice the target, so that rounding to a power of four never halves the pass
    P = 1
    while P * 4 <= min(2 * target, MAX_PASS_SPP, int(total)):
        P *= 4
    full, rest = divmod(int(total), P)
    tail = []
    q = P // 4
    while q >= 1:
        k, rest = divmod(rest, q)
        tail += [q] * k
        q //= 4
    return [P] * full + tail


def _pass_seed(seed: int, k: int) -> int:
    """Mitsuba's 32-bit sampler seed of pass k (a fixed mix: distinct passes, distinct seeds)."""
    return (int(seed) * 2654435761 + k * 97 + 1) % (1 << 32)


def write_render(result: RenderResult, path, *, preview=None, aovs: bool = True,
                 metadata: dict | None = None) -> list[str]:
    """Write the radiance (float32 EXR, RGB) and, next to it, one EXR per AOV
    (``<stem>.<aov>.exr``); optionally a tone-mapped PNG preview. Returns the paths written.
    """
    from iblkit.io import write_image, write_preview
    path = Path(path)
    targets = [path] + ([Path(preview)] if preview is not None else [])
    if aovs:
        targets += [path.with_name(f"{path.stem}.{n}{path.suffix}") for n in result.aovs if n != "mask"]
    clash = sorted({str(t.resolve()) for t in targets} & set(result.inputs))
    if clash:
        raise IblkitError(f"refusing to overwrite an input of the scene: {clash[0]}", path=clash[0],
                          hint="write the render somewhere else")
    meta = {"iblkit:spp": str(result.spp), "iblkit:seed": str(result.seed),
            "iblkit:objects": ",".join(result.object_names)}
    meta.update(metadata or {})
    written = []
    write_image(path, result.image, metadata=meta)
    written.append(str(path))
    if aovs:
        for name, arr in result.aovs.items():
            if name == "mask":
                continue
            p = path.with_name(f"{path.stem}.{name}{path.suffix}")
            a = (arr if arr.ndim == 3 else arr[..., None]).astype(np.float32)
            write_image(p, np.ascontiguousarray(a, np.float32))
            written.append(str(p))
    if preview is not None:
        write_preview(preview, result.image)
        written.append(str(preview))
    return written
