"""The ILF light lookup: analytic scenes (furnace, a linear field), sampling consistency, outside modes."""
import json

import numpy as np
import pytest

from iblkit.ilf.manifest import read_ilf, write_ilf
from tests.ilf.conftest import make_field


def _mi():
    from iblkit._mitsuba import mitsuba
    mi = mitsuba()
    import drjit as dr
    return mi, dr


def _vec(mi, a):
    a = np.asarray(a, np.float32)
    if a.ndim == 1:
        return mi.Vector3f(*(float(x) for x in a))
    return mi.Vector3f(mi.Float(a[:, 0]), mi.Float(a[:, 1]), mi.Float(a[:, 2]))


def _plane_scene(tmp_path, field, spp=16, y=-0.004, size=0.3, outside="clamp", extra_env=None):
    write_ilf(field, tmp_path / "ilf.json")
    env = {"ilf": str(tmp_path / "ilf.json"), "outside": outside, **(extra_env or {})}
    return {"camera": {"position": [0, 1.0, 0], "look_at": [0, 0, 0], "up": [0, 0, -1], "projection": "orthographic",
                       "ortho_height": size, "width": 24, "height": 24},
            "environment": env,
            "objects": [{"name": "floor", "rectangle": {"center": [0, y, 0], "normal": [0, 1, 0], "size": [2, 2]},
                         "material": {"type": "diffuse", "reflectance": [0.5, 0.5, 0.5]}}],
            "render": {"max_depth": 2, "spp": spp}}


def test_furnace_constant_field_lights_a_lambertian_floor_to_albedo_times_radiance(tmp_path):
    """Uniform radiance L over the upper hemisphere everywhere: a Lambertian floor reflects ρ L."""
    from iblkit.render.api import render
    r = render(_plane_scene(tmp_path, make_field(np.full((3, 3), 2.0), tile=16)), spp=16, seed=1, aovs=())
    assert np.allclose(r.image.mean(axis=(0, 1)), 0.5 * 2.0, rtol=0.01)
    assert r.image.std() / r.image.mean() < 0.05


def test_floor_follows_a_linear_field_bilinearly(tmp_path):
    """Probe (i, j) = 1 + i + 3 j (constant over its hemisphere): at grid coordinates (a, b) the floor just
    below the plane shows ρ (1 + a + 3 b) (bilinear interpolation of a linear function is exact)."""
    from iblkit.render.api import render
    ni, nj, s = 5, 4, 0.05
    vals = 1.0 + np.arange(ni)[None, :] + 3.0 * np.arange(nj)[:, None]
    r = render(_plane_scene(tmp_path, make_field(vals, tile=16, spacing=s), size=0.12, y=-1e-4), spp=256, seed=2,
               aovs=())
    # camera up = −Z: image column → +X (a), image row → +Z (b)
    n = r.image.shape[0]
    c = ((np.arange(n) + 0.5) / n - 0.5) * 0.12
    a = c / s + (ni - 1) / 2
    b = c / s + (nj - 1) / 2
    want = 0.5 * (1 + a[None, :] + 3 * b[:, None])
    blocks = lambda x: x.reshape(n // 4, 4, n // 4, 4).mean(axis=(1, 3))   # noqa: E731  (a linear field's
    assert np.allclose(blocks(r.image[..., 1]), blocks(want), rtol=0.02)    # block mean is its centre value)


def test_outside_black_and_environment(tmp_path):
    """Beyond half a spacing past the edge probes: black; 'environment' fades a constant map in over a spacing."""
    mi, dr = _mi()
    from iblkit.ilf.lookup import IlfLookup
    f = make_field(np.ones((2, 2)), tile=8, spacing=0.1)
    env = mi.load_dict({"type": "constant", "radiance": {"type": "rgb", "value": [3.0, 3.0, 3.0]}})
    d = _vec(mi, np.tile([0.0, 1.0, 0.0], (4, 1)))
    # grid coordinates a = x/0.1 + 0.5: inside, 0.4 past the edge, 0.7 past, 2 past
    xs = np.array([0.0, 0.09, 0.12, 0.25])
    p = _vec(mi, np.stack([xs, np.zeros(4), np.zeros(4)], 1))
    act = mi.Bool(True)
    clamp = np.array(IlfLookup(f, outside="clamp").eval(p, d, mi.Bool(False), act).y)
    black = np.array(IlfLookup(f, outside="black").eval(p, d, mi.Bool(False), act).y)
    fade = np.array(IlfLookup(f, outside="environment", environment=env).eval(p, d, mi.Bool(False), act).y)
    assert np.allclose(clamp, 1.0)
    assert np.allclose(black, [1, 1, 0, 0])
    e = np.array([0.0, 0.4, 0.7, 2.0])
    assert np.allclose(fade, (1 - np.clip(e, 0, 1)) * 1.0 + np.clip(e, 0, 1) * 3.0, atol=1e-5)
    # light going down through the plane is not in the field
    assert np.allclose(np.array(IlfLookup(f).eval(p, -d, mi.Bool(False), act).y), 0.0)


def test_eval_reads_the_lamp_where_the_truth_puts_it(ilf_dev):
    """Along the line from a probe to each lamp of truth.json (checking only), the field is bright."""
    mi, dr = _mi()
    from iblkit.ilf.lookup import IlfLookup
    f = read_ilf(ilf_dev / "ilf.json")
    lk = IlfLookup(f)
    lamps = json.loads((ilf_dev / "truth.json").read_text())["spot_lights"]
    pos = f.positions().reshape(-1, 3)
    peak = f.tiles().reshape(len(pos), -1, 3).max(axis=1)
    for k, lamp in enumerate(lamps):
        c = np.argmax(np.asarray(lamp["color"]))
        d = np.asarray(lamp["position"])[None, :] - pos
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        # probes whose brightest pixel (in the lamp's main colour) lies within 8° of the lamp
        arg = f.tiles()[..., c].reshape(len(pos), -1).argmax(axis=1)
        dirs = f.world_directions()[0].reshape(-1, 3)[arg]
        lit = np.flatnonzero((np.einsum("kc,kc->k", dirs, d) > np.cos(np.radians(8))) & (peak[:, c] > 0))
        assert lit.size > 10
        d = d[lit]
        L = np.array(getattr(lk.eval(_vec(mi, pos[lit]), _vec(mi, d), mi.Bool(False), mi.Bool(True)), "xyz"[c]))
        assert np.median(L / peak[lit, c]) > 0.3


@pytest.mark.parametrize("point", [(0.08, 0.0, 0.10), (0.04, 0.09, -0.084), (-0.25, 0.0, 0.2)])
def test_sampling_is_consistent_with_eval(ilf_dev, point):
    """Importance-sampled irradiance = uniformly sampled irradiance; the density integrates to ≤ 1,
    sample() reports the pdf() of what it drew, and it has far less variance than uniform sampling."""
    mi, dr = _mi()
    from iblkit.ilf.lookup import IlfLookup
    lk = IlfLookup(read_ilf(ilf_dev / "ilf.json"))
    rng = np.random.default_rng(7)
    n = 1 << 19
    p = _vec(mi, np.tile(point, (n, 1)))
    z, ph = rng.random(n), 2 * np.pi * rng.random(n)
    s = np.sqrt(1 - z * z)
    d = _vec(mi, np.stack([s * np.cos(ph), z, s * np.sin(ph)], 1))
    act = mi.Bool(True)
    L = np.array(lk.eval(p, d, mi.Bool(False), act).y)
    pdf = np.array(lk.pdf(p, d, act))
    uni = L * z * 2 * np.pi
    assert np.mean(pdf) * 2 * np.pi < 1.03
    ds, ps = lk.sample(p, mi.Float(rng.random(n).astype(np.float32)),
                       mi.Point2f(mi.Float(rng.random(n).astype(np.float32)), mi.Float(rng.random(n).astype(np.float32))),
                       act)
    Ls = np.array(lk.eval(p, ds, mi.Bool(False), act).y)
    ps = np.array(ps)
    assert np.allclose(np.array(lk.pdf(p, ds, act)), ps, rtol=1e-4, atol=1e-6)
    ok = ps > 0
    est = np.where(ok, Ls * np.clip(np.array(ds.y), 0, None) / np.where(ok, ps, 1), 0.0)
    se = np.sqrt(est.var() / n + uni.var() / n)
    assert abs(est.mean() - uni.mean()) < 4 * se + 0.01 * uni.mean()
    assert est.var() < 0.1 * uni.var()
