"""``iblkit lights --format cube|angular``: the same environment in three formats gives the same lights.

The maps are written here from the formulas of docs/conventions.md (§2.2 angular, §2.4 OpenEXR cube,
§3 iblkit lat-long), point-sampling one smooth analytic environment — a sky brighter towards +Y plus
a bright lobe of width ~6° — whose power ∫L dΩ and first moment ∫L ω dΩ are known in closed form.
A misread format (wrong face order, mirrored axis, wrong centre) moves the lobe, which the first
moment of the lights shows.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from iblkit.cli import main
from iblkit.io import write_image

S = np.array([0.5, 0.45, -0.74]) / np.linalg.norm([0.5, 0.45, -0.74])
SIGMA, PEAK = 0.006, 60.0


def env(d):
    """L(ω) = 0.5 + 0.3 ω_y + PEAK · exp((ω·s − 1)/σ), grey, (…, 3)."""
    L = 0.5 + 0.3 * d[..., 1] + PEAK * np.exp((d @ S - 1) / SIGMA)
    return np.repeat(L[..., None], 3, -1).astype(np.float32)


def analytic_power_and_moment():
    e = math.exp(-2 / SIGMA)
    lobe = 2 * math.pi * SIGMA * (1 - e)                            # ∫ exp((μ − 1)/σ) dΩ
    lobe_mu = 2 * math.pi * (SIGMA * (1 + e) - SIGMA ** 2 * (1 - e))  # ∫ μ exp((μ − 1)/σ) dΩ
    power = 0.5 * 4 * math.pi + PEAK * lobe
    moment = 0.3 * 4 * math.pi / 3 * np.array([0, 1.0, 0]) + PEAK * lobe_mu * S
    return power, moment


def angular_map(n):
    c = (np.arange(n) + 0.5) * 2 / n - 1
    u, v = np.meshgrid(c, -c)
    r = np.hypot(u, v)
    a = math.pi * r
    rr = np.maximum(r, 1e-12)
    d = np.stack([np.sin(a) * u / rr, np.sin(a) * v / rr, np.cos(a)], -1)
    img = env(d)
    img[r > 1] = 0
    return img


CUBE_FACES = [lambda a, b: (1 + 0 * a, -b, a), lambda a, b: (-1 + 0 * a, -b, -a), lambda a, b: (a, 1 + 0 * a, -b),
              lambda a, b: (a, -1 + 0 * a, b), lambda a, b: (-a, -b, 1 + 0 * a), lambda a, b: (a, -b, -1 + 0 * a)]


def cube_map(n):
    lx = np.arange(n)
    a, b = np.meshgrid(2 * lx / (n - 1) - 1, 2 * lx / (n - 1) - 1)   # `openexr`: edge texels on the edges
    faces = []
    for f in CUBE_FACES:
        d = np.stack(f(a, b), -1)
        faces.append(env(d / np.linalg.norm(d, axis=-1, keepdims=True)))
    return np.concatenate(faces, 0)


def latlong_map(h):
    th = np.pi * (np.arange(h) + 0.5) / h
    ph = 2 * np.pi * ((np.arange(2 * h) + 0.5) / (2 * h) - 0.5)
    T, P = np.meshgrid(th, ph, indexing="ij")
    return env(np.stack([np.sin(T) * np.sin(P), np.cos(T), -np.sin(T) * np.cos(P)], -1))


def _lights(tmp_path, capsys, fmt, img):
    write_image(tmp_path / f"{fmt}.exr", img)
    out = tmp_path / f"out-{fmt}"
    assert main(["lights", str(tmp_path / f"{fmt}.exr"), "--format", fmt, "--count", "16", "--out", str(out),
                 "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["lights"] == 16 and summary["probe_mapping"].startswith(fmt)
    doc = json.loads((out / "lights.json").read_text())
    P = np.array([x["irradiance"][1] for x in doc["lights"]])
    D = np.array([x["direction"] for x in doc["lights"]])
    return summary, P, D


def _angle(a, b):
    return math.degrees(math.acos(min(1.0, a @ b / np.linalg.norm(a) / np.linalg.norm(b))))


@pytest.mark.parametrize("fmt, make", [("angular", lambda: angular_map(256)), ("cube", lambda: cube_map(96))])
def test_lights_from_each_format(tmp_path, capsys, fmt, make):
    power, moment = analytic_power_and_moment()
    summary, P, D = _lights(tmp_path, capsys, fmt, make())
    _, P_ll, D_ll = _lights(tmp_path, capsys, "latlong", latlong_map(128))
    m, m_ll = (P[:, None] * D).sum(0), (P_ll[:, None] * D_ll).sum(0)
    print(f"\n{fmt}: power {P.sum():.4f} (analytic {power:.4f}), first moment {np.round(m, 4).tolist()} "
          f"(lat-long's lights {np.round(m_ll, 4).tolist()}, the map's {np.round(moment, 4).tolist()})")
    assert summary["map_power"][1] == pytest.approx(power, rel=0.01)
    assert P.sum() == pytest.approx(power, rel=0.01) and P_ll.sum() == pytest.approx(power, rel=0.01)
    # the lights are where the light is. Sixteen point lights at their regions' centroids overstate the
    # moment's length by a few per cent (|mean of a region's directions| < 1), not its direction.
    assert _angle(m, moment) < 1.5 and _angle(m_ll, moment) < 1.5
    assert np.linalg.norm(m) == pytest.approx(np.linalg.norm(moment), rel=0.05)
    # and the same environment in another format makes the same light set (to resampling)
    assert np.linalg.norm(m - m_ll) < 0.01 * np.linalg.norm(moment)
    brightest = D[np.argmax(P)]
    assert _angle(brightest, S) < 8.0 and _angle(D_ll[np.argmax(P_ll)], S) < 8.0
