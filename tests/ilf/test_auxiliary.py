"""The field mapped onto auxiliary geometry (a dome, a proxy mesh; chapter Fig. 6.27) and the distant
map's sampling with ``outside = "environment"``."""
import numpy as np
import pytest

from iblkit.errors import IblkitError
from iblkit.ilf.field import IncidentLightField
from iblkit.ilf.manifest import write_ilf
from tests.ilf.conftest import make_field

H = 0.5          # height of the textured ceiling above the plane (m)
K = 2 * np.pi / 0.4    # its stripes: f(x) = 1.5 + sin(K x), period 40 cm


def _mi():
    from iblkit._mitsuba import mitsuba
    mi = mitsuba()
    import drjit as dr
    return mi, dr


def _vec(mi, a):
    a = np.asarray(a, np.float32)
    return mi.Vector3f(mi.Float(a[:, 0]), mi.Float(a[:, 1]), mi.Float(a[:, 2]))


def _stripes(x):
    return 1.5 + np.sin(K * x)


def ceiling_field(n=7, spacing=0.08, tile=64):
    """Probes on y = 0 under a striped ceiling y = H: each pixel records f at the ceiling point its ray
    meets (the exact light field of that ceiling; pixel centres, no filter)."""
    from iblkit.probe.fisheye import fisheye_directions
    d, inside = fisheye_directions(tile)                # probe frame: +Z = optical axis
    # probe frame → world: right = +X, up = −Z, axis = +Y
    dw = np.stack([d[..., 0], d[..., 2], -d[..., 1]], -1)
    xs = (np.arange(n) - (n - 1) / 2) * spacing
    tiles = np.zeros((n, n, tile, tile, 3), np.float32)
    up = dw[..., 1] > 1e-3
    t = H / np.where(up, dw[..., 1], 1.0)
    for i, x in enumerate(xs):
        v = np.where(inside & up, _stripes(x + t * dw[..., 0]), 0.0)
        tiles[:, i] = v[None, :, :, None]
    mosaic = np.ascontiguousarray(tiles.transpose(0, 2, 1, 3, 4).reshape(n * tile, n * tile, 3))
    return IncidentLightField(origin=(0, 0, 0), axis_i=(1, 0, 0), axis_j=(0, 0, 1), normal=(0, 1, 0), n_i=n, n_j=n,
                              spacing=spacing, mosaic=mosaic)


def _write_obj(path, V, F):
    path.write_text("".join(f"v {a} {b} {c}\n" for a, b, c in V) + "".join(f"f {a + 1} {b + 1} {c + 1}\n"
                                                                         for a, b, c in F))
    return path


def _quad(path, y, half):
    V = [(-half, y, -half), (half, y, -half), (half, y, half), (-half, y, half)]
    return _write_obj(path, V, [(0, 1, 2), (0, 2, 3)])


def _box(path, half):
    V = [(x, y, z) for x in (-half, half) for y in (-half, half) for z in (-half, half)]
    F = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1), (2, 3, 7), (2, 7, 6), (0, 2, 6),
         (0, 6, 4), (1, 5, 7), (1, 7, 3)]
    return _write_obj(path, V, F)


def _rays(n, seed=3):
    rng = np.random.default_rng(seed)
    p = np.stack([rng.uniform(-0.1, 0.1, n), rng.uniform(0.02, 0.15, n), rng.uniform(-0.1, 0.1, n)], 1)
    z = rng.uniform(0.77, 1.0, n)                 # within 40° of the normal (stripes ≥ 6 px wide)
    ph = 2 * np.pi * rng.random(n)
    s = np.sqrt(1 - z * z)
    d = np.stack([s * np.cos(ph), z, s * np.sin(ph)], 1)
    return p, d


def test_a_proxy_at_the_true_surface_reads_the_light_it_sent(tmp_path):
    """Rays from points above the plane: with the ceiling itself as the proxy every probe is read toward
    the ceiling point the ray meets, so eval = f(X) up to the pixels' interpolation; the plane lookup
    (parallel rays from probes 8 cm apart, stripes 40 cm wide) is several times worse."""
    mi, dr = _mi()
    from iblkit.ilf.geometry import proxy_scene
    from iblkit.ilf.lookup import IlfLookup
    f = ceiling_field()
    p, d = _rays(4000)
    X = p + ((H - p[:, 1]) / d[:, 1])[:, None] * d
    want = _stripes(X[:, 0])
    args = (_vec(mi, p), _vec(mi, d), mi.Bool(False), mi.Bool(True))
    proxy = IlfLookup(f, proxy_scene=proxy_scene(_quad(tmp_path / "ceiling.obj", H, 5.0), f))
    got = np.array(proxy.eval(*args).x)
    plane = np.array(IlfLookup(f).eval(*args).x)
    e_proxy = np.sqrt(np.mean((got - want) ** 2))
    e_plane = np.sqrt(np.mean((plane - want) ** 2))
    assert e_proxy < 0.02 * want.mean()
    assert e_plane > 4 * e_proxy


def test_a_far_proxy_is_the_plane_lookup_and_a_sphere_mesh_is_the_dome(tmp_path):
    """A box 1 km away leaves every probe's direction the ray's own (the plane lookup); a finely
    tessellated sphere of radius R gives what dome_radius = R gives."""
    mi, dr = _mi()
    from iblkit.ilf.geometry import proxy_scene
    from iblkit.ilf.lookup import IlfLookup
    f = ceiling_field(n=5, tile=32)
    p, d = _rays(3000, seed=5)
    args = (_vec(mi, p), _vec(mi, d), mi.Bool(False), mi.Bool(True))
    plane = np.array(IlfLookup(f).eval(*args).x)
    far = np.array(IlfLookup(f, proxy_scene=proxy_scene(_box(tmp_path / "box.obj", 1000.0), f)).eval(*args).x)
    assert np.allclose(far, plane, rtol=1e-3, atol=1e-4)
    R = 0.6
    th, ph = np.meshgrid(np.linspace(0, np.pi, 121), np.linspace(0, 2 * np.pi, 241), indexing="ij")
    V = R * np.stack([np.sin(th) * np.cos(ph), np.cos(th), np.sin(th) * np.sin(ph)], -1).reshape(-1, 3)
    idx = np.arange(121 * 241).reshape(121, 241)
    F = np.concatenate([np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:]], -1).reshape(-1, 3),
                        np.stack([idx[:-1, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 3)])
    sphere = IlfLookup(f, proxy_scene=proxy_scene(_write_obj(tmp_path / "dome.obj", V, F), f))
    dome = np.array(IlfLookup(f, dome_radius=R).eval(*args).x)
    assert np.abs(dome - plane).mean() > 0.05            # the dome does change the lookup here …
    assert np.abs(np.array(sphere.eval(*args).x) - dome).mean() < 0.01   # … and the sphere mesh agrees


def test_proxy_through_the_scene_file(tmp_path):
    """``"proxy": "room.obj"`` in a scene: a floor under a field whose probes are constant (parallax
    cannot change them) renders the bilinear irradiance, as the plane lookup does; a proxy wholly
    below the plane is a clear error."""
    from iblkit.render.api import render
    ni, nj, s = 4, 4, 0.05
    vals = 1.0 + np.arange(ni)[None, :] + 2.0 * np.arange(nj)[:, None]
    write_ilf(make_field(vals, tile=16, spacing=s), tmp_path / "ilf.json")
    _box(tmp_path / "room.obj", 2.0)
    scene = {"camera": {"position": [0, 1.0, 0], "look_at": [0, 0, 0], "up": [0, 0, -1],
                        "projection": "orthographic", "ortho_height": 0.1, "width": 8, "height": 8},
             "environment": {"ilf": str(tmp_path / "ilf.json"), "outside": "clamp",
                             "proxy": str(tmp_path / "room.obj")},
             "objects": [{"name": "floor", "rectangle": {"center": [0, -1e-4, 0], "normal": [0, 1, 0], "size": [2, 2]},
                          "material": {"type": "diffuse", "reflectance": [0.5, 0.5, 0.5]}}],
             "render": {"max_depth": 2, "spp": 64}}
    r = render(scene, spp=64, seed=2, aovs=())
    n = r.image.shape[0]
    c = ((np.arange(n) + 0.5) / n - 0.5) * 0.1
    want = 0.5 * (1 + (c[None, :] / s + 1.5) + 2 * (c[:, None] / s + 1.5))
    assert np.allclose(r.image[..., 0].mean(), want.mean(), rtol=0.02)
    assert np.allclose(r.image[..., 0], want, rtol=0.08)
    scene["environment"]["proxy"] = str(_box(tmp_path / "room.txt", 2.0))
    with pytest.raises(IblkitError, match="must be an .obj or .ply mesh"):
        render(scene, spp=4, seed=2, aovs=())
    _quad(tmp_path / "low.obj", -0.5, 2.0)
    scene["environment"]["proxy"] = str(tmp_path / "low.obj")
    with pytest.raises(IblkitError, match="below the light field's plane"):
        render(scene, spp=4, seed=2, aovs=())


def test_outside_environment_samples_the_map_too():
    """outside = environment: sample() mixes the field's sampling with the map's own; the density
    integrates to 1 over the sphere, sample() reports pdf() of what it drew, and the sampled estimate
    of eval's irradiance equals the uniform one (near the grid's edge, where both lights count)."""
    mi, dr = _mi()
    from iblkit.ilf.lookup import IlfLookup
    f = make_field(np.full((3, 3), 2.0), tile=16, spacing=0.1)
    env = mi.load_dict({"type": "constant", "radiance": {"type": "rgb", "value": [5.0, 5.0, 5.0]}})
    lk = IlfLookup(f, outside="environment", environment=env, environment_power=5.0 * 4 * np.pi)
    assert 0.1 <= lk.env_share <= 0.9
    rng = np.random.default_rng(11)
    n = 1 << 19
    p = _vec(mi, np.tile([0.13, 0.05, 0.0], (n, 1)))
    z, ph = 2 * rng.random(n) - 1, 2 * np.pi * rng.random(n)
    s = np.sqrt(1 - z * z)
    d = _vec(mi, np.stack([s * np.cos(ph), z, s * np.sin(ph)], 1))
    act = mi.Bool(True)
    pdf = np.array(lk.pdf(p, d, act))
    assert abs(pdf.mean() * 4 * np.pi - 1.0) < 0.02
    nz = np.clip(np.array(d.y), 0, None)
    uni = np.array(lk.eval(p, d, mi.Bool(False), act).y) * nz * 4 * np.pi
    u1 = mi.Float(rng.random(n).astype(np.float32))
    u2 = mi.Point2f(mi.Float(rng.random(n).astype(np.float32)), mi.Float(rng.random(n).astype(np.float32)))
    ds, ps = lk.sample(p, u1, u2, act)
    ps = np.array(ps)
    ok = ps > 0                                   # (a field sample past the fisheye's rim fails)
    assert ok.mean() > 0.97
    assert np.allclose(np.array(lk.pdf(p, ds, act))[ok], ps[ok], rtol=1e-4, atol=1e-6)
    from_map = np.array(u1) < lk.env_share
    assert (ps[from_map] > 0).mean() > 0.99 and (np.array(ds.y)[from_map] < 0).mean() > 0.3   # the whole sphere
    Ls = np.array(lk.eval(p, ds, mi.Bool(False), act).y)
    est = np.where(ok, Ls * np.clip(np.array(ds.y), 0, None) / np.where(ok, ps, 1), 0.0)
    se = np.sqrt(est.var() / n + uni.var() / n)
    assert abs(est.mean() - uni.mean()) < 4 * se + 0.005 * uni.mean()
