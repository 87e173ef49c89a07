"""The inputs of §6.2.1's sun recovery, checked: the calibrated probe and gray sphere, their masks, a direction.

:func:`checked_spheres` refuses what :func:`iblkit.sun.recover_sun` cannot use
(wrong shapes, masks of another size, an implausible disk, a gray sphere that
is unrecorded, black or framed unlike the probe) with an IblkitError, and
returns the two spheres with what is known of their pixels (:class:`Spheres`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iblkit.errors import IblkitError
from iblkit.sun.detect import saturated_plateau
from iblkit.sun.irradiance import diffuse_sphere_from_probe, diffuse_sphere_normals, mirrorball_pixel_directions


def check_square(img, what: str, path=None) -> np.ndarray:
    """*img* as an array, if it is a square RGB(A) image of at least 8×8 pixels (a cropped sphere)."""
    a = np.asarray(img)
    if a.ndim != 3 or a.shape[0] != a.shape[1] or a.shape[2] < 3 or a.shape[0] < 8:
        raise IblkitError(f"{what} must be a square RGB image with the sphere as its inscribed circle, "
                          f"got shape {a.shape}", path=path,
                          hint="crop the image to the sphere's bounding square (same framing as the probe)")
    return a


def check_mask(mask, shape, what: str) -> np.ndarray:
    """A boolean mask (any channel set, for an RGB mask) of the given image *shape* (H, W)."""
    m = np.asarray(mask, dtype=bool)
    if m.ndim == 3:
        m = m.any(axis=-1)
    if m.shape != tuple(shape):
        raise IblkitError(f"{what} has shape {m.shape}, its image {tuple(shape)}", path=what,
                          hint="the mask must come from the same assembly as the image")
    return m


def unit_direction(v, what="direction") -> np.ndarray:
    """Three finite numbers, not all zero, as a unit vector (3,)."""
    d = np.asarray(v, dtype=np.float64).reshape(-1)
    if d.size != 3 or not np.all(np.isfinite(d)) or np.linalg.norm(d) == 0:
        raise IblkitError(f"{what} must be three finite numbers, not all zero, got {d.tolist()}",
                          path=what, hint="e.g. --direction 0.748,0.199,0.633")
    return d / np.linalg.norm(d)


@dataclass
class Spheres:
    """:func:`iblkit.sun.recover_sun`'s checked inputs: both spheres and what is known of their pixels."""
    probe: np.ndarray           # (N, N, 3) float32, calibrated environment radiance (P_incomplete)
    never_recorded: np.ndarray  # (N, N) bool, on the ball only
    on_ball: np.ndarray         # (N, N) bool: probe pixels that see the environment
    gray: np.ndarray            # (M, M, 3) float32, the white-scaled diffuse sphere (D_complete)
    normals: np.ndarray         # (M, M, 3) the gray sphere's normals
    interior: np.ndarray        # (M, M) bool: pixels wholly inside its silhouette
    verify_mask: np.ndarray     # (M, M) bool: interior pixels recorded and finite
    diameter_deg: float
    integration_size: int | None

    @property
    def n(self) -> int:
        return self.probe.shape[0]

    @property
    def m(self) -> int:
        return self.gray.shape[0]

    def d_complete(self) -> np.ndarray:
        """D_complete, the gray sphere in float64."""
        return self.gray.astype(np.float64)

    def diffuse(self, probe_image) -> np.ndarray:
        """A white sphere like the gray one lit by *probe_image* (:func:`diffuse_sphere_from_probe`)."""
        return diffuse_sphere_from_probe(probe_image, self.m, integration_size=self.integration_size,
                                         valid=self.on_ball)


def check_gray_sphere(gray, interior, verify_mask):
    """Refuse a gray sphere that is mostly unrecorded, black, or not framed like the probe."""
    m = gray.shape[0]
    if verify_mask.sum() < 0.25 * interior.sum():
        raise IblkitError("the gray sphere image has too few recorded pixels inside its silhouette "
                          f"({int(verify_mask.sum())} of {int(interior.sum())})", path="gray sphere",
                          hint="check that the gray-sphere image is exposed and framed like the probe")
    lum_img = gray.mean(axis=-1)
    lum = lum_img[verify_mask]
    if not np.any(lum > 0):
        raise IblkitError("the gray sphere image is black inside its silhouette", path="gray sphere",
                          hint="check the file and its exposure")
    # the rim of a sphere that fills the frame is lit on most sides (sky, ground bounce); a rim black
    # nearly all round means the sphere is smaller than the inscribed circle (not framed as the probe)
    uu = (np.arange(m) + 0.5) * 2.0 / m - 1.0
    r2 = uu[None, :] ** 2 + uu[:, None] ** 2
    rim = verify_mask & (r2 > 0.85 ** 2) & (r2 < 0.97 ** 2)
    dark = float(np.mean(lum_img[rim] <= 1e-3 * np.median(lum[lum > 0]))) if rim.any() else 0.0
    if dark > 0.75:
        raise IblkitError(f"{100 * dark:.0f} % of the gray sphere's rim is black: the image is not "
                          "framed like the probe", path="gray sphere",
                          hint="crop the gray-sphere image to the sphere's bounding square (silhouette = "
                               "inscribed circle)")


def checked_spheres(probe, never_recorded, gray, gray_never_recorded, diameter_deg, alpha_method,
                     integration_size, notes) -> Spheres:
    """recover_sun's input checks (square RGB spheres, masks of their size, a plausible disk and α method)
    → :class:`Spheres`; without a mask, the probe's clipped plateau is taken (said in *notes*)."""
    probe = check_square(probe, "probe").astype(np.float32)[..., :3]
    gray = check_square(gray, "gray sphere").astype(np.float32)[..., :3]
    n, m = probe.shape[0], gray.shape[0]
    if alpha_method not in ("wls", "region_mean"):
        raise IblkitError(f"unknown alpha method {alpha_method!r}", path="alpha_method",
                          hint="use 'wls' or 'region_mean'")
    if not (0.0 < float(diameter_deg) < 30.0):
        raise IblkitError(f"sun diameter {diameter_deg}° is not plausible", path="diameter_deg",
                          hint="the real sun is 0.53°; give the disk's full angular diameter in degrees")
    if never_recorded is None:
        never_recorded = saturated_plateau(probe)
        notes.append(f"no never-recorded mask given: {int(never_recorded.sum())} clipped plateau pixels found")
    never_recorded = check_mask(never_recorded, (n, n), "never_recorded mask")
    gray_rec = None if gray_never_recorded is None else ~check_mask(gray_never_recorded, (m, m),
                                                                     "gray never_recorded mask")
    _, ball_sa = mirrorball_pixel_directions(n)
    on_ball = ball_sa > 0
    normals, gcov = diffuse_sphere_normals(m)
    interior = gcov >= 1.0
    verify_mask = interior & np.all(np.isfinite(gray), axis=-1)
    if gray_rec is not None:
        verify_mask &= gray_rec
    check_gray_sphere(gray, interior, verify_mask)
    return Spheres(probe=probe, never_recorded=never_recorded & on_ball, on_ball=on_ball, gray=gray,
                    normals=normals, interior=interior, verify_mask=verify_mask, diameter_deg=diameter_deg,
                    integration_size=integration_size)
