"""Run a batch on Dask distributed: a LocalCluster by default, or an existing scheduler.

One worker per machine, one task at a time, with all the machine's threads
(Mitsuba parallelises inside a render); on a machine with CUDA devices, one
worker per device, pinned to it (:mod:`iblkit.batch.cluster`). For Slurm/PBS
clusters start the workers with dask-jobqueue (``SLURMCluster(cores=1,
processes=1, job_cpu=N)``: one task at a time on a whole node;
``cluster.scale(N)``) and pass its ``scheduler_address`` as ``--scheduler``
(docs/cli.md).

Resuming: a task whose outputs all exist and are newer than every input is
skipped (a render chunk's merged output counts for its chunks). Every
output is written atomically, so a killed task leaves no half file; a task
that raises is retried ``retries`` times, and one whose worker dies is
rescheduled on another worker by the scheduler.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path

from iblkit.batch.jobs import Task, load_jobs
from iblkit.errors import IblkitError


def newest_mtime(paths) -> float:
    """The newest modification time among *paths* (folders: every file inside); missing paths count as 0."""
    t = 0.0
    for p in paths:
        p = Path(p)
        if p.is_dir():
            for q in p.rglob("*"):
                if q.is_file():
                    t = max(t, q.stat().st_mtime)
        elif p.is_file():
            t = max(t, p.stat().st_mtime)
    return t


def up_to_date(task: Task) -> bool:
    """All outputs exist and the oldest is at least as new as the newest input."""
    if not task.outputs or not all(p.is_file() for p in task.outputs):
        return False
    return min(p.stat().st_mtime for p in task.outputs) >= newest_mtime(task.inputs)


@dataclass
class BatchResult:
    """Per task: status ("done", "skipped", "failed"), worker, seconds, error."""

    tasks: dict = field(default_factory=dict)
    seconds: float = 0.0
    scheduler: str = ""
    workers: list = field(default_factory=list)     # a local cluster's workers: name, env, resources

    @property
    def failed(self) -> list[str]:
        return [k for k, v in self.tasks.items() if v["status"] == "failed"]

    def counts(self) -> dict:
        out: dict = {}
        for v in self.tasks.values():
            out[v["status"]] = out.get(v["status"], 0) + 1
        return out

    def summary(self) -> dict:
        return {"scheduler": self.scheduler, "workers": self.workers, "seconds": round(self.seconds, 3),
                "counts": self.counts(), "tasks": self.tasks}


def _plan(tasks: list[Task]) -> tuple[list[Task], dict]:
    """The tasks to run, and the skipped ones' records (a merge that is up to date skips its chunks)."""
    skipped = {}
    merged_done = {d for t in tasks if t.kind == "merge" and up_to_date(t) for d in t.depends}
    todo = []
    for t in tasks:
        if t.key in merged_done or up_to_date(t):
            skipped[t.key] = {"status": "skipped", "job": t.job, "outputs": [str(p) for p in t.outputs]}
        else:
            todo.append(t)
    return todo, skipped


def _clean_temporaries(tasks: list[Task], before: float) -> int:
    """Remove temp files a killed task left beside its outputs (atomic_output's ``.<stem>.*<suffix>``)."""
    n = 0
    for t in tasks:
        for p in t.outputs:
            if not p.parent.is_dir():
                continue
            for q in p.parent.glob(f".{p.stem}.*{p.suffix}"):
                try:
                    if q.stat().st_mtime <= before:
                        q.unlink()
                        n += 1
                except FileNotFoundError:
                    pass
    return n


def run_batch(jobs_file, *, scheduler: str | None = None, workers: int | None = None, gpus=None,
              threads: int | None = None, retries: int | None = None, client=None, on_progress=None) -> BatchResult:
    """Run every task of *jobs_file* that is not up to date; returns a :class:`BatchResult`.

    scheduler : ``tcp://HOST:PORT`` of a running Dask scheduler (default: a local cluster of
        process workers, one task each at a time: :func:`iblkit.batch.cluster.local_workers`).
    workers, gpus : the local cluster's CPU workers (default 1) or CUDA devices ("auto": every
        device found, one worker each; "none"; "0,1"); *gpus* defaults to the jobs file's ``gpus``.
    threads : Dr.Jit threads per render (default: all the worker machine's cores).
    client : an existing ``distributed.Client`` (tests, notebooks); overrides *scheduler*.
    on_progress : called with (done, total) after each task finishes.
    """
    from distributed import Client, as_completed

    from iblkit.batch.cluster import local_workers, parse_gpus, start_local_cluster
    t0 = time.time()
    tasks, opts = load_jobs(jobs_file)
    gpus = opts.get("gpus") if gpus is None else gpus
    if (scheduler or client is not None) and parse_gpus(gpus):
        raise IblkitError("gpus is for the local cluster: an existing cluster's workers pin their own devices",
                          path=scheduler, hint="start one worker per GPU with CUDA_VISIBLE_DEVICES set "
                                               "(docs/cli.md, GPU workers)")
    layout = local_workers(workers, gpus) if not (scheduler or client is not None) else None
    todo, records = _plan(tasks)
    result = BatchResult(tasks=dict(records))
    for t in tasks:
        for p in t.outputs:
            p.parent.mkdir(parents=True, exist_ok=True)
    own, own_client = None, False
    if not todo:
        result.seconds = time.time() - t0
        return result
    try:
        if client is None:
            if scheduler:
                try:
                    client = Client(scheduler, timeout="20s")
                    own_client = True
                except (OSError, TimeoutError) as e:
                    raise IblkitError(f"cannot reach the Dask scheduler: {e}", path=scheduler,
                                      hint="start one with `dask scheduler` (and `dask worker ADDRESS`)") from None
            else:
                own = start_local_cluster(layout)
                result.workers = layout
                client, own_client = Client(own), True
        result.scheduler = client.scheduler.address
        futures, by_key = {}, {}
        for t in todo:
            deps = [futures[d] for d in t.depends if d in futures]
            from iblkit.batch.tasks import run_task
            fut = client.submit(run_task, t.kind, t.args, str(t.outputs[0]) if t.outputs else None, threads, *deps,
                                key=f"iblkit-{t.key}-{os.getpid()}-{int(t0 * 1000)}", pure=False,
                                retries=t.retries if retries is None else retries)
            futures[t.key] = fut
            by_key[fut.key] = t
        done = 0
        if on_progress:
            on_progress(0, len(futures))
        for fut in as_completed(list(futures.values())):
            t = by_key[fut.key]
            rec = {"job": t.job, "outputs": [str(p) for p in t.outputs], "key": fut.key}
            try:
                info = fut.result()
                rec.update(status="done", worker=info.get("worker"), seconds=round(info.get("seconds", 0.0), 3))
            except Exception as e:  # noqa: BLE001 - every failure is reported per task, not raised
                rec.update(status="failed", error=f"{type(e).__name__}: {e}"[-2000:])
            result.tasks[t.key] = rec
            done += 1
            if on_progress:
                on_progress(done, len(futures))
    finally:
        if own_client:
            client.close()
        if own is not None:
            own.close()
    _clean_temporaries(tasks, t0)
    result.seconds = time.time() - t0
    return result
