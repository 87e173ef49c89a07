"""Frames from files: EXIF, f-number/ISO, and every bad input of the issue, through the API and the CLI."""
import json

import numpy as np
import pytest

from iblkit import IblkitError
from iblkit.capture import assemble_hdr, parse_times, stack_info
from iblkit.cli import main
from iblkit.io import load_image, write_image

from capture_synth import sensor_stack


def _tif(path, codes, **meta):
    write_image(path, codes.astype(np.float32) / 65535.0, metadata=meta or None)
    return path


@pytest.fixture
def stack(tmp_path, scene):
    times = [1 / 60, 1 / 250, 1 / 1000]
    frames = sensor_stack(scene, times)
    paths = [_tif(tmp_path / f"f{k}.tif", f) for k, f in enumerate(frames)]
    return tmp_path, paths, times


def test_parse_times():
    assert parse_times("1/60,1/250, 0.001,2") == pytest.approx([1 / 60, 0.004, 0.001, 2.0])
    for bad in ["1/0", "-1", "abc", "0"]:
        with pytest.raises(IblkitError):
            parse_times(bad)


def test_exif_time_fnumber_iso(tmp_path):
    # JPEG: OpenImageIO's TIFF writer keeps ExposureTime and FNumber but drops ISO
    a = np.full((8, 8, 3), 0.3, np.float32)
    p1, p2 = tmp_path / "a.jpg", tmp_path / "b.jpg"
    write_image(p1, a, metadata={"ExposureTime": 1 / 100, "FNumber": 8.0, "Exif:ISOSpeedRatings": 100})
    write_image(p2, a, metadata={"ExposureTime": 1 / 100, "FNumber": 4.0, "Exif:ISOSpeedRatings": 400})
    infos = stack_info([p1, p2])
    assert infos[0].exposure_time == pytest.approx(0.01, rel=1e-3) and infos[0].time_source == "exif"
    # same time, 2 stops wider, 2 stops more gain: 16× the exposure of the first
    assert infos[1].exposure / infos[0].exposure == pytest.approx(16.0)


def test_exif_from_tiff_written_elsewhere(tmp_path):
    # a camera/raw-converter TIFF: ExposureTime (33434), FNumber (33437), ISO (34855) as tifffile writes them
    import tifffile
    a = (np.random.default_rng(0).random((8, 8, 3)) * 30000).astype(np.uint16)
    for name, t, n, iso in (("a.tif", (1, 250), (8, 1), 100), ("b.tif", (1, 1000), (4, 1), 200)):
        tifffile.imwrite(tmp_path / name, a, extratags=[(33434, "2I", 1, t, True), (33437, "2I", 1, n, True),
                                                        (34855, "H", 1, iso, True)])
    fa, fb = stack_info([tmp_path / "a.tif", tmp_path / "b.tif"])
    assert (fa.exposure_time, fa.f_number, fa.iso) == pytest.approx((1 / 250, 8, 100), rel=1e-6)
    assert (fb.exposure_time, fb.f_number, fb.iso) == pytest.approx((1 / 1000, 4, 200), rel=1e-6)
    # ¼ of the time, 2 stops wider, 1 stop more gain: e_b / e_a = ¼ · 4 · 2 = 2
    assert fb.exposure / fa.exposure == pytest.approx(2.0, rel=1e-6)


def test_files_assemble_like_arrays(stack, scene):
    d, paths, times = stack
    res = assemble_hdr(paths, times)
    assert res.method == "linear" and res.radiance.shape == scene.shape
    assert np.array_equal(res.never_recorded[10:14, 20:24], np.ones((4, 4), bool))


@pytest.mark.parametrize("case", ["single", "sizes", "duplicate", "unsorted", "missing_times", "eight_bit_linear",
                                  "all_saturated", "nan", "inf", "negative", "truncated", "corrupt", "unknown_ext",
                                  "missing_file", "copied_frame", "times_count", "half_overflow"])
def test_bad_input_cli(tmp_path, stack, scene, case, capsys):
    d, paths, times = stack
    args, tstr, needle = [str(p) for p in paths], "1/60,1/250,1/1000", None
    if case == "single":
        args, tstr, needle = args[:1], "1/60", "at least 2 frames"
    elif case == "sizes":
        _tif(d / "small.tif", np.zeros((10, 10, 3), np.uint16) + 100)
        args[1], needle = str(d / "small.tif"), "small.tif"
    elif case == "duplicate":
        tstr, needle = "1/60,1/60,1/1000", "same exposure"
    elif case == "unsorted":
        tstr, needle = "1/1000,1/250,1/60", "darker"
    elif case == "missing_times":
        tstr, needle = None, "no exposure time"
    elif case == "eight_bit_linear":
        for k in range(2):
            write_image(d / f"e{k}.png", np.full((8, 8, 3), 0.2 * (k + 1), np.float32))
        args, tstr, needle = [str(d / "e0.png"), str(d / "e1.png")], "1/100,1/50", "8-bit"
        args += ["--response", "linear"]
    elif case == "all_saturated":
        for k in range(2):
            _tif(d / f"s{k}.tif", np.full((8, 8, 3), 65535, np.uint16))
        args, tstr, needle = [str(d / "s0.tif"), str(d / "s1.tif")], "1/100,1/50", "saturated"
    elif case in ("nan", "inf", "negative"):
        a = np.ones((8, 8, 3), np.float32) * np.linspace(0.1, 0.5, 8)[:, None, None]
        b = a / 4
        b[3, 3] = {"nan": np.nan, "inf": np.inf, "negative": -0.5}[case]
        write_image(d / "a.exr", a)
        write_image(d / "b.exr", b)
        args, tstr = [str(d / "a.exr"), str(d / "b.exr")], "1/10,1/40"
        needle = {"nan": "b.exr: 1 pixel is NaN", "inf": "b.exr: 1 pixel is NaN or infinite",
                  "negative": "b.exr: 1 pixel is negative"}[case]
    elif case == "corrupt":
        raw = bytearray(paths[1].read_bytes())
        raw[:8] = b"\xde\xad\xbe\xef" * 2  # the TIFF magic destroyed: not an image any more
        (d / "bad.tif").write_bytes(bytes(raw))
        args[1], needle = str(d / "bad.tif"), "bad.tif: cannot read image"
    elif case == "copied_frame":
        # the same frame under another name and another time: equally bright, so only its pixels tell
        (d / "copy.tif").write_bytes(paths[0].read_bytes())
        args[1], needle = str(d / "copy.tif"), "same pixels"
    elif case == "times_count":
        tstr, needle = "1/60,1/250", "2 exposure times given for 3 frames"
    elif case == "half_overflow":  # the bright end (5e6 DN/s) and the sun would become +Inf in half float
        args, needle = args + ["--half"], "out.exr: "
        expect_over = _half_overflow_counts(scene)
    elif case == "truncated":
        raw = paths[1].read_bytes()
        (d / "cut.tif").write_bytes(raw[: len(raw) // 3])
        args[1], needle = str(d / "cut.tif"), "cut.tif"
    elif case == "unknown_ext":
        (d / "frame.xyz").write_bytes(b"\0" * 100)
        args[1], needle = str(d / "frame.xyz"), "extension"
    elif case == "missing_file":
        args[1], needle = str(d / "nope.tif"), "not found"
    out = d / "out.exr"
    cmd = ["assemble", *args, "--out", str(out), "--mask", str(d / "mask.png")]
    if tstr:
        cmd += ["--times", tstr]
    rc = main(cmd)
    err = capsys.readouterr().err
    assert rc != 0
    assert needle.lower() in err.lower(), err
    assert "Traceback" not in err
    assert not out.exists() and not (d / "mask.png").exists()
    if case == "half_overflow":
        import re
        n = int(re.search(r"out\.exr: (\d+) values exceed half float", err).group(1))
        truth, near = expect_over
        # the merged radiance is the scene's to sensor noise: only values near the limit may flip
        assert abs(n - truth) <= near, (n, truth, near)


def _half_overflow_counts(scene):
    """How many of the scene's values (DN/s, the merge's unit) exceed half float's 65504, and how many
    lie within 2 % of it (shot and read noise of the merged frames is under 1 % there)."""
    half_max = float(np.finfo(np.float16).max)
    return int((scene > half_max).sum()), int((np.abs(scene / half_max - 1) < 0.02).sum())


def test_cli_success_json_mask_scale(stack, capsys):
    d, paths, times = stack
    cal = d / "cal.json"
    cal.write_text(json.dumps({"lens_ratio": [2, 2, 2], "mirror_reflectivity": [0.5, 0.5, 0.5]}))
    rc = main(["assemble", *map(str, paths), "--times", "1/60,1/250,1/1000", "--out", str(d / "a.exr"),
               "--mask", str(d / "m.png"), "--json"])
    s = json.loads(capsys.readouterr().out)
    assert rc == 0 and s["never_recorded"] == 16 and s["width"] == 96 and s["dynamic_range"] > 1e3
    rc = main(["assemble", *map(str, paths), "--times", "1/60,1/250,1/1000", "--out", str(d / "b.exr"),
               "--calibration", str(cal), "--quiet"])
    assert rc == 0 and capsys.readouterr().out == ""
    a, b = load_image(d / "a.exr").pixels, load_image(d / "b.exr").pixels
    assert np.allclose(b, a * 4, rtol=1e-6)
    m = load_image(d / "m.png").pixels
    assert m.shape[:2] == (64, 96) and (m[..., 0] > 0).sum() == 16


def test_cli_calibrate(tmp_path, capsys):
    ref = np.ones((20, 20, 3), np.float32) * 3.0
    write_image(tmp_path / "ref.exr", ref)
    write_image(tmp_path / "probe.exr", ref / np.array([1.42, 1.40, 1.38], np.float32))
    cal = tmp_path / "cal.json"
    rc = main(["calibrate", "lens", str(tmp_path / "ref.exr"), str(tmp_path / "probe.exr"), "--region", "2,2,10,10",
               "--write", str(cal), "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and np.allclose(out["value"], [1.42, 1.40, 1.38], rtol=1e-5)
    assert np.allclose(json.loads(cal.read_text())["lens_ratio"], [1.42, 1.40, 1.38], rtol=1e-5)
    rc = main(["calibrate", "mirror", str(tmp_path / "ref.exr"), "--direct", "0,0,5,5", "--reflected", "30,0,5,5"])
    assert rc == 2 and "outside" in capsys.readouterr().err


def test_cli_debevec_with_response_files_and_align(tmp_path, capsys):
    rng = np.random.default_rng(0)
    from scipy.ndimage import gaussian_filter
    g = gaussian_filter(rng.random((96, 128)), 6)
    g = (g - g.min()) / (g.max() - g.min())
    X = np.exp(8 * g - 4)[..., None] * np.array([1.0, 0.8, 0.6])  # e^-4 … e^4
    times = [1.0, 1 / 4, 1 / 16, 1 / 64]
    paths = []
    for k, t in enumerate(times):
        v = np.clip((X * t / (X * t + 1)) ** (1 / 2.2), 0, 1).astype(np.float32)
        write_image(tmp_path / f"j{k}.png", v)
        paths.append(str(tmp_path / f"j{k}.png"))
    rc = main(["assemble", *paths, "--times", "1,1/4,1/16,1/64", "--out", str(tmp_path / "o.hdr"), "--align",
               "--response", "debevec", "--save-response", str(tmp_path / "r.json"), "--plot-response", str(tmp_path / "r.png"), "--json"])
    s = json.loads(capsys.readouterr().out)
    assert rc == 0 and s["method"] == "debevec1997"
    assert np.abs(np.array(s["offsets"])).max() <= 1  # a registered stack: MTB finds ≤ 1 px (clipped frames)
    assert (tmp_path / "r.json").exists() and (tmp_path / "r.png").exists() and (tmp_path / "o.hdr").exists()
    rc = main(["assemble", *paths, "--times", "1,1/4,1/16,1/64", "--out", str(tmp_path / "o2.exr"),
               "--response", str(tmp_path / "r.json"), "--align", "--quiet"])
    assert rc == 0
    a, b = load_image(tmp_path / "o.hdr").pixels, load_image(tmp_path / "o2.exr").pixels
    assert np.allclose(a, b, rtol=1 / 128)  # same response and offsets; RGBE vs float storage
    # a linear response asked of 8-bit frames, and a response file for other data, are refused
    assert main(["assemble", *paths, "--times", "1,1/4,1/16,1/64", "--out", str(tmp_path / "o3.exr"),
                 "--response", "linear"]) == 2
    assert not (tmp_path / "o3.exr").exists()


def test_cli_previews_exposure_and_convert_scale(stack, capsys):
    d, paths, times = stack
    rc = main(["assemble", *map(str, paths), "--times", "1/60,1/250,1/1000", "--out", str(d / "a.exr"),
               "--preview", str(d / "auto.png"), "--json"])
    s = json.loads(capsys.readouterr().out)
    assert rc == 0 and s["preview"] == str(d / "auto.png") and np.isfinite(s["preview_exposure"])
    rc = main(["assemble", *map(str, paths), "--times", "1/60,1/250,1/1000", "--out", str(d / "b.exr"),
               "--preview", str(d / "dark.png"), "--exposure", str(s["preview_exposure"] - 3), "--quiet"])
    assert rc == 0
    auto, dark = load_image(d / "auto.png").pixels, load_image(d / "dark.png").pixels
    assert auto.shape == (64, 96, 3) and auto.max() <= 255
    assert dark.mean() < auto.mean()  # 3 stops less exposure: a darker preview
    # --exposure without a preview is an error, and nothing is written
    assert main(["assemble", *map(str, paths), "--times", "1/60,1/250,1/1000", "--out", str(d / "c.exr"),
                 "--exposure", "1"]) == 2
    assert not (d / "c.exr").exists()
    # convert: --scale multiplies the radiance before resampling, so the power scales with it
    ll = np.random.default_rng(3).random((16, 32, 3)).astype(np.float32) + 0.1
    write_image(d / "ll.exr", ll)
    capsys.readouterr()
    assert main(["convert", str(d / "ll.exr"), str(d / "x.exr"), "--to", "latlong", "--json"]) == 0
    p1 = json.loads(capsys.readouterr().out)["power_out"]
    assert main(["convert", str(d / "ll.exr"), str(d / "y.exr"), "--to", "latlong", "--scale", "2,3,4",
                 "--preview", str(d / "y.png"), "--json"]) == 0
    p2 = json.loads(capsys.readouterr().out)["power_out"]
    assert np.allclose(np.array(p2) / np.array(p1), [2, 3, 4], rtol=1e-5) and (d / "y.png").exists()


def test_cli_calibrate_refuses_8bit_and_reads_16bit_linear(tmp_path, capsys):
    write_image(tmp_path / "a.png", np.full((8, 8, 3), 0.5, np.float32))
    rc = main(["calibrate", "mirror", str(tmp_path / "a.png"), "--direct", "0,0,4,4", "--reflected", "4,4,4,4"])
    assert rc == 2 and "a.png: 8-bit" in capsys.readouterr().err
    a = np.ones((8, 8, 3), np.float32) * 0.8
    a[4:, 4:] *= np.array([0.632, 0.647, 0.653], np.float32)
    write_image(tmp_path / "b.tif", a)  # 16-bit code values: linear, and the ratio is unit-free
    rc = main(["calibrate", "mirror", str(tmp_path / "b.tif"), "--direct", "0,0,4,4", "--reflected", "4,4,4,4",
               "--json"])
    assert rc == 0 and np.allclose(json.loads(capsys.readouterr().out)["value"], [0.632, 0.647, 0.653], atol=1e-4)


@pytest.mark.parametrize("opts,needle", [(["--lambda", "-1"], "--lambda"), (["--lambda", "nan"], "--lambda"),
                                         (["--samples", "100"], "cannot determine"),
                                         (["--saturation", "300"], "above the frame's largest code value 255")])
def test_bad_response_options(tmp_path, capsys, opts, needle):
    # 3 frames of 8 bits: Debevec needs N·2 > 255 samples; a clipping level above 255 would hide the clipped pixels
    x = np.linspace(0.02, 1.0, 24 * 32, dtype=np.float32).reshape(24, 32, 1).repeat(3, axis=2)
    paths = []
    for k, t in enumerate((1.0, 0.5, 0.25)):
        write_image(tmp_path / f"f{k}.png", np.clip(x * t * 1.5, 0, 1) ** (1 / 2.2))
        paths.append(str(tmp_path / f"f{k}.png"))
    rc = main(["assemble", *paths, "--times", "1,1/2,1/4", "--response", "debevec", "--out", str(tmp_path / "o.exr"),
               *opts])
    err = capsys.readouterr().err
    assert rc == 2 and needle in err and "Traceback" not in err and not (tmp_path / "o.exr").exists()
