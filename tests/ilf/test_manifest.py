"""The manifest + mosaic layout: reading ilf-dev, round trips, the probe folder, and bad input."""
import json
import shutil

import numpy as np
import pytest

from iblkit.errors import IblkitError
from iblkit.ilf.manifest import read_ilf, write_ilf, write_probe_folder
from tests.ilf.conftest import make_field


def test_reads_ilf_dev_from_its_manifest(ilf_dev):
    doc = json.loads((ilf_dev / "ilf.json").read_text())
    f = read_ilf(ilf_dev / "ilf.json")
    assert (f.n_i, f.n_j) == (doc["grid"]["n_i"], doc["grid"]["n_j"])
    assert f.tile == doc["mosaic"]["tile_size_px"] and f.mosaic.dtype == np.float32
    pos = f.positions()
    assert np.allclose(pos[0, 0], doc["grid"]["first_probe"]) and np.allclose(pos[-1, -1], doc["grid"]["last_probe"])
    # an all-zero tile is data (probes outside every beam), not a missing tile
    assert (f.tiles().max(axis=(2, 3, 4)) == 0).any()


def _plate_pixels(ilf_dev, points):
    """Plate radiance at world points on the table, through the scene camera (pinhole, row 0 = top)."""
    from iblkit.io import read_image
    cam = json.loads((ilf_dev / "scene.json").read_text())["camera"]
    plate = read_image(ilf_dev / "plate.exr")
    o = np.array(cam["position"])
    fw = np.array(cam["look_at"]) - o
    fw /= np.linalg.norm(fw)
    r = np.cross(fw, cam["up"])
    r /= np.linalg.norm(r)
    u = np.cross(r, fw)
    th = np.tan(np.radians(cam["vfov_deg"]) / 2)
    W, H = cam["width"], cam["height"]
    v = points - o
    z = v @ fw
    col = ((v @ r) / z / (th * W / H) + 1) / 2 * W - 0.5
    row = (1 - (v @ u) / z / th) / 2 * H - 0.5
    ok = (col > 1) & (col < W - 2) & (row > 1) & (row < H - 2)
    ci, ri = np.clip(np.rint(col).astype(int), 0, W - 1), np.clip(np.rint(row).astype(int), 0, H - 1)
    return plate[ri, ci], ok


def test_probe_irradiance_matches_the_plate(ilf_dev):
    """Each probe's cosine-weighted integral (our fisheye solid angles and directions) against the
    Cycles plate of the Lambertian 0.5 table: L = 0.5/π · E (dev README: median 1.004)."""
    f = read_ilf(ilf_dev / "ilf.json")
    E = f.irradiance()
    pts = f.positions().reshape(-1, 3).copy()
    pts[:, 1] = 0.0
    pl, ok = _plate_pixels(ilf_dev, pts)
    lum = np.array([0.2126, 0.7152, 0.0722])
    pred, seen = 0.5 / np.pi * E.reshape(-1, 3) @ lum, pl @ lum
    sel = ok & (seen > 0.05 * seen.max())
    assert sel.sum() > 100
    ratio = pred[sel] / seen[sel]
    assert abs(np.median(ratio) - 1.0) < 0.02
    assert np.percentile(ratio, 10) > 0.85 and np.percentile(ratio, 90) < 1.1


def test_round_trip_and_folder(tmp_path):
    rng = np.random.default_rng(3)
    f = make_field(rng.uniform(0, 2, (3, 4)), tile=8, spacing=(0.02, 0.03), origin=(0.1, 0.5, -0.2))
    f.mosaic *= rng.uniform(0.5, 1.5, f.mosaic.shape).astype(np.float32)
    write_ilf(f, tmp_path / "out" / "ilf.json")
    g = read_ilf(tmp_path / "out" / "ilf.json")
    assert np.array_equal(g.mosaic, f.mosaic) and g.spacing == (0.02, 0.03)
    assert np.allclose(g.positions(), f.positions())
    csv = write_probe_folder(g, tmp_path / "folder")
    lines = csv.read_text().splitlines()
    assert lines[0] == "file,x,y,z" and len(lines) == 1 + 12
    from iblkit.io import read_image
    name, x, y, z = lines[1 + 4 + 2].split(",")        # j = 1, i = 2
    assert np.allclose([float(x), float(y), float(z)], f.positions()[1, 2], atol=1e-8)
    assert np.array_equal(read_image(tmp_path / "folder" / name), f.probe(2, 1))


def test_downsampling_keeps_each_probes_power():
    rng = np.random.default_rng(4)
    f = make_field(np.ones((2, 2)), tile=32)
    f.mosaic *= rng.uniform(0, 4, f.mosaic.shape).astype(np.float32)
    g = f.downsampled(8)
    assert g.tile == 8
    p_f = np.einsum("jiyxc,yx->jic", f.tiles(), f.solid_angles())
    p_g = np.einsum("jiyxc,yx->jic", g.tiles(), g.solid_angles())
    assert np.allclose(p_f, p_g, rtol=1e-4)


@pytest.fixture
def dev_copy(ilf_dev, tmp_path):
    shutil.copy(ilf_dev / "ilf.json", tmp_path / "ilf.json")
    shutil.copy(ilf_dev / "ilf_mosaic.exr", tmp_path / "ilf_mosaic.exr")
    return tmp_path


def _edit(path, fn):
    doc = json.loads(path.read_text())
    fn(doc)
    path.write_text(json.dumps(doc))


def test_grid_times_tile_must_match_the_mosaic(dev_copy):
    _edit(dev_copy / "ilf.json", lambda d: d["grid"].update(n_i=d["grid"]["n_i"] - 1))
    with pytest.raises(IblkitError) as e:
        read_ilf(dev_copy / "ilf.json")
    assert "ilf.json" in str(e.value) and ("grid" in e.value.message or "mosaic" in e.value.message)
    _edit(dev_copy / "ilf.json", lambda d: (d["grid"].update(n_i=d["grid"]["n_i"] + 1),
                                            d["mosaic"].update(tile_size_px=d["mosaic"]["tile_size_px"] // 2)))
    with pytest.raises(IblkitError, match="tile"):
        read_ilf(dev_copy / "ilf.json")


def test_axes_must_be_orthonormal(dev_copy):
    _edit(dev_copy / "ilf.json", lambda d: d["plane"].update(axis_j=[0.0, 0.3, 1.0]))
    with pytest.raises(IblkitError, match="orthogonal|unit") as e:
        read_ilf(dev_copy / "ilf.json")
    assert "ilf.json" in str(e.value)


@pytest.mark.parametrize("bad", [np.nan, -1.0, np.inf])
def test_radiance_must_be_finite_and_non_negative(tmp_path, bad):
    f = make_field(np.ones((2, 2)), tile=8)
    write_ilf(f, tmp_path / "ilf.json")
    m = f.mosaic.copy()
    m[3, 3, 1] = bad
    from iblkit.io import write_image
    write_image(tmp_path / "ilf_mosaic.exr", m)
    with pytest.raises(IblkitError, match="NaN|negative|infinite") as e:
        read_ilf(tmp_path / "ilf.json")
    assert "ilf_mosaic.exr" in str(e.value)


def test_writer_refuses_a_bad_field_and_writes_nothing(tmp_path):
    f = make_field(np.ones((2, 2)), tile=8)
    f.mosaic[0, 0, 0] = -2.0
    with pytest.raises(IblkitError, match="negative"):
        write_ilf(f, tmp_path / "ilf.json")
    assert list(tmp_path.iterdir()) == []
