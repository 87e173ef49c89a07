"""The local Dask cluster of a batch: CPU workers, or one worker per CUDA device pinned to it.

A GPU worker is a Dask worker process whose environment holds ``CUDA_VISIBLE_DEVICES=<its
device>`` (so CUDA shows it that one device, as device 0) and ``IBLKIT_VARIANT=cuda_ad_rgb`` (so
Mitsuba takes its CUDA variant, and a worker whose device does not work fails its tasks instead of
falling back to the CPU: :func:`iblkit.batch.tasks.check_variant`). It runs one task at a time and
advertises the Dask resource ``GPU=1``. CPU workers get ``IBLKIT_NO_CUDA=1``: several of them on
a GPU machine would otherwise all pick the same device.
"""
from __future__ import annotations

import os
import subprocess

from iblkit.errors import IblkitError

CUDA_VARIANT = "cuda_ad_rgb"


def _nvidia_smi() -> list[str]:
    """Indices of the machine's NVIDIA GPUs from ``nvidia-smi`` ([] where it is missing or fails)."""
    try:
        p = subprocess.run(["nvidia-smi", "--query-gpu=index", "--format=csv,noheader"],
                           capture_output=True, text=True, timeout=20)
    except (OSError, subprocess.SubprocessError):
        return []
    if p.returncode != 0:
        return []
    return [s.strip() for s in p.stdout.splitlines() if s.strip().isdigit()]


def cuda_devices(environ=None, list_gpus=_nvidia_smi) -> list[str]:
    """The CUDA devices this process may use, as ``CUDA_VISIBLE_DEVICES`` entries (indices or UUIDs).

    ``IBLKIT_NO_CUDA=1``: none. ``CUDA_VISIBLE_DEVICES`` set: its entries up to the first invalid
    one (CUDA's own rule; empty or ``-1`` hides every device). Otherwise every GPU ``nvidia-smi``
    lists; none where there is no driver.
    """
    env = os.environ if environ is None else environ
    if env.get("IBLKIT_NO_CUDA") == "1":
        return []
    if "CUDA_VISIBLE_DEVICES" in env:
        out = []
        for s in env["CUDA_VISIBLE_DEVICES"].split(","):
            s = s.strip()
            if not s or s.startswith("-"):
                break
            out.append(s)
        return out
    return list_gpus()


def parse_gpus(spec) -> list[str] | None:
    """``--gpus`` / the jobs file's ``gpus``: "auto" (None: detect), "none" ([]), "0,1" or [0, 1]."""
    if spec is None or (isinstance(spec, str) and spec.strip().lower() == "auto"):
        return None
    if isinstance(spec, str):
        if spec.strip().lower() in ("none", ""):
            return []
        items = [s.strip() for s in spec.split(",")]
    elif isinstance(spec, (list, tuple)):
        items = [str(s).strip() for s in spec]
    else:
        raise IblkitError(f"gpus must be \"auto\", \"none\" or a list of devices, got {spec!r}",
                          hint="e.g. --gpus 0,1")
    if not items or any(not s or s.startswith("-") or "," in s for s in items) or len(set(items)) != len(items):
        raise IblkitError(f"gpus: {spec!r} is not a list of distinct device indices or UUIDs",
                          hint="e.g. --gpus 0,1 (the indices nvidia-smi shows)")
    return items


def local_workers(workers: int | None = None, gpus=None, environ=None, list_gpus=_nvidia_smi) -> list[dict]:
    """The workers of a local batch cluster: [{"name", "env", "resources"}], one task at a time each.

    gpus : as :func:`parse_gpus`. "auto" (default) uses every device :func:`cuda_devices` finds,
        one worker each; with none found, or "none", *workers* CPU workers (default 1: one per
        machine, each render using all its cores).
    workers : with GPU workers, must be left out or equal their number.
    """
    devices = parse_gpus(gpus)
    explicit = devices is not None
    if devices is None:
        devices = cuda_devices(environ, list_gpus)
    if not devices:
        return [{"name": f"cpu-{i}", "env": {"IBLKIT_NO_CUDA": "1"}, "resources": {}}
                for i in range(workers or 1)]
    if workers is not None and workers != len(devices):
        raise IblkitError(f"--workers {workers} with {len(devices)} CUDA device(s) "
                          f"({'given' if explicit else 'found'}: {','.join(devices)}): a GPU batch runs one "
                          "worker per device", hint="leave out --workers, or pass --gpus none for CPU workers")
    return [{"name": f"gpu-{d}", "env": {"CUDA_VISIBLE_DEVICES": d, "IBLKIT_VARIANT": CUDA_VARIANT},
             "resources": {"GPU": 1}} for d in devices]


def start_local_cluster(workers: list[dict], silence_logs: int = 40):
    """A Dask ``SpecCluster`` of process workers (nannies) from :func:`local_workers`."""
    from distributed import Nanny, Scheduler, SpecCluster
    spec = {w["name"]: {"cls": Nanny, "options": {"nthreads": 1, "env": dict(w["env"]),
                                                  "resources": dict(w["resources"]) or None}}
            for w in workers}
    return SpecCluster(workers=spec, scheduler={"cls": Scheduler, "options": {"dashboard_address": ":0"}},
                       silence_logs=silence_logs)
