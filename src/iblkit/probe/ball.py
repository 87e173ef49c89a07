"""Finding the mirror ball in an uncropped photograph, cropping it, filling what it hides.

* :func:`find_ball` — Hough circle transform (Yuen et al. 1990, OpenCV's
  ``HOUGH_GRADIENT``) on a log-tone-mapped luminance image for a first guess,
  then a sub-pixel refinement: along rays from the centre, the silhouette is
  the strongest radial step of (highlight-clipped) linear luminance
  (parabolic peak of the gradient);
  an algebraic least-squares circle fit (Kåsa 1976) to those edge points,
  repeated with outlier rejection (3 × MAD).
* :func:`crop_ball` — resample the disk to an N × N image whose inscribed
  circle is the silhouette (docs/conventions.md §2.1), and fill the hidden
  region around −Z (docs/conventions.md §5).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from iblkit.errors import IblkitError


class Circle(NamedTuple):
    """A circle in pixel coordinates: centre (x = column, y = row; pixel centres at integers), radius in pixels."""
    x: float
    y: float
    radius: float


def _luminance(img):
    img = np.asarray(img, dtype=np.float64)
    if img.ndim == 2:
        return img
    if img.shape[2] >= 3:
        return img[..., :3] @ np.array([0.2126, 0.7152, 0.0722])
    return img[..., 0]


def _log_image(lum):
    pos = lum[lum > 0]
    ref = np.median(pos) if pos.size else 1.0
    return np.log1p(np.maximum(lum, 0.0) / max(ref, 1e-30))


def _bilinear(img, x, y):
    """Bilinear lookup of a (H, W[, C]) array at continuous (x, y), clamped to the border."""
    h, w = img.shape[:2]
    x = np.clip(x, 0.0, w - 1.0)
    y = np.clip(y, 0.0, h - 1.0)
    x0 = np.minimum(np.floor(x).astype(np.int64), w - 2) if w > 1 else np.zeros(x.shape, np.int64)
    y0 = np.minimum(np.floor(y).astype(np.int64), h - 2) if h > 1 else np.zeros(y.shape, np.int64)
    fx, fy = x - x0, y - y0
    if img.ndim == 3:
        fx, fy = fx[..., None], fy[..., None]
    x1, y1 = np.minimum(x0 + 1, w - 1), np.minimum(y0 + 1, h - 1)
    return ((1 - fx) * (1 - fy) * img[y0, x0] + fx * (1 - fy) * img[y0, x1]
            + (1 - fx) * fy * img[y1, x0] + fx * fy * img[y1, x1])


def fit_circle(x, y) -> Circle:
    """Algebraic least-squares circle through points (Kåsa 1976): x² + y² + D x + E y + F = 0."""
    x = np.asarray(x, np.float64)
    y = np.asarray(y, np.float64)
    a = np.stack([x, y, np.ones_like(x)], axis=1)
    b = -(x * x + y * y)
    (d, e, f), *_ = np.linalg.lstsq(a, b, rcond=None)
    cx, cy = -d / 2.0, -e / 2.0
    return Circle(float(cx), float(cy), float(np.sqrt(max(cx * cx + cy * cy - f, 0.0))))


def refine_circle(image, guess: Circle, *, rays: int = 720, search: float = 0.15, iterations: int = 3) -> Circle:
    """Sub-pixel refinement of a circle guess: the strongest radial luminance step along each ray."""
    lum = np.maximum(_luminance(image), 0.0)
    c = guess
    for _ in range(iterations):
        ang = (np.arange(rays) + 0.5) * (2 * np.pi / rays)
        half = max(3.0, search * c.radius)
        steps = np.arange(-half, half + 0.25, 0.25)
        rr = c.radius + steps
        xs = c.x + np.cos(ang)[:, None] * rr[None, :]
        ys = c.y + np.sin(ang)[:, None] * rr[None, :]
        prof = _bilinear(lum, xs, ys)
        # linear luminance: the step of an antialiased edge is symmetric about coverage ½, so
        # the gradient peak is unbiased (log-luminance shifts it towards the dark side by
        # ~0.1 px); clipping at a high percentile keeps highlights (the sun) from dominating
        prof = np.minimum(prof, np.percentile(prof, 95))
        grad = np.abs(np.gradient(prof, axis=1))  # bright ball on a dark surround, or the reverse
        k = np.argmax(grad[:, 1:-1], axis=1) + 1
        g0, g1, g2 = (grad[np.arange(rays), k - 1], grad[np.arange(rays), k], grad[np.arange(rays), k + 1])
        den = g0 - 2 * g1 + g2
        sub = np.where(np.abs(den) > 1e-12, 0.5 * (g0 - g2) / np.where(np.abs(den) > 1e-12, den, 1.0), 0.0)
        r_edge = c.radius + steps[k] + np.clip(sub, -1, 1) * 0.25
        ex, ey = c.x + np.cos(ang) * r_edge, c.y + np.sin(ang) * r_edge
        keep = g1 > 0.2 * np.median(g1[g1 > 0]) if np.any(g1 > 0) else np.ones(rays, bool)
        for _ in range(3):
            if keep.sum() < 8:
                break
            fit = fit_circle(ex[keep], ey[keep])
            res = np.hypot(ex - fit.x, ey - fit.y) - fit.radius
            mad = np.median(np.abs(res[keep] - np.median(res[keep]))) + 1e-6
            keep = keep & (np.abs(res) < 3.0 * 1.4826 * mad + 0.25)
        if keep.sum() < 8:
            raise IblkitError("could not find the ball's edge", hint="give --center x,y and --radius r")
        c = fit_circle(ex[keep], ey[keep])
    return c


def find_ball(image, *, min_radius_frac: float = 0.1, refine: bool = True) -> Circle:
    """Locate a mirror ball's silhouette in an uncropped photograph (H, W[, C]) → :class:`Circle`.

    Raises IblkitError when no circle is found.
    """
    import cv2
    img = np.asarray(image)
    if img.ndim not in (2, 3) or min(img.shape[:2]) < 16:
        raise IblkitError(f"cannot look for a ball in an image of shape {img.shape}")
    if not np.all(np.isfinite(img)):
        raise IblkitError("image contains NaN or Inf values", hint="fix the HDR merge first")
    logl = _log_image(_luminance(img))
    h, w = logl.shape
    scale = min(1.0, 1024.0 / max(h, w))
    small = cv2.resize(logl.astype(np.float32), (max(1, int(round(w * scale))), max(1, int(round(h * scale)))),
                       interpolation=cv2.INTER_AREA) if scale < 1 else logl.astype(np.float32)
    hi = np.percentile(small, 99.5)
    g8 = np.clip(small / (hi if hi > 0 else 1.0) * 255.0, 0, 255).astype(np.uint8)
    g8 = cv2.GaussianBlur(g8, (5, 5), 1.5)
    m = min(g8.shape)
    circles = None
    for p2 in (60, 40, 25, 15):
        circles = cv2.HoughCircles(g8, cv2.HOUGH_GRADIENT, dp=1.5, minDist=m, param1=80, param2=p2,
                                   minRadius=int(min_radius_frac * m), maxRadius=int(0.5 * m) + 2)
        if circles is not None and len(circles[0]):
            break
    if circles is None or not len(circles[0]):
        raise IblkitError("no circular ball silhouette found in the photograph",
                          hint="give --center x,y and --radius r (pixels)")
    cx, cy, r = (float(v) for v in circles[0][0])
    # OpenCV's pixel centres are at integers too, so only the scale changes
    guess = Circle((cx + 0.5) / scale - 0.5, (cy + 0.5) / scale - 0.5, r / scale)
    return refine_circle(img, guess) if refine else guess


def crop_ball(image, circle: Circle | None = None, *, size: int | None = None, hidden_deg: float = 20.0,
              supersample: int = 2):
    """Crop the ball to a square mirror-ball image and fill the region it hides.

    image : uncropped photograph (H, W[, C]), linear.
    circle : the silhouette (:class:`Circle` or (x, y, r)); found with :func:`find_ball` when None.
    size : output side N (default round(2r)).
    hidden_deg : half-angle of the cone around −Z (directly behind the ball)
        that is replaced by the smooth fill of docs/conventions.md §5; 0 keeps everything.
    Returns (crop (N, N, C) float32, mask (N, N) bool: True where filled or outside the ball, circle).
    """
    img = np.asarray(image, dtype=np.float64)
    if img.ndim == 2:
        img = img[:, :, None]
    if not np.all(np.isfinite(img)):
        raise IblkitError("image contains NaN or Inf values", hint="fix the HDR merge first")
    c = find_ball(img) if circle is None else Circle(*(float(v) for v in circle))
    if not (c.radius > 1):
        raise IblkitError(f"ball radius must be > 1 pixel, got {c.radius}")
    h, w = img.shape[:2]
    if c.x - c.radius < -1 or c.y - c.radius < -1 or c.x + c.radius > w or c.y + c.radius > h:
        raise IblkitError(f"the ball (centre {c.x:.1f},{c.y:.1f}, radius {c.radius:.1f}) is not inside "
                          f"the {w}×{h} photograph", hint="check --center/--radius (pixels, x = column)")
    if not (0 <= hidden_deg < 90):
        raise IblkitError(f"hidden_deg must be in [0, 90), got {hidden_deg}")
    n = int(size) if size else max(2, int(round(2 * c.radius)))
    k = max(1, int(supersample))
    off = (np.arange(k) + 0.5) / k - 0.5
    idx = np.arange(n, dtype=np.float64)
    jj = idx[None, :, None, None] + off[None, None, None, :]
    ii = idx[:, None, None, None] + off[None, None, :, None]
    u = 2 * (jj + 0.5) / n - 1
    v = 1 - 2 * (ii + 0.5) / n
    u, v = np.broadcast_arrays(u, v)
    inside = (u * u + v * v) < 1.0
    vals = _bilinear(img, c.x + u * c.radius, c.y - v * c.radius)
    wsum = inside.sum(axis=(2, 3))
    crop = np.einsum("ijab,ijabc->ijc", inside.astype(np.float64), vals) / np.maximum(wsum, 1)[..., None]
    from iblkit.probe.mapping import directions
    d, valid = directions("mirrorball", n, n)
    crop[~valid] = 0.0
    mask = ~valid
    if hidden_deg > 0:
        crop, hidden = fill_hidden(crop, hidden_deg)
        mask |= hidden
    return crop.astype(np.float32), mask, c


def fill_hidden(ball, hidden_deg: float = 20.0):
    """Replace the directions within *hidden_deg* of −Z of a mirror-ball image by a smooth fill.

    The ring at angle β₀ = hidden_deg from −Z is sampled (720 azimuths ψ); a
    hidden direction at (β, ψ) gets (β/β₀)·ring(ψ) + (1 − β/β₀)·mean(ring):
    continuous with the recorded data at the ring, the ring's mean at −Z.
    Returns (filled image, hidden mask (N, N) bool).
    """
    from iblkit.probe.mapping import directions, sample
    ball = np.asarray(ball, dtype=np.float64)
    if ball.ndim == 2:
        ball = ball[:, :, None]
    n = ball.shape[0]
    b0 = np.radians(hidden_deg)
    d, valid = directions("mirrorball", n, n)
    beta = np.arccos(np.clip(-d[..., 2], -1, 1))
    hidden = valid & (beta < b0)
    out = ball.copy()
    if not hidden.any():
        return out, hidden
    m = 720
    psi = (np.arange(m) + 0.5) * (2 * np.pi / m)
    ring_d = np.stack([np.sin(b0) * np.cos(psi), np.sin(b0) * np.sin(psi), -np.cos(b0) * np.ones(m)], axis=-1)
    ring = sample(ball, "mirrorball", ring_d)
    mean = ring.mean(axis=0)
    hp = np.mod(np.arctan2(d[hidden][:, 1], d[hidden][:, 0]), 2 * np.pi)
    t = (beta[hidden] / b0)[:, None]
    ring_at = np.stack([np.interp(hp, psi, ring[:, ch], period=2 * np.pi) for ch in range(ball.shape[2])], axis=-1)
    out[hidden] = t * ring_at + (1 - t) * mean
    return out, hidden
