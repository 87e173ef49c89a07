"""jobs.toml: a batch of iblkit commands and render sequences, parsed into tasks.

::

    retries = 2                       # per task (default 2); a worker lost mid-task is rescheduled too
    gpus = "auto"                     # local cluster: "auto" (one worker per CUDA device found), "none", [0, 1]

    [[jobs]]                          # any iblkit command with its arguments
    name = "sun"
    command = "sun shoot --out sun"   # a string (shell words) or a list
    inputs = ["shoot"]                # files or folders it reads (newest file counts)
    outputs = ["sun/sun.json"]        # what it writes: all newer than every input → skipped

    [[jobs]]                          # a render sequence
    name = "turntable"
    render = "scene.json"             # a scene file (docs/scene-format.md)
    frames = 4
    turntable = { center = [0, 0.3, 0], degrees = 360 }   # orbit the camera about +Y through center
    # camera_path = [{ position = [..], look_at = [..] }, …]  keyframes, interpolated over the frames
    out = "frames/frame_{frame:04d}.exr"
    spp = 16
    seed = 0
    chunks = 1                        # split each frame into this many chunks of its pass schedule

A render of S spp is a schedule of passes (:func:`iblkit.render.render_pass_schedule`: at least 2M
samples and ``render.pass_spp`` each, every pass with its own seed). A chunk is a range of those passes, rendered with
the frame's own seed; the merge is their spp-weighted mean, which is the unsplit render to float
rounding (bench/batch.py: RMSE ratio 1.00). So ``chunks`` is at most the number of passes: a
1920×1080 frame at 1024 spp has 64 passes of 16, a 96×54 preview at 64 spp only one. Split for
wall-clock time across machines; the noise is that of the one render.

Relative paths are relative to the jobs file's folder.
"""
from __future__ import annotations

import math
import shlex
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from iblkit.errors import IblkitError

JOB_KEYS = {"name", "command", "inputs", "outputs", "render", "frames", "turntable", "camera_path", "out", "spp",
            "seed", "chunks", "retries", "camera"}


@dataclass
class Task:
    """One unit of work on a worker.

    kind : "command" (argv of ``iblkit``), "render" (one spp chunk or a whole frame) or "merge"
        (the mean of chunk files into *outputs[0]*).
    """

    key: str
    kind: str
    job: str
    inputs: list[Path]
    outputs: list[Path]
    args: dict = field(default_factory=dict)
    depends: list[str] = field(default_factory=list)
    retries: int = 2


def split_passes(schedule: list[int], chunks: int) -> list[tuple[int, int]]:
    """*chunks* contiguous ranges [a, b) of a pass *schedule* with near-equal spp (each ≥ one pass).

    The ranges tile 0 … len(schedule); the merge weights each chunk by its spp.
    """
    n = len(schedule)
    if chunks < 1 or chunks > n:
        raise IblkitError(f"chunks must be in 1…{n} (the passes of the render), got {chunks}")
    cum = np.concatenate([[0], np.cumsum(schedule)])
    cuts = [0]
    for i in range(1, chunks):
        j = int(np.argmin(np.abs(cum - cum[-1] * i / chunks)))
        cuts.append(min(max(j, cuts[-1] + 1), n - (chunks - i)))
    cuts.append(n)
    return [(cuts[i], cuts[i + 1]) for i in range(chunks)]


def _look(position, look_at, up=(0.0, 1.0, 0.0)) -> dict:
    return {"position": [float(v) for v in position], "look_at": [float(v) for v in look_at],
            "up": [float(v) for v in up]}


def turntable_cameras(camera: dict, frames: int, center, degrees: float = 360.0) -> list[dict]:
    """The scene camera orbited about the vertical (+Y) axis through *center*, *frames* evenly spaced steps.

    Frame k turns the camera by degrees·k/frames (right-handed about +Y), keeping its height and
    looking at *center*; a full turn does not repeat frame 0.
    """
    c = np.asarray(center, np.float64)
    p = np.asarray(camera["position"], np.float64) - c
    out = []
    for k in range(frames):
        a = math.radians(degrees * k / frames)
        R = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
        out.append(_look(c + R @ p, c, camera.get("up", [0, 1, 0])))
    return out


def path_cameras(keys: list[dict], frames: int) -> list[dict]:
    """Keyframes {position, look_at[, up]} linearly interpolated over *frames* (first and last hit exactly)."""
    if len(keys) < 1:
        raise IblkitError("camera_path needs at least one keyframe")
    P = np.array([k["position"] for k in keys], np.float64)
    T = np.array([k["look_at"] for k in keys], np.float64)
    s = np.linspace(0, len(keys) - 1, frames) if frames > 1 else np.zeros(1)
    out = []
    for x in s:
        i = min(int(x), len(keys) - 2) if len(keys) > 1 else 0
        f = x - i
        j = min(i + 1, len(keys) - 1)
        out.append(_look((1 - f) * P[i] + f * P[j], (1 - f) * T[i] + f * T[j], keys[i].get("up", [0, 1, 0])))
    return out


def _paths(v, base: Path, where: str, jobs_file) -> list[Path]:
    if v is None:
        return []
    if isinstance(v, str):
        v = [v]
    if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
        raise IblkitError(f"{where} must be a path or a list of paths", path=jobs_file)
    return [(base / x).resolve() for x in v]


def load_jobs(path) -> tuple[list[Task], dict]:
    """Parse a jobs file into tasks (in submission order) and the batch options."""
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise IblkitError("jobs file not found", path=path) from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise IblkitError(f"not a readable TOML jobs file: {e}", path=path) from None
    base = path.parent.resolve()
    jobs = doc.get("jobs")
    if not isinstance(jobs, list) or not jobs:
        raise IblkitError("no [[jobs]] in the jobs file", path=path, hint="see iblkit batch --help")
    unknown = set(doc) - {"jobs", "retries", "gpus"}
    if unknown:
        raise IblkitError(f"unknown top-level key(s): {', '.join(sorted(unknown))}", path=path)
    retries = int(doc.get("retries", 2))
    tasks: list[Task] = []
    names = set()
    for i, j in enumerate(jobs):
        where = f"jobs[{i}]"
        if not isinstance(j, dict):
            raise IblkitError(f"{where} must be a table", path=path)
        bad = set(j) - JOB_KEYS
        if bad:
            raise IblkitError(f"{where}: unknown key(s) {', '.join(sorted(bad))}", path=path)
        name = str(j.get("name", f"job{i}"))
        if name in names:
            raise IblkitError(f"{where}: duplicate job name '{name}'", path=path)
        names.add(name)
        r = int(j.get("retries", retries))
        if ("command" in j) == ("render" in j):
            raise IblkitError(f"{where} ({name}): give exactly one of 'command' or 'render'", path=path)
        if "command" in j:
            argv = shlex.split(j["command"]) if isinstance(j["command"], str) else [str(a) for a in j["command"]]
            outs = _paths(j.get("outputs"), base, f"{where}.outputs", path)
            if not outs:
                raise IblkitError(f"{where} ({name}): a command job must name its outputs (for resuming)", path=path)
            tasks.append(Task(name, "command", name, _paths(j.get("inputs"), base, f"{where}.inputs", path), outs,
                              {"argv": argv, "cwd": str(base)}, retries=r))
        else:
            tasks += _render_tasks(j, name, base, path, where, r)
    gpus = doc.get("gpus", "auto")
    try:
        from iblkit.batch.cluster import parse_gpus
        parse_gpus(gpus)
    except IblkitError as e:
        raise IblkitError(e.message, path=path, hint=e.hint) from None
    return tasks, {"retries": retries, "base": base, "gpus": gpus}


def _chunk_ranges(scene, spp: int, chunks: int, name: str, where: str, jobs_file: Path):
    """The pass ranges of each chunk and their spp (one chunk: the whole render)."""
    from iblkit.render import load_scene, render_pass_schedule
    if chunks == 1:
        return [None], [spp]
    if chunks < 1:
        raise IblkitError(f"{where} ({name}): chunks must be ≥ 1, got {chunks}", path=jobs_file)
    if scene.spec["render"]["time_budget"] is not None:
        raise IblkitError(f"{where} ({name}): a scene with render.time_budget cannot be split into chunks "
                          "(its passes depend on its speed)", path=jobs_file, hint="give spp, or chunks = 1")
    try:
        schedule = render_pass_schedule(load_scene(scene), spp)
    except IblkitError as e:
        raise IblkitError(f"{where} ({name}): {e.message}", path=jobs_file, hint=e.hint) from None
    if chunks > len(schedule):
        cam = scene.spec["camera"]
        shown = f"{schedule[:6]}{'…' if len(schedule) > 6 else ''}"
        raise IblkitError(f"{where} ({name}): chunks = {chunks}, but a {spp}-spp render of {cam['width']}×"
                          f"{cam['height']} px is {len(schedule)} pass(es) {shown} (passes hold at least 2M "
                          "samples); a chunk is a range of passes", path=jobs_file,
                          hint=f"chunks ≤ {len(schedule)}, or more spp: chunks pay off for renders of many passes")
    ranges = split_passes(schedule, chunks)
    return ranges, [sum(schedule[a:b]) for a, b in ranges]


def _render_tasks(j: dict, name: str, base: Path, jobs_file: Path, where: str, retries: int) -> list[Task]:
    from iblkit.render import load_scene
    scene_path = (base / str(j["render"])).resolve()
    scene = load_scene(scene_path)
    inputs = [Path(p) for p in scene.input_files()]
    frames = int(j.get("frames", 1))
    if frames < 1:
        raise IblkitError(f"{where} ({name}): frames must be ≥ 1", path=jobs_file)
    cam = scene.spec["camera"]
    if "turntable" in j:
        t = j["turntable"]
        cams = turntable_cameras(cam, frames, t.get("center", [0, 0, 0]), float(t.get("degrees", 360.0)))
    elif "camera_path" in j:
        cams = path_cameras(j["camera_path"], frames)
    else:
        cams = [None] * frames
    out_t = str(j.get("out", f"{name}_{{frame:04d}}.exr" if frames > 1 else f"{name}.exr"))
    if frames > 1 and "{frame" not in out_t:
        raise IblkitError(f"{where} ({name}): out must contain {{frame}} (e.g. frame_{{frame:04d}}.exr) "
                          "for more than one frame", path=jobs_file)
    spp = int(j.get("spp", scene.spec["render"].get("spp") or 64))
    seed = int(j.get("seed", scene.spec["render"].get("seed") or 0))
    chunks = int(j.get("chunks", 1))
    ranges, parts = _chunk_ranges(scene, spp, chunks, name, where, jobs_file)
    tasks = []
    for k, c in enumerate(cams):
        out = (base / out_t.format(frame=k)).resolve()
        fkey = f"{name}[{k}]" if frames > 1 else name
        common = {"scene": str(scene_path), "camera": c}
        if chunks == 1:
            tasks.append(Task(fkey, "render", name, inputs, [out], dict(common, spp=spp, seed=seed), retries=retries))
            continue
        keys = []
        for i, (a, b) in enumerate(ranges):
            cp = out.with_name(f"{out.stem}.chunk{i:03d}{out.suffix}")
            keys.append(f"{fkey}.chunk{i}")
            tasks.append(Task(keys[-1], "render", name, inputs, [cp],
                              dict(common, spp=spp, seed=seed, passes=[a, b]), retries=retries))
        chunk_files = [t.outputs[0] for t in tasks[-chunks:]]
        tasks.append(Task(fkey, "merge", name, inputs, [out], {"chunks": [str(p) for p in chunk_files],
                                                               "spp": parts}, depends=keys, retries=retries))
    return tasks
