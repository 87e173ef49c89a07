"""Albedo recovery and compositing arithmetic; projective texture mapping geometry (no renders).

That the differential leaves the plate where the objects have no effect is tested through renders
(test_differential_render.py): on arrays it would hold by the formula's form."""
from __future__ import annotations

import numpy as np
import pytest

from iblkit.composite import (Camera, LocalSurface, albedo_from_irradiance, albedo_out_of_range,
                              check_albedo_range, check_objects, check_plate_size, default_ground_extent,
                              differential_composite, drop_hidden_cells, full_composite,
                              irradiance_from_stand_in, load_object_geometry, parse_local_surface,
                              planar_surface_mesh, subdivided_mesh)
from iblkit.errors import IblkitError

CAM = Camera((0.0, 1.2, 4.0), (0.0, 0.4, 0.0), (0.0, 1.0, 0.0), 40.0, 64, 36)


def rng_images(seed=0, shape=(36, 64)):
    rng = np.random.default_rng(seed)
    P = rng.uniform(1e3, 1e6, shape + (3,)).astype(np.float32)
    G = rng.uniform(1e3, 1e6, shape + (3,)).astype(np.float32)
    O = rng.uniform(1e3, 1e6, shape + (3,)).astype(np.float32)
    return rng, P, G, O


def test_differential_matches_debevec_formula():
    """C = M·O + (1 − M)(P + G_with − G_without), with the with-render mixing O and G_with by M."""
    rng, P, G0, O = rng_images(1)
    Gw = (G0 * rng.uniform(0.3, 1.0, G0.shape)).astype(np.float32)  # shadowed local scene
    M = rng.uniform(0, 1, P.shape[:2]).astype(np.float32)
    M[:5] = 0.0
    M[-5:] = 1.0
    Rw = M[..., None] * O + (1 - M[..., None]) * Gw
    C = differential_composite(P, Rw, G0, M)
    ref = M[..., None] * O + (1 - M[..., None]) * (P + Gw - G0)
    # float32 rounding of sums of ~1e6 values: a few ulps (0.06 each)
    assert np.allclose(C, ref, rtol=1e-5, atol=1.0)
    assert np.allclose(C[-5:], O[-5:], rtol=1e-5, atol=1.0)     # fully covered: the rendered object


def test_full_mode_uses_the_render_on_the_local_scene():
    rng, P, G, O = rng_images(2)
    M = np.zeros(P.shape[:2], np.float32)
    L = np.zeros(P.shape[:2], np.float32)
    L[18:] = 1.0
    C = full_composite(P, O, G, M, L)
    assert np.array_equal(C[18:], O[18:])
    assert np.allclose(C[:18], (P + O - G)[:18], rtol=1e-6, atol=1.0)


def test_albedo_is_radiance_over_irradiance_and_never_clamped():
    rng = np.random.default_rng(3)
    E = rng.uniform(1e6, 2e6, (36, 64, 3))
    rho = rng.uniform(0.1, 0.9, (36, 64, 3))
    rho[0, 0] = [1.3, 0.5, 0.5]        # too bright for the light
    rho[0, 1] = [-0.01, 0.5, 0.5]      # noise below zero
    plate = (rho * E / np.pi).astype(np.float32)
    render = (0.5 * E / np.pi).astype(np.float32)    # 50 % gray stand-in (the chapter)
    E_rec = irradiance_from_stand_in(render, 0.5)
    assert np.allclose(E_rec, E, rtol=1e-6)
    cov = np.ones((36, 64), np.float32)
    cov[-1] = 0.0
    a = albedo_from_irradiance(plate, E_rec, cov)
    assert np.allclose(a[:-1], rho[:-1], rtol=1e-5)
    assert a[0, 0, 0] == pytest.approx(1.3, rel=1e-5)   # not clamped
    assert (a[-1] == 0).all()
    r = albedo_out_of_range(a, cov)
    assert (r.count_above, r.count_below) == (1, 1) and r.mask[0, 0] and r.mask[0, 1]
    assert "not clamped" in check_albedo_range(r)


def test_sunless_probe_on_sunny_plate_is_refused():
    """Irradiance without the sun (~1/6 of the real) → albedo ≫ 1 everywhere → exit 3."""
    E_sky = 2.4e5
    plate = np.full((36, 64, 3), 0.4 * (E_sky * 6) / np.pi, np.float32)
    a = albedo_from_irradiance(plate, np.full_like(plate, E_sky), np.ones((36, 64)))
    with pytest.raises(IblkitError, match="far too weak") as e:
        check_albedo_range(albedo_out_of_range(a, np.ones((36, 64))))
    assert e.value.exit_code == 3 and "sun" in e.value.hint


def test_plate_size_must_match_camera():
    with pytest.raises(IblkitError, match="64×36"):
        check_plate_size(np.zeros((36, 60, 3)), 64, 36)


def ground(**kw):
    return parse_local_surface({"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], **kw}, "ground")


def test_ground_mesh_is_the_pixel_footprints():
    """Projective texture mapping by construction: any ray through pixel (i, j) that hits the ground
    lands on a triangle whose interpolated texture coordinate is inside texel (i, j)."""
    m = planar_surface_mesh(CAM, ground(radius=20.0))
    xy, z = CAM.project(m.vertices)
    assert np.abs(xy / [64, 36] - m.uv).max() < 1e-9            # uv = projection of each vertex
    assert m.pixel_cover[-1].all() and not m.pixel_cover[0].any()  # ground at the bottom, sky on top
    rng = np.random.default_rng(0)
    ii, jj = np.nonzero(m.pixel_cover)
    k = rng.integers(0, len(ii), 4000)
    pix = np.stack([jj[k], ii[k]], 1) + rng.uniform(0, 1, (4000, 2))
    d = CAM.rays(pix)
    C = np.asarray(CAM.position)
    t = -C[1] / d[:, 1]
    X = C + t[:, None] * d
    # locate each hit in the two faces of its cell and interpolate uv there
    cell_of_pixel = -np.ones((36, 64), int)
    cell_of_pixel[m.cell_rc[:, 0], m.cell_rc[:, 1]] = np.arange(len(m.cell_rc))
    c = cell_of_pixel[ii[k], jj[k]]
    nc = len(m.cell_rc)
    found = np.zeros(4000, bool)
    uv = np.zeros((4000, 2))
    for f in (c, c + nc):
        tri = m.faces[f]
        A, B, Cc = (m.vertices[tri[:, q]] for q in range(3))
        v0, v1, v2 = B - A, Cc - A, X - A
        d00, d01, d11 = (v0 * v0).sum(1), (v0 * v1).sum(1), (v1 * v1).sum(1)
        d20, d21 = (v2 * v0).sum(1), (v2 * v1).sum(1)
        den = d00 * d11 - d01 ** 2
        b1 = (d11 * d20 - d01 * d21) / den
        b2 = (d00 * d21 - d01 * d20) / den
        b0 = 1 - b1 - b2
        inside = (b0 > -1e-9) & (b1 > -1e-9) & (b2 > -1e-9) & ~found
        w = np.stack([b0, b1, b2], 1)
        uvi = np.einsum("nk,nkd->nd", w, m.uv[tri])
        uv[inside] = uvi[inside]
        found |= inside
    assert found.all()
    texel = np.floor(uv * [64, 36] + 1e-9).astype(int)
    assert np.array_equal(texel, np.stack([jj[k], ii[k]], 1))


def test_ground_patch_radius_and_extent():
    c, r = default_ground_extent([(np.array([-0.5, 0, -0.5]), np.array([0.5, 1.0, 0.5]))], [0, 0, 0], [0, 1, 0],
                                 sun_direction=[0.0, 0.2, 1.0])
    # bounding radius √3/2 = 0.866; shadow reach 1/tan(11.3°) = 5 m → 1.5·5 + 0.866 (> 4 r)
    assert np.allclose(c, [0, 0, 0]) and r == pytest.approx(1.5 * 5.0 + np.sqrt(3) / 2, rel=1e-3)
    m = planar_surface_mesh(CAM, ground(radius=2.0))
    assert np.linalg.norm(m.vertices[:, [0, 2]], axis=1).max() <= 2.0 + 1e-9


def test_hidden_cells_are_dropped():
    wall = parse_local_surface({"type": "polygon", "mode": "radiance",
                                "vertices": [[-3, 0, -1], [3, 0, -1], [3, 3, -1], [-3, 3, -1]]}, "wall")
    g = planar_surface_mesh(CAM, ground(radius=30.0))
    w = planar_surface_mesh(CAM, wall)
    g2, w2 = drop_hidden_cells([g, w])
    assert not (g2.pixel_cover & w2.pixel_cover).any()
    assert w2.pixel_cover.sum() == w.pixel_cover.sum()      # the wall is in front of the ground behind it
    assert g2.pixel_cover.sum() < g.pixel_cover.sum()


def test_camera_below_ground_and_sky_only_camera():
    with pytest.raises(IblkitError, match="below the ground"):
        planar_surface_mesh(Camera((0, -1, 4), (0, -1, 0), (0, 1, 0), 40, 64, 36), ground())
    up = Camera((0, 1.2, 4), (0, 5, 0), (0, 1, 0), 20, 64, 36)
    assert planar_surface_mesh(up, ground(radius=10.0)).pixel_cover.sum() == 0


def test_mesh_surface_subdivided_below_a_pixel():
    s = LocalSurface(kind="mesh", mode="albedo", name="box")
    V = np.array([[-1, 0, -1], [1, 0, -1], [1, 1, -1], [-1, 1, -1.0]])
    F = np.array([[0, 1, 2], [0, 2, 3]])
    m = subdivided_mesh(CAM, s, V, F, max_edge_px=1.0)
    xy, _ = CAM.project(m.vertices)
    e = np.linalg.norm(xy[m.faces[:, 0]] - xy[m.faces[:, 1]], axis=1)
    assert e.max() <= 1.0 and np.allclose(m.uv * [64, 36], xy)


def test_object_checks(tmp_path):
    f = tmp_path / "tri.obj"
    f.write_text("v -0.5 -0.2 0\nv 0.5 -0.2 0\nv 0 0.8 0\nf 1 2 3\n")
    ob = load_object_geometry({"mesh": str(f), "name": "sunk"}, None, "objects[0]")
    with pytest.raises(IblkitError, match="below the ground"):
        check_objects([ob], CAM, [0, 0, 0], [0, 1, 0])
    box = tmp_path / "box.obj"
    # a closed cube around the camera position
    c = np.array(CAM.position)
    verts = [c + 0.5 * np.array(v) for v in
             [(-1, -1, -1), (1, -1, -1), (1, 1, -1), (-1, 1, -1), (-1, -1, 1), (1, -1, 1), (1, 1, 1), (-1, 1, 1)]]
    faces = [(1, 2, 3), (1, 3, 4), (5, 7, 6), (5, 8, 7), (1, 5, 6), (1, 6, 2), (2, 6, 7), (2, 7, 3), (3, 7, 8),
             (3, 8, 4), (4, 8, 5), (4, 5, 1)]
    box.write_text("".join(f"v {a} {b} {d}\n" for a, b, d in verts) + "".join(f"f {a} {b} {d}\n" for a, b, d in faces))
    ob2 = load_object_geometry({"mesh": str(box), "name": "cage"}, None, "objects[0]")
    with pytest.raises(IblkitError, match="contains or touches the camera"):
        check_objects([ob2], CAM, None, None)
    nan = tmp_path / "nan.obj"
    nan.write_text("v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(IblkitError, match="non-finite"):
        load_object_geometry({"mesh": str(nan)}, None, "objects[0]")


def test_local_scene_key_errors():
    with pytest.raises(IblkitError, match="did you mean 'normal'"):
        parse_local_surface({"type": "plane", "normall": [0, 1, 0]}, "local_scene[0]")
    with pytest.raises(IblkitError, match="did you mean 'radiance'"):
        parse_local_surface({"type": "plane", "mode": "radiances"}, "local_scene[0]")
    with pytest.raises(IblkitError, match="not planar"):
        parse_local_surface({"type": "polygon", "vertices": [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 1]]}, "p")


def test_sun_in_environment_detects_a_doubled_sun():
    # a probe that still holds the sun (probe_complete) lights the scene with the sun twice: refused
    from iblkit.composite import Lighting, check_sun_not_in_environment, sun_in_environment
    from iblkit.sun import sun_probe_image
    s = np.array([0.45, 0.6, 0.66])
    s /= np.linalg.norm(s)
    L_sun = np.array([5.0e4, 4.6e4, 4.0e4])
    sky = np.full((256, 256, 3), [1.0, 0.9, 1.2], np.float32)
    sun = {"direction": s.tolist(), "diameter_deg": 0.53, "radiance": L_sun.tolist()}
    clean = Lighting(probe=sky, sun=sun)
    assert abs(sun_in_environment(clean)) < 1e-3
    with_sun = Lighting(probe=sky + sun_probe_image(s, 0.53, 256, radiance=L_sun).astype(np.float32), sun=sun)
    r = sun_in_environment(with_sun)
    print(f"sun flux found in the environment: {r:.4f} of the explicit sun's (clean map {sun_in_environment(clean):.1e})")
    assert abs(r - 1) < 0.05
    with pytest.raises(IblkitError, match="already contains the sun"):
        check_sun_not_in_environment(with_sun)
