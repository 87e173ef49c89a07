"""Baking probes onto a proxy, against a room whose wall radiance is known everywhere."""
import numpy as np
import pytest

from iblkit.errors import IblkitError
from iblkit.fiatlux.bake import bake_probes, blend, proxy_atlas
from iblkit.fiatlux.proxy import read_proxy
from iblkit.render.schema.light import environment
from tests.fiatlux.conftest import checker


def _env(probes, obj, **kw):
    return environment({"probes": probes, "proxy": str(obj), **kw}, None, "scene")


def test_atlas_covers_every_triangle_once(box_room):
    _, obj, _ = box_room
    P = read_proxy(obj)
    A = proxy_atlas(P, 0.05)
    np.testing.assert_allclose(np.bincount(A.triangle, A.area), P.areas, rtol=1e-12)
    assert A.area[~A.valid].sum() == 0


@pytest.mark.parametrize("blend_kind", ["weighted", "nearest"])
def test_baked_radiance_is_the_wall_radiance(box_room, blend_kind):
    _, obj, probes = box_room
    env = _env(probes, obj, blend=blend_kind)
    B = bake_probes(env, read_proxy(obj), texel_size=0.05)
    A = B.atlas
    truth = checker(A.centre)
    # away from the checker's edges (a texel there mixes both colours)
    frac = A.centre % 1.0
    in_plane = np.abs(A.normal) < 0.5
    inner = A.valid & ((np.abs(frac - 0.5) < 0.4) | ~in_plane).all(axis=1)
    err = np.abs(B.radiance[inner] / truth[inner] - 1)
    assert np.median(err) < 0.01
    assert np.percentile(err, 90) < 0.05
    assert B.report["unseen_cells"] == B.unseen.sum()
    ag = B.report["agreement"][0]
    np.testing.assert_allclose(ag["median_ratio"], 1.0, atol=0.01)


def test_weighted_blend_is_a_convex_combination_and_nearest_picks_one(box_room):
    _, obj, probes = box_room
    B = bake_probes(_env(probes, obj), read_proxy(obj), texel_size=0.1)
    v0, v1 = B.views
    v1.radiance = v1.radiance * 1.1
    both = v0.seen & v1.seen & (v0.radiance[:, 1] > 0)
    Lw, _ = blend([v0, v1], "weighted")
    Ln, _ = blend([v0, v1], "nearest")
    lo = np.minimum(v0.radiance, v1.radiance)[both]
    hi = np.maximum(v0.radiance, v1.radiance)[both]
    assert ((Lw[both] >= lo - 1e-9) & (Lw[both] <= hi + 1e-9)).all()
    strictly = (Lw[both, 1] > lo[:, 1] * 1.0001) & (Lw[both, 1] < hi[:, 1] / 1.0001)
    assert strictly.mean() > 0.5             # both probes contribute over much of the overlap
    closer0 = (v0.distance < v1.distance - 1e-6)[both]
    closer1 = (v1.distance < v0.distance - 1e-6)[both]
    np.testing.assert_allclose(Ln[both][closer0], v0.radiance[both][closer0])
    np.testing.assert_allclose(Ln[both][closer1], v1.radiance[both][closer1])


def test_contradicting_probe_position_is_refused(box_room):
    _, obj, probes = box_room
    probes = [dict(p) for p in probes]
    probes[1]["position"] = [probes[1]["position"][0] + 0.6, 1.6, probes[1]["position"][2] - 0.3]
    with pytest.raises(IblkitError, match="contradict"):
        bake_probes(_env(probes, obj), read_proxy(obj), texel_size=0.05, source="probes.json")


def test_probe_outside_the_proxy_is_refused_by_the_bake(box_room):
    _, obj, probes = box_room
    probes = [dict(p) for p in probes]
    probes[0]["position"] = [5.0, 1.0, 0.0]
    with pytest.raises(IblkitError, match="outside the proxy"):
        bake_probes(_env(probes, obj), read_proxy(obj), texel_size=0.1, source="probes.json")


def test_per_probe_scale_makes_probes_agree(box_room):
    _, obj, probes = box_room
    from iblkit.io import read_image, write_image
    img = read_image(probes[1]["file"]) * np.array([2.0, 1.5, 1.0], np.float32)
    f = write_image(box_room[0] / "bright.exr", img)
    p2 = [probes[0], {**probes[1], "file": str(f)}]
    ag = bake_probes(_env(p2, obj), read_proxy(obj), texel_size=0.1).report["agreement"][0]
    np.testing.assert_allclose(ag["median_ratio"], [0.5, 1 / 1.5, 1.0], rtol=0.01)
    p3 = [probes[0], {**probes[1], "file": str(f), "scale": [0.5, 1 / 1.5, 1.0]}]
    ag = bake_probes(_env(p3, obj), read_proxy(obj), texel_size=0.1).report["agreement"][0]
    np.testing.assert_allclose(ag["median_ratio"], 1.0, atol=0.01)
