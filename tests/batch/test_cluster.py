"""Batches on a real LocalCluster of 2 process workers: a turntable, a worker killed mid-batch, resuming."""
import io
import json
import os
import signal
import sys
import threading
import time

import numpy as np


from iblkit.batch import run_batch


def _jobs(tmp_path, scene, extra=""):
    p = tmp_path / "jobs.toml"
    p.write_text(f"""
[[jobs]]
name = "turntable"
render = "{scene}"
frames = 4
turntable = {{ center = [0, 0.3, 0] }}
out = "frames/frame_{{frame:04d}}.exr"
spp = 4
seed = 3
{extra}
""")
    return p


def _kill_a_busy_worker(client, stop: threading.Event, killed: dict):
    """SIGKILL the process of the first worker seen running a turntable frame (its nanny restarts it)."""
    while not stop.is_set():
        busy = {w: ks for w, ks in client.processing().items() if any("turntable" in str(k) for k in ks)}
        if busy:
            addr = next(iter(busy))
            pid = client.run(os.getpid, workers=[addr])[addr]
            killed.update(worker=addr, keys=[str(k) for k in busy[addr]])
            os.kill(pid, signal.SIGKILL)
            return
        time.sleep(0.05)


def test_turntable_survives_a_killed_worker_and_resumes(tmp_path, tiny_scene, cluster_client):
    from iblkit.io import read_image
    from iblkit.batch.tasks import run_render
    jobs = _jobs(tmp_path, tiny_scene)
    stop, killed = threading.Event(), {}
    killer = threading.Thread(target=_kill_a_busy_worker, args=(cluster_client, stop, killed))
    killer.start()
    try:
        res = run_batch(jobs, client=cluster_client, threads=1)
    finally:
        stop.set()
        killer.join()
    assert killed, "no worker was seen running a frame"
    assert res.failed == [] and res.counts() == {"done": 4}, res.tasks
    frames = sorted((tmp_path / "frames").iterdir())
    assert [f.name for f in frames] == [f"frame_{k:04d}.exr" for k in range(4)]  # no temporaries, no partials
    imgs = [read_image(f) for f in frames]
    assert all(i.shape == (18, 32, 3) and np.isfinite(i).all() and i.mean() > 0 for i in imgs)
    assert np.abs(imgs[0] - imgs[1]).mean() > 0.01 * imgs[0].mean()  # the camera turned
    # the frame whose worker was killed, re-rendered here: identical (fixed seeds are deterministic)
    k = int(killed["keys"][0].split("turntable[")[1].split("]")[0])
    from iblkit.batch import load_jobs
    task = next(t for t in load_jobs(jobs)[0] if t.key == f"turntable[{k}]")
    run_render(task.args, str(tmp_path / "again.exr"), threads=1)
    np.testing.assert_array_equal(read_image(tmp_path / "again.exr"), imgs[k])
    # a second run of the same batch does nothing
    mtimes = [f.stat().st_mtime_ns for f in frames]
    again = run_batch(jobs, client=cluster_client)
    assert again.counts() == {"skipped": 4}
    assert [f.stat().st_mtime_ns for f in frames] == mtimes
    # a newer input makes the frames stale again
    os.utime(tiny_scene, None)
    from iblkit.batch import up_to_date
    assert not any(up_to_date(t) for t in load_jobs(jobs)[0])
    os.utime(tiny_scene, (time.time() - 3600, time.time() - 3600))


def test_failures_are_retried_and_reported_and_chunks_merge_into_one_render(tmp_path, tiny_scene, cluster_client):
    jobs = tmp_path / "jobs.toml"
    jobs.write_text(f"""
retries = 1
[[jobs]]
name = "broken"
command = "report {tmp_path / 'nowhere'}"
outputs = ["never.html"]

[[jobs]]
name = "still"
render = "{tiny_scene}"
out = "still.exr"
spp = 5
seed = 4
chunks = 2
""")
    # through --scheduler: the running cluster's address
    res = run_batch(jobs, scheduler=cluster_client.scheduler.address, threads=1)
    assert res.failed == ["broken"]
    assert "not a folder" in res.tasks["broken"]["error"]
    # retries = 1: the scheduler sent the failing task to a worker twice
    key = res.tasks["broken"]["key"]
    story = cluster_client.story(key)
    assert sum(1 for s in story if s[:2] == ("scheduler", key) and s[3] == "processing") == 2, story
    assert res.tasks["still"]["status"] == "done" and (tmp_path / "still.exr").is_file()
    assert not list(tmp_path.glob("still.chunk*"))  # the chunks were merged and removed
    from iblkit.io import read_header, read_image
    assert read_header(tmp_path / "still.exr").metadata.get("iblkit:spp") == "5"
    # 32×18 px at 5 spp is two passes (4, 1): each chunk one of them; merged, the unsplit render
    from iblkit.batch import load_jobs
    from iblkit.batch.tasks import run_render
    chunks = [t for t in load_jobs(jobs)[0] if t.key.startswith("still.chunk")]
    assert [t.args["passes"] for t in chunks] == [[0, 1], [1, 2]]
    run_render({"scene": str(tiny_scene), "camera": None, "spp": 5, "seed": 4}, str(tmp_path / "one.exr"), 1)
    run_render({"scene": str(tiny_scene), "camera": None, "spp": 5, "seed": 5}, str(tmp_path / "other.exr"), 1)
    one, merged = read_image(tmp_path / "one.exr"), read_image(tmp_path / "still.exr")
    noise = np.abs(read_image(tmp_path / "other.exr") - one).max()
    diff = np.abs(merged - one).max()
    assert diff <= 1e-6 * one.max() and diff < 1e-4 * noise, (diff, noise)


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_cli_batch_draws_a_progress_bar_and_resumes(tmp_path, tiny_scene, capsys, monkeypatch):
    from iblkit.cli import main
    jobs = _jobs(tmp_path, tiny_scene).read_text().replace("frames = 4", "frames = 2")
    (tmp_path / "j.toml").write_text(jobs)
    term = _Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    assert main(["batch", str(tmp_path / "j.toml"), "--threads", "1", "--gpus", "none"]) == 0
    monkeypatch.undo()
    assert "batch: 2 tasks — 2 done, 0 skipped" in capsys.readouterr().out
    # the bar spans the batch's tasks from its first draw (its last draw may be skipped by tqdm's
    # refresh interval before the bar is cleared, so only the total is certain)
    assert "0/2 [" in term.getvalue() and "task" in term.getvalue()
    # one frame lost: only it is rendered again
    (tmp_path / "frames" / "frame_0001.exr").unlink()
    assert main(["batch", str(tmp_path / "j.toml"), "--threads", "1", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["counts"] == {"done": 1, "skipped": 1} and doc["tasks"]["turntable[1]"]["status"] == "done"
    assert [w["env"] for w in doc["workers"]] == [{"IBLKIT_NO_CUDA": "1"}]   # no CUDA device here
    assert main(["batch", str(tmp_path / "missing.toml")]) == 2
    assert "jobs file not found" in capsys.readouterr().err
    assert main(["batch", str(tmp_path / "j.toml"), "--gpus", "0,0"]) == 2
    assert "--gpus" in capsys.readouterr().err


def test_temporaries_of_killed_tasks_are_removed(tmp_path):
    from iblkit.batch.jobs import Task
    from iblkit.batch.run import _clean_temporaries
    out = tmp_path / "f" / "frame_0001.exr"
    out.parent.mkdir()
    left = out.parent / ".frame_0001.x1y2.exr"       # what atomic_output leaves when killed mid-write
    left.write_bytes(b"half")
    other = out.parent / ".frame_0002.x1y2.exr"      # not this batch's output: kept
    other.write_bytes(b"")
    fresh = out.parent / ".frame_0001.new.exr"       # written after the batch began (another run): kept
    fresh.write_bytes(b"")
    t = time.time()
    os.utime(left, (t - 60, t - 60))
    os.utime(fresh, (t + 60, t + 60))
    assert _clean_temporaries([Task("k", "render", "j", [], [out])], before=t) == 1
    assert not left.exists() and other.exists() and fresh.exists()


def test_gpu_worker_is_pinned_and_refuses_to_render_without_its_device(tmp_path, tiny_scene):
    """A real worker started for device 7 (none here): its environment, and a render refused, not
    run on the CPU. (No GPU on this machine: a render on one is not tested here.)"""
    from distributed import Client
    from iblkit.batch.cluster import local_workers, start_local_cluster
    from iblkit.batch.tasks import run_task
    cluster = start_local_cluster(local_workers(None, "7"), silence_logs=50)
    client = Client(cluster)
    try:
        env = client.run(lambda: (os.environ.get("CUDA_VISIBLE_DEVICES"), os.environ.get("IBLKIT_VARIANT")))
        assert list(env.values()) == [("7", "cuda_ad_rgb")]
        assert list(client.scheduler_info()["workers"].values())[0]["resources"] == {"GPU": 1}
        fut = client.submit(run_task, "render", {"scene": str(tiny_scene), "camera": None, "spp": 1, "seed": 0},
                            str(tmp_path / "x.exr"), 1, pure=False)
        import pytest
        with pytest.raises(RuntimeError, match="cuda_ad_rgb.*CUDA_VISIBLE_DEVICES=7"):
            fut.result()
        assert not (tmp_path / "x.exr").exists()
    finally:
        client.close()
        cluster.close()


