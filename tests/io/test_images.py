import numpy as np
import pytest

from iblkit import IblkitError
from iblkit.io import load_image, read_image, write_image
from iblkit.io.rgbe import read_rgbe, write_rgbe


@pytest.mark.parametrize("ext", [".exr", ".pfm", ".hdr", ".tif", ".png"])
def test_round_trip(tmp_path, ext):
    rng = np.random.default_rng(0)
    a = rng.random((17, 23, 3)).astype(np.float32)
    write_image(tmp_path / f"a{ext}", a)
    b = read_image(tmp_path / f"a{ext}")
    assert b.shape == a.shape
    if ext == ".hdr":
        # RGBE shares one exponent per pixel: the error is at most half a step of the
        # 8-bit mantissa of the largest channel, i.e. 1/256 of the pixel's maximum.
        assert np.max(np.abs(a - b) / a.max(axis=2, keepdims=True)) <= 1 / 256 + 1e-6
    else:
        # integer formats: half a code value
        tol = {".exr": 0, ".pfm": 0, ".tif": 0.5 / 65535, ".png": 0.5 / 255}[ext]
        assert np.max(np.abs(a - b)) <= tol + 1e-7


def test_integer_code_values(tmp_path):
    a = np.linspace(0, 1, 12, dtype=np.float32).reshape(2, 2, 3)
    write_image(tmp_path / "x.tif", a)
    img = load_image(tmp_path / "x.tif")
    assert img.bits == 16 and not img.is_float and img.max_code == 65535
    assert np.allclose(img.pixels, np.round(a * 65535))


def test_bad_files(tmp_path):
    with pytest.raises(IblkitError, match="not found"):
        read_image(tmp_path / "missing.exr")
    (tmp_path / "empty.exr").write_bytes(b"")
    with pytest.raises(IblkitError, match="empty"):
        read_image(tmp_path / "empty.exr")
    (tmp_path / "junk.exr").write_bytes(b"not an exr at all" * 10)
    with pytest.raises(IblkitError):
        read_image(tmp_path / "junk.exr")
    (tmp_path / "a.xyz").write_bytes(b"\0" * 64)
    with pytest.raises(IblkitError, match="extension"):
        read_image(tmp_path / "a.xyz")


def test_write_is_atomic_and_leaves_no_temp(tmp_path):
    write_image(tmp_path / "a.exr", np.ones((4, 4, 3), np.float32))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.exr"]


def test_rgbe_orientations_and_preamble(tmp_path):
    rng = np.random.default_rng(1)
    a = rng.random((5, 9, 3)).astype(np.float32) + 0.1
    write_rgbe(tmp_path / "a.hdr", a)
    raw = (tmp_path / "a.hdr").read_bytes()
    ref, _ = read_rgbe(tmp_path / "a.hdr")
    assert np.all(np.abs(ref - a) <= a.max(axis=2, keepdims=True) / 256 + 1e-7)
    header, _, body = raw.partition(b"-Y 5 +X 9\n")
    # flip to +Y (bottom-up scanlines) and add a VIEW= line before the magic
    flipped = b"VIEW= -vtv\n" + header + b"+Y 5 +X 9\n" + body
    (tmp_path / "b.hdr").write_bytes(flipped)
    b, meta = read_rgbe(tmp_path / "b.hdr")
    assert np.array_equal(b, ref[::-1])
    assert meta["orientation"] == "+Y +X"


def test_shared_exrs_read(shared_data):
    for name in ["grace_latlong.exr", "openexr_Desk.exr", "openexr_StageEnvCube.exr",
                 "blender-studiolights/city.exr"]:
        img = load_image(shared_data / "real" / name)
        assert img.pixels.ndim == 3 and np.isfinite(img.pixels).all()
    assert load_image(shared_data / "real" / "openexr_StageEnvLatLong.exr").envmap == "latlong"
    assert load_image(shared_data / "real" / "openexr_StageEnvCube.exr").envmap == "cube"
