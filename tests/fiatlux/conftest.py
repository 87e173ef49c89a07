"""Fixtures made in code: a box room, written the way exporters do (each triangle its own vertices),
and mirror-ball probes of it rendered analytically (ray–box exit point, the brief's eq. 6.1–6.3)."""
from __future__ import annotations

import numpy as np
import pytest

BOX_MIN = np.array([-2.0, 0.0, -1.5])
BOX_MAX = np.array([2.0, 2.5, 1.5])


def box_triangles(lo=BOX_MIN, hi=BOX_MAX, inward=True):
    """12 triangles of an axis-aligned box, (12, 3, 3), counter-clockwise seen from inside if *inward*."""
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    c = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                  [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]])
    # quads counter-clockwise seen from outside
    quads = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 4, 7, 3), (1, 2, 6, 5), (0, 1, 5, 4), (3, 7, 6, 2)]
    tris = []
    for a, b, cc, d in quads:
        tris += [(a, b, cc), (a, cc, d)]
    T = c[np.array(tris)]
    return T[:, ::-1] if inward else T


def write_obj(path, tris):
    """One vertex per triangle corner (no sharing), like the dev shoot's room.obj."""
    lines = []
    for t in tris:
        lines += [f"v {x:.7f} {y:.7f} {z:.7f}" for x, y, z in t]
    lines += [f"f {3 * i + 1} {3 * i + 2} {3 * i + 3}" for i in range(len(tris))]
    path.write_text("\n".join(lines) + "\n")
    return path


def box_exit(o, d, lo=BOX_MIN, hi=BOX_MAX):
    """Where rays o + t d (o inside the box) leave it: (N, 3)."""
    with np.errstate(divide="ignore"):
        t1 = (hi - o) / d
        t0 = (lo - o) / d
    t = np.where(d > 0, t1, np.where(d < 0, t0, np.inf)).min(axis=1)
    return o + t[:, None] * d


def checker(X, size=1.0):
    """A radiance pattern on the walls: a colour checker of *size* metres plus a smooth ramp, (N, 3)."""
    k = np.floor(X / size).astype(int).sum(axis=1) % 2
    base = np.stack([0.4 + 0.1 * X[:, 0], 0.5 + 0.1 * X[:, 1], 0.6 + 0.05 * X[:, 2]], axis=1)
    return base * np.where(k == 1, 2.0, 1.0)[:, None]


def mirrorball_probe(centre, n=256, fn=checker, ss=3):
    """An n×n mirror-ball image of the box seen from *centre* (ball radius 0), ss² samples per pixel."""
    img = np.zeros((n, n, 3))
    cnt = np.zeros((n, n, 1))
    for a in range(ss):
        for b in range(ss):
            c = (np.arange(n) + (a + 0.5) / ss) * (2.0 / n) - 1.0
            r_ = 1.0 - (np.arange(n) + (b + 0.5) / ss) * (2.0 / n)
            u, v = np.meshgrid(c, r_)
            r2 = u * u + v * v
            ok = r2 < 1
            s = np.sqrt(np.clip(1 - r2, 0, 1))
            D = np.stack([2 * u * s, 2 * v * s, 1 - 2 * r2], axis=-1)[ok]
            X = box_exit(np.broadcast_to(centre, D.shape), D)
            img[ok] += fn(X)
            cnt[ok] += 1
    return img / np.maximum(cnt, 1)


@pytest.fixture
def box_room(tmp_path):
    """(proxy path, probes environment dict) for a box room with two analytic probes."""
    from iblkit.io import write_image
    obj = write_obj(tmp_path / "room.obj", box_triangles())
    probes = []
    for k, c in enumerate([np.array([-0.8, 1.0, 0.3]), np.array([0.9, 1.2, -0.4])]):
        f = write_image(tmp_path / f"probe_{k}.exr", mirrorball_probe(c).astype(np.float32))
        probes.append({"file": str(f), "mapping": "mirrorball", "position": c.tolist()})
    return tmp_path, obj, probes
