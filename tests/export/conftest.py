"""A small demo run (with extracted lights and scene area lights added) exported to USD once."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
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
def run_dir(demo_run_copy) -> Path:
    from iblkit.lights import export_lights, extract_lights, load_latlong
    out, _ = demo_run_copy("export")
    shoot = out / "shoot"
    pr = load_latlong(out / "probe_latlong.exr")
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


#: Positional lights of a synthetic lights.json version 2 (world frame): a tilted rectangle, an L-shaped
#: hexagon (area 3 m², not convex) and a sphere.
_C, _S = np.cos(np.radians(30)), np.sin(np.radians(30))
POSITIONAL = [
    {"type": "area", "name": "window", "radiance": [30.0, 28.0, 25.0], "illum": True,
     # 1.2 × 0.8 m in the plane x = 2, tilted 30° about +X; counter-clockwise seen from +X (it lights +X)
     "vertices": [[2.0, 1.0, 0.5], [2.0, 1.0 + 0.8 * _C, 0.5 + 0.8 * _S],
                  [2.0, 1.0 + 0.8 * _C - 1.2 * _S, 0.5 + 0.8 * _S + 1.2 * _C], [2.0, 1.0 - 1.2 * _S, 0.5 + 1.2 * _C]]},
    {"type": "area", "name": "ell", "radiance": [4.0, 5.0, 6.0], "illum": False,
     # on the ceiling y = 3, [0, 2]² less [1, 2] × [0, 1] in (x, z), facing down (−Y)
     "vertices": [[1, 3, 0], [1, 3, 1], [2, 3, 1], [2, 3, 2], [0, 3, 2], [0, 3, 0]]},
    {"type": "sphere", "name": "bulb", "center": [-0.5, 2.2, 0.3], "radius": 0.07, "radiance": [90.0, 80.0, 60.0]},
]


def ilf_sky(d: np.ndarray) -> np.ndarray:
    """The radiance every probe of the test ILF records from world direction d (…, 3), before its scale."""
    a = np.array([1.0, 2.0, 0.5]) / np.linalg.norm([1.0, 2.0, 0.5])
    return (1 + 4 * np.clip(d @ a, 0, None) ** 2)[..., None] * np.array([1.0, 0.8, 0.6])


def ilf_scale(i: int, j: int) -> float:
    return 1 + 0.5 * i + j


@pytest.fixture(scope="session")
def positional_inputs():
    """What the positional fixtures were made from: the v2 lights, the ILF's sky and per-probe scale."""
    return {"lights": POSITIONAL, "sky": ilf_sky, "scale": ilf_scale}


@pytest.fixture(scope="session")
def positional_dirs(tmp_path_factory, shared_data, require_data):
    """(A, B): A = what ``iblkit lights --sources --scene`` writes for the shared fiatlux-dev shoot;
    B = a synthetic lights.json version 2 (POSITIONAL) and a 3 × 3 ILF (sky ilf_sky × ilf_scale(i, j))."""
    from iblkit.fiatlux import write_scene_sources
    from iblkit.ilf import IncidentLightField, write_ilf
    scene = require_data(shared_data / "synthetic" / "fiatlux-dev" / "scene.json", "the fiatlux-dev shoot")
    root = tmp_path_factory.mktemp("positional")
    write_scene_sources(scene, root / "A" / "fiatlux")
    b = root / "B"
    (b / "rig").mkdir(parents=True)
    (b / "rig" / "lights.json").write_text(json.dumps({"format": "iblkit-lights/2", "frame": "world",
                                                       "lights": POSITIONAL, "residual_map": None}))
    T, n = 32, 3
    f = IncidentLightField(origin=[0.0, 0.8, 0.0], axis_i=[1, 0, 0], axis_j=[0, 0, 1], normal=[0, 1, 0],
                           n_i=n, n_j=n, spacing=0.1, mosaic=np.zeros((n * T, n * T, 3), np.float32))
    d, inside = f.world_directions()
    for j in range(n):
        for i in range(n):
            f.mosaic[j * T:(j + 1) * T, i * T:(i + 1) * T] = ilf_scale(i, j) * ilf_sky(d) * inside[..., None]
    (b / "ilf").mkdir()
    write_ilf(f, b / "ilf" / "ilf.json")
    return root / "A", b


@pytest.fixture(scope="session")
def positional_usd(positional_dirs, tmp_path_factory):
    """Both folders exported: {"A": (path, summary), "B": (path, summary)}."""
    from iblkit.export import export_usd
    out = tmp_path_factory.mktemp("positional_usd")
    a, b = positional_dirs
    res = {"A": (out / "A.usda", export_usd(a, out / "A.usda"))}
    with pytest.warns(UserWarning, match="no UsdLux equivalent"):     # the ILF exported as one probe
        res["B"] = (out / "B.usda", export_usd(b, out / "B.usda"))
    return res
