"""``iblkit calibrate reflectance``: a painted sample against a standard in one linear image (§6.2.1).

The image is made here with the chapter's numbers: gray paint of reflectance (0.32, 0.333, 0.346)
next to a reflectance standard (≈ 100 %, or a MacBeth white patch at 86 %), both under the same
smooth light, with sensor noise.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from iblkit.cli import main
from iblkit.io import write_image

PAINT = np.array([0.32, 0.333, 0.346])


def _photo(path, standard):
    rng = np.random.default_rng(5)
    y, x = np.mgrid[0:40, 0:80]
    light = 900.0 * (1 + 0.05 * np.sin(y / 13.0))[..., None] * np.array([1.0, 0.95, 0.8])   # same in both halves
    refl = np.where((x < 40)[..., None], PAINT, np.asarray(standard, float))
    img = rng.poisson(light * refl * 40) / 40.0                     # shot noise
    write_image(path, img.astype(np.float32))
    return path


@pytest.mark.parametrize("standard, flags", [(1.0, []), (0.86, ["--macbeth-white"]),
                                             ([0.9, 0.8, 0.7], ["--standard-reflectance", "0.9,0.8,0.7"])])
def test_reflectance_from_the_cli(tmp_path, capsys, standard, flags):
    img = _photo(tmp_path / "paint.exr", standard)
    cal = tmp_path / "cal.json"
    cal.write_text(json.dumps({"lens_ratio": [1.5, 1.5, 1.5]}))       # an earlier `calibrate lens`
    rc = main(["calibrate", "reflectance", str(img), "--sample", "5,5,30,30", "--standard", "45,5,30,30", *flags,
               "--write", str(cal), "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["key"] == "gray_reflectance"
    np.testing.assert_allclose(out["value"], PAINT, rtol=3e-3)
    doc = json.loads(cal.read_text())
    np.testing.assert_allclose(doc["gray_reflectance"], PAINT, rtol=3e-3)
    assert doc["lens_ratio"] == [1.5, 1.5, 1.5]                      # other keys kept


def test_human_readable_line_and_bad_region(tmp_path, capsys):
    img = _photo(tmp_path / "paint.exr", 1.0)
    assert main(["calibrate", "reflectance", str(img), "--sample", "5,5,30,30", "--standard", "45,5,30,30"]) == 0
    line = capsys.readouterr().out
    vals = [float(v) for v in line.split(":")[1].split(",")]
    np.testing.assert_allclose(vals, PAINT, atol=1.5e-3)
    rc = main(["calibrate", "reflectance", str(img), "--sample", "5,5,30,30", "--standard", "70,5,30,30"])
    err = capsys.readouterr().err
    assert rc != 0 and "Traceback" not in err and "paint.exr" in err
