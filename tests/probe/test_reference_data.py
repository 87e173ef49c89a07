"""Conventions against files made by other software: OpenEXR's Stage pair, Blender Cycles' render-xcheck."""
import json

import numpy as np

from iblkit.io import load_image
from iblkit.probe import detect_format, direction_to_pixel, resample, sample

LUMA = np.array([0.2126, 0.7152, 0.0722])


def test_stage_cube_and_latlong_agree(shared_data):
    ll = load_image(shared_data / "real" / "openexr_StageEnvLatLong.exr")
    cube = load_image(shared_data / "real" / "openexr_StageEnvCube.exr")
    fl, fc = detect_format(ll), detect_format(cube)  # from their envmap attributes
    assert fl == ("latlong", "openexr") and fc == ("cube", "openexr")
    ref = ll.pixels[..., :3] @ LUMA
    out = resample(cube.pixels[..., :3], fc.fmt, fl.fmt, ll.pixels.shape[:2], src_convention=fc.convention,
                   dst_convention=fl.convention, supersample=2)
    rel = np.abs(out @ LUMA - ref) / np.maximum(ref, 1e-3)
    assert np.median(rel) < 0.02  # measured 1.1 % (the two files were filtered separately by ILM)
    # the agreement really tests the conventions: our own lat-long convention is far off
    wrong = resample(cube.pixels[..., :3], "cube", "latlong", ll.pixels.shape[:2], supersample=1,
                     dst_convention="iblkit")
    assert np.median(np.abs(wrong @ LUMA - ref) / np.maximum(ref, 1e-3)) > 0.3


def _readme_blender_direction(col, row, w=1024, h=512):
    """render-xcheck README: u = (col + ½)/W, θ = π(row + ½)/H, φ = 2πu, d = (−sinθ cosφ, cosθ, −sinθ sinφ)."""
    u = (np.asarray(col) + 0.5) / w
    th = np.pi * (np.asarray(row) + 0.5) / h
    ph = 2 * np.pi * u
    return np.stack([-np.sin(th) * np.cos(ph), np.cos(th), -np.sin(th) * np.sin(ph)], axis=-1)


def test_render_xcheck_blender_landmarks(shared_data):
    h, w = 512, 1024
    x, y = direction_to_pixel("latlong", np.array([[1.0, 0, 0], [0, 0, -1], [0, 0, 1], [-1, 0, 0]]), h, w, "blender")
    assert np.allclose(x, [w * 0.5 - 0.5, w * 0.25 - 0.5, w * 0.75 - 0.5, -0.5])  # centre +X, u=¼ −Z, u=¾ +Z, u=0 −X
    assert np.allclose(y, h / 2 - 0.5)
    _, yz = direction_to_pixel("latlong", [0, 1, 0], h, w, "blender")
    assert np.isclose(yz, -0.5)  # row 0 = +Y (its top edge is the zenith)


def test_render_xcheck_narrow_fov_values(shared_data):
    folder = shared_data / "synthetic" / "render-xcheck"
    env = load_image(folder / "env_latlong.exr").pixels[..., :3]
    ver = json.loads((folder / "verification.json").read_text())
    for view in ver["env"]["narrow_fov"]:
        # the pixel position Cycles' formula gives for the listed (4-decimal) direction
        x, y = direction_to_pixel("latlong", view["dir_w"], 512, 1024, "blender")
        assert abs(x - view["env_col"]) < 0.05 and abs(y - view["env_row"]) < 0.05
        # the bilinear value at the exact direction (rebuilt from the README's formula)
        d = _readme_blender_direction(view["env_col"], view["env_row"])
        got = sample(env, "latlong", d, convention="blender")
        pred = np.array(view["predicted"])  # printed to 5 decimals
        assert np.all(np.abs(got - pred) <= 6e-6 + 3e-4 * pred), (view["dir_w"], got, pred)


def test_mitsuba_convention_is_mitsubas_own_envmap_lookup():
    """Mitsuba 3's envmap emitter (identity to_world) evaluated in random directions == sample(…, "mitsuba")."""
    import drjit as dr

    from iblkit._mitsuba import mitsuba
    mi = mitsuba()
    rng = np.random.default_rng(0)
    img = rng.uniform(0.2, 1.0, (8, 16, 3)).astype(np.float32)
    emitter = mi.load_dict({"type": "envmap", "bitmap": mi.Bitmap(img)})
    d = rng.normal(size=(500, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    si = dr.zeros(mi.SurfaceInteraction3f, len(d))
    si.wi = mi.Vector3f(-d[:, 0], -d[:, 1], -d[:, 2])  # wi points away from the emitter
    val = emitter.eval(si)
    val = np.stack([np.array(val[i]) for i in range(3)], axis=-1)
    assert np.abs(val - sample(img, "latlong", d, "mitsuba")).max() < 1e-5
    # and a neighbouring convention is measurably different
    assert np.abs(val - sample(img, "latlong", d, "iblkit")).max() > 0.05
