"""The accuracy table: diffuse irradiance error of N = 16, 64, 256 lights on Grace and Stage.

The maps are 256×128 here (bench/lights.py runs the full-size maps and
colour-hdri at N = 256 too); colour-hdri's variance minimisation runs on the
same inputs at N = 16 and 64 (its pure-Python cut search is slow).
"""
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
        peer_rows = accuracy_table(small_real_maps, (16, 64), {"colour-hdri": colour_hdri_variance_minimization},
                                   peer=False)
    rows = rows + peer_rows
    rows.sort(key=lambda r: (r["map"], r["N"]))
    print("\n" + format_table(rows))
    return rows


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
        pytest.skip("colour-hdri not installed")
    for r in table:
        if r["method"] in METHODS and (r["map"], r["N"]) in peer:
            assert r["error"] <= peer[(r["map"], r["N"])], r
