"""Finding the sun in a mirror-ball probe (§6.2.1, eq. 6.1–6.3) or computing it from time and place.

The chapter takes the centre of the saturated region in (u, v) and maps it by
eq. 6.1–6.3. With a 0.53° sun a few pixels across, that centroid is only
good to about ±0.4 px (≈0.2°), so :func:`disk_footprint_fit` refines it: it
asks which disk positions would saturate exactly the observed pixels and
returns the mean of those positions (the posterior mean under a uniform
prior). The same fit scores every saturated region, which is how the sun is
told apart from small saturated glints.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from iblkit.probe import mirrorball_direction, mirrorball_uv, mirrorball_uv_to_pixel


# -------------------------------------------------------------------------------------------------
# regions

def saturated_plateau(probe: np.ndarray, *, rtol: float = 1e-6, min_pixels: int = 2,
                      min_contrast: float = 10.0) -> np.ndarray:
    """Pixels of an HDR probe (H, W, C) stuck at its clip level, (H, W) bool.

    Without a never-recorded mask from assembly the clipped sun shows as a
    *plateau*: several pixels sharing a channel's maximum value (clipped
    pixels of an assembled HDR are equal to float rounding, hence the tight
    ``rtol``) and lying at least ``min_contrast`` times above the median. An
    unclipped maximum is a single pixel and gives an empty mask.
    """
    p = np.asarray(probe, dtype=np.float64)
    p = np.where(np.isfinite(p), p, -np.inf)
    out = np.zeros(p.shape[:2], dtype=bool)
    for c in range(min(3, p.shape[2])):
        ch = p[..., c]
        top = ch.max()
        positive = ch[ch > 0]
        if not np.isfinite(top) or top <= 0 or positive.size == 0:
            continue
        # a clip level lies far above the typical radiance (the sun: 10⁴–10⁵ times); a flat image has none
        if top < min_contrast * np.median(positive):
            continue
        plateau = ch >= top * (1.0 - rtol)
        if plateau.sum() >= min_pixels:
            out |= plateau
    return out


def saturated_regions(mask: np.ndarray) -> tuple[np.ndarray, int]:
    """8-connected components of a saturated / never-recorded mask: (labels (H, W) int, count)."""
    return ndimage.label(np.asarray(mask, dtype=bool), structure=np.ones((3, 3), dtype=int))


def mirrorball_centroid(region: np.ndarray) -> tuple[float, float]:
    """Solid-angle-weighted centre (u, v) of a region (N, N) bool of a mirror-ball image.

    The mirror-ball map is equal-area (dΩ = 4 du dv), so every pixel weighs
    the same (the partial coverage of rim pixels is neglected: a sun on the
    very rim is behind the ball).
    """
    n = region.shape[0]
    rows, cols = np.nonzero(region)
    u = 2.0 * (cols + 0.5) / n - 1.0
    v = 1.0 - 2.0 * (rows + 0.5) / n
    return float(u.mean()), float(v.mean())


def centroid_direction(region: np.ndarray) -> np.ndarray:
    """The chapter's estimate: the centroid of the saturated region mapped by eq. 6.1–6.3, (3,)."""
    u, v = mirrorball_centroid(region)
    r = math.hypot(u, v)
    if r >= 1.0:  # a rim-straddling region can average outside the disk
        u, v = u / r * (1 - 1e-9), v / r * (1 - 1e-9)
    return mirrorball_direction(u, v)


# -------------------------------------------------------------------------------------------------
# disk footprint

def _pixel_uv(row, col, n):
    u = 2.0 * (col + 0.5) / n - 1.0
    v = 1.0 - 2.0 * (row + 0.5) / n
    r = math.hypot(u, v)
    return (u, v) if r < 1.0 else (u / r * (1 - 1e-9), v / r * (1 - 1e-9))


def _pixel_to_direction(x, y, n):
    u = 2.0 * (np.asarray(x) + 0.5) / n - 1.0
    v = 1.0 - 2.0 * (np.asarray(y) + 0.5) / n
    r = np.hypot(u, v)
    scale = np.where(r >= 1.0, (1.0 - 1e-9) / np.maximum(r, 1e-300), 1.0)
    return mirrorball_direction(u * scale, v * scale)


def disk_footprint(direction, diameter_deg: float, n: int, rows: np.ndarray, cols: np.ndarray,
                   *, edge_points: int = 8) -> np.ndarray:
    """Which of the pixels (rows, cols) of an n×n mirror ball a disk sun touches, bool (…, P).

    ``direction`` (…, 3) may hold several candidate centres. A pixel is touched
    when any point of its square lies within the disk's angular radius: the
    centre of the disk inside the square, or a point of its boundary (sampled
    with ``edge_points`` per side) closer than the radius.
    """
    s = np.asarray(direction, dtype=np.float64).reshape(-1, 3)
    s = s / np.linalg.norm(s, axis=1, keepdims=True)
    a = math.radians(diameter_deg) / 2.0
    t = (np.arange(edge_points) + 0.5) / edge_points - 0.5
    ex = np.concatenate([t, np.full_like(t, 0.5), -t, np.full_like(t, -0.5)])
    ey = np.concatenate([np.full_like(t, -0.5), t, np.full_like(t, 0.5), -t])
    bx = cols[:, None] + ex[None, :]
    by = rows[:, None] + ey[None, :]
    bd = _pixel_to_direction(bx, by, n).reshape(-1, 3)                    # (P·4e, 3)
    cos_max = (s @ bd.T).reshape(s.shape[0], cols.size, -1).max(axis=2)    # (C, P)
    touched = cos_max >= math.cos(a)
    u, v = mirrorball_uv(s)
    x, y = mirrorball_uv_to_pixel(u, v, n)
    inside = (np.abs(x[:, None] - cols[None, :]) <= 0.5) & (np.abs(y[:, None] - rows[None, :]) <= 0.5)
    return (touched | inside).reshape(np.asarray(direction).shape[:-1] + (cols.size,))


#: coverage thresholds (in 36ths of a pixel) tried when the sun's edge pixels were recorded
_COVERAGE_LEVELS = np.array([1, 2, 3, 5, 8, 12, 17, 24, 30])


def disk_coverage_counts(direction, diameter_deg: float, n: int, rows: np.ndarray, cols: np.ndarray,
                         *, supersample: int = 6) -> np.ndarray:
    """How many of ``supersample``² sub-pixel points of each pixel (rows, cols) lie in the disk, int (C, P)."""
    s = np.asarray(direction, dtype=np.float64).reshape(-1, 3)
    a = math.radians(diameter_deg) / 2.0
    off = (np.arange(supersample) + 0.5) / supersample - 0.5
    ox, oy = np.meshgrid(off, off)
    pd = _pixel_to_direction(cols[:, None] + ox.ravel(), rows[:, None] + oy.ravel(), n).reshape(-1, 3)
    hit = (s @ pd.T) >= math.cos(a)
    return hit.reshape(s.shape[0], cols.size, -1).sum(axis=2)


@dataclass
class FootprintFit:
    """Result of :func:`disk_footprint_fit` for one saturated region."""
    direction: np.ndarray          # refined disk centre (3,)
    centroid_direction: np.ndarray  # the chapter's centroid estimate (3,)
    pixels: int                    # size of the region
    footprint_pixels: int          # pixels the fitted disk touches
    mismatch: int                  # pixels where region and best footprint disagree
    relative_mismatch: float       # mismatch / (pixels + footprint_pixels)
    uncertainty_deg: float         # posterior standard deviation of the centre (degrees)
    pixel_rc: tuple = field(default=(0.0, 0.0))  # refined centre, (row, col)
    coverage_threshold: float = 0.0  # pixels saturate above this covered fraction (0: when touched)
    candidates: np.ndarray | None = field(default=None, repr=False)  # candidate centres (C, 3)
    candidate_mismatch: np.ndarray | None = field(default=None, repr=False)  # (C,)

    def consistent(self) -> np.ndarray:
        """Candidate centres whose footprint matches the region as well as the best one, (k, 3)."""
        return self.candidates[self.candidate_mismatch == self.mismatch]


def _footprint_radius_px(direction, diameter_deg: float, n: int) -> float:
    """Largest pixel radius of the disk's footprint near ``direction`` (tangential stretch 1/(2√(1−r²)))."""
    u, v = mirrorball_uv(np.asarray(direction, dtype=np.float64))
    one_minus_r2 = max(1.0 - float(u * u + v * v), 1e-4)
    return math.radians(diameter_deg) / 2.0 * n / (4.0 * math.sqrt(one_minus_r2))


def disk_footprint_fit(region: np.ndarray, diameter_deg: float, *, ignore: np.ndarray | None = None,
                       search_px: float = 1.5, step_px: float = 0.1, flip_probability: float = 0.05,
                       coverage_threshold: bool = False) -> FootprintFit:
    """Refine the centre of a saturated region (N, N) bool by fitting the footprint of a disk sun.

    For candidate centres on a ``step_px`` grid within ``search_px`` of the
    region's centroid, :func:`disk_footprint` predicts the touched pixels; the
    mismatch is the number of pixels of the window where prediction and region
    disagree (``ignore`` pixels, e.g. other regions, don't count). Each pixel is
    taken to flip independently with ``flip_probability`` (a sensor that
    saturates not quite at zero coverage), so a candidate's posterior weight
    is p^mismatch / (1−p)^…; the estimate is the posterior mean centre. A region
    a disk of this size cannot make (a one-pixel glint, a large bright window)
    keeps a large relative mismatch.

    With ``coverage_threshold`` the footprint is instead the pixels covered by
    more than a fraction τ of the disk, τ fitted per candidate from a few
    levels (a large or dim disk whose edge pixels were recorded, only its
    interior saturating).
    """
    n = region.shape[0]
    c0 = centroid_direction(region)
    u0, v0 = mirrorball_uv(c0)
    x0, y0 = mirrorball_uv_to_pixel(u0, v0, n)
    rows, cols = np.nonzero(region)
    margin = int(math.ceil(_footprint_radius_px(c0, diameter_deg, n) + search_px)) + 2
    r_lo, r_hi = max(rows.min() - margin, 0), min(rows.max() + margin, n - 1)
    c_lo, c_hi = max(cols.min() - margin, 0), min(cols.max() + margin, n - 1)
    wr, wc = np.mgrid[r_lo:r_hi + 1, c_lo:c_hi + 1]
    wr, wc = wr.ravel(), wc.ravel()
    inside_ball = (2.0 * (wc + 0.5) / n - 1.0) ** 2 + (1.0 - 2.0 * (wr + 0.5) / n) ** 2 < 1.0
    care = inside_ball & ~(ignore[wr, wc] if ignore is not None else False)
    observed = region[wr, wc]

    def evaluate(xc, yc, half, step):
        k = int(round(half / step))
        off = np.arange(-k, k + 1) * step
        cx, cy = np.meshgrid(xc + off, yc + off)
        cx, cy = cx.ravel(), cy.ravel()
        cand = _pixel_to_direction(cx, cy, n)
        mism = np.empty(cand.shape[0], dtype=np.int64)
        fp = np.empty(cand.shape[0], dtype=np.int64)
        lev = np.zeros(cand.shape[0], dtype=np.int64)
        chunk = max(1, int(2e6 // max(1, wr.size * 36)))
        for i in range(0, cand.shape[0], chunk):
            if not coverage_threshold:
                t = disk_footprint(cand[i:i + chunk], diameter_deg, n, wr, wc)
                mism[i:i + chunk] = ((t != observed) & care).sum(axis=1)
                fp[i:i + chunk] = (t & care).sum(axis=1)
                continue
            cnt = disk_coverage_counts(cand[i:i + chunk], diameter_deg, n, wr, wc)
            t = cnt[:, None, :] > _COVERAGE_LEVELS[None, :, None]                  # (c, levels, P)
            mm = ((t != observed) & care).sum(axis=2)
            j = np.argmin(mm, axis=1)
            mism[i:i + chunk] = mm[np.arange(mm.shape[0]), j]
            fp[i:i + chunk] = (t[np.arange(mm.shape[0]), j] & care).sum(axis=1)
            lev[i:i + chunk] = _COVERAGE_LEVELS[j]
        evaluate.levels = lev
        best = int(mism.min())
        p = flip_probability
        w = (p / (1.0 - p)) ** (mism - best).astype(np.float64)
        w /= w.sum()
        return cx, cy, cand, mism, fp, best, w

    # coarse grid around the centroid, then a finer one (≤ 31² points) around the coarse posterior mean
    cx, cy, cand, mism, fp, best, w = evaluate(x0, y0, search_px, step_px)
    xm, ym = float((cx * w).sum()), float((cy * w).sum())
    spread = float(np.sqrt((w * ((cx - xm) ** 2 + (cy - ym) ** 2)).sum()))
    half = min(search_px, max(3.0 * spread, 2.0 * step_px))
    fine = max(step_px / 5.0, half / 15.0)
    lev = evaluate.levels
    cx2, cy2, cand2, mism2, fp2, best2, w2 = evaluate(xm, ym, half, fine)
    if best2 <= best:
        cx, cy, cand, mism, fp, best, w = cx2, cy2, cand2, mism2, fp2, best2, w2
        lev = evaluate.levels
    xm, ym = float((cx * w).sum()), float((cy * w).sum())
    d = _pixel_to_direction(xm, ym, n)
    ang = np.degrees(np.arccos(np.clip(cand @ d, -1.0, 1.0)))
    unc = float(np.sqrt((w * ang ** 2).sum()))
    i_best = int(np.argmax(w))
    return FootprintFit(direction=d, centroid_direction=c0, pixels=int(region.sum()),
                        footprint_pixels=int(fp[i_best]), mismatch=best,
                        relative_mismatch=best / max(1, int(region.sum()) + int(fp[i_best])),
                        coverage_threshold=float(lev[i_best]) / 36.0 if coverage_threshold else 0.0,
                        uncertainty_deg=unc, pixel_rc=(ym, xm), candidates=cand, candidate_mismatch=mism)


@dataclass
class SunDetection:
    """Which saturated region is the sun, and why."""
    found: bool
    direction: np.ndarray | None
    centroid_direction: np.ndarray | None
    region_label: int | None          # label in ``labels`` (1-based) of the chosen region
    labels: np.ndarray                # (N, N) int, connected components of the mask
    regions: list                     # one dict per region: label, pixels, relative_mismatch, …
    reason: str
    fit: FootprintFit | None = None   # the chosen region's footprint fit

    def region_mask(self) -> np.ndarray:
        if self.region_label is None:
            return np.zeros(self.labels.shape, dtype=bool)
        return self.labels == self.region_label


def detect_sun(never_recorded: np.ndarray, diameter_deg: float, *, max_regions: int = 32,
               accept_small: float = 0.25, accept_large: float = 0.5) -> SunDetection:
    """Find the sun among the saturated regions of a mirror-ball probe's mask (N, N) bool.

    Every 8-connected region (the ``max_regions`` largest) is fitted with
    :func:`disk_footprint_fit`. The sun is the region with the smallest
    relative mismatch (ties: the larger), accepted if that is at most
    ``accept_small`` — or ``accept_large`` when the region is at least as big
    as the disk's footprint (blooming can only enlarge it). If none passes,
    regions of ≥ 5 px are refitted with a fitted coverage threshold (a large
    or dim disk whose edge pixels were recorded) and accepted up to
    ``accept_large``. Small glints
    that no disk of ``diameter_deg`` could make are rejected, and if nothing
    qualifies the result says no sun was found (pass a direction instead).
    """
    mask = np.asarray(never_recorded, dtype=bool)
    if mask.ndim != 2 or mask.shape[0] != mask.shape[1]:
        raise ValueError(f"never-recorded mask must be square (N, N), got {mask.shape}")
    labels, count = saturated_regions(mask)
    if count == 0:
        return SunDetection(False, None, None, None, labels, [], "no saturated region in the probe")
    sizes = ndimage.sum_labels(np.ones_like(labels), labels, index=np.arange(1, count + 1))
    order = np.argsort(-sizes, kind="stable")[:max_regions] + 1
    regions, fits = [], {}
    n = mask.shape[0]
    for lab in order:
        region = labels == lab
        rows, cols = np.nonzero(region)
        rc = mirrorball_direction(*_pixel_uv(rows.mean(), cols.mean(), n))
        biggest = math.pi * (_footprint_radius_px(rc, diameter_deg, n) + 1.5) ** 2
        if rows.size > 4.0 * biggest:
            # far more pixels than any footprint of this disk: a clipped sky or window, not the sun
            regions.append({"label": int(lab), "pixels": int(rows.size), "footprint_pixels": None,
                            "mismatch": None, "relative_mismatch": 1.0,
                            "pixel_rc": [round(float(rows.mean()), 3), round(float(cols.mean()), 3)],
                            "direction": [round(float(x), 6) for x in rc]})
            continue
        fit = disk_footprint_fit(region, diameter_deg, ignore=mask & ~region)
        fits[int(lab)] = fit
        regions.append({"label": int(lab), "pixels": fit.pixels, "footprint_pixels": fit.footprint_pixels,
                        "mismatch": fit.mismatch, "relative_mismatch": round(fit.relative_mismatch, 4),
                        "pixel_rc": [round(fit.pixel_rc[0], 3), round(fit.pixel_rc[1], 3)],
                        "direction": [round(float(x), 6) for x in fit.direction]})
    best = min(regions, key=lambda r: (r["relative_mismatch"], -r["pixels"]))
    if best["label"] not in fits:
        for r in regions:
            r["chosen"] = False
        return SunDetection(False, None, None, None, labels, regions,
                            f"{count} saturated region(s), all far larger than a {diameter_deg}° disk")
    fit = fits[best["label"]]
    limit = accept_large if fit.pixels >= fit.footprint_pixels else accept_small
    if 0 < fit.mismatch and fit.pixels >= 5 and fit.relative_mismatch <= limit:
        # imperfect: perhaps the edge pixels were recorded; a fitted coverage threshold may explain it
        region = labels == best["label"]
        f2 = disk_footprint_fit(region, diameter_deg, ignore=mask & ~region, coverage_threshold=True)
        if f2.mismatch < fit.mismatch:
            fit = fits[best["label"]] = f2
            best.update({"footprint_pixels": f2.footprint_pixels, "mismatch": f2.mismatch,
                         "relative_mismatch": round(f2.relative_mismatch, 4),
                         "coverage_threshold": round(f2.coverage_threshold, 3),
                         "pixel_rc": [round(f2.pixel_rc[0], 3), round(f2.pixel_rc[1], 3)],
                         "direction": [round(float(x), 6) for x in f2.direction]})
    if fit.relative_mismatch > limit:
        # second chance for a disk whose edge pixels were recorded (large or dim sun): only pixels
        # covered by more than a fraction τ saturated. Only regions of ≥ 5 px, so that a glint cannot
        # pass as the core of a small disk.
        alt = {}
        for r in regions:
            if r["label"] in fits and r["pixels"] >= 5:
                region = labels == r["label"]
                alt[r["label"]] = disk_footprint_fit(region, diameter_deg, ignore=mask & ~region,
                                                     coverage_threshold=True)
        if alt:
            lab, f2 = min(alt.items(), key=lambda kv: (kv[1].relative_mismatch, -kv[1].pixels))
            if f2.relative_mismatch <= accept_large:
                fit, fits[lab] = f2, f2
                best = next(r for r in regions if r["label"] == lab)
                best.update({"footprint_pixels": f2.footprint_pixels, "mismatch": f2.mismatch,
                             "relative_mismatch": round(f2.relative_mismatch, 4),
                             "coverage_threshold": round(f2.coverage_threshold, 3),
                             "pixel_rc": [round(f2.pixel_rc[0], 3), round(f2.pixel_rc[1], 3)],
                             "direction": [round(float(x), 6) for x in f2.direction]})
                limit = accept_large
    for r in regions:
        r["chosen"] = r is best and fit.relative_mismatch <= limit
    if fit.relative_mismatch > limit:
        return SunDetection(False, None, None, None, labels, regions,
                            f"{count} saturated region(s), none shaped like a {diameter_deg}° disk "
                            f"(best: {best['pixels']} px, relative mismatch {fit.relative_mismatch:.2f})")
    return SunDetection(True, fit.direction, fit.centroid_direction, best["label"], labels, regions,
                        f"region {best['label']} of {count}: {fit.pixels} px at (row, col) "
                        f"({fit.pixel_rc[0]:.2f}, {fit.pixel_rc[1]:.2f}), a {diameter_deg}° disk "
                        f"footprint fits with {fit.mismatch} mismatched px (±{fit.uncertainty_deg:.3f}°)"
                        + (f", saturating above {100 * fit.coverage_threshold:.0f} % coverage"
                           if fit.coverage_threshold > 0 else ""),
                        fit=fit)


# -------------------------------------------------------------------------------------------------
# solar position

def solar_direction(time, latitude: float, longitude: float, north_yaw_deg: float = 0.0, *,
                    altitude: float = 0.0) -> tuple[np.ndarray, dict]:
    """Sun direction in the probe frame from date, time and place (NREL SPA via pvlib), (3,), info.

    ``time``: ISO 8601 string or datetime; without a time zone it is taken as
    UTC. ``north_yaw_deg``: the direction of geographic north in the probe
    frame, as the angle from −Z (into the mirror-ball picture) towards +X
    about +Y; so north = (sin ψ, 0, −cos ψ), east = (cos ψ, 0, sin ψ), up = +Y.
    Uses the apparent (refraction-corrected) elevation.
    """
    import pandas as pd
    import pvlib

    from iblkit.errors import IblkitError
    for name, v, lim in (("latitude", latitude, 90.0), ("longitude", longitude, 180.0),
                         ("north_yaw_deg", north_yaw_deg, 360.0)):
        if not isinstance(v, (int, float, np.number)) or not np.isfinite(v) or abs(v) > lim:
            raise IblkitError(f"{name} must be a finite number of degrees in [−{lim:g}, {lim:g}], got {v!r}")
    ts = pd.Timestamp(time)
    tz_note = ""
    if ts.tzinfo is None:
        ts = ts.tz_localize("UTC")
        tz_note = " (no time zone given: UTC assumed)"
    pos = pvlib.solarposition.get_solarposition(pd.DatetimeIndex([ts]), latitude, longitude,
                                                altitude=altitude, method="nrel_numpy")
    el = math.radians(float(pos["apparent_elevation"].iloc[0]))
    az = math.radians(float(pos["azimuth"].iloc[0]))
    psi = math.radians(north_yaw_deg)
    north = np.array([math.sin(psi), 0.0, -math.cos(psi)])
    east = np.array([math.cos(psi), 0.0, math.sin(psi)])
    d = math.cos(el) * (math.cos(az) * north + math.sin(az) * east) + math.sin(el) * np.array([0.0, 1.0, 0.0])
    info = {"time": ts.isoformat() + tz_note, "latitude": float(latitude), "longitude": float(longitude),
            "north_yaw_deg": float(north_yaw_deg), "elevation_deg": math.degrees(el),
            "azimuth_deg": math.degrees(az), "algorithm": "NREL SPA (pvlib)"}
    return d / np.linalg.norm(d), info


def angle_between_deg(a, b) -> float:
    """Angle between two directions (degrees)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    # atan2 form: accurate for tiny angles, where arccos loses half the digits
    return float(np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b)), np.dot(a, b))))


def disk_footprint_mask(direction, diameter_deg: float, n: int) -> np.ndarray:
    """All pixels of an n×n mirror ball that a disk sun at ``direction`` touches, (n, n) bool."""
    s = np.asarray(direction, dtype=np.float64)
    s = s / np.linalg.norm(s)
    u, v = mirrorball_uv(s)
    x0, y0 = mirrorball_uv_to_pixel(u, v, n)
    rad = _footprint_radius_px(s, diameter_deg, n) + 2.0
    r_lo, r_hi = max(int(math.floor(y0 - rad)), 0), min(int(math.ceil(y0 + rad)), n - 1)
    c_lo, c_hi = max(int(math.floor(x0 - rad)), 0), min(int(math.ceil(x0 + rad)), n - 1)
    rr, cc = np.mgrid[r_lo:r_hi + 1, c_lo:c_hi + 1]
    rr, cc = rr.ravel(), cc.ravel()
    out = np.zeros((n, n), dtype=bool)
    out[rr, cc] = disk_footprint(s, diameter_deg, n, rr, cc)
    return out
