"""HTML pieces of the report: HDR figures, plain pictures, before/after sliders, tables."""
from __future__ import annotations

import itertools
import math

import numpy as np

from iblkit.report.encode import MAX_SIDE, esc, file_uri, fit_size, pack_hdr, preview_uri

_ids = itertools.count(1)


def _fid(prefix: str) -> str:
    return f"{prefix}-{next(_ids)}"


next_id = _fid


def hdr_figure(title: str, rgb: np.ndarray, caption: str = "", *, view: str = "tone",
               ev: float | None = None, overlay_svg: str = "", max_side: int | None = MAX_SIDE,
               fid: str | None = None, cls: str = "") -> str:
    """An HDR image the reader can re-expose (EV slider) or view as false-colour log10 luminance.

    overlay_svg : drawn over the picture (see :func:`svg_overlay`); max_side : None keeps every pixel.
    """
    a = np.asarray(rgb, dtype=np.float32)
    attrs = pack_hdr(a if max_side is None else fit_size(a, max_side))
    if ev is not None:
        attrs["ev"] = f"{ev:.3f}"
    e = float(attrs["ev"])
    data = " ".join(f'data-{k}="{esc(v)}"' for k, v in attrs.items())
    lmin, lmax = float(attrs["lmin"]), float(attrs["lmax"])
    ticks = "".join(f"<span>10<sup>{v:.1f}</sup></span>" for v in np.linspace(lmin, lmax, 5))
    sel = lambda v: " selected" if v == view else ""  # noqa: E731
    return (
        f'<figure class="hdr {esc(cls)}" id="{fid or _fid("hdr")}" {data} data-view="{esc(view)}">'
        f'<div class="title">{esc(title)}</div><div class="stack">'
        f'<canvas class="pic" width="{attrs["width"]}" height="{attrs["height"]}"></canvas>{overlay_svg}</div>'
        f'<div class="controls"><label>exposure <input type="range" class="ev" min="{e - 10:.2f}" '
        f'max="{e + 10:.2f}" step="0.25" value="{e:.2f}"> <output class="evout">{e:+.2f} EV</output></label> '
        f'<select class="view"><option value="tone"{sel("tone")}>tone-mapped (sRGB)</option>'
        f'<option value="false"{sel("false")}>false colour: log10 luminance</option></select></div>'
        f'<div class="scale"><canvas class="bar" width="256" height="10"></canvas>'
        f'<div class="ticks">{ticks}</div></div>'
        f'<figcaption>{caption}</figcaption></figure>')


def picture(title: str, src: str, caption: str = "", overlay_svg: str = "") -> str:
    """A plain picture (*src*: data URI), optionally with an SVG drawn over it."""
    return (f'<figure class="pic"><div class="title">{esc(title)}</div><div class="stack">'
            f'<img src="{src}" alt="{esc(title)}">{overlay_svg}</div><figcaption>{caption}</figcaption></figure>')


def file_picture(title: str, path, caption: str = "") -> str:
    return picture(title, file_uri(path), caption)


def before_after(title: str, before: np.ndarray, after: np.ndarray, caption: str = "",
                 ev: float | None = None) -> str:
    """Two linear images at one exposure; a slider reveals *after* over *before* from the left."""
    from iblkit.io.preview import auto_exposure
    b = fit_size(np.asarray(before, dtype=np.float32))
    a = fit_size(np.asarray(after, dtype=np.float32))
    e = auto_exposure(b) if ev is None else ev
    return (f'<figure class="ba" id="{_fid("ba")}"><div class="title">{esc(title)}</div>'
            f'<div class="ba-stack"><img class="before" src="{preview_uri(b, e)}" alt="before">'
            f'<img class="after" src="{preview_uri(a, e)}" alt="after" style="clip-path: inset(0 50% 0 0)">'
            f'<div class="ba-line" style="left: 50%"></div></div>'
            f'<input type="range" class="ba-slider" min="0" max="100" step="0.5" value="50">'
            f'<figcaption>{caption} Left of the line: after; right: before ({e:+.2f} EV).</figcaption></figure>')


def table(header: list[str], rows: list[list], cls: str = "") -> str:
    h = "".join(f"<th>{esc(c)}</th>" for c in header)
    body = "".join("<tr>" + "".join(f"<td>{esc(fmt(c))}</td>" for c in r) + "</tr>" for r in rows)
    return f'<table class="{cls}"><thead><tr>{h}</tr></thead><tbody>{body}</tbody></table>'


def fmt(v) -> str:
    """A number as a person reads it (4 significant digits, exponent when large or small)."""
    if isinstance(v, bool) or v is None:
        return str(v)
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        x = float(v)
        if not math.isfinite(x):
            return str(x)
        if x != 0 and (abs(x) >= 1e5 or abs(x) < 1e-3):
            return f"{x:.4e}"
        return f"{x:.5g}"
    if isinstance(v, (list, tuple)) and len(v) <= 4 and all(isinstance(t, (int, float)) for t in v):
        return "(" + ", ".join(fmt(t) for t in v) + ")"
    return str(v)


def flatten(doc, prefix: str = "") -> list[tuple[str, object]]:
    """Every leaf of a JSON document as (dotted.key, value); short number lists stay one value."""
    out: list[tuple[str, object]] = []
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += flatten(v, f"{prefix}.{k}" if prefix else str(k))
    elif isinstance(doc, list):
        if len(doc) <= 4 and all(isinstance(t, (int, float)) and not isinstance(t, bool) for t in doc):
            out.append((prefix, doc))
        elif all(isinstance(t, (int, float)) and not isinstance(t, bool) for t in doc):
            a = np.asarray(doc, dtype=np.float64)
            out.append((prefix, f"{a.size} numbers, min {fmt(a.min())}, max {fmt(a.max())}" if a.size else "[]"))
        else:
            for i, v in enumerate(doc):
                out += flatten(v, f"{prefix}[{i}]")
    else:
        out.append((prefix, doc))
    return out


def svg_overlay(width: int, height: int, items: str) -> str:
    """An SVG in the picture's pixel coordinates, stretched over it."""
    return (f'<svg class="overlay" viewBox="0 0 {width} {height}" preserveAspectRatio="none" '
            f'xmlns="http://www.w3.org/2000/svg">{items}</svg>')
