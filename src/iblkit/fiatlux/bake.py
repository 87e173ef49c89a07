"""Probes projected onto the proxy and baked into a per-triangle atlas (chapter §6.2.3).

Atlas: triangle k of the proxy gets an n_k × n_k grid over its barycentric
coordinates (b1, b2), n_k = ⌈longest edge / texel size⌉; cell (i, j) covers
b1 ∈ [i, i+1)/n_k, b2 ∈ [j, j+1)/n_k. Cells with i + j < n_k − 1 lie wholly
inside the triangle (world area 2A/n_k²), cells with i + j = n_k − 1 are cut
by the hypotenuse (their lower half, A/n_k²); only these are stored.

Projection: a texel centre X is seen by probe k if the ray from the probe's
reflection point S_k to X meets the proxy first at X. For a mirror ball of
radius ρ at c, S = c + ρ R n with n the bisector of the viewing direction
(+Z of the probe frame) and the reflected direction D = (X − S)/|X − S|;
three fixed-point steps converge to ≪ 1 mm. The radiance is the probe image
at D (bilinear), times the probe's ``scale``, divided by its mirror
reflectivity.

Blending (``"weighted"``, the default): w_k = (cos θ_k / d_k² · (1 − r_k²))⁴,
the inverse of the wall area one probe pixel covers (mirror-ball pixels all
subtend 16/N² sr, so footprint ∝ d²/cos θ) times a fall-off toward the ball's
rim, where the reflection grazes the ball and the image is stretched, raised
to the 4th power so the sharpest view dominates (with the plain ratio,
oblique views blur a checker on the walls: 13 % of texels off by > 5 %
against 3.6 % with the 4th power, tests/fiatlux/test_bake.py). The
weights change continuously wherever visibility does not, so walls seen by
two probes show no seam where the "nearest" choice switches probe (a seam is
where the probes disagree, e.g. at a piece of furniture the proxy lacks).
``"nearest"`` takes the closest probe that sees the texel.

Points no probe sees (behind the balls' blind cones, hidden corners) take the
value of the nearest seen texel (in 3-D) and are reported.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from iblkit.errors import IblkitError
from iblkit.fiatlux.proxy import Proxy

#: default texel size of the atlas, metres
TEXEL_SIZE_M = 0.025
#: a probe pixel farther than this (in u² + v²) from the ball centre is not used (rim: grazing reflection)
RIM_R2 = 0.985
#: median |log ratio| of overlapping probes above which their positions are taken to contradict the images
MAX_DISAGREEMENT = 0.15
#: exponent of the blend weight: sharper than the plain footprint ratio (less blur from oblique views)
WEIGHT_POWER = 4.0


@dataclass
class Atlas:
    """Per-triangle texel grids (see the module docstring). Arrays are per cell (C = Σ n_k(n_k + 1)/2)."""

    res: np.ndarray          # (F,) n_k
    offset: np.ndarray       # (F,) first cell of triangle k
    triangle: np.ndarray     # (C,) triangle of each cell
    valid: np.ndarray        # (C,) cell lies (partly) inside its triangle
    half: np.ndarray         # (C,) cell is cut by the hypotenuse
    centre: np.ndarray       # (C, 3) world centre (centroid of the part inside)
    area: np.ndarray         # (C,) m² (0 for unused cells)
    normal: np.ndarray       # (C, 3) the triangle's inward normal
    row: np.ndarray | None = None    # (C,) i
    col: np.ndarray | None = None    # (C,) j


def proxy_atlas(proxy: Proxy, texel_size: float = TEXEL_SIZE_M) -> Atlas:
    """The atlas of *proxy* at about *texel_size* metres per texel.

    Only cells that touch their triangle are stored, row by row: cell (i, j) of triangle k is
    number offset_k + i n_k − i(i − 1)/2 + j (row i holds n_k − i cells).
    """
    C = proxy.corners
    edges = np.linalg.norm(C[:, [1, 2, 0]] - C, axis=2)
    res = np.maximum(1, np.ceil(edges.max(axis=1) / texel_size)).astype(np.int64)
    cnt = res * (res + 1) // 2
    offset = np.concatenate([[0], np.cumsum(cnt)[:-1]])
    tri = np.repeat(np.arange(len(res)), cnt)
    n = res[tri]
    local = np.arange(cnt.sum()) - offset[tri]
    # invert the row start s(i) = i n − i(i − 1)/2 (then correct the float rounding)
    b = 2.0 * n + 1.0
    i = np.floor((b - np.sqrt(np.maximum(b * b - 8.0 * local, 0.0))) / 2.0).astype(np.int64)
    start = lambda r: r * n - r * (r - 1) // 2          # noqa: E731
    i = np.where(start(i) > local, i - 1, i)
    i = np.where(start(i + 1) <= local, i + 1, i)
    j = local - start(i)
    valid = np.ones(len(tri), bool)
    half = i + j == n - 1
    frac = np.where(half, 1.0 / 3.0, 0.5)
    b1, b2 = (i + frac) / n, (j + frac) / n
    c = C[tri]
    centre = c[:, 0] * (1 - b1 - b2)[:, None] + c[:, 1] * b1[:, None] + c[:, 2] * b2[:, None]
    A = proxy.areas[tri]
    area = np.where(half, A / n ** 2, 2 * A / n ** 2)
    return Atlas(res, offset, tri, valid, half, centre, area, proxy.normals[tri], i.astype(np.int32),
                 j.astype(np.int32))


def cell_of(atlas: Atlas, tri, b1, b2) -> np.ndarray:
    """Cell index of barycentric points (b1, b2) of triangles *tri* (the lookup's gather, in numpy)."""
    n = atlas.res[tri]
    i = np.clip(np.floor(b1 * n), 0, n - 1).astype(np.int64)
    j = np.clip(np.floor(b2 * n), 0, n - 1).astype(np.int64)
    j = np.minimum(j, n - 1 - i)
    return atlas.offset[tri] + i * n - i * (i - 1) // 2 + j


@dataclass
class ProbeView:
    """What one probe says about each texel: radiance (C, 3), weight (C,), seen (C,), pixel (C, 2)."""

    name: str
    radiance: np.ndarray
    weight: np.ndarray
    seen: np.ndarray
    pixel: np.ndarray
    distance: np.ndarray
    origin: np.ndarray | None = None


def load_probe_image(p: dict) -> np.ndarray:
    """The probe image (H, W, 3) float, checked against its mapping."""
    from iblkit.io import read_image
    from iblkit.probe import check_shape, resolve
    img = read_image(p["file"]).astype(np.float64)
    fmt, conv = resolve(p["mapping"], p.get("convention"))
    try:
        check_shape(fmt, img.shape[0], img.shape[1], conv)
    except IblkitError as e:
        raise IblkitError(e.message, path=p["file"], hint=e.hint) from None
    if not np.isfinite(img).all():
        raise IblkitError("the probe image has NaN or infinite pixels", path=p["file"])
    return img


def reflection_points(p: dict, X: np.ndarray, steps: int = 3) -> np.ndarray:
    """Where on the ball the ray toward each point X (N, 3) reflects (see the module docstring)."""
    c = np.asarray(p["position"], np.float64)
    rho = p.get("ball_radius_m")
    if not rho or p["mapping"] != "mirrorball":
        return np.broadcast_to(c, X.shape).copy()
    R = np.asarray(p["rotation"], np.float64)
    S = np.broadcast_to(c, X.shape).copy()
    z = np.array([0.0, 0.0, 1.0])
    for _ in range(steps):
        D = _unit(_rows_times(X - S, R))          # world → probe frame (R maps probe → world)
        S = c + rho * _rows_times(_unit(D + z), R.T)
    return S


def _unit(v):
    return v / np.maximum(np.sqrt(np.einsum("ij,ij->i", v, v)), 1e-12)[:, None]


def _rows_times(v, M):
    """v @ M for (N, 3) rows, written out (small-matrix matmul of tall arrays is slow in numpy)."""
    return v[:, :1] * M[0] + v[:, 1:2] * M[1] + v[:, 2:3] * M[2]


def project_probe(p: dict, image: np.ndarray, atlas: Atlas, scene) -> ProbeView:
    """Project one probe onto the atlas: radiance, weight and visibility of every texel."""
    from iblkit.fiatlux.raycast import intersect
    from iblkit.probe import direction_to_pixel, resolve
    from iblkit.probe.mapping import _lookup
    fmt, conv = resolve(p["mapping"], p.get("convention"))
    X = atlas.centre
    S = reflection_points(p, X)
    v = X - S
    dist = np.sqrt(np.einsum("ij,ij->i", v, v))
    d = v / np.maximum(dist, 1e-12)[:, None]
    t, _, _, _ = intersect(scene, S, d)
    seen = t >= dist * (1 - 1e-3) - 2e-3
    R = np.asarray(p["rotation"], np.float64)
    dl = _rows_times(d, R)
    h, w = image.shape[:2]
    x, y = direction_to_pixel(fmt, dl, h, w, conv)
    g = np.ones(len(X))
    if fmt == "mirrorball":
        u, vv = (x + 0.5) * (2.0 / h) - 1.0, 1.0 - (y + 0.5) * (2.0 / h)
        r2 = u * u + vv * vv
        seen &= r2 < min(RIM_R2, (1 - 1.5 / h) ** 2)
        g = np.clip(1 - r2, 0, 1)
    L = _lookup(image, fmt, conv, dl, "bilinear")
    L = L * np.asarray(p["scale"], np.float64) / np.asarray(p["mirror_reflectivity"], np.float64)
    cos = np.clip(-np.einsum("ij,ij->i", d, atlas.normal), 0.0, 1.0)
    seen &= cos > 1e-3
    wgt = np.where(seen, (cos / np.maximum(dist, 1e-6) ** 2 * g) ** WEIGHT_POWER, 0.0)
    return ProbeView(p["name"], np.where(seen[:, None], L, 0.0), wgt, seen, np.stack([x, y], axis=1), dist, S)


def blend(views: list[ProbeView], method: str = "weighted", exclude: list | None = None):
    """Combine probe views → (radiance (C, 3), seen (C,)); *exclude*[k] (C,) drops probe k's texels."""
    W = np.stack([v.weight * (1.0 if exclude is None or exclude[k] is None else ~exclude[k])
                  for k, v in enumerate(views)])
    if method == "nearest":
        D = np.stack([np.where(w > 0, v.distance, np.inf) for w, v in zip(W, views)])
        best = np.argmin(D, axis=0)
        W = np.where(np.arange(len(views))[:, None] == best[None], W > 0, 0.0)
    tot = W.sum(axis=0)
    L = np.einsum("kc,kcj->cj", W, np.stack([v.radiance for v in views]))
    seen = tot > 0
    return np.where(seen[:, None], L / np.where(seen, tot, 1.0)[:, None], 0.0), seen


def fill_unseen(atlas: Atlas, radiance: np.ndarray, seen: np.ndarray) -> np.ndarray:
    """Unseen valid texels take the nearest seen texel's value (3-D distance)."""
    from scipy.spatial import cKDTree
    todo = atlas.valid & ~seen
    out = radiance.copy()
    if todo.any() and seen.any():
        _, nn = cKDTree(atlas.centre[seen]).query(atlas.centre[todo])
        out[todo] = radiance[seen][nn]
    return out


def agreement(views: list[ProbeView], atlas: Atlas) -> list[dict]:
    """How well each pair of probes agrees where both see the proxy: per channel the median ratio
    (a radiometric scale between them) and the median absolute deviation of the log luminance ratio
    about its median (``median_abs_log_ratio``: ≈ 0 when both see the same radiance there)."""
    out = []
    for a in range(len(views)):
        for b in range(a + 1, len(views)):
            both = views[a].seen & views[b].seen
            both &= (views[a].radiance.sum(1) > 0) & (views[b].radiance.sum(1) > 0)
            if both.sum() < 16:
                continue
            ra, rb = views[a].radiance[both], views[b].radiance[both]
            ratio = np.median(ra / np.maximum(rb, 1e-12), axis=0)
            Ya, Yb = ra @ [0.2126, 0.7152, 0.0722], rb @ [0.2126, 0.7152, 0.0722]
            lr = np.log(np.maximum(Ya, 1e-12) / np.maximum(Yb, 1e-12))
            # a common factor is an exposure or white-balance difference (reported as median_ratio); a
            # spread about it means the probes see different things at the same proxy point
            dis = float(np.median(np.abs(lr - np.median(lr))))
            out.append({"probes": [views[a].name, views[b].name], "texels": int(both.sum()),
                        "area_m2": float(atlas.area[both].sum()), "median_ratio": ratio.tolist(),
                        "median_abs_log_ratio": dis})
    return out


@dataclass
class Bake:
    """The baked proxy: radiance per atlas cell (full, and without the sources), masks and a report."""

    atlas: Atlas
    radiance: np.ndarray            # (C, 3): what the camera sees
    lighting: np.ndarray            # (C, 3): the same without the concentrated sources (they are lights)
    unseen: np.ndarray              # (C,) no probe saw the cell (filled from the nearest seen cell)
    views: list = field(default_factory=list)
    report: dict = field(default_factory=dict)


def lights_scene(lights: list[dict]):
    """A Mitsuba scene of the area lights (polygons and spheres of the scene schema), or None."""
    from iblkit._mitsuba import mitsuba
    mi = mitsuba()
    d = {"type": "scene"}
    for k, a in enumerate(lights):
        if a["shape"] == "sphere":
            d[f"l{k}"] = {"type": "sphere", "center": list(a["center"]), "radius": float(a["radius"])}
        elif a["shape"] == "polygon":
            P = np.asarray(a["polygon"], np.float64)
            F = np.array([[0, i, i + 1] for i in range(1, len(P) - 1)], np.uint32)
            m = mi.Mesh(f"l{k}", len(P), len(F))
            par = mi.traverse(m)
            par["vertex_positions"] = mi.Float(P.astype(np.float32).ravel())
            par["faces"] = mi.UInt32(F.ravel())
            par.update()
            d[f"l{k}"] = m
    return mi.load_dict(d) if len(d) > 1 else None


def light_pixels(p: dict, shape, lights, proxy_sc, grow: int = 2) -> np.ndarray:
    """(H, W) pixels of probe *p* whose ray meets one of the *lights* (a Mitsuba scene) before the proxy,
    grown by *grow* pixels: the source as the probe recorded it, with its partly covered edge pixels
    (and the bilinear taps that reach them)."""
    from scipy import ndimage
    from iblkit.fiatlux.raycast import intersect
    from iblkit.fiatlux.sources import ball_points
    from iblkit.probe import pixel_to_direction, resolve
    fmt, conv = resolve(p["mapping"], p.get("convention"))
    h, w = shape
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    d, ok = pixel_to_direction(fmt, xx.ravel(), yy.ravel(), h, w, conv)
    d = d[ok] @ np.asarray(p["rotation"], np.float64).T
    o = ball_points(p, xx.ravel()[ok], yy.ravel()[ok], h)
    tl, _, _, _ = intersect(lights, o, d)
    tp, _, _, _ = intersect(proxy_sc, o, d)
    m = np.zeros(h * w, bool)
    m[np.flatnonzero(ok)] = tl < tp
    m = m.reshape(h, w)
    return ndimage.binary_dilation(m, np.ones((3, 3)), iterations=grow) if grow and m.any() else m


def bake_probes(env: dict, proxy: Proxy, *, texel_size: float = TEXEL_SIZE_M, source_masks=None,
                exclude_lights=None, images=None, source=None) -> Bake:
    """Bake the validated probes environment *env* onto *proxy* (see the module docstring).

    source_masks : optional list (one per probe) of (H, W) bool pixel masks of concentrated sources;
        their texels are left out of ``lighting`` (and filled), not out of ``radiance``.
    exclude_lights : scene-schema area lights (polygons, spheres) standing for sources the probes saw;
        without *source_masks*, each probe's pixels that see one of them (grown by two pixels) are the
        source masks.
    """
    from iblkit.fiatlux.raycast import proxy_scene
    from iblkit.fiatlux.proxy import check_inside
    probes = env["probes"]
    check_inside(proxy, [p["position"] for p in probes], [p["name"] for p in probes], source)
    atlas = proxy_atlas(proxy, texel_size)
    scene = proxy_scene(proxy)
    images = images or [load_probe_image(p) for p in probes]
    views = [project_probe(p, im, atlas, scene) for p, im in zip(probes, images)]
    L, seen = blend(views, env.get("blend", "weighted"))
    radiance = fill_unseen(atlas, L, seen)
    lighting = radiance
    lscene = lights_scene(exclude_lights) if exclude_lights else None
    if lscene is not None and source_masks is None:
        source_masks = [light_pixels(p, im.shape[:2], lscene, scene) for p, im in zip(probes, images)]
    if source_masks is not None:
        excl = []
        for v, m in zip(views, source_masks):
            if m is None:
                excl.append(None)
                continue
            h, w = m.shape
            xi = np.clip(np.rint(v.pixel[:, 0]).astype(np.int64), 0, w - 1)
            yi = np.clip(np.rint(v.pixel[:, 1]).astype(np.int64), 0, h - 1)
            excl.append(v.seen & m[yi, xi])
        Ll, seen_l = blend(views, env.get("blend", "weighted"), excl)
        lighting = fill_unseen(atlas, Ll, seen_l)
    agree = agreement(views, atlas)
    bad = [a for a in agree if a["median_abs_log_ratio"] > MAX_DISAGREEMENT]
    if bad:
        a = bad[0]
        files = {p["name"]: p["file"] for p in probes}
        raise IblkitError(f"probes {a['probes'][0]} ({files[a['probes'][0]]}) and {a['probes'][1]} "
                          f"({files[a['probes'][1]]}) disagree on the proxy (median "
                          f"|log ratio| {a['median_abs_log_ratio']:.2f} over {a['area_m2']:.1f} m²): their positions "
                          "contradict what they see", path=source,
                          hint="check each probe's position and rotation, and the proxy's placement")
    unseen = atlas.valid & ~seen
    report = {"texel_size_m": texel_size, "cells": int(atlas.valid.sum()),
              "triangles": int(len(atlas.res)), "resolution_per_triangle": atlas.res.tolist(),
              "unseen_cells": int(unseen.sum()), "unseen_area_m2": float(atlas.area[unseen].sum()),
              "area_m2": float(atlas.area.sum()), "blend": env.get("blend", "weighted"),
              "seen_by": [{"probe": v.name, "area_m2": float(atlas.area[v.seen].sum())} for v in views],
              "agreement": agree}
    return Bake(atlas, radiance, lighting, unseen, views, report)
