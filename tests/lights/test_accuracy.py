"""The accuracy table: diffuse irradiance error of N = 16, 64, 256 lights on Grace and Stage.

The maps are 256×128 here (bench/lights.py runs the full-size maps and
colour-hdri at N = 256 too); colour-hdri's variance minimisation runs on the
same inputs at N = 16 on Grace (its pure-Python cut search is slow: bench/lights.py
runs it at every N on both maps).
"""
import os

import numpy as np
import pytest

from iblkit.lights import METHODS, accuracy_table, colour_hdri_variance_minimization, format_table

COUNTS = (16, 64, 256)


@pytest.fixture(scope="module")
def table(small_real_maps):
    rows = accuracy_table(small_real_maps, COUNTS, peer=False)
    try:
        import colour_hdri  # noqa: F401
    except ImportError:  # pragma: no cover - colour-hdri is a bench dependency
        peer_rows = []
    else:
        peer_rows = accuracy_table({"grace": small_real_maps["grace"]}, (16,),
                                   {"colour-hdri": colour_hdri_variance_minimization}, peer=False)
    rows = rows + peer_rows
    rows.sort(key=lambda r: (r["map"], r["N"]))
    return rows


def test_print_table(table, capsys):
    text = format_table(table)
    with capsys.disabled():
        print("\n" + text)
    # the printed table says what the rows say: read it back, cell by cell
    lines = text.splitlines()
    methods = lines[1].split()[2:]
    peer = "colour-hdri" in methods
    if peer:
        assert methods[-1] == "peer/ours"
        methods = methods[:-1]
    assert set(methods) == {r["method"] for r in table}
    keys = {(r["map"], r["N"]) for r in table}
    assert len(lines) == 2 + len(keys)
    seen = set()
    for line in lines[2:]:
        f = line.split()
        mp, n, cells = f[0], int(f[1]), f[2:2 + len(methods)]
        seen.add((mp, n))
        got = {}
        for m, c in zip(methods, cells):
            rows = [r for r in table if (r["map"], r["N"], r["method"]) == (mp, n, m)]
            if c == "-":
                assert not rows, (mp, n, m)
                continue
            (r,) = rows
            err, perr = c.rstrip("]").split("[")
            assert float(err) == pytest.approx(r["error"], abs=5.1e-5)
            assert float(perr) == pytest.approx(r["power_error"], rel=0.5, abs=1e-300)
            got[m] = r["error"]
        if "colour-hdri" in got:
            best = min(v for m, v in got.items() if m != "colour-hdri")
            assert float(f[-1]) == pytest.approx(got["colour-hdri"] / best, abs=0.051)
    assert seen == keys


def test_energy_to_a_thousandth(table):
    for r in table:
        if r["method"] in METHODS:
            assert r["lights"] == r["N"]
            assert r["power_error"] < 1e-3, r


@pytest.mark.parametrize("method", list(METHODS))
def test_error_falls_with_count(table, method):
    for mp in ("grace", "stage"):
        e = [r["error"] for n in COUNTS for r in table if r["map"] == mp and r["N"] == n and r["method"] == method]
        assert len(e) == 3 and e[0] > e[1] > e[2], (mp, method, e)


def test_at_least_as_good_as_colour_hdri(table):
    # Same maps, same N: every method of ours is no worse than colour-hdri's variance minimisation
    # (which ignores solid angles: its lights' power is off by percents).
    peer = {(r["map"], r["N"]): r["error"] for r in table if r["method"] == "colour-hdri"}
    if not peer:
        if os.environ.get("CI"):
            pytest.fail("colour-hdri (a test extra) is not installed: the comparison cannot run in CI")
        pytest.skip("colour-hdri not installed")
    for r in table:
        if r["method"] in METHODS and (r["map"], r["N"]) in peer:
            assert r["error"] <= peer[(r["map"], r["N"])], r


def test_sources_on_real_maps(small_real_maps):
    # The default threshold (20 × mean luminance) on the real maps: area lights + residual hold the power.
    from iblkit.lights import extract_sources, map_power, threshold_regions
    for a in small_real_maps.values():
        lab = threshold_regions(a)
        lights, res = extract_sources(a, lab)
        assert len(lights) >= 1 and lights.illum.all()
        assert np.allclose(map_power(res) + lights.total_power, map_power(a), rtol=1e-9)
        # The sources are concentrated: a small part of the sphere with a large part of the power.
        assert lights.solid_angles.sum() < 0.05 * 4 * np.pi
        assert (lights.total_power / map_power(a)).min() > 0.1


def test_stage_cube_and_latlong_give_the_same_lights(shared_data):
    # The OpenEXR cube and lat-long Stage maps are one environment in two formats: after
    # resampling each into iblkit's lat-long, the lights made from them agree.
    from iblkit.io import load_image
    from iblkit.lights import (extract_sources, fibonacci_sphere, irradiance_error, lights_irradiance, map_power,
                               median_cut_Debevec2005, threshold_regions)
    from iblkit.probe import detect_format, resample
    maps = []
    for f in ("openexr_StageEnvCube.exr", "openexr_StageEnvLatLong.exr"):
        img = load_image(shared_data / "real" / f)
        m = detect_format(img)
        maps.append(resample(img.pixels[:, :, :3], m.fmt, "latlong", size=(128, 256), src_convention=m.convention,
                             dst_convention="iblkit", supersample=3).astype(np.float64))
    assert np.allclose(map_power(maps[0]), map_power(maps[1]), rtol=1e-2)
    # 64 lights from the cube light like 64 lights from the lat-long (measured: 0.6 % apart).
    nrm = fibonacci_sphere(512)
    a, b = (median_cut_Debevec2005(x, 64) for x in maps)
    assert irradiance_error(lights_irradiance(b, nrm), lights_irradiance(a, nrm)) < 0.015
    # The brightest concentrated source (the stage lamp) is found at the same place with the same power.
    (sa, _), (sb, _) = (extract_sources(x, threshold_regions(x)) for x in maps)
    assert np.degrees(np.arccos(np.clip(sa.directions[0] @ sb.directions[0], -1, 1))) < 1.0
    assert np.allclose(sa.power[0], sb.power[0], rtol=0.02)
