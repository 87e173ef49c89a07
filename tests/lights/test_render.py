"""Render checks with iblkit.render: lights vs the full map on a diffuse + plastic scene.

Relative RMSE over the objects' pixels; the noise of each render is
estimated from a second seed (RMSE between two seeds / √2).
"""

import numpy as np

from iblkit.lights import export_lights, extract_sources, lights_document, median_cut_Debevec2005, threshold_regions
from iblkit.probe import latlong_directions

import iblkit.render as render_mod

CAMERA = {"width": 48, "height": 32, "position": [0, 0.3, 4], "look_at": [0, 0, 0], "vfov_deg": 35}
OBJECTS = [
    {"name": "diffuse", "sphere": {"center": [-0.8, 0, 0], "radius": 0.7},
     "material": {"type": "diffuse", "reflectance": [0.6, 0.6, 0.6]}},
    {"name": "plastic", "sphere": {"center": [0.8, 0, 0], "radius": 0.7},
     "material": {"type": "plastic", "reflectance": [0.3, 0.4, 0.6], "roughness": 0.2}},
]


def _env(a):
    return {"file": np.asarray(a, np.float32), "mapping": "latlong", "convention": "iblkit"}


def _lights_for_renderer(lights):
    """lights.json as a dict, every key as the lights stage writes it."""
    return lights_document(lights, source_image="probe.exr")


def _stats(a, a2, b, b2, name):
    """(relative RMSE of b vs a, its expected value from noise alone, mean ratio b/a, σ of that ratio)."""
    m = a.aovs["mask." + name] > 0.999
    ref = np.sqrt(np.mean(a.image[m] ** 2))
    rel = lambda x, y: float(np.sqrt(np.mean((x[m] - y[m]) ** 2)) / ref)  # noqa: E731
    noise = np.hypot(rel(a.image, a2.image), rel(b.image, b2.image)) / np.sqrt(2)
    # σ of a mean over the mask from the per-pixel variances, (x − x₂)²/2, pixels independent.
    sig = lambda x, y: float(np.sqrt(np.sum((x[m] - y[m]) ** 2) / 2) / m.sum() / x[m].mean())  # noqa: E731
    return (rel(b.image, a.image), noise, float(b.image[m].mean() / a.image[m].mean()),
            float(np.hypot(sig(a.image, a2.image), sig(b.image, b2.image))))


def test_lights_json_file_is_accepted(tmp_path, sky):
    # The agreed schema, read by the renderer from the file itself.
    ls = median_cut_Debevec2005(sky, 4)
    export_lights(tmp_path, ls, source_image=tmp_path / "probe.exr")
    scene = {"camera": CAMERA, "objects": OBJECTS, "lights": str(tmp_path / "lights.json")}
    suns = render_mod.load_scene(scene).spec["suns"]
    assert len(suns) == 4
    for s, d, om, rad in zip(suns, ls.directions, ls.solid_angles, ls.radiance):
        np.testing.assert_allclose(s["direction"], d / np.linalg.norm(d), atol=1e-12)
        np.testing.assert_allclose(2 * np.pi * s["one_minus_cos"], om, rtol=1e-12)
        np.testing.assert_allclose(s["radiance"], rad, rtol=1e-12)


def test_median_cut_64_vs_full_map(small_real_maps, capsys):
    grace = small_real_maps["grace"]
    lights = median_cut_Debevec2005(grace, 64)
    full = {"camera": CAMERA, "objects": OBJECTS, "environment": _env(grace)}
    lit = {"camera": CAMERA, "objects": OBJECTS, "lights": _lights_for_renderer(lights)}
    a, a2 = (render_mod.render(full, spp=2048, seed=s) for s in (1, 2))
    b, b2 = (render_mod.render(lit, spp=512, seed=s) for s in (1, 2))
    for name in ("diffuse", "plastic"):
        err, noise, ratio, sig = _stats(a, a2, b, b2, name)
        with capsys.disabled():
            print(f"64 median-cut lights vs full Grace map, {name}: relative RMSE {err:.3f} "
                  f"(noise {noise:.3f}), mean ratio {ratio:.4f} ± {sig:.4f}")
        # 64 lights shade within a few percent of the full map (their irradiance error is 1 %;
        # glossy highlights of discrete lights differ more): the mean agrees to 1.5 % beyond
        # noise, the RMSE is noise plus a few percent.
        assert abs(ratio - 1) < 0.015 + 4 * sig
        assert err < noise + 0.05


def _window_map(h=128, w=256):
    d = latlong_directions(h, w)
    sky = np.where(d[..., 1:2] > 0, np.array([0.4, 0.5, 0.7]) * (0.5 + d[..., 1:2]), np.array([0.25, 0.2, 0.15]))
    for i0, i1, j0, j1, v in [(30, 38, 40, 52, (60, 55, 50)), (40, 50, 150, 158, (40, 45, 60)),
                              (20, 26, 200, 216, (80, 80, 70))]:
        sky[i0:i1, j0:j1] = v
    return sky.astype(np.float32)


def test_sources_plus_residual_equal_full_map(capsys):
    a_map = _window_map()
    lab = threshold_regions(a_map)
    assert lab.max() == 3
    src, residual = extract_sources(a_map, lab)
    full = {"camera": CAMERA, "objects": OBJECTS, "environment": _env(a_map)}
    split = {"camera": CAMERA, "objects": OBJECTS, "lights": _lights_for_renderer(src),
             "environment": _env(residual)}
    a, a2 = (render_mod.render(full, spp=2048, seed=s) for s in (1, 2))
    b, b2 = (render_mod.render(split, spp=512, seed=s) for s in (1, 2))
    for name in ("diffuse", "plastic"):
        err, noise, ratio, sig = _stats(a, a2, b, b2, name)
        with capsys.disabled():
            print(f"residual map + {len(src)} area lights vs full map, {name}: relative RMSE {err:.3f} "
                  f"(expected from noise {noise:.3f}), mean ratio {ratio:.4f} ± {sig:.4f}")
        # Equal to noise: no error beyond what two independent renders show, mean within 4σ. The
        # area lights are cones with each window's solid angle and power but not its rectangular
        # shape: a diffuse surface cannot tell, a glossy highlight can (≈ 2 % RMSE, seen once the
        # stratified sampler took the noise below it).
        shape_error = 0.0 if name == "diffuse" else 0.02
        assert err < 1.3 * noise + shape_error
        assert abs(ratio - 1) < 4 * sig + 1e-3
