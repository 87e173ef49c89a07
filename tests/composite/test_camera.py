"""Camera solve: synthetic correspondences from a known camera (issue 5, check 3)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from iblkit.composite import (Camera, camera_from_dict, camera_from_opencv, camera_from_vanishing_points,
                              read_points_csv, solve_camera_from_points, solve_camera_pnp)
from iblkit.errors import IblkitError

TRUE = Camera((0.3, 1.2, 4.0), (-0.2, 0.4, 0.0), (0.0, 1.0, 0.0), 40.0, 640, 360)


def rotation_error_deg(a: Camera, b: Camera) -> float:
    R = a.R @ b.R.T
    return math.degrees(math.acos(np.clip((np.trace(R) - 1) / 2, -1, 1)))


def points(n, rng, coplanar=False):
    """World points spread over the view: on the ground (y = 0) and, unless coplanar, up to 1.5 m high."""
    x = rng.uniform(-2.0, 2.0, n)
    z = rng.uniform(-3.0, 1.5, n)
    y = np.zeros(n) if coplanar else rng.uniform(0.0, 1.5, n)
    P = np.stack([x, y, z], 1)
    xy, depth = TRUE.project(P)
    inside = (depth > 0) & (xy[:, 0] > 0) & (xy[:, 0] < 640) & (xy[:, 1] > 0) & (xy[:, 1] < 360)
    return xy[inside], P[inside]


def test_projection_matches_rays():
    rng = np.random.default_rng(0)
    xy = rng.uniform([0, 0], [640, 360], (50, 2))
    d = TRUE.rays(xy)
    back, z = TRUE.project(np.asarray(TRUE.position) + 3.0 * d)
    assert np.abs(back - xy).max() < 1e-9 and (z > 0).all()
    # the image centre looks at look_at
    c, _ = TRUE.project(np.asarray([TRUE.look_at]))
    assert np.allclose(c, [[320, 180]], atol=1e-9)


def test_opencv_round_trip():
    cam = camera_from_opencv(TRUE.K, TRUE.R, TRUE.t, 640, 360)
    assert rotation_error_deg(cam, TRUE) < 1e-9
    assert np.allclose(cam.position, TRUE.position) and abs(cam.vfov_deg - 40.0) < 1e-9


@pytest.mark.parametrize("n", [4, 5, 12])
def test_pose_known_focal_exact(n):
    rng = np.random.default_rng(n)
    xy, P = points(n + 4, rng)
    xy, P = xy[:n], P[:n]
    s = solve_camera_pnp(xy, P, 640, 360, vfov_deg=40.0)
    print(f"pose, {n} points: reprojection {s.reprojection_rms_px:.2e} px, rotation error "
          f"{rotation_error_deg(s.camera, TRUE):.2e} deg")
    assert s.reprojection_rms_px < 0.1
    assert rotation_error_deg(s.camera, TRUE) < 0.1
    assert np.linalg.norm(np.subtract(s.camera.position, TRUE.position)) < 1e-3
    assert not s.focal_solved and not s.warnings


@pytest.mark.parametrize("coplanar", [False, True])
def test_focal_solved_from_six_or_more(coplanar):
    rng = np.random.default_rng(7)
    xy, P = points(12, rng, coplanar=coplanar)
    s = solve_camera_pnp(xy[:8], P[:8], 640, 360)
    print(f"focal solve ({'coplanar' if coplanar else 'general'}), 8 points: {s.method}; reprojection "
          f"{s.reprojection_rms_px:.2e} px, rotation error {rotation_error_deg(s.camera, TRUE):.2e} deg, "
          f"vfov {s.camera.vfov_deg:.5f} (true 40)")
    assert s.focal_solved
    assert s.reprojection_rms_px < 0.1
    assert rotation_error_deg(s.camera, TRUE) < 0.1
    assert abs(s.camera.vfov_deg - 40.0) < 0.05


def test_noise_is_reported_honestly():
    """1 px noise: the reported RMS is the real residual, and the reported σ covers the real error."""
    rng = np.random.default_rng(3)
    errs, sig, rms = [], [], []
    for trial in range(20):
        xy, P = points(30, rng)
        xy = xy[:20] + rng.normal(0, 1.0, (20, 2))
        s = solve_camera_pnp(xy, P[:20], 640, 360)
        errs.append(rotation_error_deg(s.camera, TRUE))
        sig.append(s.sigma_rotation_deg)
        rms.append(s.reprojection_rms_px)
        # the reported RMS is recomputed from the residuals it lists
        assert abs(s.reprojection_rms_px - np.sqrt(np.mean(s.residuals_px ** 2))) < 1e-9
    errs, sig, rms = map(np.asarray, (errs, sig, rms))
    print(f"1 px noise, 20 points, focal solved: RMS reprojection {rms.mean():.3f} px (expected "
          f"√(1 − 7/40)·√2 = {math.sqrt(2 * (1 - 7 / 40)):.3f}), rotation error {errs.mean():.4f}° "
          f"(reported σ {sig.mean():.4f}°)")
    # residual of a least-squares fit with p = 7 parameters: E[rms²] = 2σ²(1 − p/2N) per point (2-D)
    assert abs(rms.mean() - math.sqrt(2 * (1 - 7 / 40))) < 0.15
    # honest error bars: the real rotation errors are consistent with the reported σ
    assert np.mean(errs <= 3 * sig) >= 0.9
    ratio = np.sqrt(np.mean(errs ** 2)) / np.sqrt(np.mean(sig ** 2))
    print(f"RMS real rotation error / reported σ = {ratio:.2f} (1 = honest)")
    assert 0.6 < ratio < 1.6


def test_large_error_warns():
    rng = np.random.default_rng(5)
    xy, P = points(20, rng)
    xy = xy[:12] + rng.normal(0, 4.0, (12, 2))
    with pytest.warns(UserWarning, match="exceeds 2 px"):
        s = solve_camera_pnp(xy, P[:12], 640, 360, vfov_deg=40.0)
    assert s.reprojection_rms_px > 2 and s.warnings


def test_degenerate_correspondences():
    rng = np.random.default_rng(1)
    xy, P = points(10, rng)
    with pytest.raises(IblkitError, match="at least 4"):
        solve_camera_pnp(xy[:3], P[:3], 640, 360, vfov_deg=40)
    with pytest.raises(IblkitError, match="at least 6"):
        solve_camera_pnp(xy[:5], P[:5], 640, 360)
    line = np.stack([np.linspace(-1, 1, 6), np.zeros(6), np.linspace(0, -2, 6)], 1)
    lxy, _ = TRUE.project(line)
    with pytest.raises(IblkitError, match="collinear"):
        solve_camera_pnp(lxy, line, 640, 360, vfov_deg=40)
    with pytest.raises(IblkitError, match="collinear"):
        solve_camera_pnp(np.c_[np.linspace(10, 600, 8), np.full(8, 100.0)], P[:8], 640, 360, vfov_deg=40)


def test_points_csv(tmp_path):
    rng = np.random.default_rng(2)
    xy, P = points(10, rng)
    f = tmp_path / "points.csv"
    f.write_text("x_px,y_px,X,Y,Z\n" + "\n".join(",".join(f"{v:.10f}" for v in (*a, *b)) for a, b in zip(xy, P)))
    a, b = read_points_csv(f)
    assert np.allclose(a, xy) and np.allclose(b, P)
    s = solve_camera_from_points(f, 640, 360)
    assert rotation_error_deg(s.camera, TRUE) < 0.1
    g = tmp_path / "five.csv"
    g.write_text("\n".join(",".join(str(v) for v in (*a, *b)) for a, b in zip(xy[:5], P[:5])))
    with pytest.raises(IblkitError, match="at least 6"):
        solve_camera_from_points(g, 640, 360)
    bad = tmp_path / "bad.csv"
    bad.write_text("1,2,3\n")
    with pytest.raises(IblkitError, match="expected 5"):
        read_points_csv(bad)


def test_vanishing_points_fspy_style():
    """Two orthogonal vanishing directions (X and Z on the ground) + one known length."""
    def seg(p, q):
        (a, b), _ = TRUE.project(np.asarray([p, q], float))
        return (tuple(a), tuple(b))
    lines_x = [seg((-1, 0, 0), (1, 0, 0)), seg((-1, 0, -2), (1, 0, -2))]
    # segments are drawn along the positive axis direction (second point minus first)
    lines_z = [seg((-1, 0, -2), (-1, 0, 1)), seg((1.5, 0, -2), (1.5, 0, 1))]
    (o,), _ = TRUE.project(np.asarray([[0, 0, 0.0]]))
    (l,), _ = TRUE.project(np.asarray([[1, 0, 0.0]]))
    cam = camera_from_vanishing_points(lines_x, lines_z, 640, 360, axis_a="x", axis_b="z", origin_px=o,
                                       length_point_px=l, length_m=1.0)
    print(f"vanishing points: rotation error {rotation_error_deg(cam, TRUE):.2e}°, position error "
          f"{np.linalg.norm(np.subtract(cam.position, TRUE.position)):.2e} m, vfov {cam.vfov_deg:.6f}")
    assert rotation_error_deg(cam, TRUE) < 1e-6
    assert np.allclose(cam.position, TRUE.position, atol=1e-6)
    assert abs(cam.vfov_deg - 40.0) < 1e-6
    with pytest.raises(IblkitError, match="orthogonal"):
        camera_from_vanishing_points(lines_x, lines_x, 640, 360, axis_a="x", axis_b="z", origin_px=o,
                                     length_point_px=l, length_m=1.0)


def test_camera_dict_errors():
    good = TRUE.to_dict()
    assert camera_from_dict(good) == camera_from_dict(dict(good))
    for bad, msg in [({**good, "look_at": good["position"]}, "look_at equals"),
                     ({**good, "up": [0, 0, 1]} | {"look_at": [0, 1.2, 0], "position": [0, 1.2, 4]}, "parallel"),
                     ({k: v for k, v in good.items() if k != "width"}, "missing"),
                     ({**good, "vfov_deg": 0}, "vfov"),
                     ({**good, "pixel_filter": "gaussian"}, "box")]:
        with pytest.raises(IblkitError, match=msg):
            camera_from_dict(bad)


def test_vanishing_file(tmp_path):
    import json
    from iblkit.composite import camera_from_vanishing_file

    def seg(p, q):
        (a, b), _ = TRUE.project(np.asarray([p, q], float))
        return [a.tolist(), b.tolist()]
    (o,), _ = TRUE.project(np.asarray([[0, 0, 0.0]]))
    (l,), _ = TRUE.project(np.asarray([[0, 0, 1.0]]))
    v = {"lines_a": [seg((-1, 0, 0), (1, 0, 0)), seg((-1, 0, -2), (1, 0, -2))], "axis_a": "x",
         "lines_b": [seg((-1, 0, -2), (-1, 0, 1)), seg((1.5, 0, -2), (1.5, 0, 1))], "axis_b": "z",
         "origin_px": o.tolist(), "length_point_px": l.tolist(), "length_m": 1.0, "length_axis": "z"}
    f = tmp_path / "vp.json"
    f.write_text(json.dumps(v))
    cam = camera_from_vanishing_file(f, 640, 360)
    assert rotation_error_deg(cam, TRUE) < 1e-6 and np.allclose(cam.position, TRUE.position, atol=1e-6)
    f.write_text(json.dumps({**v, "lenght_m": 1}))
    with pytest.raises(IblkitError, match="unknown key"):
        camera_from_vanishing_file(f, 640, 360)
