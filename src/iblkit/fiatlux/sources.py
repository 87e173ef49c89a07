"""Concentrated sources seen by several probes → area lights with a position (chapter §6.2.3).

Fiat Lux outlined each window and lamp by hand, projected the outline onto
the model of the Basilica and gave the light the outline's mean radiance, as
an ``illum`` (invisible to the camera, so the photographed detail stays).

Here a source region of probe k comes from the user's polygon (probe pixels)
or from a threshold: pixels above ``relative`` × the probe's mean luminance
form candidate components, of which the pixels above ``peak_fraction`` × the
component's peak are kept (so a lamp's brightly lit ceiling is not taken
for the lamp). For each region a first estimate of its power

    P_k = Σ_p max(L_p − B, 0) Ω_p + B Ω_outline

over the region grown by one pixel, B the median of a ring around it (0 for
a user's polygon), serves to place and size it; once the light is placed, the
power each probe records over the light's own pixels (parallax, partial
pixels and background measured properly) is :mod:`iblkit.fiatlux.coverage`'s.
Its outline (the user's polygon, or the iso-line halfway between B and the
peak) and its power centroid are rays from the ball's surface (c + ρ n).

Regions of different probes are the same source when their centroid rays
pass close to each other (the midpoint of the shortest segment between the
lines, least squares for more rays); the gap is reported. A source whose
triangulated point lies on the proxy becomes a polygon on the proxy (the
outline of the probe that sees it largest, projected, 2 mm in front); one off
the proxy (a lamp hanging in the room) — and every source when there is no
proxy — becomes a sphere of the measured size at the triangulated point.

Radiance and the power balance: :func:`iblkit.fiatlux.arealights.power_balance`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


_Y = np.array([0.2126, 0.7152, 0.0722])
#: candidate source pixels: above this many times the probe's mean luminance
RELATIVE_THRESHOLD = 4.0
#: of a candidate component, keep the pixels above this fraction of its peak
PEAK_FRACTION = 0.2
#: offset of a light polygon in front of the proxy, metres (so it hides the proxy from non-camera rays)
FRONT_OFFSET_M = 0.002


@dataclass
class SourceRegion:
    """One source as one probe sees it (world frame)."""

    probe: int
    mask: np.ndarray          # (H, W) pixels of the region (grown), for the bake
    power: np.ndarray         # (3,) P_k
    origin: np.ndarray        # (3,) point on the ball the centroid ray leaves from
    direction: np.ndarray     # (3,) unit, power centroid
    outline_origins: np.ndarray   # (K, 3)
    outline_dirs: np.ndarray      # (K, 3) unit
    solid_angle: float        # sr inside the outline
    pixels: int


def ball_points(p: dict, x, y, n: int) -> np.ndarray:
    """Where the pixel (x, y) ray reflects on a mirror ball of radius ρ at the probe's position (world)."""
    c = np.asarray(p["position"], np.float64)
    rho = p.get("ball_radius_m") or 0.0
    if p["mapping"] != "mirrorball" or rho == 0:
        return np.broadcast_to(c, np.shape(x) + (3,)).copy()
    u = (np.asarray(x, np.float64) + 0.5) * (2.0 / n) - 1.0
    v = 1.0 - (np.asarray(y, np.float64) + 0.5) * (2.0 / n)
    nz = np.sqrt(np.clip(1 - u * u - v * v, 0, 1))
    nrm = np.stack([u, v, nz], axis=-1)
    return c + rho * nrm @ np.asarray(p["rotation"], np.float64).T


def _dirs(p, x, y, shape):
    from iblkit.probe import pixel_to_direction, resolve
    fmt, conv = resolve(p["mapping"], p.get("convention"))
    d, _ = pixel_to_direction(fmt, x, y, shape[0], shape[1], conv)
    return d @ np.asarray(p["rotation"], np.float64).T


def threshold_labels(image: np.ndarray, p: dict, relative: float = RELATIVE_THRESHOLD,
                     peak_fraction: float = PEAK_FRACTION, min_pixels: int = 3) -> np.ndarray:
    """Source regions of one probe image (see the module docstring) → labels (H, W), 0 = none."""
    from scipy import ndimage
    from iblkit.probe import resolve, solid_angles
    fmt, conv = resolve(p["mapping"], p.get("convention"))
    om = solid_angles(fmt, image.shape[0], image.shape[1], conv)
    Y = image @ _Y
    mean = float((Y * om).sum() / om.sum())
    lab, n = ndimage.label(Y > relative * mean, structure=np.ones((3, 3)))
    out = np.zeros(Y.shape, np.int32)
    k = 0
    for i, sl in enumerate(ndimage.find_objects(lab), 1):
        comp = lab[sl] == i
        peak = Y[sl][comp].max()
        core = comp & (Y[sl] >= peak_fraction * peak)
        sub, m = ndimage.label(core, structure=np.ones((3, 3)))
        for j in range(1, m + 1):
            if (sub == j).sum() >= min_pixels:
                k += 1
                out[sl][sub == j] = k
    return out


def region_from_mask(p: dict, k: int, image: np.ndarray, core: np.ndarray, outline=None) -> SourceRegion:
    """A :class:`SourceRegion` from a pixel mask; *outline* (K, 2) pixel coordinates (a user's polygon)
    or None (the half-peak iso-line, background subtracted)."""
    from scipy import ndimage
    from iblkit.probe import resolve, solid_angles
    fmt, conv = resolve(p["mapping"], p.get("convention"))
    h, w = image.shape[:2]
    om = solid_angles(fmt, h, w, conv)
    onball = om > 0
    if outline is None:
        grown = ndimage.binary_dilation(core, np.ones((3, 3))) & onball
        ring = ndimage.binary_dilation(core, np.ones((3, 3)), iterations=3) & ~grown & onball
        B = np.median(image[ring], axis=0) if ring.any() else np.zeros(3)
    else:
        grown, B = core & onball, np.zeros(3)
    excess = np.clip(image - B, 0.0, None) * grown[..., None]
    P = (excess * om[..., None]).sum(axis=(0, 1))
    wgt = (excess @ _Y) * om
    yy, xx = np.nonzero(grown)
    dirs = _dirs(p, xx.astype(float), yy.astype(float), (h, w))
    cen = (dirs * wgt[yy, xx, None]).sum(0)
    cen /= np.linalg.norm(cen)
    from iblkit.probe import direction_to_pixel
    cx, cy = direction_to_pixel(fmt, cen @ np.asarray(p["rotation"]), h, w, conv)
    if outline is None:
        outline = _half_peak_outline(image @ _Y, grown, float(B @ _Y))
    outline = np.asarray(outline, np.float64)
    area_px = 0.5 * abs(np.dot(outline[:, 0], np.roll(outline[:, 1], -1))
                        - np.dot(outline[:, 1], np.roll(outline[:, 0], -1)))
    if fmt == "mirrorball":
        sa = area_px * 16.0 / (h * h)        # the mirror ball is equal-area: dΩ = 4 du dv
    else:
        sa = float(om[core].sum())
    # the source hides what is behind it: its radiance is the excess over the background plus the
    # background itself over the source's own solid angle
    P = P + B * sa
    return SourceRegion(k, grown, P, ball_points(p, cx, cy, h), cen,
                        ball_points(p, outline[:, 0], outline[:, 1], h),
                        _dirs(p, outline[:, 0], outline[:, 1], (h, w)), sa, int(core.sum()))


def _half_peak_outline(Y: np.ndarray, grown: np.ndarray, background: float) -> np.ndarray:
    """The iso-line halfway between the background and the region's peak (pixel coords (K, 2))."""
    import contourpy
    from scipy import ndimage
    sl = ndimage.find_objects(grown.astype(np.int32))[0]
    pad = 2
    r0, r1 = max(sl[0].start - pad, 0), min(sl[0].stop + pad, Y.shape[0])
    c0, c1 = max(sl[1].start - pad, 0), min(sl[1].stop + pad, Y.shape[1])
    z = np.where(grown[r0:r1, c0:c1], Y[r0:r1, c0:c1], background)
    z = np.pad(z, 1, constant_values=background)       # closed iso-lines, also at the image's edge
    c0, r0 = c0 - 1, r0 - 1
    level = background + 0.5 * (z.max() - background)
    lines = contourpy.contour_generator(z=z).lines(level)
    if not lines:
        yy, xx = np.nonzero(grown)
        return np.array([[xx.min(), yy.min()], [xx.max(), yy.min()], [xx.max(), yy.max()], [xx.min(), yy.max()]],
                        float)
    best = max(lines, key=len)
    pts = best[:-1] if np.allclose(best[0], best[-1]) else best
    if len(pts) > 256:
        pts = pts[np.linspace(0, len(pts) - 1, 256).astype(int)]
    return pts + [c0, r0]


def triangulate(origins, directions) -> tuple[np.ndarray, float]:
    """Least-squares closest point to the lines o_k + t d_k, and the RMS distance of the lines from it (m).

    x = (Σ (I − d dᵀ))⁻¹ Σ (I − d dᵀ) o  (the point minimising Σ distance²).
    """
    O = np.asarray(origins, np.float64)
    D = np.asarray(directions, np.float64)
    D = D / np.linalg.norm(D, axis=1, keepdims=True)
    M = np.eye(3)[None] - D[:, :, None] * D[:, None, :]
    x = np.linalg.solve(M.sum(0), np.einsum("kij,kj->i", M, O))
    r = np.einsum("kij,kj->ki", M, x - O)
    return x, float(np.sqrt((r * r).sum(1).mean()))


def polygon_solid_angle(poly: np.ndarray, point: np.ndarray) -> float:
    """Solid angle (sr) of a simple planar polygon (K, 3) seen from *point*: a fan of triangles from
    its centroid, each by Van Oosterom & Strackee (1983) with its sign, so the triangles that fall
    outside a non-convex outline cancel (the sum is exact for any simple polygon, not only
    star-shaped ones)."""
    P = np.asarray(poly, np.float64) - point
    c = P.mean(0)
    a, b = P, np.roll(P, -1, axis=0)
    cc = np.broadcast_to(c, a.shape)
    la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, cc))
    det = np.einsum("ij,ij->i", a, np.cross(b, cc))
    den = la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", b, cc) * la \
        + np.einsum("ij,ij->i", cc, a) * lb
    return float(abs((2.0 * np.arctan2(det, den)).sum()))


def sphere_solid_angle(center, radius: float, point) -> float:
    """Ω = 2π(1 − √(1 − r²/d²)) of a sphere seen from outside."""
    d2 = float(np.sum((np.asarray(center) - np.asarray(point)) ** 2))
    s = min(radius * radius / d2, 1.0)
    return 2.0 * np.pi * s / (1.0 + np.sqrt(1.0 - s))     # = 2π(1 − √(1 − s)) without cancellation
