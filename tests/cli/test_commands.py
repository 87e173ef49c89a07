"""What the CLI layer itself promises: flags reach the API, --json, --force, the workload estimate."""
from __future__ import annotations

import inspect
import json

import numpy as np
import pytest

from iblkit.cli import _workload, main
from iblkit.errors import IblkitError


class _Called(Exception):
    def __init__(self, kwargs):
        self.kwargs = kwargs


def test_composite_scene_file_gets_seed_depth_and_albedo_spp(tmp_path, monkeypatch):
    import iblkit.composite

    def fake(path, out_dir=None, **kwargs):
        raise _Called(kwargs)

    monkeypatch.setattr(iblkit.composite, "composite_scene_file", fake)
    scene = tmp_path / "scene.json"
    scene.write_text("{}")
    with pytest.raises(_Called) as e:
        main(["composite", str(scene), "--out", str(tmp_path / "c"), "--seed", "5", "--max-depth", "3",
              "--albedo-spp", "7"])
    assert (e.value.kwargs["seed"], e.value.kwargs["max_depth"], e.value.kwargs["albedo_spp"]) == (5, 3, 7)
    with pytest.raises(_Called) as e:
        main(["composite", str(scene), "--out", str(tmp_path / "c")])
    assert not {"seed", "max_depth", "albedo_spp"} & set(e.value.kwargs)  # the file's own values stand


def test_composite_scene_file_accepts_those_keywords():
    """The API side of the test above (composite/ takes seed=, max_depth=, albedo_spp=)."""
    from iblkit.composite import composite_scene_file
    params = inspect.signature(composite_scene_file).parameters
    assert {"seed", "max_depth", "albedo_spp"} <= set(params)


def _scene(tmp_path, width=8, height=8):
    from iblkit.io import write_image
    write_image(tmp_path / "env.exr", np.full((8, 16, 3), 0.5, np.float32))
    scene = {"camera": {"position": [0, 0, 10], "look_at": [0, 0, 0], "vfov_deg": 20, "width": width,
                        "height": height},
             "environment": {"file": "env.exr", "mapping": "iblkit"},
             "objects": [{"name": "b", "sphere": {"center": [0, 0, 0], "radius": 1},
                          "material": {"type": "diffuse", "reflectance": 0.5}}], "render": {"spp": 4}}
    p = tmp_path / "scene.json"
    p.write_text(json.dumps(scene))
    return p


def test_render_writes_its_set_and_json_carries_warnings(tmp_path, capsys):
    scene = _scene(tmp_path)
    out = tmp_path / "o.exr"
    assert main(["render", str(scene), "--out", str(out), "--aov", "albedo", "--preview",
                 str(tmp_path / "o.png"), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["warnings"] == [] and sorted(p.name for p in tmp_path.iterdir()) == \
        ["env.exr", "o.albedo.exr", "o.exr", "o.png", "scene.json"]


def test_render_denoise_writes_the_denoised_image_and_only_the_asked_aovs(tmp_path, capsys):
    """--denoise: the image is the denoiser's (render.denoise.denoise_render of the same render),
    the guide and split AOVs it needed are not written, the ones asked for are."""
    from iblkit.render import load_scene, render
    from iblkit.render.denoise import GUIDE_AOVS, denoise_render
    from iblkit.io import read_image
    scene = _scene(tmp_path, 32, 24)
    out = tmp_path / "o.exr"
    assert main(["render", str(scene), "--out", str(out), "--denoise", "--aov", "normal", "--seed", "3",
                 "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["denoised"] is True
    assert sorted(p.name for p in tmp_path.iterdir()) == ["env.exr", "o.exr", "o.normal.exr", "scene.json"]
    res = render(load_scene(scene), spp=4, seed=3, aovs=("normal",) + GUIDE_AOVS)
    expected = denoise_render(load_scene(scene), res)
    np.testing.assert_allclose(read_image(out), expected, rtol=1e-5, atol=1e-6)
    assert not np.allclose(read_image(out), res.image, rtol=1e-3)


def test_render_refuses_a_runaway_before_starting_and_force_lets_the_check_pass(tmp_path, capsys):
    scene = _scene(tmp_path, 256, 256)
    rc = main(["render", str(scene), "--out", str(tmp_path / "o.exr"), "--spp", "16777216"])
    err = capsys.readouterr().err
    assert rc == 2 and "--force" in err and "--spp" in err and "hour" in err
    wl = _workload.render_workload(256, 256, 16777216)

    class Args:
        force, quiet, json = True, True, False
    assert _workload.check(wl, Args()) is wl  # past the time limit with --force: allowed


def test_what_cannot_fit_is_refused_even_with_force():
    _, total = _workload.memory()

    class Args:
        force, quiet, json = True, True, False
    with pytest.raises(IblkitError, match="too large for this machine"):
        _workload.check(_workload.Workload("x", 1.0, 2 * total, "--size"), Args())


def test_workload_estimates_scale_with_the_work():
    a = _workload.render_workload(100, 100, 64)
    b = _workload.render_workload(200, 100, 128)
    assert b.seconds == pytest.approx(4 * a.seconds)
    c = _workload.resample_workload(1e6, 3, 4)
    assert c.seconds == pytest.approx(4 * _workload.resample_workload(1e6, 3, 2).seconds)


def test_a_warning_reaches_json_and_stderr(tmp_path, capsys, monkeypatch):
    import warnings

    import iblkit.cli.calibrate as calibrate
    from iblkit.io import write_image
    write_image(tmp_path / "img.exr", np.full((8, 8, 3), 0.5, np.float32))
    real = calibrate._linear_image

    def warn_then_read(path):
        warnings.warn("something to know", UserWarning)
        return real(path)

    monkeypatch.setattr(calibrate, "_linear_image", warn_then_read)
    argv = ["calibrate", "reflectance", str(tmp_path / "img.exr"), "--sample", "0,0,2,2", "--standard", "4,4,2,2"]
    assert main(argv + ["--json"]) == 0
    assert json.loads(capsys.readouterr().out)["warnings"] == ["something to know"]
    assert main(argv) == 0
    assert "warning: something to know" in capsys.readouterr().err


def test_convert_probe_returns_a_result():
    from iblkit.io import Image
    from iblkit.probe import resolve
    from iblkit.probe.convert import convert_probe
    rng = np.random.default_rng(1)
    px = (0.1 + rng.random((32, 64, 3))).astype(np.float32)
    img = Image(pixels=px, path="mem.exr", bits=32, is_float=True, metadata={"iblkit:format": "latlong"})
    r = convert_probe(img, resolve("cube"), src=resolve("latlong"), size=16)
    assert r.pixels.shape == (96, 16, 3) and not r.mask.any()
    assert np.allclose(r.power_ratio, 1.0, atol=0.02)
    neg = px.copy()
    neg[:4] = -1.0
    img = Image(pixels=neg, path="neg.exr", bits=32, is_float=True)
    with pytest.raises(IblkitError, match="negative") as e:
        convert_probe(img, resolve("cube"), src=resolve("latlong"), size=8)
    assert e.value.path == "neg.exr"
    r = convert_probe(img, resolve("cube"), src=resolve("latlong"), size=8, clamp_negative=True)
    assert r.clamped_pixels == 4 * 64 and r.pixels.min() >= 0
    tiny = px.copy()
    tiny[0, 0] = -1e-7  # compression noise: kept as it is
    r = convert_probe(Image(pixels=tiny, path="t.exr", bits=32, is_float=True), resolve("cube"),
                      src=resolve("latlong"), size=8)
    assert r.negative_pixels == 1 and r.clamped_pixels == 0


def test_shoot_files_made_by_iblkit_are_valid(tmp_path):
    from iblkit.capture.shoot import validate_shoot
    from iblkit.demo.synthetic import make_shoot
    folder = make_shoot(tmp_path / "shoot", probe_size=16, gray_size=8, seed=1)
    meta = json.loads((folder / "shoot.json").read_text())
    assert validate_shoot(meta, folder / "shoot.json") is meta
    meta["exposures"] = {"probe_a.tif": float("inf")}
    with pytest.raises(IblkitError, match="positive number of seconds"):
        validate_shoot(meta, folder / "shoot.json")
