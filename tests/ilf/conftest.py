"""Fixtures for the incident-light-field tests: the ilf-dev shoot and small fields made in code."""
from __future__ import annotations

import os

import numpy as np
import pytest

from iblkit.ilf.field import IncidentLightField


@pytest.fixture(scope="session")
def ilf_dev(shared_data):
    d = shared_data / "synthetic" / "ilf-dev"
    if not (d / "ilf.json").is_file():
        if os.environ.get("CI"):
            pytest.fail(f"ilf-dev shoot missing at {d}")
        pytest.skip(f"ilf-dev shoot missing at {d}")
    return d


def make_field(values, tile=16, spacing=0.05, origin=(0.0, 0.0, 0.0), projection="equidistant", **kw):
    """A field whose probe (i, j) is the constant values[j][i] (RGB or scalar) inside the fisheye disk."""
    from iblkit.probe.fisheye import fisheye_directions
    v = np.asarray(values, np.float32)
    if v.ndim == 2:
        v = np.repeat(v[..., None], 3, axis=2)
    nj, ni = v.shape[:2]
    _, inside = fisheye_directions(tile, projection)
    tiles = v[:, :, None, None, :] * inside[None, None, :, :, None]
    mosaic = np.ascontiguousarray(tiles.transpose(0, 2, 1, 3, 4).reshape(nj * tile, ni * tile, 3), np.float32)
    return IncidentLightField(origin=origin, axis_i=(1, 0, 0), axis_j=(0, 0, 1), normal=(0, 1, 0), n_i=ni,
                              n_j=nj, spacing=spacing, mosaic=mosaic, projection=projection, **kw)
