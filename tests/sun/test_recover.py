"""§6.2.1 end to end: analytic cases, the Cycles sun-dev shoot, overcast, outputs and bad inputs."""
import json
import math
import re

import numpy as np
import pytest

from iblkit.cli import main as cli
from iblkit.errors import IblkitError
from iblkit.io import read_image, write_image
from iblkit.sun import (SUN_JSON_KEYS, angle_between_deg, diffuse_sphere_normals,
                        load_sun_json, recover_sun, recover_sun_from_shoot, sun_diffuse_sphere,
                        sun_disk_coverage, write_sun_outputs)

SUN_DEV = "synthetic/sun-dev"


def analytic_case(diameter=0.53, n=256, m=128, sun=(5.0e4, 4.6e4, 4.0e4), env=(1.0, 0.9, 1.2),
                  direction=(0.45, 0.6, 0.66), clip=50.0, saturates_above=2e-3):
    """A constant environment plus a disk sun, clipped where it covers more than ``saturates_above`` of
    a pixel (recorded, partly covered, below), and the exact white sphere (D_complete) it makes.

    Built with the solver's own disk model; test_independent_reference.py builds both without it."""
    s = np.asarray(direction, float)
    s /= np.linalg.norm(s)
    sun = np.asarray(sun, float) * (0.53 / diameter) ** 2   # keep the sun's irradiance similar
    env = np.asarray(env, float)
    cov = sun_disk_coverage(s, diameter, n)
    probe = (env + cov[..., None] * sun).astype(np.float32)
    never = cov > saturates_above
    probe[never] = clip * env                               # what an assembly reports for clipped pixels
    nrm, _ = diffuse_sphere_normals(m)
    lit = np.stack([sun_diffuse_sphere(nrm, s, diameter, radiance=L, rings=64, azimuths=128) for L in sun], -1)
    gray = (env + lit).astype(np.float32)
    return probe, never, gray, s, sun


@pytest.mark.parametrize("diameter, saturates_above", [(0.53, 2e-3), (3.0, 2e-3), (4.0, 0.6)])
def test_analytic_constant_environment_and_disk_sun(diameter, saturates_above):
    # (4°, 0.6): a large dim sun whose edge pixels were recorded, only its core clipped
    probe, never, gray, s, sun = analytic_case(diameter, saturates_above=saturates_above)
    res = recover_sun(probe, never, gray, diameter_deg=diameter)
    assert res.found and res.direction_source == "detected"
    assert np.all(np.abs(res.radiance / sun - 1) < 1e-3), res.radiance / sun
    assert np.all(np.abs(res.alpha_region_mean * res.unit_radiance / sun - 1) < 1e-3)
    assert angle_between_deg(res.direction, s) < 0.05
    assert res.rms_error < 1e-3
    # the complete probe holds the sun's full flux, the sun-less one none of it
    sa = 16.0 / probe.shape[0] ** 2
    flux = (res.probe_complete - res.probe_nosun).sum(axis=(0, 1)) * sa
    omega = 2 * math.pi * (1 - math.cos(math.radians(diameter / 2)))
    assert np.allclose(flux, res.radiance * omega, rtol=1e-4)
    assert np.allclose(res.probe_nosun[never], np.array([1.0, 0.9, 1.2]), rtol=1e-4)


def test_given_direction_and_region_mean():
    probe, never, gray, s, sun = analytic_case(direction=(-0.3, 0.2, 0.93))
    solar = {"time": "2024-06-20T12:00:00Z", "latitude": 51.48, "longitude": 0.0, "north_yaw_deg": 30.0}
    res = recover_sun(probe, never, gray, direction=s, alpha_method="region_mean", solar=solar)
    assert res.direction_source == "given" and np.allclose(res.direction, s)
    assert np.all(np.abs(res.radiance / sun - 1) < 1e-3)
    assert "region-mean" in res.method
    # the solar position is reported against the direction used
    assert res.solar["angle_to_used_direction_deg"] == pytest.approx(
        angle_between_deg(s, res.solar["direction"]), abs=1e-9)
    assert "solar" in res.sun_json()


def test_overcast_probe_is_left_unchanged(tmp_path):
    probe, never, gray, s, sun = analytic_case()
    env = np.broadcast_to(np.array([1.0, 0.9, 1.2], np.float32), probe.shape).copy()
    res = recover_sun(env, None, np.broadcast_to(env[:128, :128], (128, 128, 3)).copy())
    assert not res.found and res.direction is None and np.array_equal(res.probe_complete, env)
    assert np.all(res.radiance == 0) and res.rms_error < 1e-3
    with pytest.raises(IblkitError) as e:
        recover_sun(env, np.zeros(env.shape[:2], bool), env[:128, :128].copy(), require_sun=True)
    assert e.value.exit_code == 3 and "no sun found" in str(e.value)
    paths = write_sun_outputs(res, tmp_path / "o")
    assert json.loads(open(paths["sun.json"]).read())["direction"] is None
    assert np.array_equal(read_image(paths["probe_complete.exr"]), env)


def test_outputs_sun_json_rad_and_rotation(tmp_path):
    probe, never, gray, s, sun = analytic_case()
    res = recover_sun(probe, never, gray)
    paths = write_sun_outputs(res, tmp_path / "sun")
    doc = json.loads(open(paths["sun.json"]).read())
    assert tuple(doc) == SUN_JSON_KEYS
    rad = open(paths["sun.rad"]).read().splitlines()
    assert rad[0] == "# sun.rad"
    assert re.fullmatch(r"void light suncolor 0 0 3( \S+){3}", rad[1])
    assert re.fullmatch(r"suncolor source sun 0 0 4( \S+){4}", rad[2])
    vals = [float(x) for x in rad[1].split()[-3:]]
    assert np.allclose(vals, res.radiance, rtol=1e-5)
    assert np.allclose([float(x) for x in rad[2].split()[-4:-1]], res.direction, atol=1e-5)
    back = load_sun_json(paths["sun.json"])
    assert np.allclose(back.radiance, res.radiance) and np.allclose(back.direction, res.direction)
    assert back.diameter_deg == 0.53 and back.found
    for name in ("probe_complete.exr", "probe_nosun.exr", "verification.png", "sun_report.json"):
        assert (tmp_path / "sun" / name).stat().st_size > 0
    rot = write_sun_outputs(res, tmp_path / "rot", rotation="90")
    d = np.array(json.loads(open(rot["sun.json"]).read())["direction"])
    r = res.direction
    assert np.allclose(d, [r[2], r[1], -r[0]], atol=1e-9)  # yaw +90° about +Y: x → −z, z → x


def _write_inputs(tmp_path, direction=(0.45, 0.6, 0.66)):
    probe, never, gray, s, sun = analytic_case(n=128, m=64, direction=direction)
    mirror, refl, lens = np.array([0.632, 0.647, 0.653]), np.array([0.32, 0.333, 0.346]), np.array([1.42, 1.4, 1.38])
    write_image(tmp_path / "probe.exr", probe * mirror / lens)       # back to camera units
    write_image(tmp_path / "gray.exr", gray * refl / lens)
    write_image(tmp_path / "mask.png", never.astype(np.float32))
    return ["--probe", str(tmp_path / "probe.exr"), "--probe-mask", str(tmp_path / "mask.png"),
            "--reflectance", "0.32,0.333,0.346", "--mirror-reflectivity", "0.632,0.647,0.653",
            "--lens-ratio", "1.42,1.40,1.38"], s, sun


def test_cli_end_to_end_and_bad_inputs(tmp_path, capsys):
    args, s, sun = _write_inputs(tmp_path)
    out = tmp_path / "out"
    assert cli(["sun", *args, "--diffuse", str(tmp_path / "gray.exr"), "--out", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert np.all(np.abs(np.array(doc["radiance"]) / sun - 1) < 2e-3)
    assert json.loads((out / "sun.json").read_text())["radiance"] == doc["radiance"]

    def fails(extra, text, code=2):
        o = tmp_path / f"bad{abs(hash(tuple(extra))) % 10 ** 6}"
        rc = cli(["sun", *args, *extra, "--out", str(o)])
        err = capsys.readouterr().err
        assert rc == code and text in err and "Traceback" not in err, err
        assert not o.exists() or not any(o.iterdir())

    fails(["--diffuse", str(tmp_path / "missing.exr")], "missing.exr")
    (tmp_path / "garbage.exr").write_bytes(b"not an image at all" * 10)
    fails(["--diffuse", str(tmp_path / "garbage.exr")], "garbage.exr")
    write_image(tmp_path / "wide.exr", np.ones((64, 96, 3), np.float32))
    fails(["--diffuse", str(tmp_path / "wide.exr")], "square")
    fails(["--diffuse", str(tmp_path / "gray.exr"), "--direction", "0,0,-1"], "camera-visible half")


def test_overcast_cli_exit_codes(tmp_path, capsys):
    env = np.broadcast_to(np.array([1.0, 0.9, 1.2], np.float32), (128, 128, 3)).copy()
    write_image(tmp_path / "p.exr", env)
    write_image(tmp_path / "g.exr", env[:64, :64] * 0.3)
    base = ["sun", "--probe", str(tmp_path / "p.exr"), "--diffuse", str(tmp_path / "g.exr"),
            "--reflectance", "0.3"]
    assert cli(base + ["--out", str(tmp_path / "o1")]) == 0
    assert "no sun found" in capsys.readouterr().out
    assert np.array_equal(read_image(tmp_path / "o1" / "probe_complete.exr"), env)
    assert cli(base + ["--out", str(tmp_path / "o2"), "--require-sun"]) == 3
    assert not (tmp_path / "o2").exists()


@pytest.fixture(scope="module")
def sun_dev_floats(shared_data):
    """The shoot's ideal float renders, clipped as the 1/1000 s bracket clips: an independent check of
    everything but assembly, at half the gray sphere's resolution."""
    folder = shared_data / SUN_DEV
    meta = json.loads((folder / "shoot.json").read_text())
    truth = json.loads((folder / "truth.json").read_text())
    cal = meta["calibration"]
    probe = read_image(folder / "probe_float.exr")          # environment radiance, plate units
    gray = read_image(folder / "gray_float.exr")            # white sphere, plate units
    clip = meta["saturation_dn"] / min(meta["exposures"].values()) * np.array(cal["lens_ratio"]) \
        / np.array(cal["mirror_reflectivity"])
    never = np.any(probe > clip, axis=-1)
    probe = np.minimum(probe, clip).astype(np.float32)
    gray = gray.reshape(256, 2, 256, 2, 3).mean(axis=(1, 3))   # box-filtered pixels bin exactly
    return recover_sun(probe, never, gray, diameter_deg=meta["sun_diameter_deg"]), truth


def test_sun_dev_from_float_renders(sun_dev_floats):
    res, truth = sun_dev_floats
    assert np.all(np.abs(res.radiance / np.array(truth["sun_radiance_dn"]) - 1) < 0.02)
    assert angle_between_deg(res.direction, truth["sun_direction"]) < 0.2
    assert res.rms_error < 0.02


def test_sun_dev_from_brackets(shared_data):
    """The acceptance test: through the real brackets, assembly and calibration of the shoot folder."""
    res = recover_sun_from_shoot(shared_data / SUN_DEV)
    t = res.truth_check
    assert t is not None and res.found
    assert np.all(np.abs(np.array(t["radiance_ratio"]) - 1) < 0.02), t
    assert t["direction_error_deg"] < 0.2
    assert res.rms_error < 0.02 and res.rms_error_block < res.rms_error
    # both α methods agree, and the residual is at the photograph's noise level
    assert np.allclose(res.alpha_region_mean, res.alpha_wls, rtol=0.01)
    assert np.all(res.residual_wls < 0.02)


def test_wrong_given_direction_is_flagged():
    # a given direction far from the saturated region, and a verification that cannot match: both warned
    probe, never, gray, s, sun = analytic_case()
    res = recover_sun(probe, never, gray, direction=(0.0, 1.0, 0.3))
    assert res.found and res.rms_error > 0.05
    assert any("from the saturated region" in w for w in res.warnings)
    assert any("verification RMS" in w for w in res.warnings)
    assert recover_sun(probe, never, gray).warnings == []


def test_gray_sphere_not_framed_like_the_probe():
    probe, never, gray, s, sun = analytic_case()
    small = np.zeros_like(gray)
    small[32:96, 32:96] = gray[::2, ::2]          # the sphere at half size in the middle of the frame
    with pytest.raises(IblkitError, match="not framed like the probe"):
        recover_sun(probe, never, small)


def test_glint_with_the_suns_footprint_is_told_apart_by_the_gray_sphere():
    # a saturated glint exactly the shape of the sun's footprint (the mirror image across the ball's
    # vertical axis): the footprint cannot choose, the gray sphere's shading does
    probe, never, gray, s, sun = analytic_case()
    glint = np.fliplr(never)
    probe = probe.copy()
    probe[glint] = np.array([1.0, 0.9, 1.2], np.float32)   # clipped at what it really is: consistent data
    res = recover_sun(probe, never | glint, gray)
    assert res.direction_source == "detected" and angle_between_deg(res.direction, s) < 0.05
    assert np.all(np.abs(res.radiance / sun - 1) < 1e-3), res.radiance / sun
    # the glint comes first in scan order, so the footprint alone would have taken it
    assert "explains the gray sphere best" in res.detection["reason"]


def test_negative_sun_is_an_error():
    # a gray sphere darker than the incomplete probe alone explains (wrong calibration or framing)
    probe, never, gray, s, sun = analytic_case()
    dim = (0.8 * np.array([1.0, 0.9, 1.2]) * np.ones_like(gray)).astype(np.float32)
    with pytest.raises(IblkitError, match="not positive") as e:
        recover_sun(probe, never, dim)
    assert e.value.exit_code == 3
