"""Small input files for the bad-input suite, made in code (plus links to the sun-dev shoot)."""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

SHOOT = (Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "synthetic" / "sun-dev").resolve()


def _scene(lib: Path) -> dict:
    return {"camera": {"position": [0, 0, 10], "look_at": [0, 0, 0], "up": [0, 1, 0], "vfov_deg": 20.0,
                       "width": 8, "height": 8},
            "environment": {"file": str(lib / "ll.exr"), "mapping": "iblkit"},
            "objects": [{"name": "ball", "sphere": {"center": [0, 0, 0], "radius": 1.0},
                         "material": {"type": "diffuse", "reflectance": [0.5, 0.5, 0.5]}}],
            "render": {"spp": 4, "max_depth": 4, "seed": 1}}


def _composite_scene(lib: Path) -> dict:
    scene = json.loads((SHOOT / "scene.json").read_text())
    cam = dict(scene["camera"], width=16, height=9)
    objects = [dict(o, mesh=str(SHOOT / o["mesh"])) for o in scene["objects"]]
    return {"plate": "plate.exr", "camera": cam, "environment": {"file": "ball.exr", "mapping": "mirrorball"},
            "sun": {"direction": [0.3, 0.8, 0.5], "diameter_deg": 0.53, "radiance": [1e5, 1e5, 1e5]},
            "ground_plane": scene["ground_plane"], "objects": objects, "render": {"max_depth": 4},
            "composite": {"spp": 4}}


def variant(base: dict, path: str, value):
    """A deep copy of *base* with the dotted *path* set to *value* (``...`` deletes it)."""
    doc = json.loads(json.dumps(base))
    keys = path.split(".")
    cur = doc
    for k in keys[:-1]:
        cur = cur[int(k)] if isinstance(cur, list) else cur[k]
    if value is ...:
        del cur[keys[-1]]
    else:
        cur[keys[-1]] = value
    return doc


def make_library(lib: Path) -> dict:
    """Write every input file into *lib*; returns {name: path} and the base documents."""
    from iblkit.io import write_image
    from iblkit.probe import envmap_metadata
    lib.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(3)
    ll = (0.2 + rng.random((16, 32, 3))).astype(np.float32)
    ll[3, 5] = 40.0  # a small bright source
    write_image(lib / "ll.exr", ll, metadata=envmap_metadata("latlong", "iblkit"))
    ball = (0.2 + rng.random((32, 32, 3))).astype(np.float32)
    write_image(lib / "ball.exr", ball, metadata=envmap_metadata("mirrorball"))
    write_image(lib / "gray.exr", np.full((32, 32, 3), 0.3, np.float32))
    nan = ll.copy()
    nan[2, 2] = np.nan
    write_image(lib / "nan.exr", nan)
    neg = ll.copy()
    neg[:8] = -5.0
    write_image(lib / "neg.exr", neg, metadata=envmap_metadata("latlong", "iblkit"))
    write_image(lib / "rect.exr", np.ones((20, 30, 3), np.float32))
    write_image(lib / "gray1.exr", np.ones((16, 32, 1), np.float32))
    write_image(lib / "plate.exr", np.full((9, 16, 3), 0.5, np.float32))
    data = (lib / "ll.exr").read_bytes()
    (lib / "trunc.exr").write_bytes(data[: len(data) // 2])
    (lib / "empty.exr").write_bytes(b"")
    (lib / "text.exr").write_text("this is not an image\n")
    (lib / "text.png").write_text("this is not an image either\n")
    (lib / "image.xyz").write_bytes(data)
    (lib / "folder.exr").mkdir(exist_ok=True)
    write_image(lib / "eight.png", np.clip(ll / 2, 0, 1))
    x = np.linspace(0.02, 1.0, 24 * 32, dtype=np.float32).reshape(24, 32, 1).repeat(3, axis=2)
    for k, t in enumerate((1.0, 0.5, 0.25)):
        write_image(lib / f"f{k}.tif", np.clip(x * t * 1.5, 0, 1))
    write_image(lib / "small.tif", np.clip(x[:12, :16], 0, 1))
    (lib / "times.txt").write_text("1\n1/2\n1/4\n")
    (lib / "times_bad.txt").write_text("1\nfast\n1/4\n")
    (lib / "cal.json").write_text(json.dumps({"format": "iblkit-calibration", "version": 1,
                                              "lens_ratio": [1.4, 1.4, 1.4]}))
    (lib / "cal_bad.json").write_text(json.dumps({"lens_ratio": [1, "x", 1]}))
    (lib / "cal_none.json").write_text(json.dumps({"nothing": 1}))
    (lib / "bad.json").write_text('{"camera": {"width": 8,')
    (lib / "list.json").write_text("[1, 2, 3]")
    (lib / "empty.json").write_text("")
    (lib / "points.csv").write_text("x_px,y_px,X,Y,Z\n1,2,3\n")
    (lib / "vanishing.json").write_text(json.dumps({"lines": "none"}))
    (lib / "regions_bad.json").write_text(json.dumps({"regions": [{"polygon": [[0, 0], [1]]}]}))
    (lib / "regions_empty.json").write_text(json.dumps({"regions": []}))
    (lib / "response_bad.json").write_text(json.dumps({"format": "iblkit-response", "curves": "none"}))
    scene = _scene(lib)
    (lib / "scene.json").write_text(json.dumps(scene))
    cscene = _composite_scene(lib)
    (lib / "cscene.json").write_text(json.dumps(cscene))
    (lib / "ro").mkdir(exist_ok=True)
    os.chmod(lib / "ro", 0o555)
    _shoot_variants(lib)
    return {"scene": scene, "cscene": cscene}


def _shoot_variants(lib: Path) -> None:
    """Shoot folders linking sun-dev's files, each with one thing wrong in shoot.json (or a file)."""
    if not SHOOT.is_dir():
        return
    meta = json.loads((SHOOT / "shoot.json").read_text())
    variants = {
        "typo": variant(meta, "saturation_dn", ...) | {"saturaton_dn": 65535},
        "cal_typo": variant(meta, "calibration.lens_ratio", ...) | {},
        "neg_time": variant(meta, "exposures", {**meta["exposures"], "probe_t0250.tif": -0.004}),
        "nan_sat": variant(meta, "saturation_dn", float("nan")),
        "black_above": variant(meta, "black_level_dn", 70000),
        "no_exposures": variant(meta, "exposures", ...),
        "missing_frame": variant(meta, "exposures", {**meta["exposures"], "probe_t0001.tif": 0.0001}),
        "bad_diameter": variant(meta, "sun_diameter_deg", -1),
    }
    variants["cal_typo"]["calibration"]["lens_raito"] = [1.42, 1.4, 1.38]
    for name, doc in variants.items():
        d = lib / f"shoot_{name}"
        d.mkdir(exist_ok=True)
        for f in SHOOT.iterdir():
            if f.name != "shoot.json" and not (d / f.name).exists():
                os.symlink(f, d / f.name)
        (d / "shoot.json").write_text(json.dumps(doc, allow_nan=True))
    d = lib / "shoot_broken_json"
    d.mkdir(exist_ok=True)
    (d / "shoot.json").write_text('{"exposures": ')
    d = lib / "shoot_none"
    d.mkdir(exist_ok=True)
