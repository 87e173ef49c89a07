"""Diffuse irradiance of a map and of its lights: the accuracy measure of a light set.

For a surface normal n the irradiance of the full lat-long map is the exact
sum over its pixels (constant radiance over each pixel's exact solid angle,
evaluated at its centre direction),

    E_map(n) = Σ_p L_p Δω_p max(0, n·d_p),

and that of N distant lights (each a point of power P_i = ∫_{R_i} L dΩ)

    E_lights(n) = Σ_i P_i max(0, n·d_i).

The error of a light set is the relative RMS over normals spread evenly on
the sphere (a Fibonacci lattice) and over the RGB channels:

    ε = sqrt(Σ_n Σ_c (E_lights − E_map)²) / sqrt(Σ_n Σ_c E_map²).
"""
from __future__ import annotations

import numpy as np

from iblkit.lights._common import Lights, latlong_geometry


def fibonacci_sphere(n: int) -> np.ndarray:
    """*n* unit vectors (n, 3) spread evenly over the sphere (Fibonacci lattice, equal areas)."""
    i = np.arange(n) + 0.5
    y = 1.0 - 2.0 * i / n
    r = np.sqrt(np.maximum(0.0, 1.0 - y * y))
    phi = np.pi * (3.0 - np.sqrt(5.0)) * i
    return np.stack([r * np.cos(phi), y, r * np.sin(phi)], axis=1)


def map_irradiance(radiance, normals, *, chunk: int = 64) -> np.ndarray:
    """E_map(n) (M, 3) of a lat-long map (H, W, 3) for unit normals (M, 3).

    Vectorised in blocks of *chunk* normals (float32 cosines, float64 sums).
    """
    a = np.asarray(radiance, dtype=np.float64)[:, :, :3]
    h, w = a.shape[:2]
    d, om = latlong_geometry(h, w)
    p = (a * om[:, :, None]).reshape(-1, 3)
    keep = np.any(p > 0, axis=1)
    p32 = p[keep].astype(np.float32)
    dt = np.ascontiguousarray(d.reshape(-1, 3)[keep].T, dtype=np.float32)
    normals = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    out = np.empty((normals.shape[0], 3))
    for i in range(0, normals.shape[0], chunk):
        c = normals[i:i + chunk].astype(np.float32) @ dt
        np.maximum(c, 0.0, out=c)
        out[i:i + chunk] = c @ p32
    return out


def lights_irradiance(lights: Lights, normals) -> np.ndarray:
    """E_lights(n) (M, 3) of distant point lights of power P_i (lights.power) for normals (M, 3)."""
    normals = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    cos = np.maximum(normals @ lights.directions.T, 0.0)
    return cos @ lights.power


def irradiance_error(reference: np.ndarray, estimate: np.ndarray) -> float:
    """Relative RMS error ε of irradiance *estimate* vs *reference*, both (M, 3)."""
    ref = np.asarray(reference, dtype=np.float64)
    est = np.asarray(estimate, dtype=np.float64)
    return float(np.sqrt(np.sum((est - ref) ** 2) / np.sum(ref ** 2)))
