"""ILF capture from a photograph of a 12 × 12 mirrored-sphere array (chapter Fig. 6.26a).

The photograph is rendered here with Mitsuba 3's own path tracer (not iblkit's integrator): perfect
mirror spheres over a lat-long sky with a nearby spherical lamp, seen by a close pinhole camera. The
reference probes are the same scene's radiance along each fisheye pixel's ray from every sphere centre
with the spheres removed (Mitsuba's ray casting and emitter evaluation).
"""
import numpy as np
import pytest

N_I, N_J, SPACING, RADIUS = 12, 12, 0.025, 0.0105
CAM = {"position": [0.02, 0.42, 0.16], "look_at": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0]}
VFOV, W, H = 45.0, 720, 720
LAMP = ([0.3, 0.12, -0.12], 0.05, 4.0)


def _mi():
    from iblkit._mitsuba import mitsuba
    mi = mitsuba()
    return mi


def _sky(mi):
    """A lat-long sky (Mitsuba's envmap convention), brighter toward +X and toward the zenith."""
    h, w = 64, 128
    th = (np.arange(h) + 0.5) / h * np.pi
    ph = (np.arange(w) + 0.5) / w * 2 * np.pi
    y = np.cos(th)[:, None] * np.ones((1, w))
    x = np.sin(th)[:, None] * np.sin(ph)[None, :]
    base = np.where(y > 0, 0.6 + 0.8 * y + 0.3 * x, 0.15)
    img = np.stack([base, base * 0.9, base * 0.8], -1).astype(np.float32)
    return {"type": "envmap", "bitmap": mi.Bitmap(img)}


def _scene(mi, spheres: bool):
    d = {"type": "scene", "sky": _sky(mi),
         "lamp": {"type": "sphere", "center": LAMP[0], "radius": LAMP[1],
                  "emitter": {"type": "area", "radiance": {"type": "rgb", "value": [LAMP[2], LAMP[2] * 0.7, 0.3]}}}}
    # a black board under the spheres (what the camera sees between them)
    d["board"] = {"type": "rectangle", "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0, 0, 0]}},
                  "to_world": mi.ScalarTransform4f().rotate([1, 0, 0], -90).scale([3, 3, 1])}
    if spheres:
        for k, c in enumerate(_centres()):
            d[f"s{k}"] = {"type": "sphere", "center": c.tolist(), "radius": RADIUS,
                          "bsdf": {"type": "conductor", "material": "none"}}
    return d


def _centres():
    i, j = np.meshgrid(np.arange(N_I), np.arange(N_J))
    return np.stack([(i.ravel() - (N_I - 1) / 2) * SPACING, np.full(i.size, RADIUS),
                     (j.ravel() - (N_J - 1) / 2) * SPACING], 1)


@pytest.fixture(scope="module")
def photo():
    mi = _mi()
    scene = mi.load_dict({**_scene(mi, True),
                          "sensor": {"type": "perspective", "fov": VFOV, "fov_axis": "y",
                                     "to_world": mi.ScalarTransform4f().look_at(origin=CAM["position"],
                                                                                target=CAM["look_at"], up=CAM["up"]),
                                     "film": {"type": "hdrfilm", "width": W, "height": H, "rfilter": {"type": "box"},
                                              "pixel_format": "rgb"},
                                     "sampler": {"type": "independent", "sample_count": 16}},
                          "integrator": {"type": "path", "max_depth": 6}})
    return np.array(mi.render(scene, seed=1))


def _reference(field):
    """Each probe's radiance along its pixel rays in the scene without the spheres, 4 × 4 rays per pixel."""
    mi = _mi()
    import drjit as dr
    scene = mi.load_dict(_scene(mi, False))
    from iblkit.probe.fisheye import fisheye_direction
    T = field.tile
    k = 4
    o = (np.arange(k) + 0.5) / k
    cc, rr = np.meshgrid(np.arange(T), np.arange(T))
    sub = [(cc + a, rr + b) for a in o for b in o]
    frame = field.probe_frame
    out = np.zeros((field.n_j, field.n_i, T, T, 3))
    pos = field.positions()
    for c, r in sub:
        u, v = 2 * c / T - 1, 1 - 2 * r / T
        d = fisheye_direction(u, v)
        ok = np.all(np.isfinite(d), axis=-1)
        dw = np.where(ok[..., None], d, [0, 0, 1]) @ frame.T
        P = np.broadcast_to(pos[:, :, None, None, :], out.shape).reshape(-1, 3)
        D = np.broadcast_to(dw[None, None], out.shape).reshape(-1, 3)
        ray = mi.Ray3f(mi.Point3f(*[mi.Float(P[:, q].astype(np.float32)) for q in range(3)]),
                       mi.Vector3f(*[mi.Float(D[:, q].astype(np.float32)) for q in range(3)]))
        si = scene.ray_intersect(ray)
        Le = si.emitter(scene).eval(si, si.is_valid())
        env = scene.environment().eval(si, ~si.is_valid())
        L = dr.select(si.is_valid(), Le, env)
        val = np.stack([np.array(L.x), np.array(L.y), np.array(L.z)], -1).reshape(out.shape)
        out += np.where(ok[None, None, :, :, None], val, 0.0) / len(sub)
    return out


def test_sphere_array_reproduces_directly_rendered_probes(photo):
    from iblkit.ilf.spheres import assemble_from_sphere_array
    f, rep = assemble_from_sphere_array(photo, n_i=N_I, n_j=N_J, spacing_m=SPACING, sphere_radius_m=RADIUS,
                                        vfov_deg=VFOV, camera=CAM, tile=24)
    # geometry: the recovered probe positions are the sphere centres
    got = f.positions().reshape(-1, 3)
    true = _centres()
    err = np.min(np.linalg.norm(got[:, None] - true[None], axis=2), axis=1)
    assert err.max() < 0.1 * SPACING
    assert np.allclose(f.normal, [0, 1, 0], atol=0.01)
    # the neighbours leave a wide but not full field of view (the chapter: "nearly 160°")
    fovs = np.array([p["unoccluded_fov_deg"] for p in rep["probes"]])
    assert 100 < np.median(fovs) < 180
    ref = _reference(f)
    om = f.solid_angles()
    m = f.mask.reshape(f.n_j, f.tile, f.n_i, f.tile).transpose(0, 2, 1, 3)
    p_got = np.einsum("jiyxc,jiyx,yx->jic", f.tiles(), m, om)
    p_ref = np.einsum("jiyxc,jiyx,yx->jic", ref, m, om)
    ratio = p_got.sum(-1) / p_ref.sum(-1)
    assert np.all(np.abs(ratio - 1) < 0.03), (ratio.min(), ratio.max())
