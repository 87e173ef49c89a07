"""The light lookup's precomputed tables (numpy, built once per field): what :mod:`iblkit.ilf.lookup` reads.

* :func:`fill_from_nearest` — texels without data take their nearest recorded texel's value;
* :func:`texel_blocks` — every 2 × 2 texel neighbourhood of every probe as one 64-byte record (RGB of
  the four texels, then their pixel probabilities), ordered texel-major, so a bilinear tap in one
  probe is one cache line and the same texel of neighbouring probes lies close in memory;
* :func:`alias_tables` — Walker's alias method (Vose 1991) per probe, for O(1) pixel sampling;
* :func:`light_points` — the field's compact lights, triangulated from the probes;
* :func:`device_tables` — all of it as Dr.Jit arrays, cached for the last field seen;
* :func:`distant_map_emitter` — the distant map of ``outside = "environment"``.
"""
from __future__ import annotations

import hashlib

import numpy as np

from iblkit.ilf.field import IncidentLightField

#: floats per texel-block record: RGB × 4 texels, then the 4 texels' pixel probabilities
BLOCK = 16


def fill_from_nearest(tiles: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Tiles (n_j, n_i, T, T, 3) with every texel where *valid* is False set to its nearest valid texel."""
    from scipy import ndimage
    out = np.array(tiles, np.float32, copy=True)
    nj, ni = valid.shape[:2]
    if (valid == valid[:1, :1]).all():            # one field-of-view mask for every probe: index once
        v = valid[0, 0]
        if v.all() or not v.any():
            return out if v.all() else out * 0.0
        _, (yy, xx) = ndimage.distance_transform_edt(~v, return_indices=True)
        return np.ascontiguousarray(out[:, :, yy, xx])
    for j in range(nj):
        for i in range(ni):
            v = valid[j, i]
            if v.all():
                continue
            if not v.any():
                out[j, i] = 0.0
                continue
            _, (yy, xx) = ndimage.distance_transform_edt(~v, return_indices=True)
            out[j, i] = out[j, i][yy, xx]
    return out


def texel_blocks(rad: np.ndarray, pmf: np.ndarray) -> np.ndarray:
    """Texel-block records, (T + 1, T + 1, P, 16) float32.

    rad : (P, T, T, 3) radiance per probe texel (row 0 = top); pmf : (P, T, T) pixel probabilities.
    Record (rb, cb, k) holds the texels (rb − 1 + dr, cb − 1 + dc), (dr, dc) = (0, 0), (0, 1), (1, 0),
    (1, 1), of probe k: their RGB (12 floats; rows and columns past the tile repeat the edge) and
    their probabilities (4 floats; 0 past the tile). Memory: 64 (T + 1)² P bytes.
    """
    P, T = rad.shape[0], rad.shape[1]
    radp = np.pad(rad.astype(np.float32), ((0, 0), (1, 1), (1, 1), (0, 0)), mode="edge")
    pmfp = np.pad(pmf.astype(np.float32), ((0, 0), (1, 1), (1, 1)))
    out = np.empty((T + 1, T + 1, P, BLOCK), np.float32)
    for k, (dr, dc) in enumerate(((0, 0), (0, 1), (1, 0), (1, 1))):
        out[..., 3 * k:3 * k + 3] = radp[:, dr:dr + T + 1, dc:dc + T + 1].transpose(1, 2, 0, 3)
        out[..., 12 + k] = pmfp[:, dr:dr + T + 1, dc:dc + T + 1].transpose(1, 2, 0)
    return out


def alias_tables(pmf: np.ndarray) -> np.ndarray:
    """Walker alias tables (Vose 1991, "A linear algorithm for generating random numbers with a given
    distribution") of each row of *pmf* (P, n): (P, n, 2) float32 = (acceptance q_k, alias index a_k).

    Drawing: k = ⌊u n⌋, keep k if the fraction u n − k < q_k, else a_k: P(k) = pmf_k exactly. Rows
    that sum to 0 get q = 1 (never drawn: their probes carry no light). Vectorised over rows: one pass
    of the two stacks per step, every row at once.
    """
    P, n = pmf.shape
    tot = pmf.sum(axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        scaled = np.where(tot > 0, pmf / np.where(tot > 0, tot, 1.0) * n, 1.0).astype(np.float64)
    q = np.ones((P, n))
    alias = np.tile(np.arange(n), (P, 1))
    is_large = scaled >= 1.0
    order = np.argsort(is_large, axis=1, kind="stable")        # smalls first, then larges
    n_small = (~is_large).sum(axis=1)
    small = np.zeros((P, n), np.int64)
    large = np.zeros((P, n), np.int64)
    rows = np.arange(P)
    cols = np.arange(n)[None, :]
    small[:] = np.where(cols < n_small[:, None], order, 0)
    # larges: order[n_small:] moved to the front of the large stack
    shift = (cols + n_small[:, None]) % n
    large[:] = np.take_along_axis(order, shift, axis=1)
    n_large = n - n_small
    while True:
        act = (n_small > 0) & (n_large > 0)
        if not act.any():
            break
        r = rows[act]
        s = small[r, n_small[r] - 1]
        g = large[r, n_large[r] - 1]
        n_small[r] -= 1
        q[r, s] = scaled[r, s]
        alias[r, s] = g
        scaled[r, g] -= 1.0 - scaled[r, s]
        demote = scaled[r, g] < 1.0
        rd = r[demote]
        n_large[rd] -= 1
        small[rd, n_small[rd]] = g[demote]
        n_small[rd] += 1
    out = np.empty((P, n, 2), np.float32)
    out[..., 0] = np.clip(q, 0.0, 1.0)
    out[..., 1] = alias
    return out


def light_points(field: IncidentLightField, max_lights: int = 3, cone_deg: float = 4.0) -> list[tuple]:
    """Positions of the field's compact lights, triangulated from the probes: [(X (3,), power share)].

    Every probe's local maxima that carry ≥ 2 % of its power are rays (x_k, d, power). Greedily, the
    strongest ray not yet explained seeds a light; the rays whose direction passes within *cone_deg*
    of the current estimate are explained by it, and the estimate is their power-weighted
    least-squares intersection (three rounds). A light must be seen by two probes whose rays are not
    parallel. Broad light (a sky) explains itself by no point and is simply left out: the points only
    pick which probes sampling draws from, never what is rendered.
    """
    T = field.tile
    d, inside = field.world_directions()
    om = field.solid_angles() * inside
    t = field.tiles().mean(axis=-1) * om                          # (n_j, n_i, T, T) power per pixel
    pad = np.pad(t, ((0, 0), (0, 0), (1, 1), (1, 1)))
    peak = np.ones(t.shape, bool)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dy or dx:
                peak &= t >= pad[:, :, 1 + dy:1 + dy + T, 1 + dx:1 + dx + T]
    tot = t.sum(axis=(2, 3), keepdims=True)
    peak &= (t > 0.02 * tot) & (t > 0)
    jj, ii, yy, xx = np.nonzero(peak)
    if jj.size < 2:
        return []
    # a peak's power: its 3 × 3 neighbourhood (a lamp straddles pixels)
    w = sum(pad[jj, ii, 1 + yy + dy, 1 + xx + dx] for dy in (-1, 0, 1) for dx in (-1, 0, 1))
    x = field.positions()[jj, ii]
    dirs = d[yy, xx]
    free = np.ones(len(w), bool)
    cos_tol = np.cos(np.radians(cone_deg))
    out = []
    for _ in range(max_lights):
        if not free.any() or w[free].sum() < 0.05 * w.sum():
            break
        seed = np.flatnonzero(free)[np.argmax(w[free])]
        member = np.zeros(len(w), bool)
        member[seed] = True
        X = None
        for _ in range(3):
            if X is None:
                # start from the seed's direction: every ray within the cone of it, from any probe
                member = free & (dirs @ dirs[seed] > np.cos(np.radians(4 * cone_deg)))
            else:
                v = X[None, :] - x
                r = np.linalg.norm(v, axis=1)
                member = free & (np.einsum("kc,kc->k", v, dirs) > cos_tol * r)
            if member.sum() < 2:
                break
            P = np.eye(3)[None] - dirs[member][:, :, None] * dirs[member][:, None, :]
            wm = w[member] / w[member].sum()
            A = np.einsum("k,kab->ab", wm, P)
            if np.linalg.cond(A) > 1e6:
                break
            X = np.linalg.solve(A, np.einsum("k,kab,kb->a", wm, P, x[member]))
        free[seed] = False
        if X is None or member.sum() < 2 or (X - field.origin) @ field.normal <= 0:
            continue
        free &= ~member
        out.append((X, float(w[member].sum() / w.sum())))
    return out


def unexplained_power(field: IncidentLightField, points, cone_deg: float = 12.0) -> float:
    """Fraction of the field's power (Σ L̄ Ω over every probe) in pixels farther than *cone_deg* from
    every one of *points* as seen from their probe."""
    d, inside = field.world_directions()
    pw = field.tiles().mean(axis=-1) * (field.solid_angles() * inside)[None, None]
    total = float(pw.sum())
    if total <= 0:
        return 0.0
    near = np.zeros(pw.shape, bool)
    pos = field.positions()
    c = np.cos(np.radians(cone_deg))
    for X in points:
        v = X[None, None, :] - pos
        v /= np.linalg.norm(v, axis=-1, keepdims=True)
        near |= np.einsum("jic,yxc->jiyx", v, d) > c
    return float(pw[~near].sum() / total)


_TABLES: dict = {}      # the last field's tables (a render per frame or per pass rebuilds none)


def device_tables(f: IncidentLightField) -> dict:
    """The lookup's device tables and triangulated lights for *f*, cached for the last field seen
    (keyed by a hash of its radiance, mask and geometry, so a changed field is never served stale).

    Memory: the texel records (:func:`texel_blocks`: RGB 48 B and probabilities 16 B per record,
    64 (T + 1)² n_i n_j bytes), the alias tables (8 B per probe pixel), a flag per texel block
    (whether any probe has light there: reads are skipped where none has) and one per probe.
    """
    from iblkit._mitsuba import mitsuba
    mi = mitsuba()
    h = hashlib.blake2b(np.ascontiguousarray(f.mosaic).view(np.uint8), digest_size=16)
    if f.mask is not None:
        h.update(np.ascontiguousarray(f.mask).view(np.uint8))
    h.update(repr((f.origin.tolist(), f.axis_i.tolist(), f.axis_j.tolist(), f.normal.tolist(), f.n_i, f.n_j,
                   f.spacing, f.projection, f.fov_deg, f.optical_axis.tolist(), f.image_right.tolist(),
                   f.image_up.tolist())).encode())
    key = h.hexdigest()
    if key in _TABLES:
        return _TABLES[key]
    n_probes = f.n_i * f.n_j
    out = {}
    T = f.tile
    tiles = np.ascontiguousarray(f.tiles(), dtype=np.float32)          # (n_j, n_i, T, T, 3)
    _, inside = f.local_directions()
    valid = np.broadcast_to(inside, (f.n_j, f.n_i, T, T)).astype(np.float32)
    if f.mask is not None:
        valid = valid * f.mask.reshape(f.n_j, T, f.n_i, T).transpose(0, 2, 1, 3)
    # texels without data (outside the field of view, masked) take their nearest recorded texel's
    # value, so plain bilinear interpolation near the rim uses recorded light only
    rad = fill_from_nearest(tiles, valid > 0).reshape(n_probes, T, T, 3)
    # per-probe pixel probabilities, p ∝ mean(RGB) · Ω
    om = f.solid_angles()
    pw = (tiles.mean(axis=-1).astype(np.float64) * om * valid).reshape(n_probes, T * T)
    tot = pw.sum(axis=1)
    lit = (tot > 0).reshape(f.n_j, f.n_i).astype(np.float32)
    # per grid cell (i0, j0): whether its four corner probes (i0|i1, j0|j1, clamped) have light, one packet
    i1, j1 = np.minimum(np.arange(f.n_i) + 1, f.n_i - 1), np.minimum(np.arange(f.n_j) + 1, f.n_j - 1)
    cells = np.stack([lit, lit[:, i1], lit[j1, :], lit[j1][:, i1]], axis=-1)
    out["has_light"] = mi.Float(np.ascontiguousarray(cells, np.float32).ravel())
    with np.errstate(invalid="ignore", divide="ignore"):
        pmf = np.where(tot[:, None] > 0, pw / tot[:, None], 0.0)
    blocks = texel_blocks(rad, pmf.reshape(n_probes, T, T))
    out["blocks"] = mi.Float(blocks[..., :12].ravel())                  # RGB records, 48 B
    out["block_pmf"] = mi.Float(blocks[..., 12:].ravel())               # probability records, 16 B
    # texel blocks no probe has light in (most of a field lit by small lamps): nothing to read there
    out["occupied"] = mi.Float((blocks.reshape((T + 1) ** 2, -1) != 0).any(axis=1).astype(np.float32))
    out["alias"] = mi.Float(alias_tables(pmf).ravel())
    out["select_weight"] = float((np.einsum("jiyxc,yx->c", tiles, om.astype(np.float32))).mean())
    out["mean_probe_power"] = float(tot.mean())
    out["points"] = pts = light_points(f)
    out["unexplained"] = unexplained_power(f, [X for X, _ in pts])
    _TABLES.clear()
    _TABLES[key] = out
    return out


def distant_map_emitter(env_map: dict):
    """The distant map faded in outside the grid, as a Mitsuba ``envmap`` emitter (its own lookup), and
    its power Σ L̄ Ω over the sphere (for the sampling mixture's share)."""
    from iblkit._mitsuba import mitsuba
    mi = mitsuba()
    from iblkit.render.api import Scene
    from iblkit.render.envmap import to_mitsuba_bitmap
    s = Scene(spec={"environment": env_map})
    img = s.environment_image()
    mapping, conv = s.environment_mapping()
    bmp = to_mitsuba_bitmap(img, mapping, conv, env_map.get("resolution"))
    T = np.eye(4)
    T[:3, :3] = np.asarray(env_map["rotation"], np.float64)
    emitter = mi.load_dict({"type": "envmap", "bitmap": mi.Bitmap(np.ascontiguousarray(bmp)),
                            "scale": env_map["strength"], "to_world": mi.ScalarTransform4f(T.tolist())})
    # Σ L̄ Ω over the sphere of the lat-long bitmap (rows of equal θ steps: Ω ∝ sin θ)
    b = np.asarray(bmp, np.float64)[..., :3].mean(axis=-1)
    H, W = b.shape
    sin_t = np.sin((np.arange(H) + 0.5) / H * np.pi)
    power = float((b * sin_t[:, None]).sum() * (np.pi / H) * (2 * np.pi / W) * env_map["strength"])
    return emitter, power
