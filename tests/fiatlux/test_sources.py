"""Sources as positioned lights: triangulation, solid angles, the dev shoot's lamp and windows."""
import json

import numpy as np
import pytest

from iblkit.errors import IblkitError
from iblkit.fiatlux.sources import polygon_solid_angle, sphere_solid_angle, triangulate


def test_triangulate_recovers_a_point_from_noisy_rays():
    rng = np.random.default_rng(1)
    X = np.array([0.3, 2.1, -0.7])
    O = rng.uniform(-2, 2, (4, 3))
    D = X - O
    x, gap = triangulate(O, D)
    np.testing.assert_allclose(x, X, atol=1e-12)
    assert gap < 1e-12
    x, gap = triangulate(O, D + rng.normal(0, 0.01, D.shape))
    assert np.linalg.norm(x - X) < 0.05 and gap > 0


def test_solid_angles_match_closed_forms():
    # a square of side 2a at distance h, seen from above its centre: Ω = 4 asin(a² / (a² + h²))
    a, h = 0.6, 1.3
    sq = np.array([[-a, -a, h], [a, -a, h], [a, a, h], [-a, a, h]])
    assert polygon_solid_angle(sq, np.zeros(3)) == pytest.approx(4 * np.arcsin(a * a / (a * a + h * h)), rel=1e-12)
    # sphere: 2π(1 − cos α), sin α = r/d
    assert sphere_solid_angle([0, 0, 2.0], 0.5, [0, 0, 0]) == pytest.approx(2 * np.pi * (1 - np.sqrt(1 - 1 / 16)))


@pytest.fixture(scope="module")
def dev_sources(shared_data):
    from iblkit.fiatlux.extract import scene_sources
    d = shared_data / "synthetic" / "fiatlux-dev"
    lights, report = scene_sources(d / "scene.json")
    return d, json.loads((d / "truth.json").read_text()), lights, report


def test_lamp_is_triangulated_within_2_cm(dev_sources):
    _, truth, lights, _ = dev_sources
    spheres = [a for a in lights if a["shape"] == "sphere"]
    assert len(spheres) == 1
    lamp = truth["lamp"]
    assert np.linalg.norm(np.subtract(spheres[0]["center"], lamp["center"])) < 0.02
    assert spheres[0]["radius"] == pytest.approx(lamp["radius"], rel=0.1)


def test_windows_become_polygons_on_their_walls(dev_sources):
    _, truth, lights, _ = dev_sources
    polys = [np.asarray(a["polygon"]) for a in lights if a["shape"] == "polygon"]
    assert len(polys) == len(truth["windows"])
    for w in truth["windows"]:
        ax, const = (0, truth["room"]["x"][0]) if w["wall"] == "-x" else (2, truth["room"]["z"][0])
        other = 2 if ax == 0 else 0
        P = next(p for p in polys if abs(p[:, ax].mean() - const) < 0.05)
        np.testing.assert_allclose([P[:, other].min(), P[:, other].max()], w["a"], atol=0.05)
        np.testing.assert_allclose([P[:, 1].min(), P[:, 1].max()], w["y"], atol=0.05)
        a = next(a for a in lights if a["shape"] == "polygon" and np.shape(a["polygon"]) == P.shape
                 and np.allclose(a["polygon"], P))
        np.testing.assert_allclose(a["radiance"], np.array(w["rgb"]) * w["strength"], rtol=0.01)


def test_power_balance_per_probe_that_sees_each_source(dev_sources):
    # for each probe that sees a source (its whole image in the ball's well-sampled field), the power
    # the probe records over the light's pixels equals the light's radiance times the light's exact
    # solid angle from the probe's position (iblkit.fiatlux.coverage)
    from iblkit.fiatlux.coverage import WELL_SAMPLED_R2
    _, truth, lights, report = dev_sources
    assert WELL_SAMPLED_R2 == pytest.approx(0.985)
    worst = {}
    for a, s in zip(lights, report["sources"]):
        seen = [b for b in a["power_balance"] if b["sees"]]
        assert seen, s["name"]
        for b in a["power_balance"]:
            err = np.abs(np.subtract(b["light_power"], b["recorded_power"])).max() / max(b["recorded_power"])
            assert b["relative_error"] == pytest.approx(err)
        worst[a["shape"], len(seen)] = max(worst.get((a["shape"], len(seen)), 0.0),
                                          max(b["relative_error"] for b in seen))
    # the lamp and the −X window are seen by both probes: the balance is a real check there
    assert worst["sphere", 2] <= 1e-3
    assert worst["polygon", 2] <= 1e-3
    # the −Z window lies in the rim of probe_1's ball: reported, not taken as seen
    rim = [b for a in lights for b in a["power_balance"] if not b["sees"]]
    assert [b["probe"] for b in rim] == ["probe_1"] and rim[0]["pixels"] > 0


def test_lamp_power_from_each_probe_matches_the_truth_to_half_a_percent(dev_sources):
    # the lamp of truth.json, seen from each probe's centre: Φ·rgb/(4π² r²) × its solid angle; the
    # light's power as rendered (its radiance carries the ceiling it hides: ~1 % here) is compared too
    _, truth, lights, report = dev_sources
    lamp = truth["lamp"]
    L = np.array(lamp["rgb"]) * lamp["power_W"] / (4 * np.pi ** 2 * lamp["radius"] ** 2)
    k = next(i for i, a in enumerate(lights) if a["shape"] == "sphere")
    assert report["sources"][k]["model"] == "additive"          # Cycles' lamp lets the ceiling show through
    for b, c in zip(lights[k]["power_balance"], truth["probes"]):
        true_power = L * sphere_solid_angle(lamp["center"], lamp["radius"], c)
        np.testing.assert_allclose(b["recorded_power"], true_power, rtol=5e-3)


def test_baked_proxy_plus_lights_reproduces_each_probe(dev_sources):
    # each probe re-rendered from its position (rays from the ball's surface) with the bake's lighting
    # (the sources' pixels left out) plus the lights, against the probe image in 4 × 4-pixel blocks.
    # A block's noise is σ_px / 4 (σ_px the image's own per-pixel noise, ≈ 4 %): pure noise would give
    # a median |z| of 0.67 and 0.3 % of blocks beyond 3 σ; the proxy's 2 cm error, the cabinet it lacks
    # and the sources' sharp edges add a few blocks. The total (≈ 25 % of it the sources) within 1 %:
    # a light 10 % off, or counted twice (as a light and in the bake), fails it.
    from iblkit.fiatlux.bake import bake_probes, load_probe_image
    from iblkit.fiatlux.proxy import read_proxy
    from iblkit.fiatlux.raycast import proxy_scene
    from iblkit.fiatlux.reproduce import compare_with_probe
    from iblkit.render.schema import read_scene_file, validate_scene
    d, _, lights, _ = dev_sources
    spec = validate_scene(read_scene_file(d / "scene.json"), d, d / "scene.json")
    env = spec["environment"]
    proxy = read_proxy(env["proxy"])
    bake = bake_probes(env, proxy, exclude_lights=lights)
    sc = proxy_scene(proxy)
    for p in env["probes"]:
        r = compare_with_probe(p, load_probe_image(p), bake, sc, lights, size=64)
        assert 0.02 < r["noise_block"] * 4 < 0.08, r["noise_block"]
        assert r["median_abs_z"] < 0.67, (p["name"], r["median_abs_z"])
        assert r["fraction_over_3"] < 0.05, (p["name"], r["fraction_over_3"])
        np.testing.assert_allclose(r["total_ratio"], 1.0, atol=0.01)
    # without leaving the sources out of the bake, they count twice
    both = bake_probes(env, proxy)
    r = compare_with_probe(env["probes"][0], load_probe_image(env["probes"][0]), both, sc, lights, size=64)
    assert abs(r["total_ratio"][0] - 1) > 0.01 or r["fraction_over_3"] >= 0.05


def test_regions_polygon_outside_its_probe_image_is_refused(shared_data, tmp_path):
    from iblkit.fiatlux.extract import write_scene_sources
    d = shared_data / "synthetic" / "fiatlux-dev"
    reg = tmp_path / "regions.json"
    reg.write_text(json.dumps({"regions": [{"probe": 0, "polygon": [[10, 10], [300, 10], [300, 40]]}]}))
    out = tmp_path / "out"
    with pytest.raises(IblkitError, match="outside the 256×256 image") as e:
        write_scene_sources(d / "scene.json", out, regions=reg)
    assert "regions.json" in str(e.value)
    assert not out.exists()
    reg.write_text(json.dumps({"regions": [{"probe": 5, "polygon": [[10, 10], [30, 10], [30, 40]]}]}))
    with pytest.raises(IblkitError, match="probe 5"):
        write_scene_sources(d / "scene.json", out, regions=reg)


def test_lights_json_v2_round_trips_into_the_scene_model(tmp_path):
    from iblkit.lights.export import read_lights_json, write_positional_lights_json
    from iblkit.render.schema import validate_scene
    lights = [{"name": "w", "shape": "polygon", "polygon": [[0, 1, 0], [1, 1, 0], [1, 2, 0]], "radiance": [1, 2, 3],
               "illum": True},
              {"name": "lamp", "shape": "sphere", "center": [0, 2, 0], "radius": 0.1, "radiance": [5, 5, 5],
               "illum": False}]
    p = write_positional_lights_json(tmp_path / "lights.json", lights)
    doc = read_lights_json(p)
    assert [a["shape"] for a in doc["area_lights"]] == ["polygon", "sphere"]
    spec = validate_scene({"camera": {"position": [0, 1, 3], "look_at": [0, 1, 0], "width": 8, "height": 8},
                           "lights": str(p),
                           "environment": {"constant": [0.1, 0.1, 0.1]}})
    al = spec["area_lights"]
    assert al[0]["polygon"] == lights[0]["polygon"] and al[0]["illum"] is True
    assert al[1]["center"] == [0, 2, 0] and al[1]["radius"] == 0.1 and al[1]["illum"] is False
    bad = json.loads(p.read_text())
    bad["lights"][0]["vertices"] = [[0, 1, 0], [1, 1, 0]]
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    with pytest.raises(IblkitError, match="vertices"):
        read_lights_json(tmp_path / "bad.json")
    bad["format"] = "iblkit-lights/1"
    bad["lights"][0]["vertices"] = lights[0]["polygon"]
    (tmp_path / "v1.json").write_text(json.dumps(bad))
    with pytest.raises(IblkitError, match="type"):
        read_lights_json(tmp_path / "v1.json")


def _pixel_means(radiance, c, rows, cols, n, ss):
    """Mean of *radiance*(c, u, v) over ss × ss points of each mirror-ball pixel, and whether they differ."""
    o = (np.arange(ss) + 0.5) / ss
    x, y = np.broadcast_arrays(cols[:, None, None] + o[None, None, :], rows[:, None, None] + o[None, :, None])
    val = radiance(c, x.ravel() * 2 / n - 1, 1 - y.ravel() * 2 / n).reshape(len(rows), ss * ss)
    return val.mean(1), val.min(1) != val.max(1)


def _supersampled_probe(radiance, c, n=256):
    """An n × n grey probe: 4 × 4 samples a pixel, 32 × 32 near where they differ (an edge can clip a
    pixel between its samples, so the mixed pixels' neighbours too): the image's own partial pixels
    are exact to ≪ 0.1 % of a light's power."""
    from scipy import ndimage
    rows, cols = (a.ravel() for a in np.mgrid[0:n, 0:n])
    img, mixed = _pixel_means(radiance, c, rows, cols, n, 4)
    mixed = ndimage.binary_dilation(mixed.reshape(n, n), np.ones((3, 3))).ravel()
    img[mixed], _ = _pixel_means(radiance, c, rows[mixed], cols[mixed], n, 32)
    return np.repeat(img.reshape(n, n, 1), 3, axis=2)


def test_three_probes_find_a_lamp_and_a_window(tmp_path):
    # an analytic room (conftest box), a window on the −X wall and a lamp hanging in the room, seen by
    # three probes with balls of 5 cm: one sphere at the lamp, one polygon on the window, all probes
    from iblkit.fiatlux.arealights import probe_regions, source_lights
    from iblkit.fiatlux.bake import load_probe_image
    from iblkit.fiatlux.proxy import read_proxy
    from iblkit.io import write_image
    from iblkit.render.schema.light import environment
    from tests.fiatlux.conftest import BOX_MIN, box_exit, box_triangles, write_obj
    lamp, r, L = np.array([0.4, 1.9, -0.3]), 0.07, 300.0
    win_z, win_y, Lw = (-0.8, 0.2), (0.9, 1.8), 6.0
    rho = 0.05

    def radiance(c, u, v):
        """What the ball shows at image points (u, v) (flat arrays; 0 off the ball)."""
        r2 = u * u + v * v
        ok = r2 < 1
        s = np.sqrt(np.clip(1 - r2, 0, 1))
        D = np.stack([2 * u * s, 2 * v * s, 1 - 2 * r2], -1)[ok]
        O = c + rho * np.stack([u, v, s], -1)[ok]          # the ray leaves the ball's surface
        X = box_exit(O, D)
        val = np.full(len(D), 0.05)
        wall = (np.abs(X[:, 0] - BOX_MIN[0]) < 1e-9) & (X[:, 2] > win_z[0]) & (X[:, 2] < win_z[1]) \
            & (X[:, 1] > win_y[0]) & (X[:, 1] < win_y[1])
        val[wall] = Lw
        oc = O - lamp
        bb = np.einsum("ij,ij->i", D, oc)
        disc = bb * bb - (np.einsum("ij,ij->i", oc, oc) - r * r)
        val[(disc > 0) & (-bb - np.sqrt(np.maximum(disc, 0)) > 0)] = L
        out = np.zeros(len(u))
        out[ok] = val
        return out

    obj = write_obj(tmp_path / "room.obj", box_triangles())
    probes = []
    for k, c in enumerate([[-1.0, 1.0, 0.6], [1.1, 1.1, -0.5], [0.2, 0.8, 0.9]]):
        f = write_image(tmp_path / f"p{k}.exr", _supersampled_probe(radiance, np.array(c)).astype(np.float32))
        probes.append({"file": str(f), "position": c, "ball_radius_m": rho})
    env = environment({"probes": probes, "proxy": str(obj)}, None, "s")
    images = [load_probe_image(p) for p in env["probes"]]
    lights, rep = source_lights(env, probe_regions(env["probes"], images), read_proxy(obj), images=images)
    # the power balance, for every probe that sees each source (this room is noise-free)
    for a, s in zip(lights, rep):
        seen = [b for b in a["power_balance"] if b["sees"]]
        assert len(seen) >= 2, s["name"]
        assert max(b["relative_error"] for b in seen) <= 1e-3, (s["name"], a["power_balance"])
    spheres = [a for a in lights if a["shape"] == "sphere"]
    polys = [a for a in lights if a["shape"] == "polygon"]
    assert len(spheres) == 1 and len(polys) == 1
    assert np.linalg.norm(np.subtract(spheres[0]["center"], lamp)) < 0.02
    assert len(rep[[a["shape"] for a in lights].index("sphere")]["probes"]) == 3
    P = np.asarray(polys[0]["polygon"])
    np.testing.assert_allclose(P[:, 0], BOX_MIN[0] + 0.002, atol=1e-3)        # 2 mm in front of the wall
    np.testing.assert_allclose([P[:, 2].min(), P[:, 2].max()], win_z, atol=0.04)
    np.testing.assert_allclose([P[:, 1].min(), P[:, 1].max()], win_y, atol=0.04)
    np.testing.assert_allclose(polys[0]["radiance"], Lw, rtol=0.05)
    # without a proxy every source seen by two or more probes is triangulated into a sphere
    free, _ = source_lights(env, probe_regions(env["probes"], images), None, images=images)
    assert [a["shape"] for a in free] == ["sphere", "sphere"]
    assert min(np.linalg.norm(np.subtract(a["center"], lamp)) for a in free) < 0.02
    centre_w = np.array([BOX_MIN[0], np.mean(win_y), np.mean(win_z)])
    # (a planar window's power centroid seen obliquely triangulates only roughly)
    assert min(np.linalg.norm(np.subtract(a["center"], centre_w)) for a in free) < 0.25
    # the lamp's power from each probe within a few % of the truth
    for c in env["probes"]:
        got = spheres[0]["radiance"][0] * sphere_solid_angle(spheres[0]["center"], spheres[0]["radius"], c["position"])
        assert got == pytest.approx(L * sphere_solid_angle(lamp, r, c["position"]), rel=0.05)


def test_user_outlines_become_area_lights(dev_sources, tmp_path):
    # the user outlines each window and the lamp in both probes (boxes around the detected regions):
    # the same lights come out, the windows as polygons on the walls, the lamp as a sphere
    from scipy import ndimage
    from iblkit.fiatlux.arealights import probe_regions
    from iblkit.fiatlux.bake import load_probe_image
    from iblkit.fiatlux.extract import scene_sources
    from iblkit.render.schema import read_scene_file, validate_scene
    d, truth, lights, _ = dev_sources
    spec = validate_scene(read_scene_file(d / "scene.json"), d, d / "scene.json")
    probes = spec["environment"]["probes"]
    regions = []
    for k, p in enumerate(probes):
        for r in probe_regions([p], [load_probe_image(p)])[0]:
            sl = ndimage.find_objects(r.mask.astype(int))[0]
            if (sl[0].stop - sl[0].start) * (sl[1].stop - sl[1].start) > 4 * r.mask.sum():
                continue        # a crescent along the ball's rim: no box outlines it
            y0, y1 = max(sl[0].start - 1.5, -0.5), min(sl[0].stop + 0.5, 255.5)
            x0, x1 = max(sl[1].start - 1.5, -0.5), min(sl[1].stop + 0.5, 255.5)
            regions.append({"probe": k, "polygon": [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]})
    f = tmp_path / "regions.json"
    f.write_text(json.dumps({"regions": regions}))
    got, _ = scene_sources(d / "scene.json", regions=f)
    assert sorted(a["shape"] for a in got) == ["polygon", "polygon", "sphere"]
    s = next(a for a in got if a["shape"] == "sphere")
    assert np.linalg.norm(np.subtract(s["center"], truth["lamp"]["center"])) < 0.02
