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
    # tiled mip-maps give their top (full-resolution) level; DWAB (lossy, Blender) and PIZ (Desk) decode
    sizes = {"openexr_StageEnvLatLong.exr": (500, 1000), "openexr_StageEnvCube.exr": (1536, 256),
             "blender-studiolights/studio.exr": (512, 1024), "openexr_Desk.exr": (874, 644)}
    for name, hw in sizes.items():
        img = load_image(shared_data / "real" / name)
        assert img.pixels.shape[:2] == hw, name
        assert img.pixels.max() > 0.1 and np.isfinite(img.pixels).all(), name
    assert load_image(shared_data / "real" / "openexr_Desk.exr").pixels.shape[2] == 4  # RGBA


def test_pfm_is_bottom_to_top_as_the_format_says(tmp_path):
    # an independent PFM, written by hand after the spec: first stored scanline = bottom row
    a = np.arange(2 * 3 * 3, dtype=np.float32).reshape(2, 3, 3)
    (tmp_path / "m.pfm").write_bytes(b"PF\n3 2\n-1.0\n" + a[::-1].astype("<f4").tobytes())
    assert np.array_equal(read_image(tmp_path / "m.pfm"), a)
    big = b"PF\n3 2\n1.0\n" + a[::-1].astype(">f4").tobytes()  # positive scale: big-endian
    (tmp_path / "b.pfm").write_bytes(big)
    assert np.array_equal(read_image(tmp_path / "b.pfm"), a)
    (tmp_path / "t.pfm").write_bytes(big[:-5])
    with pytest.raises(IblkitError, match="truncated"):
        read_image(tmp_path / "t.pfm")


def test_rgbe_matches_openimageio_and_x_major_orientation(tmp_path):
    import OpenImageIO as oiio
    rng = np.random.default_rng(4)
    a = rng.random((6, 10, 3)).astype(np.float32) * 5
    write_rgbe(tmp_path / "a.hdr", a)
    inp = oiio.ImageInput.open(str(tmp_path / "a.hdr"))
    ref = inp.read_image("float")
    inp.close()
    ours, _ = read_rgbe(tmp_path / "a.hdr")
    # OpenImageIO decodes m·2^(e−136), Radiance (and we) (m + ½)·2^(e−136): half a mantissa step apart
    assert np.all(np.abs(ours - ref) <= ours.max(axis=2, keepdims=True) / 256 + 1e-7)
    # "-X W +Y H": scanlines are columns from right to left, each bottom to top
    from iblkit.io.rgbe import float_to_rgbe
    cols = float_to_rgbe(a)[:, ::-1][::-1].transpose(1, 0, 2)  # (W, H, 4): col from right, rows bottom-up
    data = b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-X 10 +Y 6\n" + np.ascontiguousarray(cols).tobytes()
    (tmp_path / "x.hdr").write_bytes(data)
    x, meta = read_rgbe(tmp_path / "x.hdr")
    assert meta["orientation"] == "-X +Y" and np.array_equal(x, ours)


def test_envmap_attribute_round_trip(tmp_path):
    a = np.ones((8, 16, 3), np.float32)
    write_image(tmp_path / "ll.exr", a, metadata={"envmap": "latlong"})
    assert load_image(tmp_path / "ll.exr").envmap == "latlong"
    write_image(tmp_path / "plain.exr", a)
    assert load_image(tmp_path / "plain.exr").envmap is None
    with pytest.raises(IblkitError):
        write_image(tmp_path / "bad.exr", a, metadata={"envmap": "sphere"})
    # on disk it is OpenEXR's own attribute (name "envmap", type "envmap", 1 byte: 0 = latlong, 1 = cube),
    # which other OpenEXR readers (Nuke, exrheader, ImfEnvmap) see, not only OpenImageIO's textureformat
    write_image(tmp_path / "cube.exr", np.ones((48, 8, 3), np.float32), metadata={"envmap": "cube"})
    assert load_image(tmp_path / "cube.exr").envmap == "cube"
    for name, code in (("ll.exr", 0), ("cube.exr", 1)):
        head = (tmp_path / name).read_bytes()[:4096]
        assert b"envmap\0envmap\0\x01\0\0\0" + bytes([code]) in head, name


def test_native_codes_and_header(tmp_path):
    from iblkit.io import read_header
    a = np.linspace(0, 1, 4 * 5 * 3, dtype=np.float32).reshape(4, 5, 3)
    write_image(tmp_path / "x.tif", a)
    write_image(tmp_path / "x.png", a)
    t = load_image(tmp_path / "x.tif", native=True)
    p = load_image(tmp_path / "x.png", native=True)
    assert t.pixels.dtype == np.uint16 and np.array_equal(t.pixels, np.round(a * 65535).astype(np.uint16))
    assert p.pixels.dtype == np.uint8 and np.array_equal(p.pixels, np.round(a * 255).astype(np.uint8))
    h = read_header(tmp_path / "x.tif")
    assert (h.width, h.height, h.channels, h.bits, h.is_float) == (5, 4, 3, 16, False)


def test_exr_compressions_and_half(tmp_path):
    rng = np.random.default_rng(7)
    a = rng.random((16, 24, 3)).astype(np.float32) * 100
    for comp in ["none", "zip", "piz", "dwab", "rle"]:
        write_image(tmp_path / f"{comp}.exr", a, compression=comp)
        b = read_image(tmp_path / f"{comp}.exr")
        tol = 0.05 if comp == "dwab" else 0  # DWAB is lossy
        assert np.max(np.abs(b - a) / np.maximum(a, 1)) <= tol, comp
    write_image(tmp_path / "h.exr", a, half=True)
    assert np.allclose(read_image(tmp_path / "h.exr"), a, rtol=1e-3)


def test_tiff_and_png_bit_depths(tmp_path):
    rng = np.random.default_rng(9)
    a = rng.random((6, 7, 3)).astype(np.float32)
    write_image(tmp_path / "f.tif", a * 1000, bits=32)  # float TIFF keeps HDR values
    f = load_image(tmp_path / "f.tif")
    assert f.is_float and f.bits == 32 and np.array_equal(f.pixels, a * 1000)
    write_image(tmp_path / "b.tif", a, bits=8)
    assert load_image(tmp_path / "b.tif").bits == 8
    write_image(tmp_path / "p.png", a, bits=16)
    p = load_image(tmp_path / "p.png")
    assert p.bits == 16 and np.allclose(p.pixels, np.round(a * 65535))
    with pytest.raises(IblkitError, match="cannot hold"):
        write_image(tmp_path / "j.jpg", a, bits=16)


@pytest.mark.parametrize("res", ["-Y 5 +X 7", "-Y 5 -X 7", "+Y 5 +X 7", "+Y 5 -X 7",
                                 "+X 7 -Y 5", "+X 7 +Y 5", "-X 7 -Y 5", "-X 7 +Y 5"])
def test_rgbe_all_eight_orientations(tmp_path, res):
    # Radiance's resolution string (resolu.h): the first axis is the scanline order, the second the order within
    # a scanline; Y grows upwards, X to the right ("-Y … +X …": top row first, left to right)
    from iblkit.io.rgbe import float_to_rgbe, rgbe_to_float
    a = np.random.default_rng(2).random((5, 7, 3)).astype(np.float32) + 0.5
    q = float_to_rgbe(a)
    major, _, minor, _ = res.split()
    if major[1] == "Y":  # scanlines are rows
        lines = q if major[0] == "-" else q[::-1]
        lines = lines if minor[0] == "+" else lines[:, ::-1]
    else:  # scanlines are columns
        lines = q.transpose(1, 0, 2)
        lines = lines if major[0] == "+" else lines[::-1]
        lines = lines if minor[0] == "-" else lines[:, ::-1]
    (tmp_path / "o.hdr").write_bytes(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n" + res.encode() + b"\n"
                                     + np.ascontiguousarray(lines).tobytes())
    got, meta = read_rgbe(tmp_path / "o.hdr")
    assert np.array_equal(got, rgbe_to_float(q)), res
    assert meta["orientation"] == f"{major} {minor}"


def test_half_overflow_is_reported_not_silent(tmp_path):
    from iblkit.io.images import check_half_range, half_overflow
    a = np.ones((4, 4, 3), np.float32)
    assert half_overflow(a * 65504) is None
    a[1, 2, 0] = 1e6
    with pytest.raises(IblkitError, match="1 values exceed"):
        check_half_range(tmp_path / "x.exr", a)
    with pytest.warns(RuntimeWarning, match="infinite"):
        write_image(tmp_path / "x.exr", a, half=True)


@pytest.mark.parametrize("ext", ["jpg", "png", "tif", "exr", "hdr", "pfm"])
def test_truncated_files_of_every_format_are_errors(tmp_path, ext):
    # a cut-off JPEG decodes "successfully" in libjpeg (gray rows, a warning): it must still be refused
    a = np.random.default_rng(0).random((64, 80, 3)).astype(np.float32)
    write_image(tmp_path / f"full.{ext}", a)
    raw = (tmp_path / f"full.{ext}").read_bytes()
    for frac in (0.3, 0.9):
        (tmp_path / f"cut.{ext}").write_bytes(raw[: int(len(raw) * frac)])
        with pytest.raises(IblkitError, match=f"cut.{ext}"):
            load_image(tmp_path / f"cut.{ext}", native=True)
    assert load_image(tmp_path / f"full.{ext}").pixels.shape == (64, 80, 3)
