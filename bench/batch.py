"""Batch benchmarks: Dask overhead, worker layouts, and spp chunks against one render.

1. Per-job overhead: N tiny renders (4×4 px, 1 spp) through ``run_batch`` on a warm 1-worker
   LocalCluster against the same renders called directly in one process (the peer: no Dask).
   Overhead per job = batch time per job − direct time per job. Target < 1 s.
2. Throughput of a turntable (frames of the demo scene): 2 single-threaded process workers
   against 1 worker with 2 threads, both warm (kernels compiled on every worker first),
   runs alternating, best of 2.
   On one 2-core machine these should be about equal: the same cores do the same work.
   A cluster of N machines, one worker each with all its cores, gives ≈ N× one machine's
   frames per second for a sequence (frames are independent; the per-job overhead above
   is the cost).
3. spp chunks: one render of S spp split by the batch into k chunks, each a range of the
   render's pass schedule (its passes hold at least 2M samples: a render has to be that big to
   be split at all), on 2 process workers, and merged; against the same render unsplit, both as
   RMSE against a 4·S-spp reference (another seed). The chunks take the same passes with the
   same seeds, so the merge is the unsplit render to float rounding: RMSE ratio 1.00 and a max
   difference of float32 rounding (≤ 1e-7 of the image's peak; 0 when each chunk is one pass).

Run: ``python bench/batch.py [--quick]``. Prints tables.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))   # bench/_table.py
from _table import print_table  # noqa: E402

import numpy as np  # noqa: E402


def make_scene(root: Path, width: int, height: int) -> Path:
    from iblkit.demo.synthetic import make_local_scene, make_shoot
    from iblkit.io import read_image, write_image
    from iblkit.probe import resample
    shoot = make_shoot(root / "shoot", probe_size=128, gray_size=32, seed=4)
    make_local_scene(shoot, width=32, height=18, spp=4, seed=4)
    env = resample(read_image(shoot / "probe_float.exr"), "mirrorball", "latlong", 64)
    # the sky without its sun disk (clipped at the 99.5th percentile): with the sun in the map, the
    # RMSE of every render is ruled by a few sun fireflies and compares luck, not sample counts
    write_image(root / "env.exr", np.minimum(env, np.percentile(env, 99.5, axis=(0, 1))))
    scene = {"camera": {"position": [0, 1.1, 3.4], "look_at": [0, 0.3, 0], "up": [0, 1, 0], "vfov_deg": 40,
                        "width": width, "height": height},
             "environment": {"file": "env.exr", "mapping": "iblkit"},
             "objects": [{"name": "diffuse", "mesh": "shoot/objects/diffuse_sphere.obj",
                          "material": {"type": "diffuse", "reflectance": 0.8}},
                         {"name": "shiny", "mesh": "shoot/objects/mirror_sphere.obj",
                          "material": {"type": "plastic", "reflectance": 0.3, "roughness": 0.2}}],
             "ground_plane": {"point": [0, 0, 0], "normal": [0, 1, 0], "size": 20}}
    p = root / f"scene_{width}x{height}.json"
    p.write_text(json.dumps(scene))
    return p


def jobs_file(root: Path, name: str, body: str) -> Path:
    p = root / f"{name}.toml"
    p.write_text(body)
    return p


def warm(client, scene: Path, threads: int) -> None:
    """Compile the render kernels on every worker (the first render of a process pays for it)."""
    from iblkit.batch.tasks import run_render

    def _w(dask_worker=None):
        run_render({"scene": str(scene), "camera": None, "spp": 1, "seed": 0},
                   str(Path(tempfile.mkdtemp()) / "w.exr"), threads)
    client.run(_w)


def cluster(workers: int, threads: int):
    from distributed import Client, LocalCluster
    c = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                     silence_logs=50)
    return c, Client(c)


def overhead(root: Path, n: int) -> list:
    from iblkit.batch import run_batch
    from iblkit.batch.tasks import run_render
    scene = make_scene(root, 4, 4)
    cl, client = cluster(1, 2)
    try:
        warm(client, scene, None)
        jobs = jobs_file(root, "overhead", f'[[jobs]]\nname = "tiny"\nrender = "{scene}"\nframes = {n}\n'
                         f'turntable = {{ center = [0, 0.3, 0] }}\nout = "ov/f{{frame:04d}}.exr"\nspp = 1\n')
        t0 = time.perf_counter()
        res = run_batch(jobs, client=client)
        t_batch = (time.perf_counter() - t0) / n
        assert res.counts() == {"done": n}, res.counts()
    finally:
        client.close()
        cl.close()
    run_render({"scene": str(scene), "camera": None, "spp": 1, "seed": 0}, str(root / "w.exr"))  # warm here
    t0 = time.perf_counter()
    for k in range(n):
        run_render({"scene": str(scene), "camera": None, "spp": 1, "seed": k}, str(root / f"d{k}.exr"))
    t_direct = (time.perf_counter() - t0) / n
    return [[n, f"{t_batch * 1e3:.0f}", f"{t_direct * 1e3:.0f}", f"{(t_batch - t_direct) * 1e3:.0f}",
             "yes" if t_batch - t_direct < 1.0 else "NO"]]


def throughput(root: Path, frames: int, size: tuple, spp: int, reps: int = 2) -> list:
    """Frames per second of each layout: both clusters up and warm, runs alternating, best of *reps*."""
    from iblkit.batch import run_batch
    scene = make_scene(root, *size)
    layouts = (("1 worker × 2 threads", 1, 2), ("2 workers × 1 thread", 2, 1))
    clusters = {label: cluster(w, t) for label, w, t in layouts}
    best = {label: float("inf") for label, _, _ in layouts}
    try:
        for label, _, threads in layouts:
            warm(clusters[label][1], scene, threads)
        for r in range(reps):
            for label, workers, threads in layouts:
                jobs = jobs_file(root, f"tt{workers}_{r}", f'[[jobs]]\nname = "tt"\nrender = "{scene}"\n'
                                 f'frames = {frames}\nturntable = {{ center = [0, 0.3, 0] }}\n'
                                 f'out = "tt{workers}_{r}/f{{frame:04d}}.exr"\nspp = {spp}\n')
                t0 = time.perf_counter()
                res = run_batch(jobs, client=clusters[label][1], threads=threads)
                best[label] = min(best[label], time.perf_counter() - t0)
                assert res.counts() == {"done": frames}, res.counts()
    finally:
        for cl, client in clusters.values():
            client.close()
            cl.close()
    base = frames / best[layouts[0][0]]
    return [[label, frames, f"{best[label]:.2f}", f"{frames / best[label]:.3f}", f"{frames / best[label] / base:.2f}"]
            for label, _, _ in layouts]


def chunks(root: Path, size: tuple, spp: int, n_chunks: int) -> list:
    from iblkit.batch import run_batch
    from iblkit.batch.tasks import run_render
    from iblkit.io import read_image
    from iblkit.render import load_scene, render_pass_schedule
    scene = make_scene(root, *size)
    schedule = render_pass_schedule(load_scene(scene), spp)
    assert len(schedule) >= n_chunks, f"{spp} spp at {size} is only {len(schedule)} passes {schedule}"
    run_render({"scene": str(scene), "camera": None, "spp": 4 * spp, "seed": 99}, str(root / "ref.exr"))
    run_render({"scene": str(scene), "camera": None, "spp": spp, "seed": 0}, str(root / "one.exr"))
    cl, client = cluster(2, 1)
    try:
        warm(client, scene, 1)
        jobs = jobs_file(root, "chunks", f'[[jobs]]\nname = "hero"\nrender = "{scene}"\nout = "merged.exr"\n'
                         f'spp = {spp}\nchunks = {n_chunks}\nseed = 0\n')
        res = run_batch(jobs, client=client, threads=1)
        assert res.failed == [], res.tasks
    finally:
        client.close()
        cl.close()
    ref = read_image(root / "ref.exr").astype(np.float64)
    one = read_image(root / "one.exr").astype(np.float64)
    merged = read_image(root / "merged.exr").astype(np.float64)
    mean = ref.mean()

    def rmse(img):
        return float(np.sqrt(np.mean((img - ref) ** 2)) / mean)

    r1, rc = rmse(one), rmse(merged)
    diff = float(np.abs(merged - one).max() / np.abs(one).max())
    passes = f"{len(schedule)} passes of {sorted(set(schedule), reverse=True)}"
    return [[f"one render, {spp} spp ({passes})", f"{r1:.6f}", "1.0000", "—"],
            [f"{n_chunks} chunks of its passes on 2 workers, merged by the batch", f"{rc:.6f}", f"{rc / r1:.4f}",
             f"{diff:.1e}"]]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer jobs and smaller renders")
    ap.add_argument("--only", choices=("overhead", "throughput", "chunks"), help="run one table")
    a = ap.parse_args(argv)
    import logging
    logging.getLogger("distributed").setLevel(logging.ERROR)  # closing clusters logs at INFO otherwise
    n_jobs, frames, size, spp = (10, 4, (96, 54), 64) if a.quick else (40, 8, (160, 90), 64)
    # a render of 64×36 px has passes of 1024 spp (2.4M samples): k chunks need k·1024 spp
    n_chunks = 2 if a.quick else 4
    with tempfile.TemporaryDirectory() as td:
        root = Path(td)
        want = (lambda name: a.only in (None, name))
        if want("overhead"):
            print_table("per-job overhead (warm 1-worker LocalCluster vs direct calls in one process)",
                        ["jobs", "batch ms/job", "direct ms/job", "overhead ms/job", "< 1 s"], overhead(root, n_jobs))
        if want("throughput"):
            print_table(f"turntable throughput, {frames} frames {size[0]}×{size[1]} at {spp} spp (this machine)",
                        ["layout", "frames", "best seconds", "frames/s", "ratio vs 1×2"], throughput(root, frames, size, spp))
            print("On one machine both layouts share the same cores, so they should match (ratio ≈ 1); "
                  "N machines with one worker each give ≈ N× the frames per second of one.")
        if want("chunks"):
            print_table("spp chunks vs one render (RMSE / mean against a render of 4× the spp, another seed)",
                        ["render", "relative RMSE", "RMSE ratio vs one render", "max |merged − one| / peak"],
                        chunks(root, (64, 36), 1024 * n_chunks, n_chunks))
    return 0


if __name__ == "__main__":
    sys.exit(main())
