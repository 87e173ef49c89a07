import json

import numpy as np
import pytest

from iblkit.cli import main
from iblkit.io import write_image

from .conftest import sky_map


@pytest.fixture()
def probe(tmp_path):
    p = tmp_path / "sky.exr"
    write_image(p, sky_map(32, 64))
    return p


@pytest.mark.parametrize("method", ["median-cut", "variance", "kmeans"])
def test_methods(tmp_path, probe, method, capsys):
    out = tmp_path / f"out-{method}"
    assert main(["lights", str(probe), "--out", str(out), "--method", method, "--count", "24", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["lights"] == 24 and summary["power_error"] < 1e-3
    doc = json.loads((out / "lights.json").read_text())
    assert len(doc["lights"]) == 24 and doc["method"] == method
    for f in ("lights.rad", "lights_mitsuba.xml", "labels.exr", "labels_preview.png"):
        assert (out / f).is_file()


def test_sources_and_combined(tmp_path, probe, capsys):
    out = tmp_path / "src"
    assert main(["lights", str(probe), "--out", str(out), "--sources", "--threshold", "20x", "--quiet"]) == 0
    doc = json.loads((out / "lights.json").read_text())
    assert doc["residual_map"] == "residual.exr" and all(x["illum"] for x in doc["lights"])
    out2 = tmp_path / "both"
    assert main(["lights", str(probe), "--out", str(out2), "--sources", "--count", "8", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    doc = json.loads((out2 / "lights.json").read_text())
    assert doc["residual_map"] is None and s["power_error"] < 1e-3
    assert sum(x["illum"] for x in doc["lights"]) == s["area_lights"] and len(doc["lights"]) == s["area_lights"] + 8


def test_regions_file(tmp_path, probe):
    r = tmp_path / "regions.json"
    r.write_text(json.dumps({"regions": [{"polygon": [[40, 5], [50, 5], [50, 12], [40, 12]]}]}))
    out = tmp_path / "reg"
    assert main(["lights", str(probe), "--out", str(out), "--regions", str(r), "--quiet"]) == 0
    doc = json.loads((out / "lights.json").read_text())
    assert len(doc["lights"]) == 1 and doc["lights"][0]["pixels"] == 70


def _fails(args, capsys, match):
    code = main(args)
    err = capsys.readouterr().err
    assert code == 2, err
    assert match in err and "Traceback" not in err


@pytest.mark.parametrize("count,match", [("0", "at least 1"), (str(32 * 64 + 1), "cannot make")])
def test_bad_counts(tmp_path, probe, capsys, count, match):
    out = tmp_path / "bad"
    _fails(["lights", str(probe), "--out", str(out), "--count", count], capsys, match)
    assert not out.exists()


def test_bad_maps(tmp_path, capsys):
    z = tmp_path / "zero.exr"
    write_image(z, np.zeros((16, 32, 3), np.float32))
    _fails(["lights", str(z), "--out", str(tmp_path / "o1")], capsys, "no light")
    n = tmp_path / "nan.exr"
    a = sky_map(16, 32)
    a[3, 4] = np.nan
    write_image(n, a)
    _fails(["lights", str(n), "--out", str(tmp_path / "o2")], capsys, "NaN")
    assert not (tmp_path / "o1").exists() and not (tmp_path / "o2").exists()


def test_regions_outside(tmp_path, probe, capsys):
    r = tmp_path / "regions.json"
    r.write_text(json.dumps({"regions": [[[60, 5], [70, 5], [70, 12]]]}))
    _fails(["lights", str(probe), "--out", str(tmp_path / "o"), "--regions", str(r)], capsys, "outside")
    assert not (tmp_path / "o").exists()


def test_missing_probe(tmp_path, capsys):
    _fails(["lights", str(tmp_path / "nope.exr"), "--out", str(tmp_path / "o")], capsys, "not found")
