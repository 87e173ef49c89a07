import numpy as np
import pytest

from iblkit.errors import IblkitError
from iblkit.fiatlux import check_inside, read_proxy, signed_volume, winding_number
from tests.fiatlux.conftest import BOX_MAX, BOX_MIN, box_triangles, write_obj


def test_welds_split_triangles_into_a_closed_box(tmp_path):
    P = read_proxy(write_obj(tmp_path / "room.obj", box_triangles()))
    assert P.vertices.shape == (8, 3) and P.faces.shape == (12, 3)
    # volume of the box, negative for inward normals
    assert signed_volume(P.vertices, P.faces) == pytest.approx(-np.prod(BOX_MAX - BOX_MIN), rel=1e-9)
    # normals face into the room: from the centre, each face's normal points toward it
    centre = (BOX_MIN + BOX_MAX) / 2
    to_centre = centre - P.corners.mean(axis=1)
    assert (np.einsum("ij,ij->i", P.normals, to_centre) > 0).all()


def test_weld_merges_vertices_within_tolerance_only(tmp_path):
    T = box_triangles()
    T[0, 0] += 5e-5                      # an exporter's rounding: still the same corner
    assert read_proxy(write_obj(tmp_path / "a.obj", T)).vertices.shape == (8, 3)
    T[0, 0] += 0.05                      # a real gap: the box is open
    with pytest.raises(IblkitError, match="not closed"):
        read_proxy(write_obj(tmp_path / "b.obj", T))


def test_open_proxy_is_refused_naming_the_file(tmp_path):
    p = write_obj(tmp_path / "open.obj", box_triangles()[:-2])      # no ceiling
    with pytest.raises(IblkitError, match="not closed") as e:
        read_proxy(p)
    assert str(p) in str(e.value)


def test_outward_normals_are_refused(tmp_path):
    with pytest.raises(IblkitError, match="face out"):
        read_proxy(write_obj(tmp_path / "out.obj", box_triangles(inward=False)))


def test_inconsistent_orientation_is_refused(tmp_path):
    T = box_triangles()
    T[3] = T[3][::-1]
    with pytest.raises(IblkitError, match="oriented"):
        read_proxy(write_obj(tmp_path / "mixed.obj", T))


def test_winding_number_inside_outside():
    T = box_triangles(inward=False)
    V = T.reshape(-1, 3)
    F = np.arange(len(V)).reshape(-1, 3)
    w = winding_number(V, F, [[0, 1, 0], [3, 1, 0], [0, -0.1, 0], [1.9, 2.4, 1.4]])
    np.testing.assert_allclose(w, [1, 0, 0, 1], atol=1e-9)


def test_probe_outside_the_proxy_is_refused(tmp_path):
    P = read_proxy(write_obj(tmp_path / "room.obj", box_triangles()))
    check_inside(P, [[0, 1, 0]], ["p0"])
    with pytest.raises(IblkitError, match="p1 lies outside"):
        check_inside(P, [[0, 1, 0], [0, 3.0, 0]], ["p0", "p1"], source="probes.json")


def test_dev_shoot_proxy_reads_as_its_measured_box(shared_data):
    import json
    d = shared_data / "synthetic" / "fiatlux-dev"
    P = read_proxy(d / "proxy" / "room.obj")
    box = json.loads((d / "truth.json").read_text())["proxy_room"]
    lo, hi = P.vertices.min(0), P.vertices.max(0)
    np.testing.assert_allclose([lo[0], hi[0], lo[1], hi[1], lo[2], hi[2]],
                               box["x"] + box["y"] + box["z"], atol=1e-6)
