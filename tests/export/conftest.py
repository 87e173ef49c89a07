"""A small demo run (with extracted lights and scene area lights added) exported to USD once."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

#: Area lights added to the demo's scene file: one of each shape the scene format has.
AREA_LIGHTS = [
    {"name": "panel", "shape": "rectangle", "center": [0.5, 2.5, -1.0], "normal": [0.2, -1.0, 0.1],
     "size": [0.8, 0.3], "radiance": [40.0, 35.0, 30.0], "strength": 2.5},
    {"name": "spot", "shape": "disk", "center": [-1.0, 2.0, 0.5], "normal": [0.3, -0.8, -0.2],
     "radius": 0.17, "radiance": [12.0, 12.0, 9.0]},
    {"name": "bulb", "shape": "sphere", "center": [0.0, 1.7, -2.0], "radius": 0.06, "radiance": 250.0},
    {"name": "strip", "shape": "polygon", "vertices": [[1, 3, 0], [2, 3, 0], [2, 3, 0.2], [1, 3, 0.2]],
     "radiance": [5.0, 6.0, 7.0]},
]


@pytest.fixture(scope="session")
def area_lights():
    return AREA_LIGHTS


@pytest.fixture(scope="session")
def run_dir(tmp_path_factory) -> Path:
    from iblkit.demo.pipeline import run_demo
    from iblkit.demo.synthetic import make_local_scene, make_shoot
    from iblkit.lights import export_lights, extract_lights, load_latlong
    root = tmp_path_factory.mktemp("export")
    out = root / "run"
    shoot = make_shoot(out / "shoot", probe_size=128, gray_size=64, seed=5)
    make_local_scene(shoot, width=96, height=54, spp=16, seed=5)
    run_demo(out, shoot=shoot, spp=16, seed=5, say=lambda s: None)
    pr = load_latlong(out / "probe_latlong.exr")
    ex = extract_lights(pr.radiance, method="median-cut", count=8)
    export_lights(out / "lights", ex.lights, source_image=out / "probe_latlong.exr")
    ex = extract_lights(pr.radiance, sources=True, relative_threshold=20.0)
    export_lights(out / "sources", ex.lights, source_image=out / "probe_latlong.exr", residual=ex.residual,
                  residual_in_json=ex.residual_in_json)
    scene = json.loads((shoot / "scene.json").read_text())
    scene["area_lights"] = AREA_LIGHTS
    (shoot / "scene.json").write_text(json.dumps(scene))
    return out


@pytest.fixture(scope="session")
def usd_file(run_dir, tmp_path_factory) -> Path:
    from iblkit.export import export_usd
    out = tmp_path_factory.mktemp("usd") / "light.usda"
    export_usd(run_dir, out)
    return out


@pytest.fixture
def stage(usd_file):
    from pxr import Usd
    return Usd.Stage.Open(str(usd_file))
