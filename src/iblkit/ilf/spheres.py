"""An incident light field from one HDR photograph of an array of mirrored spheres (chapter Fig. 6.26a).

:func:`assemble_from_sphere_array` finds the spheres (bright blobs, ordered into
the n_i × n_j grid through the homography of the four corner blobs), recovers
the board's pose from the blob centres with a pinhole camera of known vertical
field of view (Zhang 2000, "A flexible new technique for camera calibration":
H ∝ [r₁ r₂ t] in normalised image coordinates), and maps every sphere onto an
equidistant fisheye tile by exact ray–sphere reflection, so a close camera's
perspective is corrected: for a tile direction d the mirror point P = C + R m
has m = normalise(d + e), e = the unit vector from P to the camera (three
fixed-point rounds). A direction is masked where the camera's view of P or
the reflected ray P + t d is blocked by a neighbouring sphere, or P faces away
from the camera; each probe reports the field of view left unoccluded.
"""
from __future__ import annotations

import numpy as np

from iblkit.errors import IblkitError
from iblkit.ilf.field import IncidentLightField, check_field


def detect_spheres(image, n: int, src=None, threshold: float | None = None):
    """Centres (continuous pixel coordinates x, y; pixel centres at +0.5) of the *n* largest bright blobs."""
    from scipy import ndimage
    lum = np.asarray(image, np.float64)[..., :3].mean(axis=-1)
    pos = lum[lum > 0]
    if pos.size == 0:
        raise IblkitError("the photograph is black", path=src)
    thr = threshold if threshold is not None else 0.05 * float(np.median(pos))
    labels, k = ndimage.label(lum > thr)
    if k < n:
        raise IblkitError(f"found {k} bright blobs, the grid needs {n} spheres", path=src,
                          hint="check the grid size, or pass a lower --threshold")
    area = ndimage.sum_labels(np.ones_like(lum), labels, np.arange(1, k + 1))
    keep = np.argsort(area)[::-1][:n] + 1
    if area[keep[-1] - 1] < 0.3 * np.median(area[keep - 1]):
        raise IblkitError(f"the {n} largest blobs differ too much in size to be the spheres", path=src,
                          hint="mask out other bright objects, or pass --threshold")
    yx = np.array(ndimage.center_of_mass(np.ones_like(lum), labels, keep))
    return yx[:, ::-1] + 0.5, float(np.sqrt(np.median(area[keep - 1]) / np.pi))


def _homography(src_pts, dst_pts):
    """DLT homography mapping src (N, 2) → dst (N, 2) (Hartley & Zisserman, alg. 4.1), normalised."""
    A = []
    for (x, y), (u, v) in zip(src_pts, dst_pts):
        A.append([-x, -y, -1, 0, 0, 0, u * x, u * y, u])
        A.append([0, 0, 0, -x, -y, -1, v * x, v * y, v])
    _, _, vt = np.linalg.svd(np.asarray(A, np.float64))
    return vt[-1].reshape(3, 3)


def _apply(H, pts):
    q = np.c_[pts, np.ones(len(pts))] @ H.T
    return q[:, :2] / q[:, 2:3]


def order_grid(centres, n_i: int, n_j: int, src=None):
    """(i, j) of each blob centre: the corner blobs fix a homography to the unit grid, then round."""
    c = np.asarray(centres, np.float64)
    s, d = c.sum(axis=1), c[:, 0] - c[:, 1]
    corners = c[[np.argmin(s), np.argmax(d), np.argmax(s), np.argmin(d)]]       # TL, TR, BR, BL in the image
    grid = np.array([[0, 0], [n_i - 1, 0], [n_i - 1, n_j - 1], [0, n_j - 1]], np.float64)
    g = _apply(_homography(corners, grid), c)
    ij = np.rint(g).astype(int)
    if (np.abs(g - ij).max() > 0.3 or ij.min() < 0 or ij[:, 0].max() >= n_i or ij[:, 1].max() >= n_j
            or len({tuple(r) for r in ij}) != len(c)):
        raise IblkitError(f"the spheres do not form a {n_i} × {n_j} grid in the photograph", path=src,
                          hint="check --grid (columns × rows as seen in the photograph)")
    return ij


def board_pose(centres_norm, ij, spacing: float):
    """Rotation (3, 3) and translation (3,) of the sphere-centre plane in the camera frame (x right,
    y up, z forward), from the blob centres in normalised image coordinates."""
    H = _homography(ij * spacing, centres_norm)
    h1, h2, h3 = H[:, 0], H[:, 1], H[:, 2]
    lam = 2.0 / (np.linalg.norm(h1) + np.linalg.norm(h2))
    if (lam * h3)[2] < 0:
        lam = -lam
    r1, r2, t = lam * h1, lam * h2, lam * h3
    U, _, Vt = np.linalg.svd(np.stack([r1, r2, np.cross(r1, r2)], axis=1))
    return U @ Vt, t


def _fibonacci_sphere(n: int) -> np.ndarray:
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    r = np.sqrt(1 - z * z)
    ph = np.pi * (1 + 5 ** 0.5) * k
    return np.stack([r * np.cos(ph), r * np.sin(ph), z], 1)


def _sphere_centres(norm, ij, spacing, R, rounds: int = 4):
    """Sphere centres in the camera frame from the bright blobs' centres (normalised image coordinates).

    A mirror sphere over a dark board is bright only where it reflects the upper hemisphere, so a
    blob's centre is not the projection of the sphere's centre. Starting from the blobs, the board
    pose is fitted, each sphere's bright region is predicted (the points that face the camera and
    reflect a direction above the board), the offset of its area-weighted centre from the projected
    sphere centre is taken off the measured blob centre, and the pose is fitted again.
    """
    S = _fibonacci_sphere(4000)
    target = norm.copy()
    for _ in range(rounds):
        Rb, t = board_pose(target, ij, spacing)
        C = (np.c_[ij * spacing, np.zeros(len(ij))] @ Rb.T) + t
        nrm = Rb[:, 2] if Rb[:, 2] @ -C.mean(axis=0) > 0 else -Rb[:, 2]
        offsets = np.zeros_like(norm)
        for k in range(len(C)):
            P = C[k] + R * S
            e = -P / np.linalg.norm(P, axis=1, keepdims=True)
            cos_v = np.sum(S * e, axis=1)
            refl = 2 * cos_v[:, None] * S - e                       # the reflected view ray
            w = np.where((cos_v > 0) & (refl @ nrm > 0), cos_v / np.sum(P * P, axis=1), 0.0)
            if w.sum() <= 0:
                continue
            proj = P[:, :2] / P[:, 2:3]
            offsets[k] = (w[:, None] * proj).sum(axis=0) / w.sum() - C[k, :2] / C[k, 2]
        target = norm - offsets
    Rb, t = board_pose(target, ij, spacing)
    return (np.c_[ij * spacing, np.zeros(len(ij))] @ Rb.T) + t


def _mirror_lookup(img, d_c, C, R, neighbours, F, W, H):
    """Photograph radiance reflected by the sphere (C, R) toward the camera from directions d_c (camera
    frame), and whether neither the view of the mirror point nor the reflected ray is blocked."""
    e = -C / np.linalg.norm(C)
    for _ in range(3):
        m = d_c + e
        m /= np.linalg.norm(m, axis=1, keepdims=True)
        P = C + R * m
        e = -P / np.linalg.norm(P, axis=1, keepdims=True)
    ok = np.einsum("kc,kc->k", m, e) > 0
    dist_p = np.linalg.norm(P, axis=1)
    for q in neighbours:
        ok &= _sphere_hit(np.zeros(3), -e, q, R) >= dist_p
        ok &= ~np.isfinite(_sphere_hit(P, d_c, q, R))
    x = W / 2.0 + F * P[:, 0] / P[:, 2]
    y = H / 2.0 - F * P[:, 1] / P[:, 2]
    ok &= (x >= 0) & (x < W) & (y >= 0) & (y < H)
    return _bilinear(img, x, y), ok


def _sphere_hit(o, d, C, R):
    """Smallest t > 1e-9 with |o + t d − C| = R for unit d, else inf; shapes broadcast."""
    oc = o - C
    b = np.sum(oc * d, axis=-1)
    c = np.sum(oc * oc, axis=-1) - R * R
    disc = b * b - c
    sq = np.sqrt(np.maximum(disc, 0.0))
    t0, t1 = -b - sq, -b + sq
    t = np.where(t0 > 1e-9, t0, np.where(t1 > 1e-9, t1, np.inf))
    return np.where(disc > 0, t, np.inf)


def _bilinear(img, x, y):
    """Sample img (H, W, 3) at continuous pixel coordinates (pixel centres at +0.5); 0 off the image."""
    h, w = img.shape[:2]
    fx, fy = x - 0.5, y - 0.5
    x0, y0 = np.floor(fx).astype(int), np.floor(fy).astype(int)
    ax, ay = (fx - x0)[..., None], (fy - y0)[..., None]
    out = np.zeros(x.shape + (img.shape[2],), np.float64)
    for dx, dy, wgt in ((0, 0, (1 - ax) * (1 - ay)), (1, 0, ax * (1 - ay)), (0, 1, (1 - ax) * ay), (1, 1, ax * ay)):
        xi, yi = x0 + dx, y0 + dy
        ok = (xi >= 0) & (xi < w) & (yi >= 0) & (yi < h)
        out += np.where(ok[..., None], img[np.clip(yi, 0, h - 1), np.clip(xi, 0, w - 1)], 0.0) * wgt
    return out


def assemble_from_sphere_array(image, *, n_i: int, n_j: int, spacing_m: float, sphere_radius_m: float,
                               vfov_deg: float, camera=None, tile: int = 32, reflectivity=1.0, supersample: int = 3,
                               threshold: float | None = None, src=None):
    """An ILF (equidistant 180° fisheye tiles with a no-data mask) from a photograph of a sphere array.

    image : HDR photograph (H, W, 3), linear, pinhole camera with square pixels, principal point at
        the centre and vertical field of view *vfov_deg*.
    n_i, n_j : spheres per row and per column as seen in the photograph; spacing_m, sphere_radius_m:
        centre-to-centre spacing and sphere radius (metres).
    camera : {"position", "look_at", "up"} of the camera in the world frame (default: at the origin
        looking along −Z with +Y up); the field is returned in the world frame.
    reflectivity : the mirrors' reflectance (scalar or RGB); the radiance is divided by it.

    Returns (field, report): report["probes"] lists per probe (i, j) its unoccluded field of view
    (degrees, the widest cone around the normal with no masked pixel) and masked fraction.
    """
    img = np.asarray(image, np.float64)[..., :3]
    H, W = img.shape[:2]
    n = n_i * n_j
    centres, r_px = detect_spheres(img, n, src, threshold)
    ij = order_grid(centres, n_i, n_j, src)
    F = (H / 2.0) / np.tan(np.radians(vfov_deg) / 2.0)
    norm = np.stack([(centres[:, 0] - W / 2.0) / F, -(centres[:, 1] - H / 2.0) / F], axis=1)
    Rs = float(sphere_radius_m)
    Ccam = _sphere_centres(norm, ij, spacing_m, Rs)
    # camera frame (x right, y up, z forward) → world
    cam = camera or {"position": [0, 0, 0], "look_at": [0, 0, -1], "up": [0, 1, 0]}
    o = np.asarray(cam["position"], np.float64)
    fw = np.asarray(cam["look_at"], np.float64) - o
    fw /= np.linalg.norm(fw)
    rt = np.cross(fw, cam["up"])
    rt /= np.linalg.norm(rt)
    up = np.cross(rt, fw)
    M = np.stack([rt, up, fw], axis=1)
    Cw = Ccam @ M.T + o
    from iblkit.ilf.capture import grid_from_positions
    g = grid_from_positions(Cw, src, up=o - Cw.mean(axis=0))
    from iblkit.probe.fisheye import fisheye_directions
    d_loc, inside = fisheye_directions(tile, "equidistant", 180.0)
    right, upv, normal = g["axis_i"], -g["axis_j"], g["normal"]
    d_w = d_loc[inside] @ np.stack([right, upv, normal], axis=1).T              # (K, 3) world
    d_c = d_w @ M                                                               # camera frame
    refl = np.broadcast_to(np.asarray(reflectivity, np.float64), (3,))
    T = tile
    mosaic = np.zeros((g["n_j"] * T, g["n_i"] * T, 3), np.float32)
    mask = np.zeros((g["n_j"] * T, g["n_i"] * T), bool)
    probes = []
    zen = np.degrees(np.arccos(np.clip(d_loc[inside][:, 2], -1, 1)))
    # k × k sub-directions per tile pixel: the tile pixel is the mean over its footprint (box filter)
    from iblkit.probe.fisheye import fisheye_direction
    ss = int(supersample)
    o = (np.arange(ss) + 0.5) / ss
    cc, rr = np.meshgrid(np.arange(T), np.arange(T))
    subs = []
    for a in o:
        for b in o:
            dl = fisheye_direction(2 * (cc + a)[inside] / T - 1, 1 - 2 * (rr + b)[inside] / T)
            good = np.all(np.isfinite(dl), axis=1)
            dl = np.where(good[:, None], dl, d_loc[inside])
            subs.append(dl @ np.stack([right, upv, normal], axis=1).T @ M)
    for k in range(n):
        C = Ccam[k]
        near = np.flatnonzero(np.linalg.norm(Ccam - C, axis=1) < 1.6 * spacing_m * np.sqrt(2))
        near = near[near != k]
        ok = np.ones(len(d_c), bool)
        L = np.zeros((len(d_c), 3))
        for dcs in subs:
            Ls, oks = _mirror_lookup(img, dcs, C, Rs, Ccam[near], F, W, H)
            L += Ls / len(subs)
            ok &= oks
        L /= refl
        i, j = g["index"][k]
        tile_img = np.zeros((T, T, 3))
        tile_m = np.zeros((T, T), bool)
        tile_img[inside] = np.where(ok[:, None], L, 0.0)
        tile_m[inside] = ok
        mosaic[j * T:(j + 1) * T, i * T:(i + 1) * T] = tile_img
        mask[j * T:(j + 1) * T, i * T:(i + 1) * T] = tile_m
        fov = 2.0 * float(zen[~ok].min()) if (~ok).any() else 180.0
        probes.append({"i": int(i), "j": int(j), "unoccluded_fov_deg": round(fov, 2),
                       "masked_fraction": round(float(1 - ok.mean()), 4)})
    f = IncidentLightField(origin=g["origin"], axis_i=g["axis_i"], axis_j=g["axis_j"], normal=normal,
                           n_i=g["n_i"], n_j=g["n_j"], spacing=g["spacing"], mosaic=mosaic, projection="equidistant",
                           fov_deg=180.0, optical_axis=normal, image_right=right, image_up=upv, mask=mask)
    check_field(f, src)
    probes.sort(key=lambda p: (p["j"], p["i"]))
    fovs = np.array([p["unoccluded_fov_deg"] for p in probes])
    report = {"spheres": n, "blob_radius_px": round(r_px, 2),
              "board_distance_m": round(float(np.linalg.norm(Ccam.mean(axis=0))), 4),
              "unoccluded_fov_deg": {"min": float(fovs.min()), "median": float(np.median(fovs))},
              "probes": probes}
    return f, report
