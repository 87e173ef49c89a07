"""Pictures for the report: HDR pixels packed for client-side tone mapping, PNG data URIs, overlays.

An HDR image travels to the browser as 16-bit codes of log2 radiance per
channel (code 0 = zero or negative; codes 1…65535 span [lo, hi] stops
linearly), base64 in a ``data-`` attribute. Over the 60 stops a report keeps
at most, one code step is 0.0009 stops (0.06 %), far below what a display
shows, and the page tone-maps it with any exposure (sRGB, IEC 61966-2-1) or
as false-colour log10 luminance without a server.
"""
from __future__ import annotations

import base64
import html

import numpy as np

#: Rec. 709 luminance weights (linear RGB), as in :mod:`iblkit.io.preview`.
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])
#: Widest span of stops an HDR image keeps in the report (darker pixels clip to the bottom code).
MAX_STOPS = 60.0
#: Longest side of a picture in the report, in pixels (larger images are area-averaged down).
MAX_SIDE = 512


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Rec. 709 luminance (H, W) of linear RGB (H, W, 3)."""
    return np.asarray(rgb, dtype=np.float64)[..., :3] @ LUMINANCE


def as_rgb(img: np.ndarray) -> np.ndarray:
    """(H, W[, C]) → finite float32 (H, W, 3): gray replicated, alpha dropped, NaN/Inf → 0."""
    a = np.asarray(img, dtype=np.float32)
    if a.ndim == 2:
        a = a[:, :, None]
    if a.shape[2] == 1:
        a = np.repeat(a, 3, axis=2)
    return np.nan_to_num(a[:, :, :3], nan=0.0, posinf=0.0, neginf=0.0)


def fit_size(img: np.ndarray, max_side: int = MAX_SIDE) -> np.ndarray:
    """Area-average *img* down so that its longest side is at most *max_side* (power-preserving mean)."""
    import cv2
    h, w = img.shape[:2]
    s = max(h, w)
    if s <= max_side:
        return img
    f = max_side / s
    size = (max(1, round(w * f)), max(1, round(h * f)))
    out = cv2.resize(np.ascontiguousarray(img, dtype=np.float32), size, interpolation=cv2.INTER_AREA)
    return out.reshape(size[1], size[0], *img.shape[2:])


def pack_hdr(rgb: np.ndarray) -> dict:
    """Pack linear RGB (H, W, 3) into log2 codes; returns the ``data-`` attributes of an HDR figure.

    Keys: width, height, lo, span (stops), pixels (base64 little-endian uint16,
    row-major, RGB interleaved), ev (automatic exposure: log-average luminance
    to 0.18, Reinhard's key), lmin/lmax (log10 luminance range of the
    false-colour view: 0.1 and 99.9 percentiles of positive pixels).
    """
    from iblkit.io.preview import auto_exposure
    a = as_rgb(rgb)
    pos = a[a > 0]
    if pos.size == 0:
        lo, hi = 0.0, 1.0
    else:
        hi = float(np.log2(pos.max()))
        lo = max(float(np.log2(pos.min())), hi - MAX_STOPS)
        if hi - lo < 1e-6:
            lo = hi - 1.0
    span = hi - lo
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (np.log2(np.where(a > 0, a, 1.0)) - lo) / span
    codes = np.where(a > 0, 1 + np.rint(np.clip(t, 0.0, 1.0) * 65534), 0).astype("<u2")
    lum = luminance(a)
    lp = lum[lum > 0]
    if lp.size:
        lmin, lmax = (float(np.log10(v)) for v in np.percentile(lp, [0.1, 99.9]))
    else:
        lmin, lmax = -1.0, 0.0
    if lmax - lmin < 1e-3:
        lmin, lmax = lmin - 0.5, lmax + 0.5
    return {"width": a.shape[1], "height": a.shape[0], "lo": f"{lo:.9g}", "span": f"{span:.9g}",
            "pixels": base64.b64encode(codes.tobytes()).decode("ascii"), "ev": f"{auto_exposure(a):.3f}",
            "lmin": f"{lmin:.4f}", "lmax": f"{lmax:.4f}"}


def unpack_hdr(attrs: dict) -> np.ndarray:
    """Inverse of :func:`pack_hdr` (as the page's script decodes it): (H, W, 3) float64."""
    q = np.frombuffer(base64.b64decode(attrs["pixels"]), dtype="<u2").astype(np.float64)
    lo, span = float(attrs["lo"]), float(attrs["span"])
    v = np.where(q > 0, np.exp2(lo + (q - 1) / 65534 * span), 0.0)
    return v.reshape(int(attrs["height"]), int(attrs["width"]), 3)


def png_bytes(srgb: np.ndarray) -> bytes:
    """Display values in [0, 1] (H, W[, 3|4]) → PNG bytes (8-bit)."""
    import cv2
    a = np.clip(np.asarray(srgb, dtype=np.float32), 0.0, 1.0)
    if a.ndim == 2:
        a = a[:, :, None]
    a8 = np.rint(a * 255).astype(np.uint8)
    if a8.shape[2] == 1:
        bgr = a8[:, :, 0]
    elif a8.shape[2] == 4:
        bgr = a8[:, :, [2, 1, 0, 3]]
    else:
        bgr = a8[:, :, [2, 1, 0]]
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(bgr))
    if not ok:  # pragma: no cover - cv2 encodes any uint8 array
        raise RuntimeError("PNG encoding failed")
    return buf.tobytes()


def data_uri(data: bytes, mime: str = "image/png") -> str:
    return f"data:{mime};base64," + base64.b64encode(data).decode("ascii")


def preview_uri(rgb: np.ndarray, exposure: float | None = None) -> str:
    """Tone-mapped (sRGB, 2**exposure) PNG data URI of linear RGB."""
    from iblkit.io import tonemap_srgb
    return data_uri(png_bytes(tonemap_srgb(as_rgb(rgb), exposure)))


def file_uri(path) -> str:
    """A PNG/JPEG file on disk as a data URI (its bytes unchanged)."""
    from pathlib import Path
    p = Path(path)
    mime = "image/jpeg" if p.suffix.lower() in (".jpg", ".jpeg") else "image/png"
    return data_uri(p.read_bytes(), mime)


def overlay_mask(display: np.ndarray, mask: np.ndarray, colour=(1.0, 0.0, 1.0), alpha: float = 0.75) -> np.ndarray:
    """Blend *colour* over display values (H, W, 3) where *mask* (H, W) is set."""
    out = np.array(display, dtype=np.float32, copy=True)
    m = np.asarray(mask, dtype=bool)
    out[m] = (1 - alpha) * out[m] + alpha * np.asarray(colour, dtype=np.float32)
    return out


def false_colour_lut(name: str = "viridis", n: int = 256) -> list[int]:
    """A colour map as a flat list of n×3 bytes (matplotlib's *name*), for the page's false-colour view."""
    from matplotlib import colormaps
    rgb = colormaps[name](np.linspace(0.0, 1.0, n))[:, :3]
    return [int(v) for v in np.rint(rgb * 255).astype(int).ravel()]


def esc(text) -> str:
    return html.escape(str(text), quote=True)
