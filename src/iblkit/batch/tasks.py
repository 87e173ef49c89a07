"""What a worker runs: one task of a batch. Every output is written atomically (temp + rename)."""
from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

_CAMERA_KEYS = ("width", "height", "pixel_filter", "projection", "vfov_deg", "ortho_height")


def _worker_name() -> str:
    try:
        from distributed import get_worker
        return get_worker().address
    except (ImportError, ValueError):
        return f"pid {os.getpid()}"


@contextlib.contextmanager
def _threads(threads: int | None):
    """Dr.Jit's thread count for one render, restored afterwards: a process that renders a task
    in-process (tests, a local run) keeps its own pool (Mitsuba's parallel scene loading
    deadlocks in a one-thread pool)."""
    import drjit as dr
    before = dr.thread_count()
    if threads and before != threads:
        dr.set_thread_count(int(threads))
    try:
        yield
    finally:
        if dr.thread_count() != before:
            dr.set_thread_count(before)


def _scene_for(scene_path: str, camera: dict | None):
    """The scene file, with the frame's camera (position, look_at, up) when a sequence gives one."""
    from iblkit.render import load_scene
    if camera is None:
        return load_scene(scene_path)
    p = Path(scene_path)
    text = p.read_text(encoding="utf-8")
    raw = tomllib.loads(text) if p.suffix.lower() == ".toml" else json.loads(text)
    spec_cam = load_scene(scene_path).spec["camera"]
    raw["camera"] = {k: spec_cam[k] for k in _CAMERA_KEYS if spec_cam.get(k) is not None} | camera
    raw["_base_dir"] = str(p.parent)
    return load_scene(raw)


def check_variant(actual: str, wanted: str | None) -> None:
    """Refuse to render on another Mitsuba variant than the worker was started for (``IBLKIT_VARIANT``,
    e.g. a GPU worker's ``cuda_ad_rgb``): Mitsuba would fall back to its slow scalar CPU variant."""
    if wanted and actual != wanted:
        dev = os.environ.get("CUDA_VISIBLE_DEVICES")
        raise RuntimeError(f"this worker was started for Mitsuba's {wanted} variant"
                           f"{f' (CUDA_VISIBLE_DEVICES={dev})' if dev is not None else ''}, but {actual} is "
                           "what works here: its device or backend is unusable")


def run_render(args: dict, out: str, threads: int | None = None) -> dict:
    """Render one frame or chunk to *out* (EXR, radiance only).

    ``args``: scene, camera, spp, seed and, for a chunk, passes = [a, b): the passes a … b−1 of
    the spp-sample render (:func:`iblkit.render.render`).
    """
    from iblkit.render import render
    from iblkit.io import write_image
    from iblkit._mitsuba import variant
    t0 = time.perf_counter()
    check_variant(variant(), os.environ.get("IBLKIT_VARIANT"))
    scene = _scene_for(args["scene"], args.get("camera"))
    with _threads(threads):
        passes = args.get("passes")
        res = render(scene, spp=int(args["spp"]), seed=int(args["seed"]), aovs=(),
                     passes=None if passes is None else tuple(passes))
    meta = {"iblkit:spp": str(res.spp), "iblkit:seed": str(res.seed)}
    if passes is not None:
        meta["iblkit:passes"] = f"{passes[0]}-{passes[1]} of the {args['spp']}-spp render"
    write_image(out, res.image, metadata=meta)
    return {"worker": _worker_name(), "seconds": time.perf_counter() - t0, "spp": res.spp}


def merge_chunks(chunks: list[str], spp: list[int]) -> np.ndarray:
    """The spp-weighted mean of chunk renders, Σ nᵢ·imageᵢ / Σ nᵢ (float64), as float32 (H, W, C).

    Chunks that are pass ranges of one render (``render(..., passes=(a, b))``) merge into that
    render: it is the same sum over the same passes, to float rounding."""
    from iblkit.io import read_image
    acc = None
    for path, n in zip(chunks, spp):
        img = read_image(path).astype(np.float64)
        acc = img * n if acc is None else acc + img * n
    return (acc / float(sum(spp))).astype(np.float32)


def run_merge(args: dict, out: str, threads: int | None = None) -> dict:
    from iblkit.io import write_image
    t0 = time.perf_counter()
    if Path(out).is_file() and not all(Path(c).is_file() for c in args["chunks"]):
        # a merge killed after writing its output, while removing the chunks: it is done
        for c in args["chunks"]:
            Path(c).unlink(missing_ok=True)
        return {"worker": _worker_name(), "seconds": time.perf_counter() - t0}
    img = merge_chunks(args["chunks"], args["spp"])
    write_image(out, img, metadata={"iblkit:spp": str(sum(args["spp"])), "iblkit:chunks": str(len(args["spp"]))})
    for c in args["chunks"]:  # the chunks were intermediates: the merged render replaces them
        Path(c).unlink(missing_ok=True)
    return {"worker": _worker_name(), "seconds": time.perf_counter() - t0}


def run_command(args: dict, out: str | None = None, threads: int | None = None) -> dict:
    """``iblkit ARGV`` in a child process (its own memory, killable) in the jobs file's folder."""
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "iblkit.cli", *args["argv"]], cwd=args["cwd"],
                       capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"iblkit {' '.join(args['argv'])} exited {p.returncode}: "
                           f"{(p.stderr or p.stdout).strip()[-2000:]}")
    return {"worker": _worker_name(), "seconds": time.perf_counter() - t0, "stdout": p.stdout[-2000:]}


RUNNERS = {"render": run_render, "merge": run_merge, "command": run_command}


def run_task(kind: str, args: dict, out: str | None, threads: int | None, *_deps) -> dict:
    """Entry point a worker runs (``_deps``: results of the tasks this one waits for)."""
    return RUNNERS[kind](args, out, threads)
