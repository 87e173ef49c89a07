"""RAW brackets through ``iblkit assemble``: small DNG files written here (tifffile's DNG tags), decoded
by rawpy/LibRaw (src/iblkit/io/raw.py), exposure times from their EXIF.

A grey scene (so demosaicing and the colour matrix keep channels equal) whose radiance spans three
decades, a 12-bit linear sensor (DN = L·t, rounded, clipped at 4095) and a block too bright for every
frame. The assembled radiance must be proportional to L over the recorded range and the block must be
reported as never recorded.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from iblkit.cli import main
from iblkit.io import read_image

WHITE = 4095
TIMES = ((1, 4), (1, 30), (1, 250))


def write_dng(path, cfa, exposure):
    import tifffile
    tags = [
        (271, "s", 0, "iblkit", True), (272, "s", 0, "test", True),
        (33421, "H", 2, (2, 2), True), (33422, "B", 4, (0, 1, 1, 2), True),   # CFA: RGGB
        (50706, "B", 4, (1, 4, 0, 0), True), (50708, "s", 0, "iblkit test camera", True),
        (50721, "2i", 9, (10000, 10000, 0, 10000, 0, 10000, 0, 10000, 10000, 10000, 0, 10000,
                          0, 10000, 0, 10000, 10000, 10000), True),                # ColorMatrix1: identity
        (50778, "H", 1, 21, True), (50728, "2I", 3, (1, 1, 1, 1, 1, 1), True),   # D65, AsShotNeutral 1,1,1
        (50714, "H", 1, 0, True), (50717, "H", 1, WHITE, True),                  # black 0, white 4095
        (33434, "2I", 1, exposure, True), (33437, "2I", 1, (8, 1), True),        # ExposureTime, FNumber
    ]
    tifffile.imwrite(path, cfa.astype(np.uint16), photometric=32803, extratags=tags, metadata=None)
    return path


@pytest.fixture(scope="module")
def bracket(tmp_path_factory):
    d = tmp_path_factory.mktemp("dng")
    h, w = 48, 128
    x = np.arange(w)
    L = np.broadcast_to(100.0 * np.exp(9.2 * x / w), (h, w)).copy()   # DN/s: 100 … 10⁶
    L[20:28, 60:68] = 1e8                                             # clipped in every frame
    paths = []
    for k, (n, dnm) in enumerate(TIMES):
        dn = np.clip(np.rint(L * n / dnm), 0, WHITE)
        paths.append(write_dng(d / f"f{k}.dng", dn, (n, dnm)))
    return d, paths, L


def test_assemble_a_dng_bracket(bracket, capsys):
    d, paths, L = bracket
    out = d / "hdr.exr"
    rc = main(["assemble", *map(str, paths), "--out", str(out), "--mask", str(d / "never.png"), "--json"])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    X = read_image(out).astype(np.float64)
    never = read_image(d / "never.png", channels=None, normalize=True)[..., 0] > 0.5
    # the block and only (about) the block was never recorded (demosaicing spreads clipping by a pixel)
    block = np.zeros(L.shape, bool)
    block[20:28, 60:68] = True
    near = np.zeros(L.shape, bool)
    near[18:30, 58:70] = True
    assert never[block].all() and not never[~near].any()
    # linear over three decades: X / L is one constant, in every channel (times from the files' EXIF)
    from scipy.ndimage import binary_dilation
    rec = ~binary_dilation(never, iterations=2)     # LibRaw's demosaic reaches further than 3×3: see below
    rec[:, :3] = rec[:, -3:] = False                                  # the CFA's border pixels
    rec[:3] = rec[-3:] = False
    rec &= (L * TIMES[0][0] / TIMES[0][1] > 100) & (L * TIMES[-1][0] / TIMES[-1][1] < WHITE)  # ≥ 100 DN, unclipped
    ratio = X[rec] / L[rec][:, None]
    k = np.median(ratio)
    rel = np.abs(ratio / k - 1)
    print(f"\nDNG bracket: X/L median {k:.5g}, median |deviation| {100 * np.median(rel):.3f} %, "
          f"max {100 * rel.max():.2f} %; span {L[rec].max() / L[rec].min():.0f}:1; summary {summary.get('method')}")
    assert L[rec].max() / L[rec].min() > 1000
    assert k == pytest.approx(65535 / WHITE, rel=5e-3)               # 12-bit codes scaled to 16 bits, per second
    assert np.median(rel) < 0.005 and rel.max() < 0.03
    # and the channels agree (grey in, grey out)
    assert np.abs(X[rec] / X[rec].mean(-1, keepdims=True) - 1).max() < 0.02


@pytest.mark.xfail(strict=True, reason="io/raw.py marks the 3×3 CFA neighbourhood of a clipped site as clipped, "
                   "but LibRaw's demosaic reaches further: a pixel two sites from the clipped block comes out "
                   "17 % too bright and is not flagged (the 5×5 neighbourhood would be)")
def test_no_unflagged_pixel_is_contaminated_by_clipping(bracket, capsys):
    from scipy.ndimage import binary_dilation
    d, paths, L = bracket
    out = d / "hdr2.exr"
    assert main(["assemble", *map(str, paths), "--out", str(out), "--mask", str(d / "never2.png"), "--quiet"]) == 0
    X = read_image(out).astype(np.float64)
    never = read_image(d / "never2.png", channels=None, normalize=True)[..., 0] > 0.5
    ring = binary_dilation(never, iterations=3) & ~never
    rel = np.abs(X[ring] / L[ring][:, None] / (65535 / WHITE) - 1)
    assert rel.max() < 0.03, rel.max()
