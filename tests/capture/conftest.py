"""Fixtures of the capture tests."""
from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture
def scene():
    """A 64×96 RGB radiance map (DN/s) spanning ~10⁵:1 with a 'sun' block far above everything else."""
    h, w = 64, 96
    y, x = np.mgrid[0:h, 0:w]
    base = 5e2 * np.exp(9.0 * x / w) * (1.0 + 0.3 * np.sin(y / 5.0))  # 5e2 … 5e6: the top clips at 1/60 s
    L = np.stack([base, 0.8 * base, 0.6 * base], axis=2)
    L[10:14, 20:24] = 5e9  # saturates every frame
    return L
