"""Assemble the report page: one self-contained HTML file (pictures, script and style inside)."""
from __future__ import annotations

import datetime
import json
from importlib import resources
from pathlib import Path

from iblkit.report import sections as S
from iblkit.report.encode import esc, false_colour_lut
from iblkit.report.figures import flatten, table

#: Every stage the report has a section for, in page order.
STAGES = ("capture", "sun", "composite", "lights", "ilf", "fiat lux")


def _asset(name: str) -> str:
    return resources.files("iblkit.report").joinpath(name).read_text(encoding="utf-8")


def _warnings(found: S.Found) -> list[tuple[str, str]]:
    """Every ``warnings`` entry of every stage's JSON, with the file it came from."""
    out = []
    for p in found.json_files:
        try:
            doc = json.loads(p.read_text(encoding="utf-8")) if p.stat().st_size < 4_000_000 else None
        except (OSError, ValueError):
            continue
        for key, v in flatten(doc) if isinstance(doc, (dict, list)) else []:
            if key == "warnings" or key.endswith(".warnings") or ".warnings[" in key or key.startswith("warnings["):
                if v not in (None, "", []):
                    out.append((str(p.relative_to(found.root)), str(v)))
    return out


def _numbers(found: S.Found) -> str:
    """Every number a stage measured: one table per JSON file (the shoot's inputs excluded)."""
    blocks = []
    for p in found.json_files:
        rel = p.relative_to(found.root)
        if found.shoot is not None and p.parent == found.shoot and p.name != "truth.json":
            continue
        try:
            doc = json.loads(p.read_text(encoding="utf-8")) if p.stat().st_size < 4_000_000 else None
        except (OSError, ValueError):
            continue
        rows = [[k, v] for k, v in flatten(doc)][:400] if isinstance(doc, (dict, list)) else []
        if rows:
            blocks.append(f'<details><summary>{esc(rel)} ({len(rows)} values)</summary>'
                          f'{table(["key", "value"], rows, "numbers")}</details>')
    return "".join(blocks)


def build_report(root) -> str:
    """The report of the run in folder *root*, as an HTML string (see :func:`write_report`)."""
    found = S.discover(root)
    body = []
    if "capture" in found.stages:
        body.append(S.capture_section(found))
    if found.sun is not None:
        body.append(S.sun_section(found))
    if found.composite is not None:
        body.append(S.composite_section(found))
    for p in found.lights:
        body.append(S.lights_section(p))
    from iblkit.report import positional as P
    for p in found.ilf:
        body.append(P.ilf_section(p, found.root))
    for p in found.fiatlux:
        body.append(P.fiatlux_section(p, found.root))
    done = {p.parent for p in found.fiatlux}
    for p in found.positional_lights:
        if p.parent not in done:     # a lights.json version 2 without the Fiat Lux report beside it
            body.append(P.section(f"lights-{esc(p.parent.name)}", f"Positional lights ({esc(p.parent.name)}/"
                                   f"{esc(p.name)})", [], [P.positional_lights_table(p)]))
    warns = _warnings(found)
    wtxt = ("".join(f"<li><code>{esc(f)}</code>: {esc(w)}</li>" for f, w in warns)
            if warns else "<li>none</li>")
    stages = ", ".join(found.stages) or "none"
    import re
    nav = "".join(f'<a href="#{m.group(1)}">{m.group(1)}</a>'
                  for m in re.finditer(r'<section id="([^"]+)"><h2>', "".join(body)))
    when = datetime.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z")
    from iblkit import __version__
    return (
        '<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f'<title>iblkit report: {esc(found.root.name)}</title><style>{_asset("report.css")}</style></head><body>'
        f'<h1>iblkit report: {esc(found.root.name)}</h1>'
        f'<p>{esc(found.root)} · iblkit {esc(__version__)} · {esc(when)}<br>stages found: {esc(stages)}; not '
        f'in this run: {esc(", ".join(s for s in STAGES if s not in found.stages) or "—")}.</p><nav>{nav}<a href="#numbers">numbers</a></nav>'
        f'<section id="warnings"><h2>Warnings</h2><ul class="warnings">{wtxt}</ul></section>'
        + "".join(body) +
        f'<section id="numbers"><h2>Every number the stages measured</h2>{_numbers(found)}</section>'
        f'<script type="application/json" id="iblkit-lut">{json.dumps(false_colour_lut())}</script>'
        f'<script>{_asset("report.js")}</script></body></html>')


def write_report(root, out=None) -> Path:
    """Write ``report.html`` for the run in *root* (default ``root/report.html``), atomically; returns its path.

    The file is self-contained: every picture is embedded (PNG data URIs, HDR
    images as 16-bit log2 codes tone-mapped by the page's script), so it opens
    from disk in any browser with no server and no network.
    """
    from iblkit.io import atomic_output
    html = build_report(root)
    out = Path(root) / "report.html" if out is None else Path(out)
    with atomic_output(out) as tmp:
        Path(tmp).write_text(html, encoding="utf-8")
    return out


