"""The proxy lookup inside the renderer, against analytic cases (closed rooms of known radiance)."""
import numpy as np
import pytest

from tests.fiatlux.conftest import BOX_MAX, BOX_MIN, box_exit, box_triangles, mirrorball_probe, write_obj


def _scene(tmp_path, probes, obj, *, aovs=False):
    return {"camera": {"position": [0.0, 2.0, 0.0], "look_at": [0.0, 0.5, 0.0], "up": [0.0, 0.0, -1.0],
                       "vfov_deg": 6.0, "width": 8, "height": 8},
            "environment": {"probes": probes, "proxy": str(obj)},
            "objects": [{"name": "card", "rectangle": {"center": [0.0, 0.5, 0.0], "normal": [0, 1, 0],
                         "size": [1.0, 1.0]}, "material": {"type": "diffuse", "reflectance": [0.5, 0.5, 0.5]}}],
            "render": {"max_depth": 2}}


def _render(scene, spp):
    from iblkit.render.api import load_scene, render
    return render(load_scene(scene), spp=spp, seed=3).image


def _probe_file(tmp_path, name, img):
    from iblkit.io import write_image
    return str(write_image(tmp_path / name, img.astype(np.float32)))


def test_uniform_room_lights_a_card_with_its_radiance(tmp_path):
    # every wall radiance 1: a diffuse card of albedo ρ inside sees L = 1 over its hemisphere → ρ
    obj = write_obj(tmp_path / "room.obj", box_triangles())
    img = mirrorball_probe(np.array([0.3, 1.0, 0.2]), n=64, fn=lambda X: np.ones((len(X), 3)))
    probes = [{"file": _probe_file(tmp_path, "p.exr", img), "mapping": "mirrorball", "position": [0.3, 1.0, 0.2]}]
    out = _render(_scene(tmp_path, probes, obj), 64)
    assert out.mean() == pytest.approx(0.5, rel=0.01)


def test_one_bright_wall_gives_the_analytic_irradiance(tmp_path):
    # only the ceiling (y = 2.5) glows, radiance 3; a card at y = 0.5 below the room's centre gets
    # E = L · π · F, F the point-to-parallel-rectangle view factor (Howell's catalogue, B-3)
    L = 3.0
    obj = write_obj(tmp_path / "room.obj", box_triangles())

    def ceiling(X):
        return np.where((X[:, 1] > BOX_MAX[1] - 1e-6)[:, None], L, 0.0) * np.ones((1, 3))
    c = np.array([-0.5, 1.2, 0.4])
    probes = [{"file": _probe_file(tmp_path, "p.exr", mirrorball_probe(c, n=256, fn=ceiling)),
               "mapping": "mirrorball", "position": c.tolist()}]
    out = _render(_scene(tmp_path, probes, obj), 128)
    h = BOX_MAX[1] - 0.5

    def F_corner(a, b):
        # view factor from a point to a parallel a × b rectangle with one corner above it at height h
        A, B = a / h, b / h
        return (A / np.sqrt(1 + A * A) * np.arctan(B / np.sqrt(1 + A * A))
                + B / np.sqrt(1 + B * B) * np.arctan(A / np.sqrt(1 + B * B))) / (2 * np.pi)
    F = sum(F_corner(abs(x), abs(z)) for x in (BOX_MIN[0], BOX_MAX[0]) for z in (BOX_MIN[2], BOX_MAX[2]))
    expected = 0.5 / np.pi * L * np.pi * F
    assert out.mean() == pytest.approx(expected, rel=0.02)


def test_hanging_sphere_irradiance_and_density(tmp_path):
    # a dark room (walls 0.01) with an illum sphere of radiance L hanging in it: at a point facing it the
    # irradiance is E = π L sin²α (fully above the horizon); sample()'s density equals pdf()
    import drjit as dr
    from iblkit._mitsuba import mitsuba
    from iblkit.fiatlux.bake import bake_probes
    from iblkit.fiatlux.lookup import ProxyLookup
    from iblkit.fiatlux.proxy import read_proxy
    from iblkit.render.schema.light import environment
    mi = mitsuba()
    obj = write_obj(tmp_path / "room.obj", box_triangles())
    c = np.array([0.3, 1.0, 0.2])
    img = mirrorball_probe(c, n=64, fn=lambda X: np.full((len(X), 3), 0.01))
    env = environment({"probes": [{"file": _probe_file(tmp_path, "p.exr", img), "position": c.tolist()}],
                       "proxy": str(obj)}, None, "s")
    proxy = read_proxy(obj)
    L, r, centre = 40.0, 0.1, np.array([0.0, 2.0, 0.0])
    lk = ProxyLookup(proxy, bake_probes(env, proxy, texel_size=0.1),
                     spheres=[{"center": centre.tolist(), "radius": r, "radiance": [L, L, L]}])
    n = 200_000
    rng = np.random.default_rng(0)
    zn = dr.zeros(mi.Float, n)
    p = mi.Point3f(zn, zn + 0.5, zn)
    u1 = mi.Float(rng.random(n).astype(np.float32))
    u2 = mi.Point2f(mi.Float(rng.random(n).astype(np.float32)), mi.Float(rng.random(n).astype(np.float32)))
    act = dr.full(mi.Bool, True, n)
    d, pdf = lk.sample(p, u1, u2, act)
    Le = lk.eval(p, d, mi.Bool(False), act)
    pdf2 = lk.pdf(p, d, act)
    cos = dr.maximum(d.y, 0.0)
    contrib = dr.select(pdf > 0, Le.x * cos / pdf, 0.0)
    wall = 0.01 * np.pi                         # the walls' own irradiance (radiance 0.01 over the hemisphere)
    sin2 = (r / (centre[1] - 0.5)) ** 2
    E = float(np.asarray(contrib).mean())
    assert E == pytest.approx(np.pi * L * sin2 + wall * (1 - sin2), rel=0.02)
    a, b = np.asarray(pdf), np.asarray(pdf2)
    keep = a > 0
    np.testing.assert_allclose(a[keep], b[keep], rtol=1e-3)
    # camera rays see through the illum sphere (the photographed detail behind it)
    # (16 lanes: LLVM cannot compile some width-1 kernels)
    z = dr.zeros(mi.Float, 16)
    p16, up = mi.Point3f(z, z + 0.5, z), mi.Vector3f(z, z + 1.0, z)
    cam = np.asarray(lk.eval(p16, up, mi.Bool(True), mi.Bool(True)).x)
    other = np.asarray(lk.eval(p16, up, mi.Bool(False), mi.Bool(True)).x)
    np.testing.assert_allclose(cam, 0.01, rtol=0.05)
    np.testing.assert_allclose(other, L, rtol=1e-6)
