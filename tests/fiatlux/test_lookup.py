"""The proxy lookup inside the renderer, against analytic cases (closed rooms of known radiance)."""
import numpy as np
import pytest

from tests.fiatlux.conftest import BOX_MAX, BOX_MIN, box_triangles, mirrorball_probe, write_obj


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


def test_hanging_lamp_found_from_two_probes_lights_a_card(tmp_path):
    # a dark room (walls 0.01) with a lamp hanging below the ceiling, seen by two probes: the environment
    # finds it (triangulated off the proxy), lights the card with E = π L sin²α (+ the walls), and does
    # not count it twice (its smear on the ceiling leaves the bake)
    L, r, centre = 200.0, 0.1, np.array([0.0, 2.0, 0.0])

    def room(o):
        def fn(X):
            d = X - o
            d /= np.linalg.norm(d, axis=1, keepdims=True)
            oc = o - centre
            b = d @ oc
            disc = b * b - (oc @ oc - r * r)
            hit = (disc > 0) & (-b - np.sqrt(np.maximum(disc, 0)) > 0)
            return np.where(hit[:, None], L, 0.01) * np.ones((1, 3))
        return fn
    obj = write_obj(tmp_path / "room.obj", box_triangles())
    probes = []
    for k, c in enumerate([np.array([-0.9, 1.0, 0.5]), np.array([1.0, 1.2, -0.6])]):
        img = mirrorball_probe(c, n=256, fn=room(c))
        probes.append({"file": _probe_file(tmp_path, f"p{k}.exr", img), "mapping": "mirrorball",
                       "position": c.tolist()})
    out = _render(_scene(tmp_path, probes, obj), 64)
    sin2 = (r / (centre[1] - 0.5)) ** 2
    expected = 0.5 / np.pi * (np.pi * L * sin2 + 0.01 * np.pi * (1 - sin2))
    assert out.mean() == pytest.approx(expected, rel=0.03)
