"""The report page without a browser: HDR packing, self-containment, discovery, CLI errors."""
import json
import re

import numpy as np
import pytest

from iblkit.cli import main
from iblkit.report import discover, pack_hdr, unpack_hdr


def test_hdr_packing_keeps_values_over_50_stops():
    rng = np.random.default_rng(0)
    img = np.exp2(rng.uniform(-25, 25, (16, 32, 3))).astype(np.float32)
    img[0, 0] = 0.0
    img[1, 1, 2] = -3.0
    back = unpack_hdr(pack_hdr(img))
    assert back[0, 0].tolist() == [0, 0, 0] and back[1, 1, 2] == 0
    ok = img > 0
    rel = np.abs(back[ok] / img[ok] - 1)
    assert rel.max() < 1e-3  # half a code step over 50 stops: 0.03 %


def test_pack_hdr_automatic_exposure_maps_log_average_to_key():
    img = np.full((8, 8, 3), 4.0, np.float32)
    assert float(pack_hdr(img)["ev"]) == pytest.approx(np.log2(0.18 / 4.0), abs=1e-3)


def test_report_is_self_contained(demo_run):
    html = (demo_run / "report.html").read_text()
    srcs = re.findall(r'\ssrc="([^"]*)"', html)
    assert srcs and all(s.startswith("data:image/") for s in srcs)
    assert not re.search(r'(src|href)="(https?:)?//', html)
    assert "<link" not in html  # the style is inline
    for sid in ("capture", "sun", "composite", "lights-lights", "numbers", "warnings"):
        assert f'id="{sid}"' in html, sid
    assert not list(demo_run.glob(".report.*"))  # the atomic write left no temporary file


def test_report_shows_every_measured_number(demo_run):
    html = (demo_run / "report.html").read_text()
    sun = json.loads((demo_run / "sun" / "sun.json").read_text())
    assert f"{sun['rms_error']:.4e}" in html or f"{sun['rms_error']:.5g}" in html
    comp = json.loads((demo_run / "composite" / "composite.json").read_text())
    assert f"{comp['albedo']['covered_pixels']}" in html
    lights = json.loads((demo_run / "lights" / "lights.json").read_text())
    assert html.count("<tr><td>") >= len(lights["lights"])


def test_discover_finds_each_stage(demo_run):
    f = discover(demo_run)
    assert f.stages == ["capture", "sun", "composite", "lights"]
    assert f.sun == (demo_run / "sun").resolve() and f.composite == (demo_run / "composite").resolve()


def test_demo_prints_its_report(demo_run_base):
    run, summary = demo_run_base
    assert summary["report"] == str(run / "report.html")
    assert (run / "report.html").stat().st_size > 10_000


def test_cli_report(demo_run, tmp_path, capsys):
    out = tmp_path / "r.html"
    assert main(["report", str(demo_run), "--out", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["report"] == str(out) and out.stat().st_size == doc["bytes"] > 10_000


def test_cli_report_errors(tmp_path, capsys):
    assert main(["report", str(tmp_path / "missing")]) == 2
    assert "not a folder" in capsys.readouterr().err
    assert main(["report", str(tmp_path)]) == 2
    assert "no stage outputs" in capsys.readouterr().err
    assert main(["report", str(tmp_path), "--out", str(tmp_path / "r.pdf")]) == 2
    assert ".html" in capsys.readouterr().err


def test_capture_only_folder_with_a_response(tmp_path):
    from iblkit.capture import Response, save_response
    from iblkit.io import write_image
    from iblkit.report import build_report
    rng = np.random.default_rng(2)
    probe = np.exp2(rng.uniform(-4, 12, (32, 32, 3))).astype(np.float32)
    write_image(tmp_path / "probe.exr", probe)
    codes = np.arange(256, dtype=np.float64)
    save_response(tmp_path / "camera_response.json",
                  Response(np.tile(codes / 128.0, (3, 1)), 255.0, "linear"))
    f = discover(tmp_path)
    assert f.stages == ["capture"] and f.responses == [tmp_path / "camera_response.json"]
    html = build_report(tmp_path)
    assert "recovered response curves" in html and 'id="sun"' not in html and 'id="composite"' not in html
    # the dynamic range of the probe, in stops, as the page states it
    lum = probe @ np.array([0.2126, 0.7152, 0.0722])
    assert f"{np.log2(lum.max() / lum.min()):.5g}" in html
