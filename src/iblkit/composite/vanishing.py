"""The plate camera from vanishing lines, fSpy-style (Caprile & Torre 1990).

Two vanishing points of orthogonal world directions give the focal length
f² = −(v₁−c)·(v₂−c) and the rotation; one known length fixes the position.
Image coordinates as in :mod:`iblkit.composite.camera`.
"""
from __future__ import annotations

import math
import warnings

import numpy as np

from iblkit.composite.camera import Camera, camera_from_opencv
from iblkit.errors import IblkitError


def _intersect_lines(seg1, seg2) -> np.ndarray:
    """Homogeneous intersection of the lines through two segments ((x1, y1), (x2, y2))."""
    def line(s):
        a = np.r_[np.asarray(s[0], float), 1.0]
        b = np.r_[np.asarray(s[1], float), 1.0]
        return np.cross(a, b)
    return np.cross(line(seg1), line(seg2))


def camera_from_vanishing_points(lines_a, lines_b, width: int, height: int, *, axis_a: str = "x",
                                 axis_b: str = "z", origin_px, length_point_px, length_m: float,
                                 length_axis: str | None = None, up: str = "y") -> Camera:
    """fSpy-style calibration from two orthogonal vanishing directions and one known length.

    lines_a, lines_b : two line segments each, [((x1, y1), (x2, y2)), …], images of
        world lines parallel to ``axis_a`` and ``axis_b`` (e.g. tile edges along
        world X and Z), in the image coordinates of this module.
    origin_px : image point of the world origin (on the plane of the two axes).
    length_point_px : image point of the point at distance ``length_m`` from the
        origin along ``length_axis`` (default ``axis_a``).

    With c the principal point (the image centre), the vanishing points v₁, v₂
    of orthogonal directions satisfy (v₁−c)·(v₂−c) + f² = 0 (Caprile & Torre
    1990), and the camera-frame directions are d_k ∝ (v_k − c, f). The sign of
    each is chosen so that the world axis points the way the marked segments
    are drawn (second point minus first). The position follows from the
    origin's viewing ray and the known length (least squares along the ray).
    """
    axes = {"x": np.array([1.0, 0, 0]), "y": np.array([0, 1.0, 0]), "z": np.array([0, 0, 1.0])}
    for name in (axis_a, axis_b, length_axis or axis_a):
        if name not in axes:
            raise IblkitError(f"axis {name!r} must be one of x, y, z")
    if axis_a == axis_b:
        raise IblkitError("the two vanishing directions must be along different world axes")
    if len(lines_a) != 2 or len(lines_b) != 2:
        raise IblkitError("each vanishing direction needs exactly two line segments")
    c = np.array([width / 2.0, height / 2.0])
    dirs = []
    for segs in (lines_a, lines_b):
        v = _intersect_lines(*segs)
        if abs(v[2]) < 1e-12 * np.linalg.norm(v[:2]):
            raise IblkitError("a pair of lines is parallel in the image (vanishing point at infinity): "
                              "the focal length is not determined from it",
                              hint="use line pairs that converge visibly, or give the camera explicitly")
        dirs.append((v[:2] / v[2], segs))
    (v1, s1), (v2, s2) = dirs
    f2 = -float(np.dot(v1 - c, v2 - c))
    if f2 <= 0:
        raise IblkitError("the two vanishing points are not of orthogonal directions for any focal length "
                          "(their offsets from the image centre point the same way)",
                          hint="check that the two line pairs follow perpendicular world directions")
    f = math.sqrt(f2)

    def cam_dir(v, segs):
        d = np.r_[v - c, f]
        d /= np.linalg.norm(d)
        # a point moving along +d (d_z > 0) has an image moving towards v; the segment's
        # drawn direction (second point minus first) says which way the world axis points
        p0, p1 = (np.asarray(p, float) for p in segs[0])
        if np.dot(v - p0, p1 - p0) < 0:
            d = -d
        return d

    R = _rotation_from_axes(cam_dir(v1, s1), cam_dir(v2, s2), axis_a, axis_b)
    K = np.array([[f, 0, c[0]], [0, f, c[1]], [0, 0, 1.0]])
    Kinv = np.linalg.inv(K)
    r0 = Kinv @ np.r_[np.asarray(origin_px, float), 1.0]
    r0 /= np.linalg.norm(r0)
    L = axes[length_axis or axis_a] * float(length_m)
    q = Kinv @ np.r_[np.asarray(length_point_px, float), 1.0]
    # origin in camera coords = s r0; the second point = s r0 + R L must lie on the ray q:
    # (s r0 + R L) × q = 0  → s (r0 × q) = −(R L) × q  (least squares in s)
    a = np.cross(r0, q)
    b = -np.cross(R @ L, q)
    s = float(a @ b / max(a @ a, 1e-300))
    if not (s > 0):
        raise IblkitError("the known length puts the origin behind the camera",
                          hint="check the origin and length points and the length axis")
    t = s * r0
    if length_m <= 0:
        raise IblkitError("the known length must be positive")
    cam = camera_from_opencv(K, R, t, width, height)
    if up == "y" and np.dot(-R[1], [0, 1, 0]) < 0:
        warnings.warn("the solved camera is upside down with respect to +Y: check the axis directions of the "
                      "marked lines", stacklevel=2)
    return cam


def _rotation_from_axes(da, db, axis_a: str, axis_b: str) -> np.ndarray:
    """World → camera rotation whose columns are the camera-frame images of the world axes:
    ``axis_a`` along da, ``axis_b`` along db (made orthogonal to da), the third right-handed."""
    axes = {"x": np.array([1.0, 0, 0]), "y": np.array([0, 1.0, 0]), "z": np.array([0, 0, 1.0])}
    db = db - np.dot(db, da) * da  # remove the residual non-orthogonality from marking noise
    db /= np.linalg.norm(db)
    Rc = np.zeros((3, 3))
    ia, ib = "xyz".index(axis_a), "xyz".index(axis_b)
    ic = 3 - ia - ib
    Rc[:, ia] = da
    Rc[:, ib] = db
    # right-handedness: e_ia × e_ib = ± e_ic
    sign = np.dot(np.cross(axes[axis_a], axes[axis_b]), axes["xyz"[ic]])
    Rc[:, ic] = sign * np.cross(da, db)
    return Rc
