"""``iblkit batch jobs.toml``: run iblkit commands and render sequences on Dask distributed."""
from __future__ import annotations

from pathlib import Path

from iblkit.cli import _args, add_output_flags, report


def register(sub) -> None:
    p = sub.add_parser("batch", help="run a batch of jobs (commands, render sequences) on Dask",
                       description="Run the jobs of a TOML file (iblkit commands with their arguments; render "
                                   "sequences: a turntable or camera path over N frames, optionally split into "
                                   "spp chunks) on a local Dask cluster (CPU workers, or one per GPU) or an "
                                   "existing scheduler. Jobs whose outputs are newer than their inputs are "
                                   "skipped; failures are retried.",
                       epilog="Slurm/PBS: start workers with dask-jobqueue (SLURMCluster(cores=1, processes=1, "
                              "job_cpu=N): one task at a time on a whole node) and pass --scheduler "
                              "tcp://HOST:PORT. Format: see iblkit.batch.jobs and docs/cli.md (Batches).")
    p.add_argument("jobs", type=Path, help="the jobs file (TOML)")
    p.add_argument("--scheduler", help="tcp://HOST:PORT of a running Dask scheduler (default: a local cluster)")
    p.add_argument("--workers", type=_args.integer(1, 1024), default=None,
                   help="local CPU process workers (default 1: one per machine, renders use every core)")
    p.add_argument("--gpus", default=None, metavar="auto|none|0,1",
                   help="local GPU workers, one per CUDA device, each pinned to it (CUDA_VISIBLE_DEVICES) and on "
                        "Mitsuba's cuda variant: 'auto' (default, or the jobs file's gpus) uses every device "
                        "found, 'none' CPU workers, '0,1' those devices")
    p.add_argument("--threads", type=_args.integer(1, 4096), default=None,
                   help="Dr.Jit threads per render (default: all cores)")
    p.add_argument("--retries", type=_args.integer(0, 100), default=None,
                   help="retries per failed task (default: the file's, or 2)")
    add_output_flags(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from iblkit.batch import load_jobs, run_batch
    from iblkit.errors import IblkitError
    from iblkit.progress import bar
    from iblkit.batch.cluster import parse_gpus
    if (args.workers is not None and args.workers < 1) or (args.threads is not None and args.threads < 1):
        raise IblkitError("--workers and --threads must be ≥ 1")
    try:
        parse_gpus(args.gpus)
    except IblkitError as e:
        raise IblkitError(e.message, path="--gpus", hint=e.hint) from None
    tasks, _ = load_jobs(args.jobs)  # bad files fail here, before a cluster starts
    with bar(total=None, desc="batch", unit="task") as b:
        state = {"n": 0}

        def tick(done, total):
            if b.__class__.__name__ != "_NullBar" and getattr(b, "total", None) != total:
                b.total = total
                b.refresh()
            b.update(done - state["n"])
            state["n"] = done

        res = run_batch(args.jobs, scheduler=args.scheduler, workers=args.workers, gpus=args.gpus,
                        threads=args.threads, retries=args.retries, on_progress=tick)
    c = res.counts()
    line = (f"batch: {len(tasks)} tasks — {c.get('done', 0)} done, {c.get('skipped', 0)} skipped (up to date), "
            f"{c.get('failed', 0)} failed in {res.seconds:.1f} s")
    for k in res.failed:
        line += f"\n  {k}: {res.tasks[k]['error']}"
    report(args, res.summary(), line)
    return 3 if res.failed else 0
