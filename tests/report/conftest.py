"""A small demo run (synthetic shoot → assemble → sun → composite, plus lights) and a headless Chromium.

The browser is Debian's ``chromium`` with ``chromium-driver``, driven by
Selenium; it never downloads anything. In CI (env CI set) a missing browser
is a failure, not a skip.
"""
from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def demo_run(demo_run_copy) -> Path:
    out, _ = demo_run_copy("report")
    from iblkit.report import write_report
    write_report(out)  # again, now with the lights
    return out


def _browser_paths():
    chrome = next((p for p in (shutil.which("chromium"), shutil.which("chromium-browser"),
                               "/usr/bin/chromium") if p and Path(p).is_file()), None)
    driver = next((p for p in (shutil.which("chromedriver"), "/usr/bin/chromedriver",
                               "/usr/lib/chromium/chromedriver") if p and Path(p).is_file()), None)
    return chrome, driver


@pytest.fixture(scope="session")
def browser():
    chrome, driver = _browser_paths()
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.options import Options
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        chrome = None
    if chrome is None or driver is None:
        msg = ("headless Chromium for the report tests not found: apt-get install chromium chromium-driver, "
               "pip install selenium")
        if os.environ.get("CI"):
            pytest.fail(msg)
        pytest.skip(msg)
    opts = Options()
    opts.binary_location = chrome
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
              "--window-size=1400,1000", "--force-device-scale-factor=1"):
        opts.add_argument(a)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    drv = webdriver.Chrome(service=Service(driver), options=opts)
    yield drv
    drv.quit()


def make_ilf(folder: Path) -> Path:
    """A tiny incident light field (4 × 3 probes, 16 px tiles): probe (i, j) sees a uniform sky of
    radiance (1 + i + 4 j) × (1, 0.5, 0.25); probe (1, 2) has its left half marked as no data."""
    import numpy as np
    from iblkit.ilf import IncidentLightField, write_ilf
    T, ni, nj = 16, 4, 3
    mos = np.zeros((nj * T, ni * T, 3), np.float32)
    for j in range(nj):
        for i in range(ni):
            mos[j * T:(j + 1) * T, i * T:(i + 1) * T] = (1 + i + 4 * j) * np.array([1.0, 0.5, 0.25])
    mask = np.ones(mos.shape[:2], bool)
    mask[2 * T:3 * T, T:T + T // 2] = False
    f = IncidentLightField(origin=[0.1, 0.0, -0.2], axis_i=[1, 0, 0], axis_j=[0, 0, 1], normal=[0, 1, 0],
                           n_i=ni, n_j=nj, spacing=(0.05, 0.04), mosaic=mos, mask=mask)
    folder.mkdir(parents=True, exist_ok=True)
    return write_ilf(f, folder / "ilf.json")


@pytest.fixture(scope="session")
def positional_run(tmp_path_factory, shared_data, require_data) -> Path:
    """A run folder with an ILF (made in code) and what ``iblkit lights --sources --scene`` writes for the
    shared fiatlux-dev shoot (its proxy's coverage by probe), and its report.html."""
    scene = require_data(shared_data / "synthetic" / "fiatlux-dev" / "scene.json", "the fiatlux-dev shoot")
    from iblkit.fiatlux import write_scene_sources
    from iblkit.report import write_report
    root = tmp_path_factory.mktemp("positional")
    make_ilf(root / "ilf")
    write_scene_sources(scene, root / "fiatlux")
    write_report(root)
    return root
