"""Sources of several probes → matched, placed area lights, and the power balance (chapter §6.2.3).

See :mod:`iblkit.fiatlux.sources` for how a region becomes rays and a power.
"""
from __future__ import annotations

import numpy as np

from iblkit.errors import IblkitError
from iblkit.fiatlux.sources import (FRONT_OFFSET_M, SourceRegion, polygon_solid_angle, region_from_mask,
                                    sphere_solid_angle, threshold_labels, triangulate)

#: two centroid rays are one source if they pass within this (metres) + 3 % of the distance
MATCH_TOLERANCE_M = 0.10
#: a triangulated source this close to the proxy (metres; or 3 × its ray gap) lies on the proxy
ON_PROXY_M = 0.05


def probe_regions(probes, images, regions=None, **threshold) -> list[list[SourceRegion]]:
    """Regions per probe: from ``regions`` (list of (probe index, polygon (K, 2))) or thresholds."""
    from iblkit.lights.sources import polygon_regions
    out = [[] for _ in probes]
    if regions is not None:
        for k, (pi, poly, name) in enumerate(regions):
            if not 0 <= pi < len(probes):
                raise IblkitError(f"region {k}: probe {pi} does not exist (the scene has {len(probes)} probes)",
                                  path=name)
            lab = polygon_regions(images[pi].shape[:2], [poly], name=f"{name} (region {k}, probe {pi})")
            out[pi].append(region_from_mask(probes[pi], pi, images[pi], lab > 0, outline=np.asarray(poly)))
        return out
    for pi, (p, im) in enumerate(zip(probes, images)):
        lab = threshold_labels(im, p, **threshold)
        out[pi] += [region_from_mask(p, pi, im, lab == j) for j in range(1, int(lab.max()) + 1)]
    return out


def match_sources(per_probe: list[list[SourceRegion]], probes) -> list[list[SourceRegion]]:
    """Group regions of different probes that are one source (greedy by the gap of their rays)."""
    flat = [r for rs in per_probe for r in rs]
    cand = []
    for a in range(len(flat)):
        for b in range(a + 1, len(flat)):
            ra, rb = flat[a], flat[b]
            if ra.probe == rb.probe:
                continue
            x, gap = triangulate([ra.origin, rb.origin], [ra.direction, rb.direction])
            ta, tb = (x - ra.origin) @ ra.direction, (x - rb.origin) @ rb.direction
            if ta <= 0 or tb <= 0:
                continue
            if gap < MATCH_TOLERANCE_M + 0.03 * 0.5 * (ta + tb):
                cand.append((gap, a, b))
    group = {i: {i} for i in range(len(flat))}
    for _, a, b in sorted(cand):
        ga, gb = group[a], group[b]
        if ga is gb or ({flat[i].probe for i in ga} & {flat[i].probe for i in gb}):
            continue
        ga |= gb
        for i in gb:
            group[i] = ga
    seen, out = set(), []
    for i in range(len(flat)):
        g = group[i]
        if id(g) in seen:
            continue
        seen.add(id(g))
        out.append([flat[j] for j in sorted(g)])
    return out


def _well_sampled(p: dict, mask: np.ndarray) -> bool:
    """The region's pixels all lie in the mirror ball's well-sampled field (any pixel of other mappings)."""
    from iblkit.fiatlux.coverage import WELL_SAMPLED_R2
    if p.get("mapping") != "mirrorball":
        return True
    n = mask.shape[0]
    yy, xx = np.nonzero(mask)
    u, v = (xx + 0.5) * (2.0 / n) - 1.0, 1.0 - (yy + 0.5) * (2.0 / n)
    return bool((u * u + v * v <= WELL_SAMPLED_R2).all())


def _on_proxy(scene, origins, dirs):
    from iblkit.fiatlux.raycast import intersect
    t, tri, _, _ = intersect(scene, origins, dirs)
    return t, tri


def refine_size(light: dict, probes, images, steps: int = 2, min_probes: int = 1) -> dict:
    """The light's size made to match what the probes that see it measure (a sphere's radius; a
    polygon scaled about its centroid in its plane): the outline (half-peak iso-line) and the
    triangulated size are a pixel's fraction off, and a light too small or too large drops or adds
    its edge pixels' light unequally in each probe. Each step: the mean over the seeing probes of the
    measured solid angle (:func:`iblkit.fiatlux.coverage.recorded_power`) over the modelled one, when
    at least *min_probes* probes see the light (a polygon's outline stands with one view: near a
    ball's rim the image of a sharp edge spreads, and one view measured a window about 2 % large)."""
    from iblkit.fiatlux.coverage import recorded_power
    for _ in range(steps):
        recs = [recorded_power(p, im, light) for p, im in zip(probes, images)]
        ratios = [r["measured_solid_angle"] / r["analytic_solid_angle"] for r in recs
                  if r["sees"] and r.get("measured_solid_angle") and r["analytic_solid_angle"] > 0]
        if len(ratios) < min_probes or not ratios:
            return light
        k = float(np.mean(ratios))
        if abs(k - 1) < 1e-4:
            break
        if light["shape"] == "sphere":
            # Ω ∝ r² for a small sphere: scale the radius by √k
            light = {**light, "radius": float(light["radius"]) * np.sqrt(k)}
        else:
            P = np.asarray(light["polygon"], np.float64)
            o = P.mean(0)
            light = {**light, "polygon": (o + (P - o) * np.sqrt(k)).tolist()}
    return light


def power_balance(light: dict, probes, images) -> tuple[np.ndarray, list[dict], dict]:
    """The light's radiance from the probes that see it, and the power balance of every probe whose
    image it covers (:mod:`iblkit.fiatlux.coverage`).

    Two models of what a source does to what lies behind it: ``opaque`` (a window: it replaces the
    wall) and ``additive`` (a lamp the background shows around and through). The one under which the
    probes that see the source agree better is kept (with one such probe: ``opaque``). The radiance
    is the one that keeps the power balance best over those probes (each probe's P_k / Ω_k, Ω_k exact
    from the ball's centre, and the minimax of their relative errors); the balance is L·Ω_k against P_k. Returns (radiance for the renderer, balance rows, summary): an ``additive``
    light is drawn as an opaque shape, so its radiance for the renderer also carries the mean
    background it hides, Σ_k (P_opaque − P_additive) / Σ_k Ω_k.
    """
    from iblkit.fiatlux.coverage import recorded_power
    recs = [(k, recorded_power(p, im, light)) for k, (p, im) in enumerate(zip(probes, images))]
    recs = [(k, r) for k, r in recs if r["pixels"] > 0]
    if not recs:
        return None, [], {}
    seeing = [(k, r) for k, r in recs if r["sees"]] or recs
    om = np.array([r["analytic_solid_angle"] for _, r in seeing])

    def spread(model):
        # each probe's own radiance P_k / Ω_k; the light's is the one whose largest relative power
        # error over the probes is least (per channel 2 / (1/L_min + 1/L_max)): the probes' errors
        # are systematic (edge pixels, background), not noise that more pixels average away
        P = np.array([r[model] for _, r in seeing])
        Lk = P / om[:, None]
        lo, hi = Lk.min(0), Lk.max(0)
        L = np.where(lo > 0, 2.0 / (1.0 / np.maximum(lo, 1e-30) + 1.0 / np.maximum(hi, 1e-30)), P.sum(0) / om.sum())
        return L, float(np.max(np.abs(L * om[:, None] - P).max(1) / np.maximum(P.max(1), 1e-30)))
    fits = {m: spread(m) for m in ("opaque", "additive")}
    model = min(fits, key=lambda m: fits[m][1]) if len(seeing) >= 2 else "opaque"
    L = fits[model][0]
    render = L
    if model == "additive":
        render = L + sum(r["opaque"] - r["additive"] for _, r in seeing) / om.sum()
    rows = [{"probe": probes[k]["name"], "sees": bool(r["sees"]), "recorded_power": r[model].tolist(),
             "light_power": (L * r["analytic_solid_angle"]).tolist(),
             "relative_error": float(np.abs(L * r["analytic_solid_angle"] - r[model]).max()
                                     / max(float(np.max(r[model])), 1e-30)),
             "covered_solid_angle": r["solid_angle"], "solid_angle": r["analytic_solid_angle"],
             "pixels": r["pixels"]} for k, r in recs]
    return render, rows, {"model": model, "source_radiance": L.tolist(),
                          "seen_by": [probes[k]["name"] for k, _ in seeing if _["sees"]]}


def source_lights(env: dict, per_probe, proxy=None, *, illum: bool = True, images=None):
    """The area lights of the matched sources and a report (triangulation gaps, power balance).

    Returns (lights, report): lights are scene-schema area lights (``shape`` ``polygon`` or
    ``sphere``, world frame) with ``power_balance`` per probe (:func:`power_balance`).
    """
    probes = env["probes"]
    if images is None:
        from iblkit.fiatlux.bake import load_probe_image
        images = [load_probe_image(p) for p in probes]
    scene = None
    if proxy is not None:
        from iblkit.fiatlux.raycast import proxy_scene
        scene = proxy_scene(proxy)
    lights, report = [], []
    work = list(match_sources(per_probe, probes))
    si = -1
    while work:
        grp = work.pop(0)
        si += 1
        P = np.array([r.power for r in grp])
        centres = [np.asarray(probes[r.probe]["position"], float) for r in grp]
        entry = {"name": f"source_{si}", "probes": [probes[r.probe]["name"] for r in grp]}
        X = gap = None
        if len(grp) >= 2:
            X, gap = triangulate([r.origin for r in grp], [r.direction for r in grp])
            entry.update(triangulated=X.tolist(), ray_gap_m=gap)
        shape = "sphere"
        if scene is not None:
            t, tri = _on_proxy(scene, np.array([r.origin for r in grp]), np.array([r.direction for r in grp]))
            if (tri < 0).any():
                raise IblkitError(f"a ray toward {entry['name']} leaves the proxy", path=env.get("proxy"),
                                  hint="the proxy must enclose the probes and the room's sources")
            hits = np.array([r.origin for r in grp]) + t[:, None] * np.array([r.direction for r in grp])
            # on the proxy: the probes' projections land together (within a quarter of the source's
            # extent, d·√Ω: centroids of an obliquely seen window differ a little) or the
            # triangulated point lies on the proxy
            extent = float(np.mean(t * np.sqrt([r.solid_angle for r in grp])))
            spread = max(np.linalg.norm(hits[:, None] - hits[None], axis=2).max(), 0.0)
            if X is None or spread < max(ON_PROXY_M, 0.25 * extent) or \
                    np.linalg.norm(hits - X, axis=1).min() < max(ON_PROXY_M, 3 * gap):
                shape = "polygon"
            entry["projection_spread_m"] = float(spread)
        elif X is None:
            continue                    # one probe, no proxy: no position to give it
        if shape == "polygon":
            # the outline of the probe that sees it largest within its ball's well-sampled field
            well = [r for r in grp if _well_sampled(probes[r.probe], r.mask)] or grp
            best = max(well, key=lambda r: r.solid_angle)
            t, tri = _on_proxy(scene, best.outline_origins, best.outline_dirs)
            ok = tri >= 0
            V = best.outline_origins[ok] + t[ok, None] * best.outline_dirs[ok]
            V += proxy.normals[tri[ok]] * FRONT_OFFSET_M
            if len(V) < 3:
                continue
            om = np.array([polygon_solid_angle(V, c) for c in centres])
            light = {"name": entry["name"], "shape": "polygon", "polygon": V.tolist()}
        else:
            d = np.array([np.linalg.norm(X - c) for c in centres])
            sa = np.array([r.solid_angle for r in grp])
            alpha = np.arccos(np.clip(1 - sa / (2 * np.pi), -1, 1))
            radii = d * np.sin(alpha)
            if radii.max() > 1.5 * radii.min() and len(grp) >= 2:
                # the probes measure different sizes: not one compact source (two windows whose rays
                # happened to cross); each region stays a source of its own probe
                work = [[r] for r in grp] + work
                si -= 1
                continue
            radius = float(np.mean(radii))
            om = np.array([sphere_solid_angle(X, radius, c) for c in centres])
            light = {"name": entry["name"], "shape": "sphere", "center": X.tolist(), "radius": radius}
        light = refine_size(light, probes, images, min_probes=1 if shape == "sphere" else 2)
        L, bal, summary = power_balance(light, probes, images)
        if L is None:
            L, bal, summary = P.sum(0) / om.sum(), [], {}
        light.update(radiance=np.asarray(L).tolist(), illum=illum, transform=None, power_balance=bal)
        entry.update(shape=shape, power_balance=bal, **summary)
        lights.append(light)
        report.append(entry)
    return lights, report
