"""Every command against bad input, through the CLI's entry point (in-process).

Each case asserts: a non-zero exit (the documented code), one error message that names the
file or flag at fault, no traceback, no file left behind, inputs unchanged, and a time limit;
then the same with ``--json``: one strict JSON object ``{"error": {file, message, hint, exit_code}}``.
Signal and permission cases run as subprocesses in test_signals.py.
"""
from __future__ import annotations

import hashlib
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from _inputs import SHOOT, make_library, variant

TIME_LIMIT_S = 20.0


@dataclass
class Case:
    id: str
    argv: list
    needle: str            # a file name or flag the message must name
    code: int = 2
    setup: dict = field(default_factory=dict)  # {name in the case folder: JSON document or b"bytes"}
    shoot: bool = False    # needs the shared sun-dev shoot
    owner: str | None = None  # a known failure in a module this suite does not own (strict xfail)


CASES: list[Case] = []


def case(id, argv, needle, **kw):
    CASES.append(Case(id, argv.split() if isinstance(argv, str) else argv, needle, **kw))


# --------------------------------------------------------------------------- numeric flags, every command

BASE = {
    "render": "render {lib}/scene.json --out {tmp}/o.exr",
    "composite": "composite {lib}/cscene.json --out {tmp}/c",
    "assemble": "assemble {lib}/f0.tif {lib}/f1.tif {lib}/f2.tif --times 1,1/2,1/4 --out {tmp}/h.exr",
    "sun": "sun --probe {lib}/ball.exr --diffuse {lib}/gray.exr --reflectance 0.3 --out {tmp}/s",
    "lights": "lights {lib}/ll.exr --sources --out {tmp}/l",
    "convert": "convert {lib}/ll.exr {tmp}/o.exr --to cube",
    "demo": "demo --out {tmp}/d",
    "calibrate": "calibrate reflectance {lib}/ll.exr --sample 0,0,2,2 --standard 5,3,1,1",
}
INF = None
# (command, flag, kind, lo, hi, lo_open, hi_open); kind: int, real, or n for n comma-separated numbers ("13": 1 or 3)
FLAGS = [
    ("render", "--spp", "int", 1, 2 ** 24, 0, 0), ("render", "--seed", "int", 0, 32767, 0, 0),
    ("render", "--max-depth", "depth", 1, 1024, 0, 0), ("render", "--time", "real", 0, 2592000, 1, 0),
    ("composite", "--spp", "int", 1, 2 ** 24, 0, 0), ("composite", "--albedo-spp", "int", 1, 2 ** 24, 0, 0),
    ("composite", "--seed", "int", 0, 32767, 0, 0), ("composite", "--max-depth", "depth", 1, 1024, 0, 0),
    ("composite", "--downsample", "int", 1, 64, 0, 0), ("composite", "--albedo-iterations", "int", 0, 16, 0, 0),
    ("composite", "--max-albedo-violation", "real", 0, 1, 0, 0),
    ("assemble", "--lambda", "real", 0, 1e6, 1, 0), ("assemble", "--samples", "int", 16, 100000, 0, 0),
    ("assemble", "--gain", "real", 0, 1e6, 1, 0), ("assemble", "--read-noise", "real", 0, 1e6, 0, 0),
    ("assemble", "--black", "13", 0, INF, 0, 0), ("assemble", "--saturation", "13", 0, INF, 1, 0),
    ("assemble", "--exposure", "real", -64, 64, 0, 0),
    ("sun", "--sun-diameter", "real", 0, 20, 1, 0), ("sun", "--lat", "real", -90, 90, 0, 0),
    ("sun", "--lon", "real", -180, 180, 0, 0), ("sun", "--north-yaw", "real", -360, 360, 0, 0),
    ("sun", "--integration-size", "int", 0, 4096, 0, 0), ("sun", "--reflectance", "13", 0, 1, 1, 0),
    ("sun", "--mirror-reflectivity", "13", 0, 1, 1, 0), ("sun", "--lens-ratio", "13", 0, 1e6, 1, 0),
    ("sun", "--direction", "3", INF, INF, 0, 0),
    ("lights", "--count", "int", 1, INF, 0, 0), ("lights", "--min-pixels", "int", 1, 2 ** 30, 0, 0),
    ("lights", "--grow", "int", 0, 1024, 0, 0),
    ("convert", "--supersample", "int", 1, 64, 0, 0), ("convert", "--radius", "real", 0, INF, 1, 0),
    ("convert", "--hidden-deg", "real", 0, 90, 0, 1), ("convert", "--exposure", "real", -64, 64, 0, 0),
    ("convert", "--rotate", "3", INF, INF, 0, 0), ("convert", "--matrix", "9", INF, INF, 0, 0),
    ("convert", "--center", "2", INF, INF, 0, 0),
    ("demo", "--spp", "int", 1, 2 ** 24, 0, 0), ("demo", "--seed", "int", 0, 32767, 0, 0),
    ("calibrate", "--standard-reflectance", "13", 0, 1, 1, 0),
]


def _bad_values(kind, lo, hi, lo_open, hi_open):
    vals = {"text": "abc", "empty": "", "nan": "nan"}
    if kind in ("int", "depth"):
        vals["fraction"] = "1.5"
        vals["below"] = str(lo - 1) if kind == "int" else "0"
        if kind == "depth":
            vals["below2"] = "-2"
        if hi is not None:
            vals["above"] = str(hi + 1)
            vals["huge"] = "99999999999999999999"
    elif kind == "real":
        vals.update(inf="inf", minus_inf="-inf")
        if lo is not None:
            vals["below"] = f"{lo:g}" if lo_open else f"{lo - 1:g}"
        if hi is not None:
            vals["above"] = f"{hi:g}" if hi_open else f"{hi + max(1, abs(hi)):g}"
    else:
        n = 3 if kind == "13" else int(kind)
        ok = "0.5" if (lo is not None and hi is not None and hi <= 1) else "1"
        vals["count"] = ",".join([ok] * (n + 1)) if kind != "13" else f"{ok},{ok}"
        vals["nan_inside"] = ",".join([ok] * (n - 1) + ["nan"])
        vals["inf_inside"] = ",".join(["inf"] + [ok] * (n - 1))
        if lo is not None:
            vals["below"] = ",".join([f"{lo:g}" if lo_open else f"{lo - 1:g}"] + [ok] * (n - 1))
        if hi is not None:
            vals["above"] = ",".join([ok] * (n - 1) + [f"{hi + max(1, abs(hi)):g}"])
    return vals


for cmd, flag, kind, lo, hi, lo_open, hi_open in FLAGS:
    for name, value in _bad_values(kind, lo, hi, lo_open, hi_open).items():
        argv = BASE[cmd].split()
        argv.insert(2 if cmd == "calibrate" else 1, f"{flag}={value}")
        case(f"{cmd}{flag}={name}", argv, flag)

for name, value in {"text": "abc", "negative": "-3", "nan": "nan", "nan_multiple": "nanx", "zero_multiple": "0x",
                    "inf": "inf"}.items():
    case(f"lights--threshold={name}", f"lights {{lib}}/ll.exr --sources --threshold={value} --out {{tmp}}/l",
         "--threshold")
for name, value in {"zero": "0x5", "text": "big", "one": "1", "too_many_px": "200000", "huge": "9999999x2",
                    "float": "1.5x3"}.items():
    case(f"convert--size={name}", f"convert {{lib}}/ll.exr {{tmp}}/o.exr --to latlong --size={value}", "--size")

# --------------------------------------------------------------------------- image inputs, every reader

BAD_IMAGES = {"missing": "nope.exr", "empty": "empty.exr", "truncated": "trunc.exr", "text": "text.exr",
              "text_png": "text.png", "folder": "folder.exr", "extension": "image.xyz"}
for name, f in BAD_IMAGES.items():
    case(f"convert-input-{name}", f"convert {{lib}}/{f} {{tmp}}/o.exr --to latlong", f)
    case(f"lights-probe-{name}", f"lights {{lib}}/{f} --out {{tmp}}/l", f)
    case(f"assemble-frame-{name}", f"assemble {{lib}}/f0.tif {{lib}}/{f} {{lib}}/f2.tif --times 1,1/2,1/4 "
                                   f"--out {{tmp}}/h.exr", f)
    case(f"sun-probe-{name}", f"sun --probe {{lib}}/{f} --diffuse {{lib}}/gray.exr --reflectance 0.3 --out {{tmp}}/s", f)
    case(f"sun-diffuse-{name}", f"sun --probe {{lib}}/ball.exr --diffuse {{lib}}/{f} --reflectance 0.3 "
                                f"--out {{tmp}}/s", f)
    case(f"calibrate-mirror-{name}", f"calibrate mirror {{lib}}/{f} --direct 0,0,2,2 --reflected 4,4,2,2", f)
    case(f"calibrate-lens-{name}", f"calibrate lens {{lib}}/ll.exr {{lib}}/{f} --region 0,0,4,4", f)
    case(f"render-envfile-{name}", "render {tmp}/s.json --out {tmp}/o.exr", f,
         setup={"s.json": "scene:environment.file=" + f})
case("convert-nan", "convert {lib}/nan.exr {tmp}/o.exr --to cube", "nan.exr")
case("convert-negative", "convert {lib}/neg.exr {tmp}/o.exr --to cube", "neg.exr")
case("lights-nan", "lights {lib}/nan.exr --out {tmp}/l", "nan.exr")
case("sun-probe-not-square", "sun --probe {lib}/rect.exr --diffuse {lib}/gray.exr --reflectance 0.3 --out {tmp}/s",
     "rect.exr")
case("sun-probe-mask-missing", "sun --probe {lib}/ball.exr --diffuse {lib}/gray.exr --reflectance 0.3 "
                               "--probe-mask {lib}/nope.png --out {tmp}/s", "nope.png")
case("sun-probe-mask-size", "sun --probe {lib}/ball.exr --diffuse {lib}/gray.exr --reflectance 0.3 "
                            "--probe-mask {lib}/small.tif --out {tmp}/s", "small.tif")
case("assemble-frame-sizes", "assemble {lib}/f0.tif {lib}/small.tif {lib}/f2.tif --times 1,1/2,1/4 --out {tmp}/h.exr",
     "small.tif")
case("calibrate-mirror-8bit", "calibrate mirror {lib}/eight.png --direct 0,0,2,2 --reflected 4,4,2,2", "eight.png")

# --------------------------------------------------------------------------- other inputs: text, JSON, CSV

case("assemble-times-count", "assemble {lib}/f0.tif {lib}/f1.tif {lib}/f2.tif --times 1,1/2 --out {tmp}/h.exr",
     "--times")
case("assemble-times-text", "assemble {lib}/f0.tif {lib}/f1.tif {lib}/f2.tif --times 1,fast,1/4 --out {tmp}/h.exr",
     "fast")
case("assemble-times-zero", "assemble {lib}/f0.tif {lib}/f1.tif {lib}/f2.tif --times 0,1/2,1/4 --out {tmp}/h.exr",
     "0")
case("assemble-times-negative", "assemble {lib}/f0.tif {lib}/f1.tif {lib}/f2.tif --times=-1,1/2,1/4 "
                                "--out {tmp}/h.exr", "-1")
case("assemble-times-file-missing", "assemble {lib}/f0.tif {lib}/f1.tif {lib}/f2.tif --times @{lib}/nope.txt "
                                    "--out {tmp}/h.exr", "nope.txt")
case("assemble-times-file-bad", "assemble {lib}/f0.tif {lib}/f1.tif {lib}/f2.tif --times @{lib}/times_bad.txt "
                                "--out {tmp}/h.exr", "times_bad.txt")
case("assemble-response-missing", "assemble {lib}/f0.tif {lib}/f1.tif {lib}/f2.tif --times 1,1/2,1/4 "
                                  "--response {lib}/nope.json --out {tmp}/h.exr", "nope.json")
case("assemble-response-bad", "assemble {lib}/f0.tif {lib}/f1.tif {lib}/f2.tif --times 1,1/2,1/4 "
                              "--response {lib}/response_bad.json --out {tmp}/h.exr", "response_bad.json")
case("assemble-response-typo", "assemble {lib}/f0.tif {lib}/f1.tif {lib}/f2.tif --times 1,1/2,1/4 "
                               "--response debevic --out {tmp}/h.exr", "debevic")
for name in ("cal_bad.json", "cal_none.json", "nope.json", "bad.json", "list.json", "empty.json"):
    case(f"assemble-calibration-{name}", f"assemble {{lib}}/f0.tif {{lib}}/f1.tif {{lib}}/f2.tif --times 1,1/2,1/4 "
                                         f"--calibration {{lib}}/{name} --out {{tmp}}/h.exr", name)
    case(f"convert-calibration-{name}", f"convert {{lib}}/ll.exr {{tmp}}/o.exr --to cube --calibration {{lib}}/{name}",
         name)
for name, value in {"text": "1,x,1", "zero": "0", "nan": "nan", "negative": "1,-1,1", "count": "1,1"}.items():
    case(f"assemble--scale={name}", f"assemble {{lib}}/f0.tif {{lib}}/f1.tif {{lib}}/f2.tif --times 1,1/2,1/4 "
                                    f"--scale={value} --out {{tmp}}/h.exr", "scale")
    case(f"convert--scale={name}", f"convert {{lib}}/ll.exr {{tmp}}/o.exr --to cube --scale={value}", "scale")
case("assemble-black-above-saturation", "assemble {lib}/f0.tif {lib}/f1.tif {lib}/f2.tif --times 1,1/2,1/4 "
                                        "--black 0.6 --saturation 0.5 --out {tmp}/h.exr", "--saturation")
case("assemble-save-response-linear", "assemble {lib}/f0.tif {lib}/f1.tif {lib}/f2.tif --times 1,1/2,1/4 "
                                      "--response linear --save-response {tmp}/r.json --out {tmp}/h.exr",
     "--save-response")
case("assemble-exposure-without-preview", "assemble {lib}/f0.tif {lib}/f1.tif {lib}/f2.tif --times 1,1/2,1/4 "
                                          "--exposure 1 --out {tmp}/h.exr", "--exposure")
for name in ("nope.json", "regions_bad.json", "regions_empty.json", "bad.json"):
    case(f"lights-regions-{name}", f"lights {{lib}}/ll.exr --regions {{lib}}/{name} --out {{tmp}}/l", name)
case("lights-threshold-without-sources", "lights {lib}/ll.exr --threshold 20x --out {tmp}/l", "--threshold")
case("lights-grow-without-sources", "lights {lib}/ll.exr --grow 3 --out {tmp}/l", "--grow")
case("lights-format-typo", "lights {lib}/ll.exr --format latlon --out {tmp}/l", "latlon")
case("lights-count-over-pixels", "lights {lib}/ll.exr --count 100000 --method kmeans --out {tmp}/l", "100000")
case("convert-from-wrong-shape", "convert {lib}/ll.exr {tmp}/o.exr --from cube --to latlong", "ll.exr")
case("convert-to-typo", "convert {lib}/ll.exr {tmp}/o.exr --to latlon", "latlon")
case("convert-convention-typo", "convert {lib}/ll.exr {tmp}/o.exr --to latlong --to-convention unity", "unity")
case("convert-from-convention-typo", "convert {lib}/ll.exr {tmp}/o.exr --to cube --from latlong "
                                     "--from-convention unity", "unity")
case("convert-no-to", "convert {lib}/ll.exr {tmp}/o.exr", "--to")
case("convert-center-alone", "convert {lib}/ll.exr {tmp}/o.exr --to cube --center 1,2", "--radius")
case("convert-radius-alone", "convert {lib}/ll.exr {tmp}/o.exr --to cube --radius 5", "--center")
case("convert-center-without-crop", "convert {lib}/ll.exr {tmp}/o.exr --to cube --center 1,2 --radius 3",
     "--crop-ball")
case("convert-rotate-and-matrix", "convert {lib}/ll.exr {tmp}/o.exr --to cube --rotate 1,2,3 "
                                  "--matrix 1,0,0,0,1,0,0,0,1", "--matrix")
case("convert-improper-matrix", "convert {lib}/ll.exr {tmp}/o.exr --to cube --matrix 1,0,0,0,1,0,0,0,-1", "rotation")
case("convert-crop-nonsquare-size", "convert {lib}/ball.exr {tmp}/o.exr --crop-ball --center 16,16 --radius 15 "
                                    "--size 20x10", "--size")
case("convert-half-overflow", "convert {tmp}/big.exr {tmp}/o.exr --to cube --half", "o.exr",
     setup={"big.exr": "image:1e6"})
case("convert-size-too-large", "convert {lib}/ll.exr {tmp}/o.exr --to latlong --size 131072x65536", "--size")
case("calibrate-region-outside", "calibrate reflectance {lib}/ll.exr --sample 100,100,5,5 --standard 0,0,2,2",
     "ll.exr")
case("calibrate-region-text", "calibrate reflectance {lib}/ll.exr --sample a,b,c,d --standard 0,0,2,2", "a,b,c,d")
case("calibrate-region-empty", "calibrate reflectance {lib}/ll.exr --sample 0,0,0,0 --standard 0,0,2,2", "0,0,0,0")
case("calibrate-mirror-above-one", "calibrate mirror {lib}/ll.exr --direct 10,10,2,2 --reflected 5,3,1,1",
     "ll.exr", code=3)
case("calibrate-reflectance-above-one", "calibrate reflectance {lib}/ll.exr --sample 5,3,1,1 --standard 10,10,2,2",
     "ll.exr", code=3)
case("calibrate-key", "calibrate reflectance {lib}/ll.exr --sample 0,0,2,2 --standard 4,4,2,2 --key lens",
     "--key")
case("calibrate-macbeth-and-standard", "calibrate reflectance {lib}/ll.exr --sample 0,0,2,2 --standard 5,3,1,1 "
                                       "--macbeth-white --standard-reflectance 0.9", "--standard-reflectance")
case("calibrate-no-kind", "calibrate", "KIND")
case("calibrate-kind-typo", "calibrate mirrors {lib}/ll.exr", "mirrors")
case("unknown-command", "rendr {lib}/scene.json", "rendr")
case("sun-no-inputs", "sun --out {tmp}/s", "--probe")
case("sun-no-reflectance", "sun --probe {lib}/ball.exr --diffuse {lib}/gray.exr --out {tmp}/s", "--reflectance")
case("sun-shoot-and-probe", "sun --shoot {lib}/shoot_none --probe {lib}/ball.exr --out {tmp}/s", "--shoot")
case("sun-time-alone", "sun --probe {lib}/ball.exr --diffuse {lib}/gray.exr --reflectance 0.3 "
                       "--time 2003-06-21T10:30:00 --out {tmp}/s", "--time")
case("sun-time-text", "sun --probe {lib}/ball.exr --diffuse {lib}/gray.exr --reflectance 0.3 --time yesterday "
                      "--lat 40 --lon 3 --out {tmp}/s", "--time")
for name, value in {"text": "abc", "count": "1,2", "nan": "nan", "improper": "1,0,0,0,1,0,0,0,-1"}.items():
    case(f"sun--rotate={name}", f"sun --probe {{lib}}/ball.exr --diffuse {{lib}}/gray.exr --reflectance 0.3 "
                                f"--rotate={value} --out {{tmp}}/s", "--rotate")
case("sun-direction-zero", "sun --probe {lib}/ball.exr --diffuse {lib}/gray.exr --reflectance 0.3 "
                           "--direction 0,0,0 --out {tmp}/s", "--direction")

# --------------------------------------------------------------------------- shoot folders (shoot.json strict)

SHOOTS = {"typo": "saturaton_dn", "cal_typo": "lens_raito", "neg_time": "probe_t0250.tif", "nan_sat": "saturation_dn",
          "black_above": "black_level_dn", "no_exposures": "exposures", "missing_frame": "probe_t0001.tif",
          "bad_diameter": "sun_diameter_deg", "broken_json": "shoot.json", "none": "shoot_none"}
for name, needle in SHOOTS.items():
    case(f"sun-shoot-{name}", f"sun --shoot {{lib}}/shoot_{name} --out {{tmp}}/s", needle, shoot=True)
    case(f"composite-shoot-{name}", f"composite --shoot {{lib}}/shoot_{name} --out {{tmp}}/c", needle, shoot=True)
    case(f"demo-shoot-{name}", f"demo --shoot {{lib}}/shoot_{name} --out {{tmp}}/d", needle, shoot=True)

# --------------------------------------------------------------------------- scene files (render schema)

RENDER_SCENES = {
    "width-nan": ("camera.width", float("nan")), "width-negative": ("camera.width", -8),
    "width-zero": ("camera.width", 0), "width-text": ("camera.width", "abc"), "width-fraction": ("camera.width", 8.5),
    "height-null": ("camera.height", None), "vfov-zero": ("camera.vfov_deg", 0), "vfov-180": ("camera.vfov_deg", 180),
    "vfov-nan": ("camera.vfov_deg", float("nan")), "camera-typo": ("camera.widht", 8),
    "position-short": ("camera.position", [0, 1]), "position-nan": ("camera.position", [0, float("nan"), 1]),
    "look-at-position": ("camera.look_at", [0, 0, 10]), "spp-text": ("render.spp", "abc"),
    "spp-negative": ("render.spp", -4), "max-depth-text": ("render.max_depth", "abc"),
    "max-depth-zero": ("render.max_depth", 0), "seed-negative": ("render.seed", -1),
    "render-typo": ("render.sppp", 4), "top-typo": ("objcts", []), "mapping-typo": ("environment.mapping", "latlon"),
    "strength-nan": ("environment.strength", float("nan")), "strength-negative": ("environment.strength", -1),
    "material-typo": ("objects.0.material.type", "difuse"),
    "reflectance-nan": ("objects.0.material.reflectance", [0.5, float("nan"), 0.5]),
    "radius-negative": ("objects.0.sphere.radius", -1), "radius-nan": ("objects.0.sphere.radius", float("nan")),
    "no-camera": ("camera", ...), "sun-zero": ("sun", {"direction": [0, 0, 0], "diameter_deg": 0.53,
                                                        "radiance": [1, 1, 1]}),
}
for name, (path, value) in RENDER_SCENES.items():
    case(f"render-scene-{name}", "render {tmp}/s.json --out {tmp}/o.exr", "s.json",
         setup={"s.json": ("scene", path, value)})
case("render-scene-missing", "render {lib}/nope.json --out {tmp}/o.exr", "nope.json")
for name in ("empty.json", "bad.json", "list.json", "text.exr"):
    case(f"render-scene-file-{name}", f"render {{lib}}/{name} --out {{tmp}}/o.exr", name)
case("render-scene-huge-camera", "render {tmp}/s.json --out {tmp}/o.exr", "s.json",
     setup={"s.json": ("scene", "camera", {"position": [0, 0, 10], "look_at": [0, 0, 0], "vfov_deg": 20,
                                           "width": 32768, "height": 32768})})
case("render-spp-runaway", "render {tmp}/s.json --out {tmp}/o.exr --spp 16777216", "--spp",
     setup={"s.json": ("scene", "camera", {"position": [0, 0, 10], "look_at": [0, 0, 0], "vfov_deg": 20,
                                           "width": 256, "height": 256})})

COMPOSITE_SCENES = {  # (key, value, the file the message must name)
    "ground-typo": ("ground_plane.nromal", [0, 1, 0], "cs.json"),
    "max-depth-text": ("render.max_depth", "abc", "cs.json"), "width-nan": ("camera.width", float("nan"), "cs.json"),
    "plate-missing": ("plate", "nope.exr", "nope.exr"), "plate-text": ("plate", "text.exr", "text.exr"),
    "composite-spp-text": ("composite.spp", "many", "cs.json"), "composite-typo": ("composite.sp", 4, "cs.json"),
    "mesh-missing": ("objects.0.mesh", "nope.obj", "nope.obj"), "no-plate": ("plate", ..., "cs.json"),
    "env-missing": ("environment.file", "nope.exr", "nope.exr"),
}
for name, (path, value, needle) in COMPOSITE_SCENES.items():
    case(f"composite-scene-{name}", "composite {tmp}/cs.json --out {tmp}/c", needle,
         setup={"cs.json": ("cscene", path, value), "plate.exr": "copy:plate.exr", "ball.exr": "copy:ball.exr",
                "text.exr": "copy:text.exr"})
case("composite-scene-missing", "composite {lib}/nope.json --out {tmp}/c", "nope.json")
case("composite-scene-bad-json", "composite {lib}/bad.json --out {tmp}/c", "bad.json")
case("composite-neither", "composite --out {tmp}/c", "--shoot")
case("composite-both", f"composite {{lib}}/cscene.json --shoot {SHOOT} --out {{tmp}}/c", "--shoot")
case("composite-points-bad", "composite {lib}/cscene.json --points {lib}/points.csv --out {tmp}/c", "points.csv")
case("composite-vanishing-bad", "composite {lib}/cscene.json --vanishing {lib}/vanishing.json --out {tmp}/c",
     "vanishing.json")
case("composite-downsample-not-divisor", "composite {lib}/cscene.json --downsample 7 --out {tmp}/c", "downsample")
case("composite-spp-runaway", f"composite --shoot {SHOOT} --spp 16777216 --out {{tmp}}/c", "--spp", shoot=True)
case("demo-spp-runaway", "demo --spp 16777216 --out {tmp}/d", "--spp")

# --------------------------------------------------------------------------- outputs

OUT_FILE_CMDS = {
    "render": "render {lib}/scene.json --out {out}",
    "convert": "convert {lib}/ll.exr {out} --to cube",
    "assemble": "assemble {lib}/f0.tif {lib}/f1.tif {lib}/f2.tif --times 1,1/2,1/4 --out {out}",
}
for cmd, line in OUT_FILE_CMDS.items():
    case(f"{cmd}-out-missing-folder", line.format(lib="{lib}", out="{tmp}/no/such/o.exr"), "no/such")
    case(f"{cmd}-out-is-folder", line.format(lib="{lib}", out="{lib}/folder.exr"), "folder.exr")
    case(f"{cmd}-out-extension", line.format(lib="{lib}", out="{tmp}/o.xyz"), "o.xyz")
    case(f"{cmd}-out-under-file", line.format(lib="{lib}", out="{lib}/ll.exr/o.exr"), "ll.exr")
case("render-out-png", "render {lib}/scene.json --out {tmp}/o.png", "o.png")
case("render-out-is-input", "render {lib}/scene.json --out {lib}/ll.exr", "ll.exr")
case("render-preview-is-out", "render {lib}/scene.json --out {tmp}/o.exr --preview {tmp}/o.exr", "--preview")
case("render-preview-jpg", "render {lib}/scene.json --out {tmp}/o.exr --preview {tmp}/p.jpg", "p.jpg")
case("render-preview-missing-folder", "render {lib}/scene.json --out {tmp}/o.exr --preview {tmp}/no/p.png", "no")
case("render-aov-typo", "render {lib}/scene.json --out {tmp}/o.exr --aov albedo,normals", "normals")
case("render-aov-is-input", "render {tmp}/s.json --out {tmp}/o.exr --aov albedo", "o.albedo.exr",
     setup={"s.json": ("scene", "environment.file", "o.albedo.exr"), "o.albedo.exr": "copy:ll.exr"})
case("convert-out-is-input", "convert {lib}/ll.exr {lib}/ll.exr --to latlong", "ll.exr")
case("convert-mask-is-out", "convert {lib}/ll.exr {tmp}/o.exr --to cube --mask-out {tmp}/o.exr", "--mask-out")
case("convert-mask-extension", "convert {lib}/ll.exr {tmp}/o.exr --to cube --mask-out {tmp}/m.xyz", "m.xyz")
case("convert-preview-exr", "convert {lib}/ll.exr {tmp}/o.exr --to cube --preview {tmp}/p.exr", "p.exr")
case("convert-preview-is-mask", "convert {lib}/ll.exr {tmp}/o.exr --to cube --mask-out {tmp}/m.png "
                                "--preview {tmp}/m.png", "--preview")
case("convert-exposure-without-preview", "convert {lib}/ll.exr {tmp}/o.exr --to cube --exposure 2", "--exposure")
case("assemble-out-png", "assemble {lib}/f0.tif {lib}/f1.tif {lib}/f2.tif --times 1,1/2,1/4 --out {tmp}/h.png",
     "h.png")
case("assemble-mask-is-out", "assemble {lib}/f0.tif {lib}/f1.tif {lib}/f2.tif --times 1,1/2,1/4 --out {tmp}/h.exr "
                             "--mask {tmp}/h.exr", "--mask")
case("assemble-mask-extension", "assemble {lib}/f0.tif {lib}/f1.tif {lib}/f2.tif --times 1,1/2,1/4 "
                                "--out {tmp}/h.exr --mask {tmp}/m.xyz", "m.xyz")
case("assemble-preview-exr", "assemble {lib}/f0.tif {lib}/f1.tif {lib}/f2.tif --times 1,1/2,1/4 --out {tmp}/h.exr "
                             "--preview {tmp}/p.exr", "p.exr")
case("assemble-plot-jpg", "assemble {lib}/f0.tif {lib}/f1.tif {lib}/f2.tif --times 1,1/2,1/4 --out {tmp}/h.exr "
                          "--response debevec --plot-response {tmp}/p.jpg", "p.jpg")
case("assemble-mask-is-frame", "assemble {lib}/f0.tif {lib}/f1.tif {lib}/f2.tif --times 1,1/2,1/4 "
                               "--out {tmp}/h.exr --mask {lib}/f1.tif", "f1.tif")
OUT_DIR_CMDS = {
    "composite": "composite {lib}/cscene.json --out {out}",
    "sun": "sun --probe {lib}/ball.exr --diffuse {lib}/gray.exr --reflectance 0.3 --out {out}",
    "lights": "lights {lib}/ll.exr --out {out}",
    "demo": "demo --out {out}",
}
for cmd, line in OUT_DIR_CMDS.items():
    case(f"{cmd}-out-is-file", line.format(lib="{lib}", out="{lib}/ll.exr"), "ll.exr")
    case(f"{cmd}-out-tree", line.format(lib="{lib}", out="{tmp}/a/b/c"), "a/b/c")
    case(f"{cmd}-out-under-file", line.format(lib="{lib}", out="{lib}/ll.exr/x"), "ll.exr")
case("demo-out-is-shoot", "demo --shoot {lib}/shoot_typo --out {lib}/shoot_typo", "shoot_typo", shoot=True)
case("demo-out-in-shoot", "demo --shoot {lib}/shoot_typo --out {lib}/shoot_typo/out", "shoot_typo", shoot=True)
case("composite-out-is-shoot", "composite --shoot {lib}/shoot_typo --out {lib}/shoot_typo", "shoot_typo", shoot=True)
case("composite-out-in-shoot", "composite --shoot {lib}/shoot_typo --out {lib}/shoot_typo/out", "shoot_typo",
     shoot=True)
case("calibrate-write-extension", "calibrate reflectance {lib}/ll.exr --sample 0,0,2,2 --standard 5,3,1,1 "
                                  "--write {tmp}/cal.txt", "cal.txt")
case("calibrate-write-missing-folder", "calibrate reflectance {lib}/ll.exr --sample 0,0,2,2 --standard 5,3,1,1 "
                                       "--write {tmp}/no/cal.json", "no")
case("calibrate-write-bad-existing", "calibrate reflectance {lib}/ll.exr --sample 0,0,2,2 --standard 5,3,1,1 "
                                     "--write {lib}/cal_bad.json", "cal_bad.json")
case("calibrate-write-folder", "calibrate reflectance {lib}/ll.exr --sample 0,0,2,2 --standard 5,3,1,1 "
                               "--write {lib}/folder.exr", "folder.exr")

# Known failures in modules this suite does not own, kept visible as strict xfails (they pass once fixed, and then
# the marker must go).
KNOWN: dict = {}


# --------------------------------------------------------------------------- the runner

@pytest.fixture(scope="session")
def library(tmp_path_factory):
    lib = tmp_path_factory.mktemp("bad_input_library")
    docs = make_library(lib)
    return lib, docs


def _snapshot(*roots) -> dict:
    """Every path under *roots* → (size, mtime, sha1 of small files): what must not change."""
    out = {}
    for root in roots:
        for dirpath, dirnames, filenames in os.walk(root):
            out[dirpath] = "dir"
            for f in filenames:
                p = os.path.join(dirpath, f)
                if os.path.islink(p):  # a link into the shared shoot: its target's size and time
                    st = os.stat(p)
                    out[p] = ("link", os.readlink(p), st.st_size, st.st_mtime_ns)
                    continue
                st = os.lstat(p)
                digest = None
                if os.path.isfile(p) and st.st_size < 1 << 20:
                    digest = hashlib.sha1(Path(p).read_bytes()).hexdigest()
                out[p] = (st.st_size, st.st_mtime_ns, digest)
    return out


def _materialise(c: Case, tmp: Path, lib: Path, docs: dict) -> None:
    import numpy as np
    from iblkit.io import write_image
    for name, spec in c.setup.items():
        target = tmp / name
        if isinstance(spec, tuple):
            base, path, value = spec
            target.write_text(json.dumps(variant(docs[base], path, value), allow_nan=True))
        elif spec.startswith("scene:"):
            path, value = spec[len("scene:"):].split("=")
            target.write_text(json.dumps(variant(docs["scene"], path, str(lib / value))))
        elif spec.startswith("copy:"):
            src = lib / spec[len("copy:"):]
            target.write_bytes(src.read_bytes())
        elif spec.startswith("image:"):
            write_image(target, np.full((16, 32, 3), float(spec[len("image:"):]), np.float32))


def _run(argv, capsys):
    from iblkit.cli import main
    t0 = time.perf_counter()
    rc = main(argv)
    seconds = time.perf_counter() - t0
    out, err = capsys.readouterr()
    return rc, out, err, seconds


def _params():
    for c in CASES:
        marks = [pytest.mark.xfail(strict=True, reason=KNOWN[c.id])] if c.id in KNOWN else []
        yield pytest.param(c, id=c.id, marks=marks)


@pytest.mark.parametrize("c", list(_params()))
def test_bad_input(c: Case, library, tmp_path, capsys, monkeypatch):
    lib, docs = library
    if c.shoot and not SHOOT.is_dir():
        if os.environ.get("CI"):
            pytest.fail(f"shared data missing: {SHOOT}")
        pytest.skip(f"shared shoot not found at {SHOOT}")
    work = tmp_path / "case"
    work.mkdir()
    monkeypatch.chdir(work)
    _materialise(c, work, lib, docs)
    argv = [a.replace("{lib}", str(lib)).replace("{tmp}", str(work)) for a in c.argv]
    before = _snapshot(lib, work)
    for as_json in (False, True):
        rc, out, err, seconds = _run(argv + (["--json"] if as_json else []), capsys)
        assert rc == c.code, f"exit {rc}, expected {c.code}\nstdout: {out}\nstderr: {err}"
        assert "Traceback" not in out + err
        assert seconds < TIME_LIMIT_S
        if as_json:
            def no_constants(name):
                raise AssertionError(f"bare {name} in the JSON output")
            doc = json.loads(out, parse_constant=no_constants)
            e = doc["error"]
            assert set(e) == {"file", "message", "hint", "exit_code"} and e["exit_code"] == rc
            text = f"{e['file'] or ''} {e['message']} {e['hint'] or ''}"
            assert "Traceback" not in err
        else:
            assert err.count("error:") == 1, err
            text = err
        assert c.needle in text, f"the message does not name {c.needle!r}:\n{text}"
        after = _snapshot(lib, work)
        assert after == before, f"files changed or left behind: {sorted(set(after.items()) ^ set(before.items()))[:6]}"


def test_the_suite_is_large_enough():
    commands = {c.argv[0] for c in CASES}
    assert len(CASES) >= 300 and len({c.id for c in CASES}) == len(CASES)
    assert commands >= {"render", "composite", "assemble", "sun", "lights", "convert", "demo", "calibrate"}
