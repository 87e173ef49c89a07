"""Firefly suppression: rare bright paths in one sample half are taken out, nothing else changes."""
import numpy as np

from iblkit.composite.renders import HalfRenders, firefly_free


def _halves(a, b):
    return HalfRenders(image=(0.5 * (a + b)).astype(np.float32), half_a=a, half_b=b, aovs={}, object_names=[],
                       seconds=0.0)


def test_firefly_takes_the_dimmer_half_and_nothing_else_changes():
    rng = np.random.default_rng(0)
    a = (1.0 + 0.05 * rng.standard_normal((8, 8, 3))).astype(np.float32)
    b = (1.0 + 0.05 * rng.standard_normal((8, 8, 3))).astype(np.float32)
    a[2, 3] = 80.0                        # a caustic path found by half A only
    b[5, 5] = 50.0                        # … and one by half B, in a pixel we must not touch (an object)
    where = np.ones((8, 8), bool)
    where[5, 5] = False
    h = _halves(a, b)
    out, fire = firefly_free(h, where)
    assert fire.sum() == 1 and fire[2, 3]
    assert np.array_equal(out[2, 3], b[2, 3])
    keep = ~fire
    assert np.array_equal(out[keep], h.image[keep])          # converged pixels and the object: untouched


def test_identical_halves_give_identical_choices():
    # with and without objects share their random numbers: where the halves are bitwise equal, so are
    # the results (differential compositing then reproduces the plate exactly there)
    rng = np.random.default_rng(1)
    a = rng.random((6, 6, 3)).astype(np.float32) + 0.5
    b = a.copy()
    b[1, 1] *= 10.0
    h1, h2 = _halves(a, b), _halves(a.copy(), b.copy())
    o1, _ = firefly_free(h1, np.ones((6, 6), bool))
    o2, _ = firefly_free(h2, np.ones((6, 6), bool))
    assert np.array_equal(o1, o2)
