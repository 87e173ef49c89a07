"""The plate camera: a pinhole, given or solved from the plate (§6.2.2, first step).

Conventions
-----------
* World frame: right-handed, +Y up, metres.
* Image coordinates: continuous, origin at the top-left *corner* of the image,
  x to the right, y down; pixel (row i, col j) covers [j, j+1) × [i, i+1) and
  its centre is (j + ½, i + ½). ``points.csv`` uses these coordinates.
* Camera frame (OpenCV): x right, y down, z forward. ``R`` maps world to
  camera, ``t = −R·C``; a world point X goes to K (R X + t), with
  K = [[f, 0, cx], [0, f, cy], [0, 0, 1]] in the image coordinates above
  (so the centred principal point is (W/2, H/2), not OpenCV's (W−1)/2).
* The scene-file form is the look-at form of ``docs/scene-format.md``: ``position``,
  ``look_at``, ``up``, ``vfov_deg`` (full vertical field of view),
  ``width``, ``height``.

The solvers:

* :func:`solve_camera_pnp` — pose from ≥ 4 2D↔3D correspondences with a
  known focal length (OpenCV ``solvePnP``, Lepetit et al. 2009 EPnP / SQPnP
  initialisation + Levenberg–Marquardt), or pose *and* focal length from ≥ 6
  (direct linear transform, Hartley & Zisserman 2004 §7.1, or Zhang 2000's
  single-view homography constraint for coplanar points, refined with OpenCV
  ``calibrateCamera``). Reports the reprojection error and the standard
  deviations of the parameters from the Gauss–Newton covariance
  σ² (JᵀJ)⁻¹.
* :func:`iblkit.composite.vanishing.camera_from_vanishing_points` — fSpy-style,
  from two vanishing points of orthogonal world directions.
"""
from __future__ import annotations

import csv
import math
import os
import warnings
from dataclasses import dataclass, field

import numpy as np

from iblkit.errors import IblkitError

REPROJECTION_WARN_PX = 2.0


@dataclass(frozen=True)
class Camera:
    """A pinhole camera with square pixels and a centred principal point.

    position, look_at, up : world coordinates (3,), metres.
    vfov_deg : full vertical field of view in degrees.
    width, height : image size in pixels.
    """

    position: tuple
    look_at: tuple
    up: tuple
    vfov_deg: float
    width: int
    height: int

    # --- derived quantities -------------------------------------------------
    @property
    def focal_px(self) -> float:
        """Focal length in pixels: f = (H/2) / tan(vfov/2)."""
        return 0.5 * self.height / math.tan(math.radians(self.vfov_deg) / 2.0)

    @property
    def K(self) -> np.ndarray:
        """Intrinsic matrix (3, 3) in the image coordinates of this module."""
        f = self.focal_px
        return np.array([[f, 0.0, self.width / 2.0], [0.0, f, self.height / 2.0], [0.0, 0.0, 1.0]])

    @property
    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(right, down, forward): the world directions of the camera's x, y, z axes."""
        c = np.asarray(self.position, float)
        fwd = np.asarray(self.look_at, float) - c
        fwd /= np.linalg.norm(fwd)
        right = np.cross(fwd, np.asarray(self.up, float))
        right /= np.linalg.norm(right)
        down = np.cross(fwd, right)
        return right, down, fwd

    @property
    def R(self) -> np.ndarray:
        """World → camera rotation (3, 3), rows = camera axes in world coordinates."""
        return np.stack(self.basis)

    @property
    def t(self) -> np.ndarray:
        return -self.R @ np.asarray(self.position, float)

    def to_dict(self) -> dict:
        """The scene-file form (the ``camera`` table of ``docs/scene-format.md``)."""
        return {"position": [float(x) for x in self.position], "look_at": [float(x) for x in self.look_at],
                "up": [float(x) for x in self.up], "vfov_deg": float(self.vfov_deg),
                "width": int(self.width), "height": int(self.height), "pixel_filter": "box"}

    # --- projection ---------------------------------------------------------
    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World points (…, 3) → image coordinates (…, 2) and camera depth z (…)."""
        p = np.asarray(points, float)
        pc = (p - np.asarray(self.position, float)) @ self.R.T
        z = pc[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            x = self.focal_px * pc[..., 0] / z + self.width / 2.0
            y = self.focal_px * pc[..., 1] / z + self.height / 2.0
        return np.stack([x, y], axis=-1), z

    def rays(self, xy: np.ndarray) -> np.ndarray:
        """Image coordinates (…, 2) → unit world directions (…, 3) of the rays through them."""
        xy = np.asarray(xy, float)
        right, down, fwd = self.basis
        f = self.focal_px
        d = ((xy[..., 0:1] - self.width / 2.0) / f) * right + ((xy[..., 1:2] - self.height / 2.0) / f) * down + fwd
        return d / np.linalg.norm(d, axis=-1, keepdims=True)


def camera_from_dict(d: dict, *, where: str = "camera", src=None) -> Camera:
    """Build a :class:`Camera` from a scene's ``camera`` table (checked by the scene schema).

    The composite's own rules on top: a pinhole (perspective) camera with a box pixel filter
    (the plate's pixels are box means) and its principal point at the image centre.
    """
    from iblkit.render.schema.camera import camera as validate_camera
    if not isinstance(d, dict) or "vfov_deg" not in d and "intrinsics" not in d:
        raise IblkitError("needs position, look_at, up, vfov_deg, width, height", path=src,
                          hint="give the camera as position, look_at, up, vfov_deg, width, height, "
                               "or solve it from the plate with --points points.csv")
    try:
        c = validate_camera(d, src)
    except IblkitError as e:
        msg = e.message if e.message.startswith("camera") or where == "camera" else f"{where}: {e.message}"
        raise IblkitError(msg, path=e.path, hint=e.hint) from None
    return camera_from_spec(c, where=where, src=src)


def camera_from_spec(c: dict, *, where: str = "camera", src=None) -> Camera:
    """A validated camera (:func:`iblkit.render.schema.camera.camera`) → :class:`Camera`."""
    if c["projection"] != "perspective":
        raise IblkitError(f"{where}.projection: compositing needs a pinhole (perspective) camera", path=src)
    if c["pixel_filter"] != "box":
        raise IblkitError(f"{where}.pixel_filter {c['pixel_filter']!r}: compositing needs a box filter "
                          "(the plate's pixels are box means)", path=src)
    if any(abs(x) > 1e-6 for x in c.get("principal_point", (0.0, 0.0))):
        raise IblkitError(f"{where}.intrinsics: the principal point must be the image centre for compositing",
                          path=src)
    return Camera(tuple(c["position"]), tuple(c["look_at"]), tuple(c["up"]), float(c["vfov_deg"]),
                  int(c["width"]), int(c["height"]))


def camera_from_opencv(K: np.ndarray, R: np.ndarray, t: np.ndarray, width: int, height: int,
                       *, check_principal_point: bool = True) -> Camera:
    """An OpenCV pose (x_img = K (R X + t), image coordinates of this module) → :class:`Camera`.

    Only square pixels and a centred principal point are representable; a
    principal point more than 1 % of the width off centre raises.
    """
    K = np.asarray(K, float)
    R = np.asarray(R, float)
    t = np.asarray(t, float).reshape(3)
    if check_principal_point:
        off = max(abs(K[0, 2] - width / 2.0), abs(K[1, 2] - height / 2.0))
        if off > 0.01 * width:
            raise IblkitError(f"principal point {K[0, 2]:.1f}, {K[1, 2]:.1f} is {off:.1f} px off the image centre",
                              hint="crop the plate symmetrically, or give the camera explicitly")
    f = 0.5 * (K[0, 0] + K[1, 1])
    C = -R.T @ t
    fwd, down = R[2], R[1]
    vfov = math.degrees(2.0 * math.atan(0.5 * height / f))
    return Camera(tuple(C), tuple(C + fwd), tuple(-down), vfov, int(width), int(height))


# --- correspondences ----------------------------------------------------------

@dataclass
class CameraSolve:
    """Result of a camera solve.

    camera : the solved :class:`Camera`.
    reprojection_rms_px : RMS over points of the 2-D reprojection error, pixels.
    reprojection_max_px : the largest per-point error, pixels.
    residuals_px : per-point error (N,).
    focal_solved : whether the focal length was estimated.
    sigma_rotation_deg, sigma_position_m, sigma_focal_px : 1-σ uncertainties from
        the Gauss–Newton covariance σ̂²(JᵀJ)⁻¹ with σ̂² = Σr²/(2N − p) (the
        honest error bars: with 1 px noise they grow, they are not hidden).
    method : which solver ran.
    warnings : messages for the user (e.g. reprojection error over 2 px).
    """

    camera: Camera
    reprojection_rms_px: float
    reprojection_max_px: float
    residuals_px: np.ndarray
    focal_solved: bool
    sigma_rotation_deg: float
    sigma_position_m: float
    sigma_focal_px: float
    method: str
    warnings: list = field(default_factory=list)

    def summary(self) -> dict:
        return {"method": self.method, "reprojection_rms_px": self.reprojection_rms_px,
                "reprojection_max_px": self.reprojection_max_px, "focal_solved": self.focal_solved,
                "focal_px": self.camera.focal_px, "vfov_deg": self.camera.vfov_deg,
                "sigma_rotation_deg": self.sigma_rotation_deg, "sigma_position_m": self.sigma_position_m,
                "sigma_focal_px": self.sigma_focal_px, "camera": self.camera.to_dict(),
                "warnings": list(self.warnings)}


def read_points_csv(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Read ``x_px, y_px, X, Y, Z`` rows (header optional, ``#`` comments) → (N, 2), (N, 3)."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise IblkitError("correspondence file not found", path=path)
    rows = []
    with open(path, newline="") as fh:
        for lineno, row in enumerate(csv.reader(fh), 1):
            cells = [c.strip() for c in row]
            if not cells or not cells[0] or cells[0].startswith("#"):
                continue
            try:
                vals = [float(c) for c in cells[:5]]
            except ValueError:
                if not rows and lineno == 1:
                    continue  # a header line
                raise IblkitError(f"line {lineno}: not five numbers: {row}", path=path,
                                  hint="each line is x_px, y_px, X, Y, Z") from None
            if len(vals) != 5:
                raise IblkitError(f"line {lineno}: {len(vals)} values, expected 5 (x_px, y_px, X, Y, Z)", path=path)
            rows.append(vals)
    if not rows:
        raise IblkitError("no correspondences in the file", path=path, hint="each line is x_px, y_px, X, Y, Z")
    a = np.asarray(rows, float)
    if not np.isfinite(a).all():
        raise IblkitError("non-finite values", path=path)
    return a[:, :2], a[:, 2:]


def _check_correspondences(xy: np.ndarray, XYZ: np.ndarray, need: int, what: str) -> bool:
    """Raise for too few or degenerate correspondences; return whether the 3-D points are coplanar."""
    n = len(xy)
    if xy.shape != (n, 2) or XYZ.shape != (n, 3):
        raise IblkitError(f"correspondences must be (N, 2) image and (N, 3) world points, got {xy.shape}, {XYZ.shape}")
    if n < need:
        raise IblkitError(f"{n} correspondences: {what} needs at least {need}",
                          hint="mark more points (4 with a known focal length, 6 to solve the focal length)")
    P = XYZ - XYZ.mean(0)
    s = np.linalg.svd(P, compute_uv=False)
    scale = max(s[0], 1e-12)
    if s[1] / scale < 1e-3:
        raise IblkitError("the 3-D points are collinear (or coincide): the camera pose is not determined",
                          hint="mark points spread over at least a plane, e.g. the corners of a tile and a point off it")
    q = xy - xy.mean(0)
    s2 = np.linalg.svd(q, compute_uv=False)
    if s2[1] / max(s2[0], 1e-12) < 1e-3:
        raise IblkitError("the image points are collinear: the camera pose is not determined",
                          hint="mark points that do not all lie on one image line")
    if len(np.unique(np.round(XYZ, 9), axis=0)) < n:
        raise IblkitError("two correspondences share the same 3-D point")
    return bool(s[2] / scale < 1e-3)


def _dlt(xy: np.ndarray, XYZ: np.ndarray) -> np.ndarray:
    """Direct linear transform (Hartley & Zisserman §7.1, normalised): P (3, 4) with x ≃ P X."""
    def norm2(p):
        c = p.mean(0)
        s = math.sqrt(2) / np.mean(np.linalg.norm(p - c, axis=1))
        T = np.array([[s, 0, -s * c[0]], [0, s, -s * c[1]], [0, 0, 1]])
        return T
    def norm3(p):
        c = p.mean(0)
        s = math.sqrt(3) / np.mean(np.linalg.norm(p - c, axis=1))
        U = np.eye(4)
        U[:3, :3] *= s
        U[:3, 3] = -s * c
        return U
    T, U = norm2(xy), norm3(XYZ)
    x = (T @ np.c_[xy, np.ones(len(xy))].T).T
    X = (U @ np.c_[XYZ, np.ones(len(XYZ))].T).T
    A = []
    for (u, v, w), Xi in zip(x, X):
        A.append(np.r_[np.zeros(4), -w * Xi, v * Xi])
        A.append(np.r_[w * Xi, np.zeros(4), -u * Xi])
    _, _, vt = np.linalg.svd(np.asarray(A))
    P = vt[-1].reshape(3, 4)
    return np.linalg.inv(T) @ P @ U


def _focal_from_dlt(P: np.ndarray) -> float:
    """Focal length of a DLT camera P = K[R|t] via RQ decomposition (mean of fx, fy)."""
    import scipy.linalg
    M = P[:, :3]
    Kq, _ = scipy.linalg.rq(M)
    Kq = Kq / Kq[2, 2]
    return float(0.5 * (abs(Kq[0, 0]) + abs(Kq[1, 1])))


def _focal_from_plane(xy: np.ndarray, XYZ: np.ndarray, cx: float, cy: float) -> float | None:
    """Single-view focal length from coplanar points (Zhang 2000, principal point known, square pixels).

    With H = K [r₁ r₂ t] the plane→image homography after shifting the
    principal point to the origin, the image of the absolute conic
    ω = K⁻ᵀK⁻¹ ∝ diag(1, 1, f²) gives h₁ᵀ ω h₂ = 0 and h₁ᵀ ω h₁ = h₂ᵀ ω h₂:
    two linear equations in f²; least squares over both.
    """
    import cv2
    c = XYZ.mean(0)
    _, _, vt = np.linalg.svd(XYZ - c)
    e1, e2 = vt[0], vt[1]
    uv = np.c_[(XYZ - c) @ e1, (XYZ - c) @ e2]
    H, _ = cv2.findHomography(uv, xy - [cx, cy], 0)
    if H is None:
        return None
    h1, h2 = H[:, 0], H[:, 1]
    # h1ᵀ diag(1,1,w) h2 = 0 ; h1ᵀ diag(1,1,w) h1 − h2ᵀ diag(1,1,w) h2 = 0,  w = f²
    a = np.array([h1[2] * h2[2], h1[2] ** 2 - h2[2] ** 2])
    b = -np.array([h1[0] * h2[0] + h1[1] * h2[1], h1[0] ** 2 + h1[1] ** 2 - h2[0] ** 2 - h2[1] ** 2])
    w = float(a @ b / max(a @ a, 1e-300))
    if not (w > 0):
        return None
    return math.sqrt(w)


def _reprojection(xy, XYZ, rvec, tvec, f, cx, cy):
    import cv2
    K = np.array([[f, 0, cx], [0, f, cy], [0, 0, 1.0]])
    proj, _ = cv2.projectPoints(XYZ.reshape(-1, 1, 3), rvec, tvec, K, None)
    return proj.reshape(-1, 2) - xy


def solve_camera_pnp(points_px: np.ndarray, points_world: np.ndarray, width: int, height: int, *,
                     focal_px: float | None = None, vfov_deg: float | None = None) -> CameraSolve:
    """Solve the plate camera from 2D↔3D correspondences (Perspective-n-Point).

    points_px : (N, 2) image coordinates (pixel centre of (i, j) = (j + ½, i + ½)).
    points_world : (N, 3) world coordinates, metres.
    focal_px / vfov_deg : a known focal length (either form). Without one the
        focal length is solved too, which needs N ≥ 6.

    Pose: OpenCV ``solvePnP`` (SQPnP, then Levenberg–Marquardt). Focal: DLT
    (non-coplanar points) or Zhang's single-view plane constraint (coplanar),
    then joint refinement of f, R, t with ``cv2.calibrateCamera`` (principal
    point fixed at the centre, square pixels, no distortion). Warns when the
    RMS reprojection error exceeds 2 px.
    """
    import cv2
    xy = np.asarray(points_px, float)
    XYZ = np.asarray(points_world, float)
    if vfov_deg is not None and focal_px is None:
        focal_px = 0.5 * height / math.tan(math.radians(vfov_deg) / 2)
    solve_f = focal_px is None
    coplanar = _check_correspondences(xy, XYZ, 6 if solve_f else 4,
                                      "solving the focal length" if solve_f else "a pose with known focal length")
    cx, cy = width / 2.0, height / 2.0
    method = "solvePnP(SQPNP)+LM"
    if solve_f:
        if coplanar:
            f0 = _focal_from_plane(xy, XYZ, cx, cy)
            method = "plane homography (Zhang) + calibrateCamera"
            if f0 is None:
                raise IblkitError("the coplanar points do not determine the focal length (the plane is seen "
                                  "nearly head-on, or the points are degenerate)",
                                  hint="add points off the plane, or give the focal length / vfov_deg")
        else:
            f0 = _focal_from_dlt(_dlt(xy, XYZ))
            method = "DLT + calibrateCamera"
        if not (0.05 * height < f0 < 100 * height):
            raise IblkitError(f"the correspondences give an implausible focal length ({f0:.0f} px)",
                              hint="check that each image point matches its 3-D point")
        K0 = np.array([[f0, 0, cx], [0, f0, cy], [0, 0, 1.0]])
        flags = (cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_FIX_PRINCIPAL_POINT | cv2.CALIB_FIX_ASPECT_RATIO |
                 cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3)
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-12)
        # calibrateCamera wants float32 and coplanar points in its own init; we give the guess.
        try:
            _, K1, _, rvecs, tvecs = cv2.calibrateCamera(
                [XYZ.astype(np.float32)], [xy.astype(np.float32)], (int(width), int(height)), K0.copy(),
                np.zeros(5), flags=flags, criteria=crit)
            f = float(K1[0, 0])
            rvec, tvec = rvecs[0].reshape(3, 1).astype(float), tvecs[0].reshape(3, 1).astype(float)
        except cv2.error:
            f, rvec, tvec = f0, None, None
        # final double-precision polish with solvePnP at the refined focal length (float32 above)
        K = np.array([[f, 0, cx], [0, f, cy], [0, 0, 1.0]])
        ok, rvec, tvec = _pnp(xy, XYZ, K, rvec, tvec)
        f, rvec, tvec = _refine_f(xy, XYZ, f, rvec, tvec, cx, cy)
    else:
        f = float(focal_px)
        K = np.array([[f, 0, cx], [0, f, cy], [0, 0, 1.0]])
        ok, rvec, tvec = _pnp(xy, XYZ, K, None, None)
    if not ok:
        raise IblkitError("solvePnP found no camera pose for these correspondences",
                          hint="check the point order (x_px, y_px, X, Y, Z) and that the points are in front of the camera")
    R, _ = cv2.Rodrigues(rvec)
    depth = (XYZ @ R.T + tvec.reshape(1, 3))[:, 2]
    if (depth <= 0).any():
        raise IblkitError(f"{int((depth <= 0).sum())} of the 3-D points come out behind the solved camera",
                          hint="check the correspondences (a mirrored or mislabelled point)")
    res = np.linalg.norm(_reprojection(xy, XYZ, rvec, tvec, f, cx, cy), axis=1)
    rms = float(np.sqrt(np.mean(res ** 2)))
    sig_r, sig_c, sig_f = _uncertainty(xy, XYZ, rvec, tvec, f, cx, cy, solve_f)
    cam = camera_from_opencv(np.array([[f, 0, cx], [0, f, cy], [0, 0, 1.0]]), R, tvec, width, height)
    warns = []
    if rms > REPROJECTION_WARN_PX:
        msg = (f"camera solve: RMS reprojection error {rms:.2f} px exceeds {REPROJECTION_WARN_PX:g} px "
               f"(worst point {res.max():.2f} px): check the marked points")
        warns.append(msg)
        warnings.warn(msg, stacklevel=2)
    return CameraSolve(cam, rms, float(res.max()), res, solve_f, sig_r, sig_c, sig_f, method, warns)


def _pnp(xy, XYZ, K, rvec, tvec):
    import cv2
    obj = XYZ.reshape(-1, 1, 3).astype(np.float64)
    img = xy.reshape(-1, 1, 2).astype(np.float64)
    if rvec is None:
        ok, rvec, tvec = cv2.solvePnP(obj, img, K, None, flags=cv2.SOLVEPNP_SQPNP)
        if not ok:
            ok, rvec, tvec = cv2.solvePnP(obj, img, K, None, flags=cv2.SOLVEPNP_ITERATIVE)
        if not ok:
            return False, None, None
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, K, None, rvec.copy(), tvec.copy(),
                                      (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14))
    return True, rvec, tvec


def _refine_f(xy, XYZ, f, rvec, tvec, cx, cy):
    """Joint Levenberg–Marquardt polish of (f, r, t) in double precision."""
    from scipy.optimize import least_squares
    x0 = np.r_[math.log(f), rvec.ravel(), tvec.ravel()]
    fun = lambda p: _reprojection(xy, XYZ, p[1:4], p[4:7], math.exp(p[0]), cx, cy).ravel()
    sol = least_squares(fun, x0, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=2000)
    p = sol.x
    return math.exp(p[0]), p[1:4].reshape(3, 1), p[4:7].reshape(3, 1)


def _uncertainty(xy, XYZ, rvec, tvec, f, cx, cy, solve_f):
    """1-σ (rotation °, camera position m, focal px) from σ̂²(JᵀJ)⁻¹ by finite differences."""
    import cv2
    # rotation perturbed on the manifold, R = exp([ω]×) R₀, so that |δω| is the rotation error angle
    R0, _ = cv2.Rodrigues(rvec)
    p0 = np.r_[0.0, 0.0, 0.0, tvec.ravel(), f]
    npar = 7 if solve_f else 6

    def rv(w):
        Rw, _ = cv2.Rodrigues(np.asarray(w, float).reshape(3, 1))
        r, _ = cv2.Rodrigues(Rw @ R0)
        return r

    def fun(p):
        return _reprojection(xy, XYZ, rv(p[0:3]), p[3:6], p[6], cx, cy).ravel()

    r0 = fun(p0)
    dof = r0.size - npar
    if dof <= 0:
        return float("nan"), float("nan"), float("nan")
    J = np.empty((r0.size, npar))
    for k in range(npar):
        h = 1e-6 * max(1.0, abs(p0[k]))
        dp = np.zeros(7)
        dp[k] = h
        J[:, k] = (fun(p0 + dp) - fun(p0 - dp)) / (2 * h)
    s2 = float(r0 @ r0) / dof
    try:
        cov = s2 * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        return float("inf"), float("inf"), float("inf")
    # RMS rotation error angle: √trace of the covariance of ω
    sig_rot = math.degrees(math.sqrt(max(np.trace(cov[:3, :3]), 0.0)))
    # camera centre C = −Rᵀ t: propagate numerically
    def centre(p):
        R, _ = cv2.Rodrigues(rv(p[0:3]))
        return -R.T @ p[3:6]
    Jc = np.empty((3, npar))
    for k in range(npar):
        h = 1e-6 * max(1.0, abs(p0[k]))
        dp = np.zeros(7)
        dp[k] = h
        Jc[:, k] = (centre(p0 + dp) - centre(p0 - dp)) / (2 * h)
    sig_c = math.sqrt(max(np.trace(Jc @ cov @ Jc.T), 0.0))
    sig_f = math.sqrt(max(cov[6, 6], 0.0)) if solve_f else 0.0
    return sig_rot, sig_c, sig_f
