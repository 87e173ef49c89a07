"""Bad input that needs a process of its own: SIGTERM/SIGINT mid-run, and unwritable output folders.

Root ignores permission bits, so the permission cases drop CAP_DAC_OVERRIDE (and
CAP_DAC_READ_SEARCH) from the child's capability bounding set when the suite runs as root.
"""
from __future__ import annotations

import ctypes
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

SRC = Path(__file__).resolve().parents[2] / "src"
TIME_LIMIT_S = 60.0


def _env():
    env = dict(os.environ, PYTHONPATH=str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env.pop("CI", None)
    return env


def _obey_permissions():
    """preexec_fn: make a root child obey file permission bits (drop the DAC override capabilities)."""
    if os.geteuid() != 0:
        return
    libc = ctypes.CDLL(None, use_errno=True)
    for cap in (1, 2):  # CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH
        if libc.prctl(24, cap, 0, 0, 0) != 0:  # PR_CAPBSET_DROP
            raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP)")


def _iblkit(*argv, cwd, **kw):
    return subprocess.Popen([sys.executable, "-m", "iblkit.cli", *map(str, argv)], cwd=cwd, env=_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    from iblkit.io import write_image
    from iblkit.probe import envmap_metadata
    d = tmp_path_factory.mktemp("signal_inputs")
    rng = np.random.default_rng(5)
    big = (0.1 + rng.random((256, 512, 3))).astype(np.float32)
    big[40:44, 100:104] = 500.0
    write_image(d / "big.exr", big, metadata=envmap_metadata("latlong", "iblkit"))
    write_image(d / "ll.exr", big[::16, ::16].copy(), metadata=envmap_metadata("latlong", "iblkit"))
    write_image(d / "ball.exr", (0.2 + rng.random((32, 32, 3))).astype(np.float32))
    write_image(d / "gray.exr", np.full((32, 32, 3), 0.3, np.float32))
    x = np.linspace(0.02, 1.0, 24 * 32, dtype=np.float32).reshape(24, 32, 1).repeat(3, axis=2)
    for k, t in enumerate((1.0, 0.5, 0.25)):
        write_image(d / f"f{k}.tif", np.clip(x * t * 1.5, 0, 1))
    scene = {"camera": {"position": [0, 0, 10], "look_at": [0, 0, 0], "vfov_deg": 20, "width": 8, "height": 8},
             "environment": {"file": str(d / "ll.exr"), "mapping": "iblkit"},
             "objects": [{"name": "b", "sphere": {"center": [0, 0, 0], "radius": 1},
                          "material": {"type": "diffuse", "reflectance": 0.5}}], "render": {"spp": 4}}
    (d / "scene.json").write_text(json.dumps(scene))
    return d


@pytest.mark.parametrize("sig,code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_mid_run_leaves_all_files_or_none(inputs, tmp_path, sig, code):
    out = tmp_path / "lights"
    argv = ["lights", inputs / "big.exr", "--out", out, "--sources", "--count", "64", "--method", "variance"]
    p = _iblkit(*argv, cwd=tmp_path)
    t0 = time.perf_counter()
    # the output folder appears when the files start to be written: stop the run then (or after 30 s)
    while not out.exists() and p.poll() is None and time.perf_counter() - t0 < 30:
        time.sleep(0.001)
    p.send_signal(sig)
    stdout, stderr = p.communicate(timeout=TIME_LIMIT_S)
    assert "Traceback" not in stdout + stderr
    names = sorted(f.name for f in tmp_path.rglob("*"))
    if p.returncode == 0:  # it finished before the signal arrived: then the whole set is there
        assert {"lights.json", "lights.rad", "labels.exr", "residual.exr"} <= set(names)
    else:
        assert p.returncode == code and stderr.count("error:") == 1 and "interrupted" in stderr, stderr
        assert names == [], names  # no folder, no temporary, no lights.rad without lights.json


def test_sigterm_during_the_work(inputs, tmp_path):
    out = tmp_path / "lights"
    p = _iblkit("lights", inputs / "big.exr", "--out", out, "--method", "kmeans", "--count", "512", cwd=tmp_path)
    time.sleep(3.0)  # imported, reading or clustering
    p.send_signal(signal.SIGTERM)
    stdout, stderr = p.communicate(timeout=TIME_LIMIT_S)
    assert "Traceback" not in stdout + stderr
    names = sorted(f.name for f in tmp_path.rglob("*"))
    complete = {"lights", "lights.json", "lights.rad", "lights_mitsuba.xml", "labels.exr", "labels_preview.png"}
    # 143: stopped and cleaned up; 0: done before the signal; -15: the signal came while Python was importing
    # (nothing written yet) or finishing (everything written)
    assert p.returncode in (0, 143, -signal.SIGTERM), stderr
    assert names == [] if p.returncode == 143 else names in ([], sorted(complete)), names


PERMISSION_CASES = {
    "convert": ["convert", "{d}/ll.exr", "{ro}/o.exr", "--to", "cube"],
    "assemble": ["assemble", "{d}/f0.tif", "{d}/f1.tif", "{d}/f2.tif", "--times", "1,1/2,1/4", "--out", "{ro}/h.exr"],
    "lights": ["lights", "{d}/ll.exr", "--out", "{ro}/lights"],
    "sun": ["sun", "--probe", "{d}/ball.exr", "--diffuse", "{d}/gray.exr", "--reflectance", "0.3", "--out",
            "{ro}/sun"],
    "render": ["render", "{d}/scene.json", "--out", "{ro}/r.exr"],
    "render-preview": ["render", "{d}/scene.json", "--out", "{w}/r.exr", "--preview", "{ro}/r.png"],
    "composite": ["composite", "{d}/scene.json", "--out", "{ro}/c"],
    "demo": ["demo", "--out", "{ro}/demo"],
    "calibrate": ["calibrate", "reflectance", "{d}/ll.exr", "--sample", "0,0,2,2", "--standard", "4,4,2,2",
                  "--write", "{ro}/cal.json"],
    "convert-existing-ro-folder": ["convert", "{d}/ll.exr", "{ro}/sub/o.exr", "--to", "cube"],
}


@pytest.mark.parametrize("name", sorted(PERMISSION_CASES))
@pytest.mark.parametrize("as_json", [False, True])
def test_unwritable_output_folder(inputs, tmp_path, name, as_json):
    ro, w = tmp_path / "ro", tmp_path / "w"
    (ro / "sub").mkdir(parents=True)
    w.mkdir()
    os.chmod(ro / "sub", 0o555)
    os.chmod(ro, 0o555)
    try:
        argv = [a.format(d=inputs, ro=ro, w=w) for a in PERMISSION_CASES[name]] + (["--json"] if as_json else [])
        t0 = time.perf_counter()
        p = _iblkit(*argv, cwd=w, preexec_fn=_obey_permissions)
        stdout, stderr = p.communicate(timeout=TIME_LIMIT_S)
        assert time.perf_counter() - t0 < TIME_LIMIT_S
        assert p.returncode == 2, stdout + stderr
        assert "Traceback" not in stdout + stderr
        if as_json:
            e = json.loads(stdout)["error"]
            text = f"{e['file']} {e['message']}"
        else:
            assert stderr.count("error:") == 1
            text = stderr
        assert "permission denied" in text and str(ro) in text, text
        assert sorted(p.name for p in ro.rglob("*")) == ["sub"] and list(w.iterdir()) == []
    finally:
        os.chmod(ro, 0o755)
        os.chmod(ro / "sub", 0o755)


def test_the_writer_itself_names_an_unwritable_folder(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    os.chmod(ro, 0o555)
    code = ("import numpy as np, sys\nfrom iblkit.io import write_image\nfrom iblkit.errors import IblkitError\n"
            f"try:\n    write_image({str(ro / 'x.exr')!r}, np.ones((2, 2, 3), np.float32))\n"
            "except IblkitError as e:\n    print(e); sys.exit(2)\n")
    try:
        r = subprocess.run([sys.executable, "-c", code], env=_env(), capture_output=True, text=True,
                           preexec_fn=_obey_permissions, timeout=TIME_LIMIT_S)
        assert r.returncode == 2 and "permission denied" in r.stdout and str(ro) in r.stdout, r.stdout + r.stderr
        assert list(ro.iterdir()) == []
    finally:
        os.chmod(ro, 0o755)
