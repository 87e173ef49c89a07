"""Malformed Radiance RGBE files never crash or hang the reader: IblkitError or a valid image."""
import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from iblkit import IblkitError
from iblkit.io.rgbe import read_rgbe, write_rgbe


def _valid_file(tmp_path_factory):
    p = tmp_path_factory.mktemp("rgbe") / "seed.hdr"
    rng = np.random.default_rng(0)
    a = rng.random((6, 12, 3)).astype(np.float32) * 10
    a[:, 4:9] = 3.0  # runs, so the RLE path is exercised
    write_rgbe(p, a)
    return p.read_bytes()


SEED = None


def _check(tmp_path, data: bytes):
    p = tmp_path / "f.hdr"
    p.write_bytes(data)
    try:
        img, meta = read_rgbe(p)
    except IblkitError:
        return
    assert img.dtype == np.float32 and img.ndim == 3 and img.shape[2] == 3
    assert np.isfinite(img).all()


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_mutated_files(tmp_path_factory, data):
    global SEED
    if SEED is None:
        SEED = _valid_file(tmp_path_factory)
    buf = bytearray(SEED)
    n_edits = data.draw(st.integers(1, 8))
    for _ in range(n_edits):
        op = data.draw(st.sampled_from(["flip", "cut", "insert", "zero"]))
        pos = data.draw(st.integers(0, max(0, len(buf) - 1)))
        if op == "flip" and buf:
            buf[pos] = data.draw(st.integers(0, 255))
        elif op == "cut":
            del buf[pos:]
        elif op == "insert":
            buf[pos:pos] = data.draw(st.binary(min_size=1, max_size=16))
        elif op == "zero" and buf:
            buf[pos:pos + 8] = bytes(len(buf[pos:pos + 8]))
    _check(tmp_path_factory.mktemp("m"), bytes(buf))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(header=st.lists(st.sampled_from([b"#?RADIANCE", b"FORMAT=32-bit_rle_rgbe", b"EXPOSURE=0",
                                         b"EXPOSURE=nan", b"EXPOSURE=1e400", b"VIEW= -vtv", b"", b"FORMAT=junk"]),
                        max_size=5),
       res=st.sampled_from([b"-Y 3 +X 9", b"+Y 3 -X 9", b"-Y 0 +X 9", b"-Y 99999999 +X 99999999", b"-X 3 +X 9",
                            b"-Y 3 +X 70000", b"junk", b""]),
       body=st.binary(max_size=200))
def test_random_headers_and_bodies(tmp_path_factory, header, res, body):
    data = b"\n".join(header) + b"\n\n" + res + b"\n" + body
    _check(tmp_path_factory.mktemp("h"), data)


def test_huge_declared_size_is_refused_before_allocating(tmp_path):
    p = tmp_path / "big.hdr"
    p.write_bytes(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 100000 +X 100000\n" + b"\x00" * 16)
    try:
        read_rgbe(p)
    except IblkitError as e:
        assert "size" in str(e) or "truncated" in str(e)
    else:
        raise AssertionError("a 10^10-pixel header with 16 bytes of data must be refused")
