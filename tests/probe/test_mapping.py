"""Direction ↔ pixel for every format and convention, solid angles, lookups, rotations, power."""
import numpy as np
import pytest

from iblkit import IblkitError
from iblkit.probe import (FORMATS, LATLONG_CONVENTIONS, as_rotation, check_shape, detect_format,
                          direction_to_pixel, directions, integrate, parse_mapping, pixel_to_direction, resample,
                          resolve, rotation_matrix, sample, size_for, solid_angles)

from ._helpers import SMOOTH_POWER, render, smooth_env

# (format, convention, natural size) — every format and every convention
CASES = [("mirrorball", None, 32), ("angular", None, 32), ("octahedral", None, 32), ("cube", "openexr", 12),
         ("cube", "texel", 12), ("cross", None, 12)] + [("latlong", c, 16) for c in ("iblkit", "blender", "mitsuba",
                                                                                      "openexr")]
IDS = [f"{f}-{c}" for f, c, _ in CASES]


def _random_dirs(n, seed=0):
    d = np.random.default_rng(seed).normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def test_chapter_example_through_the_generic_api():
    n = 1000
    # pixel whose centre is (u, v) = (0.414, 0.110): x = (u + 1) n/2 − ½, y = (1 − v) n/2 − ½
    x, y = (0.414 + 1) * n / 2 - 0.5, (1 - 0.110) * n / 2 - 0.5
    d, valid = pixel_to_direction("mirrorball", x, y, n, n)
    assert valid and np.allclose(d, [0.748, 0.199, 0.633], atol=5e-4)
    assert np.allclose(direction_to_pixel("mirrorball", d, n, n), (x, y), atol=1e-9)


@pytest.mark.parametrize("fmt,conv,n", CASES, ids=IDS)
def test_direction_pixel_direction_round_trip(fmt, conv, n):
    h, w = size_for(fmt, n, conv)
    d = _random_dirs(20000)
    if fmt in ("mirrorball", "angular"):
        d = d[d[:, 2] > -0.999]  # all of −Z is the rim
    x, y = direction_to_pixel(fmt, d, h, w, conv)
    assert np.all((x >= -0.5) & (x <= w - 0.5) & (y >= -0.5) & (y <= h - 0.5))
    d2, valid = pixel_to_direction(fmt, x, y, h, w, conv)
    assert valid.all()
    assert np.abs(d2 - d).max() < 1e-9


@pytest.mark.parametrize("fmt,conv,n", CASES, ids=IDS)
def test_pixel_direction_pixel_round_trip(fmt, conv, n):
    h, w = size_for(fmt, n, conv)
    d, valid = directions(fmt, h, w, conv)
    assert np.allclose(np.linalg.norm(d, axis=-1), 1)
    x, y = direction_to_pixel(fmt, d[valid], h, w, conv)
    d2, ok = pixel_to_direction(fmt, x, y, h, w, conv)
    assert ok.all() and np.abs(d2 - d[valid]).max() < 1e-9  # texels that coincide (poles, shared edges) agree
    if not ((fmt == "cube" and conv == "openexr") or conv in ("mitsuba", "openexr")):
        yy, xx = np.nonzero(valid)
        assert np.abs(x - xx).max() < 1e-9 and np.abs(y - yy).max() < 1e-9


@pytest.mark.parametrize("fmt,conv,n", CASES, ids=IDS)
def test_solid_angles_exact_and_consistent_with_the_mapping(fmt, conv, n):
    h, w = size_for(fmt, n, conv)
    om = solid_angles(fmt, h, w, conv)
    assert om.shape == (h, w) and np.all(om >= 0)
    # exact for all but the angular map (quadrature of its Jacobian: 3e-6 relative at N = 32)
    assert abs(om.sum() - 4 * np.pi) < (1e-4 if fmt == "angular" else 1e-9)
    # independent check: uniform random directions binned into the pixel that contains them
    m = 400_000
    d = _random_dirs(m, seed=1)
    x, y = direction_to_pixel(fmt, d, h, w, conv)
    ix = np.clip(np.floor(x + 0.5), 0, w - 1).astype(int)
    iy = np.clip(np.floor(y + 0.5), 0, h - 1).astype(int)
    counts = np.bincount(iy * w + ix, minlength=h * w).reshape(h, w)
    est = counts * (4 * np.pi / m)
    sigma = np.sqrt(np.maximum(om, 1e-12) * 4 * np.pi / m)
    assert np.all(np.abs(est - om) < 6 * sigma + 1e-6)


def test_latlong_conventions_landmarks_and_published_formulas():
    h, w = 16, 32
    d, _ = directions("latlong", h, w, "iblkit")
    s = (np.arange(w) + 0.5) / w
    t = (np.arange(h) + 0.5) / h
    # iblkit: centre −Z, s = ¾ → +X, row 0 near +Y
    assert np.allclose(pixel_to_direction("latlong", w / 2 - 0.5, h / 2 - 0.5, h, w)[0], [0, 0, -1], atol=1e-12)
    assert np.allclose(pixel_to_direction("latlong", 0.75 * w - 0.5, h / 2 - 0.5, h, w)[0], [1, 0, 0], atol=1e-12)
    # blender: the render-xcheck README's formula, verbatim
    th, ph = np.pi * t[:, None], 2 * np.pi * s[None, :]
    ref = np.stack(np.broadcast_arrays(-np.sin(th) * np.cos(ph), np.cos(th), -np.sin(th) * np.sin(ph)), axis=-1)
    assert np.abs(directions("latlong", h, w, "blender")[0] - ref).max() < 1e-12
    # Mitsuba 3 envmap source: uv = (atan2(x, −z)/2π, acos(y)/π); col = u·W − ½, row = v·(H − 1)
    dd = _random_dirs(1000)
    u = np.mod(np.arctan2(dd[:, 0], -dd[:, 2]) / (2 * np.pi), 1.0)
    x, y = direction_to_pixel("latlong", dd, h, w, "mitsuba")
    assert np.allclose(np.mod(x - (u * w - 0.5) + 0.5 * w, w) - 0.5 * w, 0, atol=1e-9)
    assert np.allclose(y, np.arccos(dd[:, 1]) / np.pi * (h - 1), atol=1e-9)
    # OpenEXR ImfEnvmap.h LatLongMap::direction(dataWindow, pixelPosition), transliterated
    yy, xx = np.mgrid[0:h, 0:w].astype(float)
    lat = -np.pi * (yy / (h - 1) - 0.5)
    lon = -2 * np.pi * (xx / (w - 1) - 0.5)
    ref = np.stack([np.sin(lon) * np.cos(lat), np.sin(lat), np.cos(lon) * np.cos(lat)], axis=-1)
    assert np.abs(directions("latlong", h, w, "openexr")[0] - ref).max() < 1e-12


def _imf_cube_direction(face, n, px, py):
    """ImfEnvmap.h: CubeMap::direction(face, dw, positionInFace) after pixelPosition's re-orientation."""
    lx, ly = px, py  # pixel within the face's data window
    m = n - 1
    pif = {0: (m - ly, lx), 1: (m - ly, m - lx), 2: (lx, m - ly), 3: (lx, ly), 4: (m - lx, m - ly), 5: (lx, m - ly)}[face]
    a, b = pif[0] / m * 2 - 1, pif[1] / m * 2 - 1
    d = {0: (1, a, b), 1: (-1, a, b), 2: (a, 1, b), 3: (a, -1, b), 4: (a, b, 1), 5: (a, b, -1)}[face]
    d = np.array(d, dtype=float)
    return d / np.linalg.norm(d)


def test_cube_matches_imfenvmap_and_cross_layout():
    n = 6
    d, _ = directions("cube", 6 * n, n, "openexr")
    for f in range(6):
        for ly in range(n):
            for lx in range(n):
                assert np.allclose(d[f * n + ly, lx], _imf_cube_direction(f, n, lx, ly), atol=1e-12)
    # cross: cell centres
    c = lambda r, col: pixel_to_direction("cross", col * n + (n - 1) / 2, r * n + (n - 1) / 2, 4 * n, 3 * n)[0]
    for (r, col), want in {(1, 1): (0, 0, -1), (1, 2): (1, 0, 0), (1, 0): (-1, 0, 0), (0, 1): (0, 1, 0),
                           (2, 1): (0, -1, 0), (3, 1): (0, 0, 1)}.items():
        assert np.allclose(c(r, col), want, atol=1e-12)
    # the strip +Y, −Z, −Y, +Z folds without seams: +Z's bottom edge meets +Y's top edge
    xs = n + np.arange(n, dtype=float)
    top = pixel_to_direction("cross", xs, np.full(n, -0.4999999), 4 * n, 3 * n)[0]
    bottom = pixel_to_direction("cross", xs, np.full(n, 4 * n - 0.5000001), 4 * n, 3 * n)[0]
    assert np.abs(top - bottom).max() < 1e-5
    _, valid = directions("cross", 4 * n, 3 * n)
    assert valid.sum() == 6 * n * n and not valid[0, 0]


def test_pbrt_octahedral():
    n = 16
    assert np.allclose(pixel_to_direction("octahedral", (n - 1) / 2, (n - 1) / 2, n, n)[0], [0, 1, 0])  # centre = +Y
    assert np.allclose(pixel_to_direction("octahedral", -0.5, -0.5, n, n)[0], [0, -1, 0], atol=1e-12)  # corners = −Y
    om = solid_angles("latlong", n, n, "pbrt")  # the pbrt lat-long convention is the equal-area square
    assert np.allclose(om, 4 * np.pi / n ** 2)
    assert resolve("latlong", "pbrt").fmt == "octahedral"


def test_octahedral_bilinear_folds_each_tap_on_its_own():
    # a smooth field L(d) = 1 + a·d: bilinear lookups within half a texel of the square's edges
    # (where taps fold across the edge) must be as good as those inside
    n = 32
    a = np.array([0.3, -0.5, 0.8])
    d, _ = directions("octahedral", n, n)
    img = (1.0 + d @ a)[..., None]
    rng = np.random.default_rng(0)
    px, py = rng.uniform(0, 1, (2, 20000))
    edge = np.minimum(np.minimum(px, 1 - px), np.minimum(py, 1 - py)) < 0.5 / n
    dd, _ = pixel_to_direction("octahedral", px * n - 0.5, py * n - 0.5, n, n)
    err = np.abs(sample(img, "octahedral", dd)[..., 0] - (1.0 + dd @ a))
    assert edge.sum() > 1000 and err[edge].max() < 1.25 * err[~edge].max()


def test_sample_bilinear_exact_on_texel_centres_and_continuous_across_seams():
    rng = np.random.default_rng(3)
    for fmt, conv, n in CASES:
        h, w = size_for(fmt, n, conv)
        img = rng.uniform(0.5, 1.5, (h, w, 2))
        d, valid = directions(fmt, h, w, conv)
        if conv in ("openexr", "mitsuba"):
            # texels that are one direction (shared cube edges, pole rows, first = last
            # column): a consistent image, values at the texel centres, as real files are
            img = smooth_env(d)[..., :2]
        got = sample(img, fmt, d[valid], conv)
        assert np.allclose(got, img[valid], atol=1e-9), (fmt, conv)
        assert np.allclose(sample(img, fmt, d[valid], conv, filter="nearest"), img[valid]), (fmt, conv)
    # a smooth map looks smooth through every seam: no jump along a great circle
    ang = np.linspace(0, 2 * np.pi, 4001)
    circle = np.stack([np.cos(ang), np.sin(ang) * 0.3, np.sin(ang)], axis=-1)
    circle /= np.linalg.norm(circle, axis=1, keepdims=True)
    for fmt, conv, n in CASES:
        img = render(fmt, 4 * n, conv)
        v = sample(img, fmt, circle, conv)
        step = np.abs(np.diff(v[:, 0]))
        assert step.max() < 0.02, (fmt, conv, step.max())


@pytest.mark.parametrize("src", CASES, ids=IDS)
def test_power_preserved_smooth_map(src):
    sf, sc, sn = src
    img = render(sf, 4 * sn, sc)
    p0 = integrate(img, sf, sc)
    assert np.allclose(p0, SMOOTH_POWER, rtol=2e-3)
    for df, dc, dn in CASES:
        out = resample(img, sf, df, 4 * dn, src_convention=sc, dst_convention=dc)
        p1 = integrate(out, df, dc)
        assert np.all(np.abs(p1 / p0 - 1) < 0.005), (df, dc, p1 / p0)
        assert np.all(np.abs(p1 / SMOOTH_POWER - 1) < 0.005)


def test_power_preserved_grace(shared_data):
    from iblkit.io import read_image
    g = read_image(shared_data / "real" / "grace_latlong.exr")
    p0 = integrate(g, "latlong")
    worst = 0.0
    # automatic supersampling (measured ≈ 0.005 %), and a fixed 4×4 (≈ 0.05 %) to keep the test quick
    for df, dc, n, k in [("mirrorball", None, 256, None), ("angular", None, 256, 4), ("cube", "openexr", 96, None),
                         ("cross", None, 64, 4), ("octahedral", None, 256, 4), ("latlong", "openexr", 128, 4)]:
        out = resample(g, "latlong", df, n, dst_convention=dc, supersample=k)
        worst = max(worst, np.abs(integrate(out, df, dc) / p0 - 1).max())
    assert worst < 0.002  # the bar is 2 %


def test_mirrorball_latlong_mirrorball_round_trip():
    ball = render("mirrorball", 128)
    ll = resample(ball, "mirrorball", "latlong", 128)
    back = resample(ll, "latlong", "mirrorball", 128)
    u = (np.arange(128) + 0.5) / 64 - 1
    r = np.hypot(u[None, :], u[:, None])
    inner = r < 0.9
    rel = np.abs(back - ball)[inner] / ball[inner]
    assert rel.max() < 0.01 and np.median(rel) < 1e-3
    assert abs(integrate(back, "mirrorball")[0] / integrate(ball, "mirrorball")[0] - 1) < 1e-3


def test_rotation_matrix_convention():
    r = rotation_matrix(90, 0, 0)
    assert np.allclose(r @ [0, 0, -1], [-1, 0, 0]) and np.allclose(r @ [0, 1, 0], [0, 1, 0])
    assert np.allclose(rotation_matrix(0, 90, 0) @ [0, 0, -1], [0, 1, 0])
    assert np.allclose(rotation_matrix(0, 0, 90) @ [1, 0, 0], [0, 1, 0])
    rr = rotation_matrix(30, -20, 10)
    assert np.allclose(rr, rotation_matrix(30, 0, 0) @ rotation_matrix(0, -20, 0) @ rotation_matrix(0, 0, 10))
    assert np.allclose(rr @ rr.T, np.eye(3)) and np.isclose(np.linalg.det(rr), 1)
    assert np.allclose(as_rotation([30, -20, 10]), rr) and np.allclose(as_rotation(rr.ravel()), rr)


def test_resample_rotation_moves_the_environment():
    h, w = 32, 64
    rng = np.random.default_rng(5)
    img = rng.uniform(size=(h, w, 1))
    # yaw by 90° on the iblkit lat-long is a shift by W/4 columns: out(R d) = in(d)
    out = resample(img, "latlong", "latlong", (h, w), rotation=(90, 0, 0), supersample=1, filter="nearest")
    x_new, _ = direction_to_pixel("latlong", rotation_matrix(90, 0, 0) @ [0, 0, -1], h, w)
    shift = int(round(float(x_new) - (w / 2 - 0.5)))
    assert np.allclose(out, np.roll(img, shift, axis=1))
    # a bright spot moves to R d
    d0 = np.array([0.3, 0.5, -0.8]) / np.linalg.norm([0.3, 0.5, -0.8])
    dirs, _ = directions("latlong", 64, 128)
    spot = np.exp((dirs @ d0 - 1) * 400)[..., None]
    rot = rotation_matrix(40, 25, -15)
    moved = resample(spot, "latlong", "cube", 48, rotation=rot)
    dc, _ = directions("cube", 6 * 48, 48)
    peak = dc.reshape(-1, 3)[np.argmax(moved[..., 0])]
    assert np.degrees(np.arccos(np.clip(peak @ (rot @ d0), -1, 1))) < 2.0


def test_detect_format_and_mapping_names():
    assert detect_format(np.zeros((8, 16, 3))) == ("latlong", "iblkit")
    assert detect_format(np.zeros((48, 8, 3))) == ("cube", "openexr")
    assert detect_format(np.zeros((16, 12, 3))) == ("cross", None)
    assert detect_format(np.zeros((9, 9, 3))) == ("mirrorball", None)
    assert detect_format(np.zeros((8, 16, 3)), {"envmap": "latlong"}) == ("latlong", "openexr")
    assert detect_format(np.zeros((8, 16, 3)), {"textureformat": "LatLong Environment"}) == ("latlong", "openexr")
    assert detect_format((8, 16), {"iblkit:format": "latlong", "iblkit:convention": "blender"}) == ("latlong", "blender")
    assert parse_mapping("blender") == ("latlong", "blender")
    assert parse_mapping("latlong:mitsuba") == ("latlong", "mitsuba")
    assert parse_mapping("pbrt") == ("octahedral", None)
    assert parse_mapping("cube:texel") == ("cube", "texel")
    assert set(FORMATS) >= {"mirrorball", "angular", "latlong", "cross", "cube"}
    assert set(LATLONG_CONVENTIONS) == {"iblkit", "blender", "mitsuba", "openexr", "pbrt"}
    with pytest.raises(IblkitError):
        detect_format(np.zeros((10, 13, 3)))
    with pytest.raises(IblkitError):  # metadata says lat-long, shape says otherwise
        detect_format(np.zeros((10, 10, 3)), {"envmap": "latlong"})


def test_bad_input():
    img = np.ones((8, 16, 3))
    with pytest.raises(IblkitError, match="did you mean 'latlong'"):
        resample(img, "latlon", "cube")
    with pytest.raises(IblkitError, match="convention"):
        sample(img, "latlong", [0, 0, 1], convention="unity")
    with pytest.raises(IblkitError, match="twice as wide"):
        check_shape("latlong", 10, 10)
    with pytest.raises(IblkitError, match="square"):
        solid_angles("mirrorball", 10, 12)
    with pytest.raises(IblkitError, match="6 faces"):
        directions("cube", 10, 10)
    with pytest.raises(IblkitError, match="3N×4N"):
        directions("cross", 16, 13)
    bad = img.copy()
    bad[2, 3, 1] = np.nan
    for call in (lambda: resample(bad, "latlong", "mirrorball", 8), lambda: integrate(bad, "latlong"),
                 lambda: sample(bad, "latlong", [0, 1, 0])):
        with pytest.raises(IblkitError, match="NaN"):
            call()
    with pytest.raises(IblkitError, match="zero"):
        sample(img, "latlong", [0, 0, 0])
    with pytest.raises(IblkitError, match="proper rotation"):
        resample(img, "latlong", "latlong", rotation=np.diag([1, 1, -1]))
    with pytest.raises(IblkitError):
        resample(img, "latlong", "latlong", rotation=[1, 2])
    with pytest.raises(IblkitError, match="no conventions"):
        resolve("mirrorball", "blender")
    assert resolve("mirrorball", "iblkit") == ("mirrorball", None) and resolve("cube", "iblkit") == ("cube", "openexr")


def test_convention_change_with_point_sampling_is_pure_interpolation():
    src = render("latlong", 32, "blender")
    out = resample(src, "latlong", "latlong", (32, 64), src_convention="blender", dst_convention="mitsuba",
                   supersample=1)
    d, _ = directions("latlong", 32, 64, "mitsuba")
    ref = sample(src, "latlong", d, "blender")
    assert np.abs(out - ref)[1:-1].max() < 1e-6
    assert np.all(out[[0, -1]] > 0.5)  # the pole rows (J = 0 at their centres) still get values
