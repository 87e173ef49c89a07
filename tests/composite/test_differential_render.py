"""Differential rendering through real renders (Debevec 1998; chapter §6.3), against closed forms.

A uniform sky of radiance L over a diffuse ground of albedo ρ: the plate is ρL everywhere on the
ground. The composite is then checked in two scenes rendered end to end (albedo recovery, the two
local-scene renders, the differential):

* an object that truly has no effect — a 1 cm ball 300 m behind the camera: no path of either render
  can reach it, so the composite must be the plate (the renders share their random numbers);
* an object with a known effect — a black square roof hanging above the ground, outside the camera's
  view: it hides the sky from the ground below it by the point-to-rectangle form factor F, so the
  composite must be ρL(1 − F) there and the plate far from it.
"""
from __future__ import annotations


import numpy as np
import pytest

from iblkit.composite import Camera, CompositeScene, Lighting, composite_scene, parse_local_surface

W, H, VFOV = 48, 27, 30.0
POS, LOOK = (0.0, 0.8, 4.0), (0.0, 0.0, 1.0)
RHO, L_SKY = 0.5, 2000.0
ROOF_Y, ROOF_CENTRE, ROOF_HALF = 1.0, (0.0, 1.5), 0.75          # height, (x, z) centre, half size (m)


def _scene(objects):
    cam = Camera(POS, LOOK, (0.0, 1.0, 0.0), VFOV, W, H)
    ground = parse_local_surface({"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "radius": 12.0},
                                 "ground")
    sky = Lighting(probe=np.full((32, 64, 3), L_SKY, np.float32), mapping="latlong", rotation_deg=0.0, sun=None)
    plate = np.full((H, W, 3), RHO * L_SKY, np.float32)
    return CompositeScene(plate=plate, camera=cam, local=[ground], objects=objects, lighting=sky, max_depth=4,
                          seed=3)


def _ground_points():
    """Where each pixel centre's ray meets the ground (the numpy pinhole of the independent references,
    not the composite's camera), (H, W, 3), and a mask."""
    from iblkit.render.xcheck import pinhole_directions
    p = np.asarray(POS, float)
    cam = {"position": POS, "look_at": LOOK, "up": (0.0, 1.0, 0.0), "vfov_deg": VFOV, "width": W, "height": H}
    d = pinhole_directions(cam, *np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5))
    down = d[..., 1] < 0
    s = np.where(down, -p[1] / np.where(down, d[..., 1], -1), 0)
    return p + s[..., None] * d, down


def _corner_form_factor(a, b, h):
    """Form factor from a point to a parallel rectangle [0, a] × [0, b] at height h above it (a, b signed)."""
    A, B = a / h, b / h
    return (A / np.sqrt(1 + A * A) * np.arctan(B / np.sqrt(1 + A * A))
            + B / np.sqrt(1 + B * B) * np.arctan(A / np.sqrt(1 + B * B))) / (2 * np.pi)


def roof_form_factor(x, z):
    """Fraction of a ground point's cosine-weighted sky hidden by the roof (superposition of corners)."""
    x0, x1 = ROOF_CENTRE[0] - ROOF_HALF - x, ROOF_CENTRE[0] + ROOF_HALF - x
    z0, z1 = ROOF_CENTRE[1] - ROOF_HALF - z, ROOF_CENTRE[1] + ROOF_HALF - z
    F = _corner_form_factor
    return F(x1, z1, ROOF_Y) - F(x0, z1, ROOF_Y) - F(x1, z0, ROOF_Y) + F(x0, z0, ROOF_Y)


def test_form_factor_closed_form():
    # the reference's reference: under the centre of a large square it tends to 1, and under the centre of
    # a square of side 2s at height h it matches a direct quadrature of cos θ / (π d²) over the square
    assert _corner_form_factor(1e6, 1e6, 1.0) * 4 == pytest.approx(1.0, abs=1e-5)
    g = (np.arange(400) + 0.5) / 400 * 2 * ROOF_HALF - ROOF_HALF
    gx, gz = np.meshgrid(g, g)
    d2 = gx ** 2 + gz ** 2 + ROOF_Y ** 2
    direct = (ROOF_Y ** 2 / (np.pi * d2 ** 2)).sum() * (2 * ROOF_HALF / 400) ** 2
    assert roof_form_factor(*ROOF_CENTRE) == pytest.approx(direct, rel=1e-4)


def test_an_object_without_effect_leaves_the_plate():
    far = [{"name": "speck", "sphere": {"center": [0.0, 0.5, 300.0], "radius": 0.01},
            "material": {"type": "diffuse", "reflectance": 0.8}}]
    with pytest.warns(UserWarning, match="outside the camera's view"):
        r = composite_scene(_scene(far), None, spp=32, figure=False)
    assert r.object_mask.max() == 0
    ground = r.coverage > 0
    assert ground.mean() > 0.8                                       # the frame is mostly ground
    rel = np.abs(r.composite - r.plate) / r.plate
    print(f"\nno-effect object: composite vs plate, max relative deviation {rel.max():.1e}, "
          f"{100 * (rel == 0).all(-1).mean():.1f} % of the pixels bit-identical")
    assert rel.max() < 1e-5
    # and the local scene reproduces the plate: the recovered albedo is ρ
    np.testing.assert_allclose(np.median(r.albedo[ground], axis=0), RHO, rtol=0.02)


def test_an_object_with_effect_darkens_the_ground_by_its_form_factor():
    roof = [{"name": "roof", "rectangle": {"center": [ROOF_CENTRE[0], ROOF_Y, ROOF_CENTRE[1]], "normal": [0, -1, 0],
                                           "size": [2 * ROOF_HALF, 2 * ROOF_HALF]},
             "material": {"type": "diffuse", "reflectance": 0.0}}]
    with pytest.warns(UserWarning, match="outside the camera's view"):
        r = composite_scene(_scene(roof), None, spp=64, figure=False)
    assert r.object_mask.max() == 0                                  # above the view: only its shadow shows
    X, down = _ground_points()
    F = roof_form_factor(X[..., 0], X[..., 2])
    expected = RHO * L_SKY * (1 - F)
    got = r.composite.astype(np.float64).mean(-1)
    ground = down & (r.coverage > 0)
    assert F[ground].max() > 0.3                                     # a deep, wide shadow in view
    # pixels binned by F: the binned means follow ρL(1 − F) (64 spp per pixel: ~5 % noise, ~0.5 % per bin)
    edges = np.array([0.0, 0.02, 0.1, 0.2, 0.3, 1.0])
    rows = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        b = ground & (F >= lo) & (F < hi)
        assert b.sum() >= 30, (lo, hi, b.sum())
        rows.append((lo, hi, int(b.sum()), got[b].mean() / expected[b].mean()))
    print("\nroof shadow: composite / ρL(1 − F) per F bin: " +
          ", ".join(f"[{lo:.2f}, {hi:.2f}) {n} px: {q:.4f}" for lo, hi, n, q in rows))
    for lo, hi, n, q in rows:
        assert abs(q - 1) < 0.015, (lo, hi, q)
    # the darkening itself, not just the level: (P − C) / P = F
    dark = ground & (F > 0.1)
    np.testing.assert_allclose(np.mean(1 - got[dark] / (RHO * L_SKY)), F[dark].mean(), rtol=0.03)
