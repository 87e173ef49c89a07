"""The ILF and Fiat Lux sections of the report (content, without a browser)."""
import json
import math
import re

import numpy as np
import pytest

from iblkit.report import discover


def _probes(html: str) -> list[dict]:
    m = re.search(r'<script type="application/json" class="probes">(.*?)</script>', html, re.S)
    assert m, "no probe table on the page"
    return json.loads(m.group(1))


def _nums(text: str) -> np.ndarray:
    return np.array([float(v) for v in re.findall(r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?", text)])


def test_discover_finds_ilf_and_fiat_lux(positional_run):
    f = discover(positional_run)
    # the lights.json version 2 the Fiat Lux run wrote counts as the lights stage (iblkit lights wrote it)
    assert f.stages == ["lights", "ilf", "fiat lux"] and f.lights == []
    assert f.positional_lights == [positional_run.resolve() / "fiatlux" / "lights.json"]
    assert f.ilf == [positional_run.resolve() / "ilf" / "ilf.json"]
    assert f.fiatlux == [positional_run.resolve() / "fiatlux" / "sources.json"]


def test_ilf_probe_numbers_against_the_grid_and_analytic_irradiance(positional_run):
    html = (positional_run / "report.html").read_text()
    probes = _probes(html)
    assert len(probes) == 12 and html.count('<option value="') >= 12
    for p in probes:
        i, j = p["i"], p["j"]
        v = p["values"]
        # p(i, j) = origin + (i − (n_i − 1)/2) s_i axis_i + (j − (n_j − 1)/2) s_j axis_j (docs/conventions.md)
        want = np.array([0.1 + (i - 1.5) * 0.05, 0.0, -0.2 + (j - 1.0) * 0.04])
        assert np.allclose(_nums(v["position (m)"]), want, atol=1e-4), (i, j)
        # a uniform sky of radiance L over the hemisphere: E = π L onto the plane
        L = (1 + i + 4 * j) * np.array([1.0, 0.5, 0.25])
        sa = _nums(v["recorded solid angle (sr)"])[0]
        if (i, j) == (1, 2):    # half the tile marked as no data
            assert sa == pytest.approx(math.pi, rel=0.02)
            assert _nums(v["irradiance onto the plane (RGB)"]) == pytest.approx(math.pi * L / 2, rel=0.02)
        else:
            assert sa == pytest.approx(2 * math.pi, rel=0.01)
            assert _nums(v["irradiance onto the plane (RGB)"]) == pytest.approx(math.pi * L, rel=0.01)
        assert _nums(v["peak radiance (RGB)"]) == pytest.approx(L, rel=1e-3)


def test_ilf_mosaic_grid_overlay_matches_the_manifest(positional_run):
    html = (positional_run / "report.html").read_text()
    fig = html[html.index('class="hdr ilf-mosaic"'):]
    fig = fig[:fig.index("</figure>")]
    assert 'data-width="64"' in fig and 'data-height="48"' in fig   # 4 × 3 tiles of 16 px, every pixel kept
    xs = sorted(float(v) for v in re.findall(r'<line x1="([\d.]+)" y1="0"', fig))
    ys = sorted(float(v) for v in re.findall(r'<line x1="0" y1="([\d.]+)"', fig))
    assert xs == [16, 32, 48] and ys == [16, 32]


def _room_hits(viewpoint, d, lo, hi):
    """Exit points of rays from *viewpoint* inside the axis-aligned box [lo, hi] (slab method)."""
    with np.errstate(divide="ignore"):
        t = np.where(d > 0, (hi - viewpoint) / d, (lo - viewpoint) / d)
    return viewpoint + np.min(np.where(np.isfinite(t), t, np.inf), axis=1)[:, None] * d


def test_fiat_lux_coverage_matches_the_blend_weights(positional_run, shared_data):
    """The coverage map's probe per pixel against an independent evaluation of the bake's documented
    weight w = cos θ / d² · (1 − r²) (iblkit.fiatlux.bake), on the room box traced analytically."""
    from iblkit.io import read_image, read_json
    from iblkit.probe import directions
    dev = shared_data / "synthetic" / "fiatlux-dev"
    rep = read_json(positional_run / "fiatlux" / "sources.json")
    cov = read_image(positional_run / "fiatlux" / rep["coverage"]["file"])
    H = cov.shape[0]
    d, _ = directions("latlong", H, 2 * H)
    d = d.reshape(-1, 3)
    V = np.array([[float(x) for x in ln.split()[1:4]] for ln in (dev / "proxy" / "room.obj").read_text().splitlines()
                  if ln.startswith("v ")])
    lo, hi = V.min(axis=0), V.max(axis=0)
    X = _room_hits(np.asarray(rep["coverage"]["viewpoint"]), d, lo, hi)
    # inward normal of the wall each point lies on
    k = np.argmin(np.minimum(np.abs(X - lo), np.abs(X - hi)), axis=1)
    n = np.zeros_like(X)
    n[np.arange(len(X)), k] = np.where(np.abs(X - lo)[np.arange(len(X)), k] < np.abs(X - hi)[np.arange(len(X)), k],
                                       1.0, -1.0)
    probes = read_json(dev / "probes.json")["probes"]
    w = []
    for p in probes:
        v = X - np.asarray(p["position"])
        dist = np.linalg.norm(v, axis=1)
        u = v / dist[:, None]
        cos = np.clip(-(u * n).sum(1), 0, 1)
        w.append(cos / dist ** 2 * (1 + u[:, 2]) / 2)   # mirror ball seen along −Z: 1 − r² = (1 + d_z)/2
    want = np.argmax(w, axis=0)
    got = np.rint(cov[..., 0]).reshape(-1)
    clear = np.abs(np.log(np.maximum(w[0], 1e-30) / np.maximum(w[1], 1e-30))) > 0.5   # not near a tie
    assert (got[clear] == want[clear]).mean() > 0.97
    assert set(np.unique(got)) == {0, 1} and cov[..., 2].max() == 0     # every cell seen in this shoot
    # where both probes see the cell the share lies in [1/2, 1]
    assert 0.5 - 1e-6 <= cov[..., 1].min() and cov[..., 1].max() <= 1 + 1e-6


def test_fiat_lux_section_numbers(positional_run):
    from iblkit.io import read_json
    from iblkit.report.positional import polygon_area
    html = (positional_run / "report.html").read_text()
    assert 'id="fiatlux"' in html or 'id="fiatlux-fiatlux"' in html
    rep = read_json(positional_run / "fiatlux" / "sources.json")
    b = rep["bake"]
    assert f"{b['unseen_cells']} of {b['cells']} cells" in html
    for a in b["agreement"]:
        assert f"{a['median_abs_log_ratio']:.5g}" in html
    assert "coverage by probe" in html and "probe_0" in html and "probe_1" in html
    lights = read_json(positional_run / "fiatlux" / "lights.json")["lights"]
    assert lights
    for L in lights:
        if L["type"] == "area":
            P = np.asarray(L["vertices"])
            # an independent area: the 2-D shoelace formula in the polygon's best-fit plane
            c = P - P.mean(axis=0)
            e = np.linalg.svd(c)[2][:2]
            x, y = c @ e[0], c @ e[1]
            A = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
            assert polygon_area(P) == pytest.approx(A, rel=1e-3)
        else:
            A = 4 * math.pi * L["radius"] ** 2
        phi = math.pi * A * np.asarray(L["radiance"])
        assert "(" + ", ".join(f"{v:.5g}" if 1e-3 <= abs(v) < 1e5 else f"{v:.4e}" for v in phi) + ")" in html


def test_report_without_coverage_files_still_shows_the_bake(positional_run, tmp_path):
    import shutil
    from iblkit.report import build_report
    shutil.copy(positional_run / "fiatlux" / "sources.json", tmp_path / "sources.json")
    html = build_report(tmp_path)
    assert "median |log ratio|" in html and "coverage by probe" not in html


def test_positional_lights_alone_get_their_table(positional_run, tmp_path):
    import shutil
    from iblkit.report import build_report
    shutil.copy(positional_run / "fiatlux" / "lights.json", tmp_path / "lights.json")
    html = build_report(tmp_path)
    assert "Positional lights (" in html and "power Φ = π L A" in html
    sec = html[html.index("Positional lights ("):html.index('id="numbers"')]
    assert sec.count("<td>sphere</td>") == 1 and sec.count("<td>area</td>") == 2
