"""Camera RAW through rawpy/LibRaw, on small DNG files written here (Bayer CFA, EXIF time and f-number)."""
import numpy as np
import pytest

import tifffile  # noqa: E402
import rawpy  # noqa: E402,F401

from iblkit.io import load_image, read_header  # noqa: E402


def write_dng(path, cfa, exposure=(1, 250), fnumber=(8, 1), white=4095):
    tags = [
        (271, "s", 0, "iblkit", True), (272, "s", 0, "test", True),
        (33421, "H", 2, (2, 2), True), (33422, "B", 4, (0, 1, 1, 2), True),   # RGGB
        (50706, "B", 4, (1, 4, 0, 0), True), (50708, "s", 0, "iblkit test camera", True),
        (50721, "2i", 9, (10000, 10000, 0, 10000, 0, 10000, 0, 10000, 10000, 10000, 0, 10000,
                          0, 10000, 0, 10000, 10000, 10000), True),
        (50778, "H", 1, 21, True), (50728, "2I", 3, (1, 1, 1, 1, 1, 1), True),
        (50714, "H", 1, 0, True), (50717, "H", 1, white, True),
        (33434, "2I", 1, exposure, True), (33437, "2I", 1, fnumber, True),
    ]
    tifffile.imwrite(path, cfa.astype(np.uint16), photometric=32803, extratags=tags, metadata=None)
    return path


def test_raw_is_linear_with_exif_and_saturation(tmp_path):
    h, w = 48, 64
    y, x = np.mgrid[0:h, 0:w]
    scene = 200 + 30 * x  # a ramp, constant over each 2×2 CFA cell's neighbourhood up to the ramp
    a = write_dng(tmp_path / "a.dng", scene, exposure=(1, 250))
    b = write_dng(tmp_path / "b.dng", np.minimum(scene * 2, 4095), exposure=(1, 125))
    hd = read_header(a)
    assert hd.metadata["ExposureTime"] == pytest.approx(1 / 250) and hd.metadata["FNumber"] == pytest.approx(8)
    ia, ib = load_image(a, native=True), load_image(b, native=True)
    assert ia.pixels.dtype == np.uint16 and ia.pixels.shape == (h, w, 3)
    pa, pb = ia.pixels.astype(float), ib.pixels.astype(float)
    ok = (pb < 65535).all(axis=2) & (pa > 0).all(axis=2)
    ok[:2] = ok[-2:] = False
    ok[:, :2] = ok[:, -2:] = False
    # linear: twice the light gives twice the code value (no gamma, no auto-brightening)
    assert np.allclose(pb[ok] / pa[ok], 2.0, rtol=0.01)
    # the sensor clipped where 2·scene > 4095: those pixels are at 65535 in every channel
    clipped = (2 * scene >= 4095)
    assert (ib.pixels[clipped[:, :] & (np.arange(w) > 2)[None, :]] == 65535).all()


def test_corrupt_raw_is_a_clear_error(tmp_path):
    from iblkit import IblkitError
    (tmp_path / "bad.nef").write_bytes(b"\0" * 4096)
    with pytest.raises(IblkitError, match="bad.nef"):
        load_image(tmp_path / "bad.nef")


def test_raw_brackets_share_one_white_point(tmp_path):
    # LibRaw by default takes a frame's own maximum as its white point once it passes 75 % of the white level;
    # a bracket peaking at 95 % of white would come out 5 % too bright against its darker neighbour
    h, w = 32, 48
    y, x = np.mgrid[0:h, 0:w]
    scene = 100.0 + 80.0 * x  # peaks at 3860 = 94 % of 4095: no clipping in either frame
    a = load_image(write_dng(tmp_path / "a.dng", np.rint(scene), exposure=(1, 125)), native=True).pixels
    b = load_image(write_dng(tmp_path / "b.dng", np.rint(scene / 2), exposure=(1, 250)), native=True).pixels
    inner = (slice(2, -2), slice(2, -2))
    ratio = a[inner].astype(float) / np.maximum(b[inner].astype(float), 1)
    assert np.median(ratio) == pytest.approx(2.0, rel=0.005)
    assert (a < 65535).all()  # nothing was clipped: the ratio is the exposure ratio, nothing else
