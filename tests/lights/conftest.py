"""Fixtures of the light-extraction tests: small synthetic maps and the two real probes."""
from __future__ import annotations

import numpy as np
import pytest

from iblkit.probe import latlong_directions


def sky_map(h: int = 64, w: int = 128) -> np.ndarray:
    """A smooth sky (brighter towards +Y, warm ground) with a small bright sun: a generic test map."""
    d = latlong_directions(h, w)
    up = d[..., 1:2]
    sky = np.where(up > 0, np.array([0.4, 0.55, 0.8]) * (0.3 + up), np.array([0.2, 0.15, 0.1]) * (1.2 + up))
    sun = np.array([0.3, 0.8, -0.52])
    sun /= np.linalg.norm(sun)
    cos = d @ sun
    sky = sky + np.where(cos[..., None] > np.cos(np.radians(4.0)), np.array([200.0, 180.0, 150.0]), 0.0)
    return sky.astype(np.float32)


@pytest.fixture(scope="session")
def sky():
    return sky_map()


def _downsample(a: np.ndarray, f: int) -> np.ndarray:
    """Box-downsample by *f*: for a lat-long this keeps ∫ L dΩ up to the rows' solid-angle weights."""
    h, w = a.shape[:2]
    return a[:h - h % f, :w - w % f].reshape(h // f, f, w // f, f, -1).mean(axis=(1, 3))


@pytest.fixture(scope="session")
def small_real_maps(shared_data):
    """Grace and Stage as 256×128 iblkit lat-long maps: the accuracy table's inputs in the tests.

    Grace (iblkit lat-long, 1024×512) is box-downsampled ×4; Stage (OpenEXR
    ``envmap=latlong``, ImfEnvmap's convention: centre = +Z) is resampled
    into iblkit's convention by :func:`iblkit.probe.resample`.
    """
    from iblkit.io import load_image
    from iblkit.probe import detect_format, resample
    grace = load_image(shared_data / "real" / "grace_latlong.exr").pixels[:, :, :3].astype(np.float64)
    img = load_image(shared_data / "real" / "openexr_StageEnvLatLong.exr")
    m = detect_format(img)
    assert (m.fmt, m.convention) == ("latlong", "openexr")
    stage = resample(img.pixels[:, :, :3], "latlong", "latlong", size=(128, 256), src_convention="openexr",
                     dst_convention="iblkit", supersample=4)
    return {"grace": _downsample(grace, 4), "stage": np.asarray(stage, dtype=np.float64)}
