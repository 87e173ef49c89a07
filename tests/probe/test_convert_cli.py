"""``iblkit convert``: conversions, metadata, ball cropping, and exit codes for bad input."""
import json
import subprocess
import sys

import numpy as np
import pytest

from iblkit.cli import main
from iblkit.io import load_image, write_image
from iblkit.probe import detect_format, integrate

from ._helpers import render, smooth_env, synth_photo


@pytest.fixture()
def ll_file(tmp_path):
    p = tmp_path / "env.exr"
    write_image(p, render("latlong", 32).astype(np.float32))
    return p


def _run(capsys, *argv):
    rc = main(["convert", *map(str, argv)])
    out, err = capsys.readouterr()
    return rc, out, err


def test_convert_latlong_to_mirrorball_json_and_mask(tmp_path, ll_file, capsys):
    out, mask = tmp_path / "ball.exr", tmp_path / "mask.png"
    rc, so, _ = _run(capsys, ll_file, out, "--to", "mirrorball", "--size", "64", "--mask-out", mask, "--json")
    assert rc == 0
    s = json.loads(so)
    assert s["from"] == "latlong" and s["from_convention"] == "iblkit" and s["to"] == "mirrorball"
    assert (s["width"], s["height"]) == (64, 64) and np.allclose(s["power_ratio"], 1, atol=5e-3)
    img = load_image(out)
    assert detect_format(img) == ("mirrorball", None) and img.envmap is None
    m = load_image(mask, normalize=True).pixels[..., 0]
    assert m[0, 0] == 1 and m[32, 32] == 0
    assert np.allclose(integrate(img.pixels, "mirrorball"), integrate(load_image(ll_file).pixels, "latlong"),
                       rtol=5e-3)


def test_convert_writes_envmap_only_for_imfenvmap_layouts(tmp_path, ll_file, capsys):
    a, b, c = tmp_path / "exr.exr", tmp_path / "blender.exr", tmp_path / "cube.exr"
    assert _run(capsys, ll_file, a, "--to", "latlong", "--to-convention", "openexr", "--quiet")[0] == 0
    assert _run(capsys, ll_file, b, "--to", "blender", "--quiet")[0] == 0
    assert _run(capsys, a, c, "--to", "cube", "--size", "16", "--quiet")[0] == 0  # --from from envmap
    ia, ib, ic = load_image(a), load_image(b), load_image(c)
    assert ia.envmap == "latlong" and detect_format(ia) == ("latlong", "openexr")
    assert ib.envmap is None and detect_format(ib) == ("latlong", "blender")
    assert ic.envmap == "cube" and ic.pixels.shape[:2] == (96, 16) and detect_format(ic) == ("cube", "openexr")


def test_rotate_and_matrix_agree(tmp_path, ll_file, capsys):
    from iblkit.probe import rotation_matrix
    r = rotation_matrix(30, 10, -5)
    a, b = tmp_path / "a.exr", tmp_path / "b.exr"
    assert _run(capsys, ll_file, a, "--to", "latlong", "--rotate", "30,10,-5", "-q")[0] == 0
    assert _run(capsys, ll_file, b, "--to", "latlong", "--matrix", ",".join(f"{v:.15g}" for v in r.ravel()), "-q")[0] == 0
    assert np.allclose(load_image(a).pixels, load_image(b).pixels, atol=1e-6)


def test_crop_ball_found_and_given(tmp_path, capsys):
    photo = tmp_path / "photo.exr"
    write_image(photo, synth_photo(None, "latlong", 240, 320, 160.4, 118.7, 90.3, env_fn=smooth_env).astype(np.float32))
    out, out2, mask = tmp_path / "ball.exr", tmp_path / "ll.exr", tmp_path / "m.png"
    rc, so, _ = _run(capsys, "--crop-ball", photo, out, "--json", "--mask-out", mask)
    s = json.loads(so)
    assert rc == 0 and s["ball"]["found"] and abs(s["ball"]["center"][0] - 160.4) < 0.3
    assert abs(s["ball"]["radius"] - 90.3) < 0.3 and s["width"] == round(2 * s["ball"]["radius"])
    assert s["ball"]["hidden_pixels"] > 0
    rc, so, _ = _run(capsys, "--crop-ball", photo, out2, "--center", "160.4,118.7", "--radius", "90.3", "--to",
                     "latlong", "--size", "64x32", "--json")
    s = json.loads(so)
    assert rc == 0 and not s["ball"]["found"] and (s["width"], s["height"]) == (64, 32)


@pytest.mark.parametrize("args,needle", [
    (["--to", "latlon"], "did you mean 'latlong'"),
    (["--to", "latlong", "--from", "cube"], "6 faces"),
    (["--to", "latlong", "--to-convention", "unity"], "convention"),
    (["--to", "cube", "--matrix", "1,0,0,0,1,0,0,0,-1"], "proper rotation"),
    (["--to", "cube", "--rotate", "1,2"], "3 finite"),
    (["--to", "cube", "--size", "0x5"], "--size"),
    (["--to", "cube", "--center", "1,2"], "together"),
    ([], "--to FMT is required"),
])
def test_bad_arguments_exit_2_without_output(tmp_path, ll_file, capsys, args, needle):
    out = tmp_path / "out.exr"
    rc, _, err = _run(capsys, ll_file, out, *args)
    assert rc == 2 and needle in err and "Traceback" not in err
    assert not out.exists()


def test_bad_files_exit_2_without_output(tmp_path, capsys):
    out = tmp_path / "out.exr"
    nan = tmp_path / "nan.exr"
    img = render("latlong", 8).astype(np.float32)
    img[3, 4, 0] = np.nan
    write_image(nan, img)
    odd = tmp_path / "odd.exr"
    write_image(odd, np.ones((10, 13, 3), np.float32))
    for src, needle in [(nan, "NaN"), (odd, "cannot tell"), (tmp_path / "missing.exr", "not found")]:
        rc, _, err = _run(capsys, src, out, "--to", "cube")
        assert rc == 2 and needle in err and str(src) in err, err
        assert not out.exists()
    rc, _, err = _run(capsys, odd, odd, "--to", "cube")
    assert rc == 2 and "overwrite" in err


def test_console_exit_codes(tmp_path, ll_file):
    out = tmp_path / "o.exr"
    ok = subprocess.run([sys.executable, "-m", "iblkit.cli", "convert", str(ll_file), str(out), "--to", "angular",
                         "--quiet"], capture_output=True, text=True)
    assert ok.returncode == 0 and out.exists() and ok.stdout == ""
    bad = subprocess.run([sys.executable, "-m", "iblkit.cli", "convert", str(ll_file), str(tmp_path / "x.exr"),
                          "--to", "nope"], capture_output=True, text=True)
    assert bad.returncode == 2 and "unknown panorama format" in bad.stderr and not (tmp_path / "x.exr").exists()


def test_negative_and_infinite_input(tmp_path, capsys):
    img = render("latlong", 8).astype(np.float32)
    out = tmp_path / "out.exr"
    # a broken map: refused, named, nothing written
    bad = img.copy()
    bad[2, 3] = -5.0
    write_image(tmp_path / "neg.exr", bad)
    rc, _, err = _run(capsys, tmp_path / "neg.exr", out, "--to", "cube")
    assert rc == 2 and "neg.exr: image holds negative values in 1 pixel" in err and not out.exists()
    rc, o, _ = _run(capsys, tmp_path / "neg.exr", out, "--to", "cube", "--clamp-negative", "--json")
    assert rc == 0 and json.loads(o)["clamped_pixels"] == 1 and load_image(out).pixels.min() >= 0
    out.unlink()
    # lossy-compression dust (as DWAB leaves in Blender's maps): kept, counted, converted
    dust = img.copy()
    dust[2, 3, 0] = -1e-6 * float(img.max())
    write_image(tmp_path / "dust.exr", dust)
    rc, o, _ = _run(capsys, tmp_path / "dust.exr", out, "--to", "cube", "--json")
    assert rc == 0 and json.loads(o)["negative_pixels"] == 1 and json.loads(o)["clamped_pixels"] == 0
    out.unlink()
    inf = img.copy()
    inf[1, 1, 2] = np.inf
    write_image(tmp_path / "inf.exr", inf)
    rc, _, err = _run(capsys, tmp_path / "inf.exr", out, "--to", "cube")
    assert rc == 2 and "inf.exr" in err and "Inf" in err and not out.exists()


def test_square_input_without_metadata_says_what_it_assumed(tmp_path, capsys):
    write_image(tmp_path / "sq.hdr", render("angular", 16).astype(np.float32))
    rc, _, err = _run(capsys, tmp_path / "sq.hdr", tmp_path / "o.exr", "--to", "latlong")
    assert rc == 0 and "taken as a mirror ball" in err and "--from angular" in err
    rc, _, err = _run(capsys, tmp_path / "sq.hdr", tmp_path / "o2.exr", "--from", "angular", "--to", "latlong")
    assert rc == 0 and "note" not in err


@pytest.mark.parametrize("args,needle", [(["--supersample", "1000"], "between 1 and 64"),
                                         (["--size", "100000"], "too large")])
def test_absurd_sizes_are_refused_not_attempted(tmp_path, ll_file, capsys, args, needle):
    rc, _, err = _run(capsys, ll_file, tmp_path / "o.exr", "--to", "latlong", *args)
    assert rc == 2 and needle in err and "Traceback" not in err and not (tmp_path / "o.exr").exists()
