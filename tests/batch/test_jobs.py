"""Jobs files, camera sequences, spp chunks and their merge (no cluster)."""
import math

import numpy as np
import pytest

from iblkit.batch import load_jobs, merge_chunks, path_cameras, split_passes, turntable_cameras
from iblkit.errors import IblkitError


def test_turntable_orbits_about_y_through_the_centre():
    cams = turntable_cameras({"position": [0, 1.1, 3.4], "up": [0, 1, 0]}, 4, [0, 0.3, 0])
    c = np.array([0, 0.3, 0])
    P = np.array([k["position"] for k in cams])
    assert np.allclose(P[:, 1], 1.1) and np.allclose(np.linalg.norm(P - c, axis=1), math.hypot(0.8, 3.4))
    np.testing.assert_allclose(P[0], [0, 1.1, 3.4])
    # right-handed about +Y by 90°: +Z goes to +X
    np.testing.assert_allclose(P[1], [3.4, 1.1, 0], atol=1e-12)
    assert all(k["look_at"] == [0, 0.3, 0] for k in cams)


def test_camera_path_hits_its_keyframes():
    keys = [{"position": [0, 1, 3], "look_at": [0, 0, 0]}, {"position": [3, 1, 0], "look_at": [0, 1, 0]}]
    cams = path_cameras(keys, 5)
    assert cams[0]["position"] == [0, 1, 3] and cams[-1]["position"] == [3, 1, 0]
    np.testing.assert_allclose(cams[2]["position"], [1.5, 1, 1.5])


def test_chunks_are_contiguous_pass_ranges_of_near_equal_spp():
    sched = [16] * 6 + [4, 4, 1]
    r = split_passes(sched, 4)
    assert r[0][0] == 0 and r[-1][1] == len(sched) and all(a < b for a, b in r)
    assert all(r[i][1] == r[i + 1][0] for i in range(3))                      # they tile the schedule
    spp = [sum(sched[a:b]) for a, b in r]
    assert sum(spp) == 105 and max(spp) - min(spp) <= 16                   # within one pass of equal
    assert split_passes([4, 1], 2) == [(0, 1), (1, 2)] and split_passes([64], 1) == [(0, 1)]
    assert split_passes([16, 1, 1, 1], 3) == [(0, 1), (1, 2), (2, 4)]     # each chunk ≥ one pass
    with pytest.raises(IblkitError):
        split_passes([4, 1], 3)


def test_merge_is_the_mean_over_all_samples(tmp_path):
    from iblkit.io import write_image
    rng = np.random.default_rng(1)
    samples = rng.exponential(1.0, (10, 6, 5, 3)).astype(np.float32)  # 10 samples per pixel
    parts = [3, 3, 2, 2]
    paths, s = [], 0
    for i, n in enumerate(parts):
        paths.append(str(write_image(tmp_path / f"c{i}.exr", samples[s:s + n].mean(0))))
        s += n
    np.testing.assert_allclose(merge_chunks(paths, parts), samples.mean(0), rtol=1e-6)


def test_jobs_file_errors(tmp_path, tiny_scene):
    bad = tmp_path / "bad.toml"
    for text, msg in [("jobs = 3", "no [[jobs]]"), ("[[jobs]]\nname='a'", "exactly one of"),
                      ("[[jobs]]\ncommand='demo'", "must name its outputs"),
                      (f"[[jobs]]\nrender='{tiny_scene}'\nframes=3\nout='x.exr'", "{frame}"),
                      ("[[jobs]]\ncomand='x'", "unknown key"), ("[[jobs]\n", "TOML"),
                      (f"[[jobs]]\nrender='{tiny_scene}'\nspp=4\nchunks=2", "1 pass"),
                      (f"gpus='0,,1'\n[[jobs]]\nrender='{tiny_scene}'", "device")]:
        bad.write_text(text)
        with pytest.raises(IblkitError, match=msg.replace("[", r"\[").replace("{", r"\{")):
            load_jobs(bad)


def test_jobs_expand_into_frames_and_chunks(tmp_path, tiny_scene):
    jobs = tmp_path / "jobs.toml"
    jobs.write_text(f"""
[[jobs]]
name = "tt"
render = "{tiny_scene}"
frames = 3
turntable = {{ center = [0, 0.3, 0] }}
out = "f/{{frame}}.exr"
spp = 9
chunks = 2
""")
    tasks, _ = load_jobs(jobs)     # 32×18 px at 9 spp: passes [4, 4, 1]
    assert [t.key for t in tasks] == ["tt[0].chunk0", "tt[0].chunk1", "tt[0]", "tt[1].chunk0", "tt[1].chunk1",
                                      "tt[1]", "tt[2].chunk0", "tt[2].chunk1", "tt[2]"]
    assert tasks[2].depends == ["tt[0].chunk0", "tt[0].chunk1"] and tasks[2].outputs == [tmp_path / "f" / "0.exr"]
    # one schedule for every chunk (same spp and seed), each its own range of passes
    assert [t.args["passes"] for t in tasks[:2]] == [[0, 1], [1, 3]] and tasks[2].args["spp"] == [4, 5]
    assert {(t.args["spp"], t.args["seed"]) for t in tasks if t.kind == "render"} == {(9, 0)}
    assert str(tiny_scene) in [str(p) for p in tasks[0].inputs]
