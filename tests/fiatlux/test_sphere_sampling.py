"""The proxy lookup's sphere lights (hanging lamps): cone sampling and its density, against closed forms.

The density of a direction is Σ_k s_k 1[d in cone_k] / Ω_k, Ω_k = 2π(1 − cos α_k), sin α_k = r_k / |c_k − p|
(the cone the sphere subtends; PBRT 3rd ed. §14.2.2); it is checked sample by sample, integrated over
the sphere of directions (it must be 1), and the samples' distribution (each sphere's share, uniform
in each cone's 1 − cos θ).
"""
import numpy as np
import pytest

SPHERES = [((0.3, 1.9, -0.2), 0.15), ((-0.5, 1.2, 0.9), 0.08)]
SELECT = [0.7, 0.3]
P = np.array([0.1, 0.8, 0.2])


@pytest.fixture(scope="module")
def lookup():
    from iblkit._mitsuba import mitsuba
    import drjit as dr
    from iblkit.fiatlux.lookup import ProxyLookup
    mi = mitsuba()
    lk = ProxyLookup.__new__(ProxyLookup)          # only the sphere part: no proxy, no bake
    lk.mi, lk.dr = mi, dr
    lk.spheres = [(c, r, (1.0, 1.0, 1.0)) for c, r in SPHERES]
    lk.sphere_sel = list(SELECT)
    return lk


def _cones():
    """(axis (K, 3), cos α (K,), Ω (K,)) from the closed forms, in numpy."""
    from iblkit.fiatlux.sources import sphere_solid_angle
    c = np.array([s[0] for s in SPHERES])
    r = np.array([s[1] for s in SPHERES])
    v = c - P
    d = np.linalg.norm(v, axis=1)
    cos_a = np.sqrt(1 - (r / d) ** 2)
    om = np.array([sphere_solid_angle(ci, ri, P) for ci, ri in zip(c, r)])
    np.testing.assert_allclose(om, 2 * np.pi * (1 - cos_a), rtol=1e-9)
    return v / d[:, None], cos_a, om


def _pdf(lk, d):
    mi = lk.mi
    D = mi.Vector3f(*(mi.Float(d[:, k].astype(np.float32)) for k in range(3)))
    out = lk._sphere_pdf(mi.Point3f(*(float(x) for x in P)), D)
    lk.dr.eval(out)
    return np.asarray(out, np.float64)


def _analytic_pdf(d):
    axis, cos_a, om = _cones()
    inside = (d @ axis.T) >= cos_a[None]
    return (inside * (np.array(SELECT) / om)[None]).sum(1)


def test_samples_and_density_agree_with_the_cones(lookup):
    mi, dr = lookup.mi, lookup.dr
    rng = np.random.default_rng(7)
    n = 40000
    u1 = mi.Float(rng.random(n).astype(np.float32))
    u2 = mi.Point2f(mi.Float(rng.random(n).astype(np.float32)), mi.Float(rng.random(n).astype(np.float32)))
    d = lookup._sample_sphere(mi.Point3f(*(float(x) for x in P)), u1, u2)
    dr.eval(d)
    D = np.stack([np.asarray(d.x), np.asarray(d.y), np.asarray(d.z)], 1).astype(np.float64)
    axis, cos_a, om = _cones()
    cosv = D @ axis.T
    which = np.argmax(cosv - cos_a[None], axis=1)
    # every sample lies in a cone (float32: a hair of slack) …
    assert (cosv[np.arange(n), which] >= cos_a[which] - 1e-5).all()
    # … each sphere gets its share of the samples (4 σ of the binomial) …
    share = np.bincount(which, minlength=2) / n
    np.testing.assert_allclose(share, SELECT, atol=4 * np.sqrt(0.7 * 0.3 / n))
    # … uniform in solid angle inside its cone: (1 − cos θ) / (1 − cos α) is uniform on [0, 1]
    from scipy.stats import kstest
    for k in range(2):
        x = (1 - cosv[which == k, k]) / (1 - cos_a[k])
        assert kstest(np.clip(x, 0, 1), "uniform").pvalue > 1e-3
    # and the density the lookup reports for them is the mixture's closed form
    np.testing.assert_allclose(_pdf(lookup, D), _analytic_pdf(D), rtol=1e-4)


def test_density_integrates_to_one_and_is_zero_elsewhere(lookup):
    axis, cos_a, om = _cones()
    rng = np.random.default_rng(11)
    total = 0.0
    for a, ca in zip(axis, cos_a):
        # stratified uniform directions in a cap of twice the cone's angle around its axis
        cap = np.cos(2 * np.arccos(ca))
        m = 400
        i = (np.arange(m)[:, None] + rng.random((m, m))) / m
        j = (np.arange(m)[None, :] + rng.random((m, m))) / m
        z = 1 - i.ravel() * (1 - cap)
        phi = 2 * np.pi * j.ravel()
        s = np.sqrt(np.clip(1 - z * z, 0, 1))
        t1 = np.cross(a, [0.0, 0.0, 1.0] if abs(a[2]) < 0.9 else [1.0, 0.0, 0.0])
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(a, t1)
        D = (s * np.cos(phi))[:, None] * t1 + (s * np.sin(phi))[:, None] * t2 + z[:, None] * a
        total += 2 * np.pi * (1 - cap) * _pdf(lookup, D).mean()
    # the two caps do not overlap here, and the cones lie inside them
    assert float(axis[0] @ axis[1]) < np.cos(2 * np.arccos(cos_a[0]) + 2 * np.arccos(cos_a[1]))
    assert total == pytest.approx(1.0, abs=2e-3)
    # uniform directions over the whole sphere outside both caps: density 0
    v = np.random.default_rng(3).normal(size=(20000, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    out = ((v @ axis.T) < np.cos(2 * np.arccos(cos_a))[None]).all(1)
    assert (_pdf(lookup, v[out]) == 0).all()
