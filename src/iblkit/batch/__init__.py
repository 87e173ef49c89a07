"""Batches on Dask distributed: iblkit commands and render sequences (turntables, camera paths).

:func:`run_batch` reads a jobs file (:mod:`iblkit.batch.jobs`), skips what is
up to date, and runs the rest on a ``LocalCluster`` or an existing scheduler,
with retries; one large render can be split into spp chunks with distinct
seeds and merged by their sample-weighted mean (:func:`merge_chunks`).
"""
from iblkit.batch.jobs import Task, chunk_seed, load_jobs, path_cameras, split_spp, turntable_cameras
from iblkit.batch.run import BatchResult, newest_mtime, run_batch, up_to_date
from iblkit.batch.tasks import merge_chunks

__all__ = ["BatchResult", "Task", "chunk_seed", "load_jobs", "merge_chunks", "newest_mtime", "path_cameras",
           "run_batch", "split_spp", "turntable_cameras", "up_to_date"]
