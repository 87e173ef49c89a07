import numpy as np

from iblkit.probe import (latlong_directions, latlong_solid_angles, latlong_st, mirrorball_direction,
                          mirrorball_solid_angles, mirrorball_uv)


def test_chapter_example():
    # the chapter: (0.414, 0.110) -> (0.748, 0.199, 0.633)
    assert np.allclose(mirrorball_direction(0.414, 0.110), [0.748, 0.199, 0.633], atol=5e-4)


def test_mirrorball_round_trip():
    rng = np.random.default_rng(0)
    u, v = rng.uniform(-0.7, 0.7, (2, 1000))
    d = mirrorball_direction(u, v)
    assert np.allclose(np.linalg.norm(d, axis=-1), 1)
    uu, vv = mirrorball_uv(d)
    assert np.allclose(uu, u) and np.allclose(vv, v)


def test_solid_angles_sum_to_sphere():
    assert abs(mirrorball_solid_angles(256).sum() - 4 * np.pi) < 1e-3
    assert abs(latlong_solid_angles(64, 128).sum() - 4 * np.pi) < 1e-9


def test_latlong_round_trip_and_landmarks():
    d = latlong_directions(32, 64)
    s, t = latlong_st(d)
    assert np.allclose(s, (np.arange(64) + 0.5) / 64)
    assert np.allclose(t[:, 0], (np.arange(32) + 0.5) / 32)
    from iblkit.probe import latlong_direction
    assert np.allclose(latlong_direction(0.5, 0.5), [0, 0, -1], atol=1e-12)
    assert np.allclose(latlong_direction(0.75, 0.5), [1, 0, 0], atol=1e-12)
