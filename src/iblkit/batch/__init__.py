"""Batches on Dask distributed: iblkit commands and render sequences (turntables, camera paths).

:func:`run_batch` reads a jobs file (:mod:`iblkit.batch.jobs`), skips what is
up to date, and runs the rest on a ``LocalCluster`` or an existing scheduler,
with retries; one large render can be split into chunks, ranges of its pass
schedule (each pass with its own seed), whose spp-weighted mean
(:func:`merge_chunks`) is the unsplit render to float rounding.
"""
from iblkit.batch.jobs import Task, load_jobs, path_cameras, split_passes, turntable_cameras
from iblkit.batch.run import BatchResult, newest_mtime, run_batch, up_to_date
from iblkit.batch.tasks import merge_chunks

__all__ = ["BatchResult", "Task", "load_jobs", "merge_chunks", "newest_mtime", "path_cameras",
           "run_batch", "split_passes", "turntable_cameras", "up_to_date"]
