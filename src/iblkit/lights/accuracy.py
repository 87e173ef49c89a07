"""The accuracy table of light extraction, beside colour-hdri's variance minimisation.

For each map and light count N, the diffuse irradiance error ε
(:func:`iblkit.lights.irradiance_error`: relative RMS over evenly spread
normals, against the exact sum over every pixel of the map) of the lights of
each method, and of colour-hdri's
``light_probe_sampling_variance_minimization_Viriyothai2009`` on the same map.

Reading colour-hdri's output (colour-hdri 0.2.x, read from its source):

* it returns 2^⌊√count⌋ lights (count = 16 → 16, 32 → 32, 64 → 256), so the
  table asks it for (log₂ N)² to get N;
* ``uv`` = (column, row) / (W, H) of the integer (floored) luminance centroid
  index of the region in the image, unweighted by solid angle: the light's
  direction is the pixel centre there (the map is an iblkit lat-long);
* ``colour`` = Σ RGB over the region's pixels, without solid angles: a sum of
  radiances. Its power ∫ L dΩ is read as ``colour`` × the solid angle of a
  pixel in the light's row (exact for a region of one row, approximate for tall
  regions — colour-hdri has no solid-angle weighting to do better).
"""
from __future__ import annotations

import math
import time

import numpy as np

from iblkit.lights._common import Lights, check_map, latlong_geometry, map_power
from iblkit.lights.irradiance import fibonacci_sphere, irradiance_error, lights_irradiance, map_irradiance


def colour_hdri_variance_minimization(radiance, count: int) -> Lights:
    """colour-hdri's Viriyothai 2009 lights of a lat-long map, as :class:`Lights` (N = *count*, a power of 2)."""
    import warnings

    from colour_hdri import light_probe_sampling_variance_minimization_Viriyothai2009 as peer
    a = check_map(radiance)
    h, w = a.shape[:2]
    k = int(round(math.log2(count)))
    if 2 ** k != count:
        raise ValueError(f"colour-hdri can only make 2^k lights, not {count}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        specs = peer(a, k * k)
    if len(specs) != count:  # pragma: no cover - a colour-hdri change
        raise RuntimeError(f"colour-hdri returned {len(specs)} lights for {count}")
    from iblkit.probe import latlong_direction
    d, om = latlong_geometry(h, w)
    idx = np.array([s.index for s in specs], dtype=np.int64)          # (row, column), floored
    colour = np.array([s.colour for s in specs], dtype=np.float64)    # Σ radiance over the pixels
    rows = np.clip(idx[:, 0], 0, h - 1)
    dirs = latlong_direction((idx[:, 1] + 0.5) / w, (rows + 0.5) / h)
    power = colour * om[rows, 0][:, None]
    n = len(specs)
    return Lights(directions=dirs, solid_angles=np.full(n, np.nan), power=power, pixels=np.zeros(n, np.int64),
                  labels=np.zeros((h, w), np.int32), label_ids=np.arange(1, n + 1), illum=np.zeros(n, bool),
                  method="colour-hdri")


def accuracy_table(maps: dict, counts=(16, 64, 256), methods=None, *, normals: int = 2048,
                   peer: bool = True) -> list[dict]:
    """Rows {map, N, method, error, power_error, seconds} for every map × count × method (+ colour-hdri).

    maps : {name: lat-long radiance (H, W, 3)}; methods : {name: fn(radiance, N) → Lights}
    (default: :data:`iblkit.lights.METHODS`).
    """
    from iblkit.lights.extract import METHODS
    methods = dict(METHODS if methods is None else methods)
    if peer:
        methods["colour-hdri"] = colour_hdri_variance_minimization
    nrm = fibonacci_sphere(normals)
    rows = []
    for name, radiance in maps.items():
        a = check_map(radiance)
        ref = map_irradiance(a, nrm)
        total = map_power(a)
        for n in counts:
            for mname, fn in methods.items():
                t = time.perf_counter()
                lights = fn(a, n)
                dt = time.perf_counter() - t
                rows.append({"map": name, "N": n, "method": mname, "lights": len(lights),
                             "error": irradiance_error(ref, lights_irradiance(lights, nrm)),
                             "power_error": float(np.max(np.abs(lights.total_power / total - 1))),
                             "seconds": dt})
    return rows


def format_table(rows: list[dict]) -> str:
    """The accuracy table as text: one line per (map, N), ε per method, then colour-hdri ÷ best of ours."""
    methods = list(dict.fromkeys(r["method"] for r in rows))
    ours = [m for m in methods if m != "colour-hdri"]
    head = f"{'map':<8} {'N':>4} " + " ".join(f"{m:>12}" for m in methods)
    if "colour-hdri" in methods:
        head += f" {'peer/ours':>10}"
    lines = ["diffuse irradiance error ε (relative RMS over normals; power error in brackets)", head]
    keys = list(dict.fromkeys((r["map"], r["N"]) for r in rows))
    for mp, n in keys:
        cells = {r["method"]: r for r in rows if r["map"] == mp and r["N"] == n}
        line = f"{mp:<8} {n:>4} " + " ".join(
            f"{cells[m]['error']:>6.4f}[{cells[m]['power_error']:.0e}]" if m in cells else f"{'-':>12}"
            for m in methods)
        if "colour-hdri" in cells:
            best = min(cells[m]["error"] for m in ours if m in cells)
            line += f" {cells['colour-hdri']['error'] / best:>10.1f}"
        lines.append(line)
    return "\n".join(lines)
