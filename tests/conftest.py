"""Shared fixtures: the project's test data lives in ../shared/data (see its README).

Missing data skips a test on a developer's machine; with the environment variable ``CI`` set it
fails it, so a CI run without the data cannot pass by skipping everything that needs it.
"""
from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = (ROOT / ".." / "shared" / "data").resolve()


def missing(reason: str):
    """Skip with *reason*, or fail with it when ``CI`` is set (never returns)."""
    if os.environ.get("CI"):
        pytest.fail(f"{reason} (CI is set: missing test data is a failure, not a skip)", pytrace=False)
    pytest.skip(reason)


def _require(path: Path, what: str | None = None) -> Path:
    path = Path(path)
    if not path.exists():
        missing(f"{what or 'test data'} not found at {path}")
    return path


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """Path to ../shared/data; skips the test (fails it under ``CI``) where it is absent."""
    return _require(SHARED_DATA, "shared test data")


@pytest.fixture(scope="session")
def require_data():
    """``require_data(path, what)`` → *path*; skips (fails under ``CI``) where it does not exist."""
    return _require


@pytest.fixture(scope="session")
def demo_run_base(tmp_path_factory):
    """One small ``iblkit demo`` run (synthetic shoot in ``run/shoot``, 16 spp) with 8 median-cut lights
    in ``run/lights``, made once per session: the report and export tests each take a copy
    (:func:`demo_run_copy`) and add what they need. Returns (run folder, the demo's summary)."""
    from iblkit.demo.pipeline import run_demo
    from iblkit.demo.synthetic import make_local_scene, make_shoot
    from iblkit.lights import export_lights, extract_lights, load_latlong
    out = tmp_path_factory.mktemp("demo_base") / "run"
    shoot = make_shoot(out / "shoot", probe_size=128, gray_size=64, seed=3)
    make_local_scene(shoot, width=96, height=54, spp=16, seed=3)
    summary = run_demo(out, shoot=shoot, spp=16, seed=3, say=lambda s: None)
    pr = load_latlong(out / "probe_latlong.exr")
    ex = extract_lights(pr.radiance, method="median-cut", count=8)
    export_lights(out / "lights", ex.lights, source_image=out / "probe_latlong.exr")
    return out, summary


@pytest.fixture(scope="session")
def demo_run_copy(demo_run_base, tmp_path_factory):
    """``demo_run_copy(name)`` → a private copy of the shared demo run folder (and its summary)."""
    import shutil

    def copy(name: str):
        src, summary = demo_run_base
        dst = tmp_path_factory.mktemp(name) / "run"
        shutil.copytree(src, dst)
        return dst, summary
    return copy
