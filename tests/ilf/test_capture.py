"""ILF capture from a folder + CSV of positions (and brackets per position); the grid finder."""
import numpy as np
import pytest

from iblkit.errors import IblkitError
from iblkit.ilf.capture import assemble_from_positions, grid_from_positions
from iblkit.ilf.manifest import read_ilf, write_probe_folder
from tests.ilf.conftest import make_field


def _grid(ni, nj, si, sj, R=np.eye(3), o=(0, 0, 0)):
    i, j = np.meshgrid(np.arange(ni), np.arange(nj))
    loc = np.stack([(i.ravel() - (ni - 1) / 2) * si, np.zeros(ni * nj), (j.ravel() - (nj - 1) / 2) * sj], 1)
    return loc @ R.T + np.asarray(o), i.ravel(), j.ravel()


def test_folder_round_trip_on_ilf_dev(ilf_dev, tmp_path):
    f = read_ilf(ilf_dev / "ilf.json")
    csv = write_probe_folder(f, tmp_path / "probes")
    g = assemble_from_positions(csv, "equidistant", image_right=f.image_right, image_up=f.image_up)
    assert (g.n_i, g.n_j) == (f.n_i, f.n_j) and np.allclose(g.spacing, f.spacing)
    assert np.allclose(g.positions(), f.positions(), atol=1e-9)
    assert np.array_equal(g.mosaic, f.mosaic)


def test_finds_a_rotated_rectangular_grid_in_any_row_order():
    a = np.radians(30)
    R = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    P, i, j = _grid(5, 3, 0.04, 0.025, R, o=(1.0, 0.3, -2.0))
    perm = np.random.default_rng(0).permutation(len(P))
    g = grid_from_positions(P[perm])
    assert {g["n_i"], g["n_j"]} == {5, 3}
    assert np.allclose(sorted(g["spacing"]), [0.025, 0.04])
    assert np.allclose(g["normal"], [0, 1, 0]) and np.allclose(g["origin"], [1.0, 0.3, -2.0])
    # the index reproduces each point from origin + axes
    s_i, s_j = g["spacing"]
    rec = (g["origin"] + (g["index"][:, :1] - (g["n_i"] - 1) / 2) * s_i * g["axis_i"]
           + (g["index"][:, 1:] - (g["n_j"] - 1) / 2) * s_j * g["axis_j"])
    assert np.allclose(rec, P[perm], atol=1e-9)


@pytest.mark.parametrize("damage,msg", [("lift", "plane"), ("drop", "grid"), ("jitter", "grid|spaced"),
                                        ("double", "grid|share")])
def test_positions_that_are_not_a_grid_on_a_plane(damage, msg):
    P, _, _ = _grid(4, 4, 0.05, 0.05)
    if damage == "lift":
        P[5, 1] += 0.01
    elif damage == "drop":
        P = P[:-1]
    elif damage == "jitter":
        P[6, 0] += 0.012
    else:
        P = np.vstack([P, P[3]])
    with pytest.raises(IblkitError, match=msg):
        grid_from_positions(P, "pos.csv")


def test_bad_csv_names_the_file(tmp_path):
    (tmp_path / "p.csv").write_text("file,x,y\na.exr,0,0\n")
    with pytest.raises(IblkitError, match="column") as e:
        assemble_from_positions(tmp_path / "p.csv")
    assert "p.csv" in str(e.value)


def test_brackets_per_position(tmp_path):
    """Three 16-bit exposures per position, clipped where bright, merge to the radiance within 1 %."""
    from iblkit.io import write_image
    rng = np.random.default_rng(5)
    f = make_field(np.ones((2, 3)), tile=16)
    f.mosaic *= rng.uniform(0.05, 40.0, f.mosaic.shape).astype(np.float32)
    lines = ["file,x,y,z,exposure_s"]
    for j in range(f.n_j):
        for i in range(f.n_i):
            x, y, z = f.positions()[j, i]
            for t in (1.0, 1 / 8, 1 / 64):
                name = f"p{i}{j}_{t:.4f}.tif"
                write_image(tmp_path / name, np.clip(f.probe(i, j) * t / 2.0, 0, 1), bits=16)
                lines.append(f"{name},{x},{y},{z},{t}")
    (tmp_path / "pos.csv").write_text("\n".join(lines) + "\n")
    g = assemble_from_positions(tmp_path / "pos.csv", "equidistant", image_right=(1, 0, 0), image_up=(0, 0, -1))
    inside = f.mosaic > 0
    ratio = g.mosaic[inside] / (f.mosaic[inside] / 2.0)
    ratio /= np.median(ratio)     # integer frames merge to code values per second: one common scale
    assert np.median(np.abs(ratio - 1)) < 0.01 and np.percentile(np.abs(ratio - 1), 99) < 0.05


def test_latlong_probes_are_resampled_onto_fisheye_tiles(tmp_path):
    """World-frame lat-long maps (iblkit convention) of a sky brighter toward +X land on the +X side."""
    from iblkit import probe
    from iblkit.io import write_image
    d = probe.directions("latlong", 32, 64)[0]
    img = np.repeat((1.0 + d[..., :1]).astype(np.float32), 3, axis=2)
    P, i, j = _grid(2, 2, 0.1, 0.1)
    lines = ["file,x,y,z"]
    for k, p in enumerate(P):
        write_image(tmp_path / f"l{k}.exr", img)
        lines.append(f"l{k}.exr,{p[0]},{p[1]},{p[2]}")
    (tmp_path / "pos.csv").write_text("\n".join(lines) + "\n")
    g = assemble_from_positions(tmp_path / "pos.csv", "latlong", tile=16)
    dw, inside = g.world_directions()
    t = g.probe(0, 0)[..., 0]
    assert np.allclose(t[inside], 1.0 + dw[inside][:, 0], atol=0.08)
