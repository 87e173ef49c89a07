"""Compact lights in a field: the depth-corrected lookup at the triangulated light, and interpolation
that respects captured occluders — against exact irradiance from a spherical lamp (made in code)."""
import numpy as np
import pytest

from iblkit.ilf.field import IncidentLightField

LAMP, RADIUS, L_LAMP = np.array([0.5, 0.7, -0.45]), 0.035, 1000.0
N, SPACING, TILE = 20, 0.03, 40          # ilf-dev's grid: a lamp covers about 2 × 2 probe pixels
CARD = np.array([[0.1, 0.15, -0.60], [0.1, 0.15, 0.0], [-0.3, 0.15, 0.0], [-0.3, 0.15, -0.60]])   # y = 0.15


def _mi():
    from iblkit._mitsuba import mitsuba
    mi = mitsuba()
    import drjit as dr
    return mi, dr


def _card_blocks(o, d):
    """Rays o + t d (t > 0) that cross the card (a horizontal quad at y = 0.15, below the lamp)."""
    t = (CARD[0, 1] - o[..., 1]) / np.where(np.abs(d[..., 1]) > 1e-12, d[..., 1], 1e-12)
    x = o[..., 0] + t * d[..., 0]
    z = o[..., 2] + t * d[..., 2]
    return (t > 0) & (x >= CARD[:, 0].min()) & (x <= CARD[:, 0].max()) & (z >= CARD[:, 2].min()) & \
        (z <= CARD[:, 2].max())


def _lamp_hits(o, d):
    oc = o - LAMP
    b = d @ oc
    c = oc @ oc - RADIUS ** 2
    return (b * b - c > 0) & (-b > 0)


def lamp_field(card: bool, sub=32):
    """Probes on y = 0.002 seeing a spherical lamp of radiance L, box-filtered (sub × sub samples per
    pixel in the 5 × 5 pixels around it), optionally behind a captured card."""
    from iblkit.probe.fisheye import fisheye_uv
    xs = (np.arange(N) - (N - 1) / 2) * SPACING
    tiles = np.zeros((N, N, TILE, TILE, 3), np.float32)
    s = (np.arange(5 * sub) + 0.5) / sub
    for j in range(N):
        for i in range(N):
            o = np.array([xs[i], 0.002, xs[j]])
            w = (LAMP - o) / np.linalg.norm(LAMP - o)
            u, v = fisheye_uv(np.array([[w[0], -w[2], w[1]]]), "equidistant", 180.0)
            c0 = min(max(int((u[0] + 1) * TILE / 2) - 2, 0), TILE - 5)
            r0 = min(max(int((1 - v[0]) * TILE / 2) - 2, 0), TILE - 5)
            U, V = np.meshgrid(2 * (c0 + s) / TILE - 1, 1 - 2 * (r0 + s) / TILE)
            rad = np.hypot(U, V)
            th = rad * np.pi / 2
            k = np.where(rad > 1e-9, np.sin(th) / np.maximum(rad, 1e-9), 0.0)
            d = np.stack([k * U, np.cos(th), -k * V], -1)
            hit = _lamp_hits(o, d) & (rad <= 1)
            if card:
                hit &= ~_card_blocks(o[None, None], d)
            tiles[j, i, r0:r0 + 5, c0:c0 + 5] = (hit.reshape(5, sub, 5, sub).mean(axis=(1, 3)) * L_LAMP)[..., None]
    mosaic = np.ascontiguousarray(tiles.transpose(0, 2, 1, 3, 4).reshape(N * TILE, N * TILE, 3))
    return IncidentLightField(origin=(0, 0.002, 0), axis_i=(1, 0, 0), axis_j=(0, 0, 1), normal=(0, 1, 0), n_i=N,
                              n_j=N, spacing=SPACING, mosaic=mosaic)


def _directions(P, n=129, half_deg=10.0):
    """A tangent-plane grid of directions around P → lamp (covers the lamp's image), and dω per direction."""
    a0 = (LAMP - P) / np.linalg.norm(LAMP - P)
    a = np.cross(a0, [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(a0, a)
    g = np.tan(np.radians(np.linspace(-half_deg, half_deg, n)))
    G1, G2 = np.meshgrid(g, g)
    D = a0 + G1.ravel()[:, None] * a + G2.ravel()[:, None] * b
    norm = np.linalg.norm(D, axis=1)
    return D / norm[:, None], (g[1] - g[0]) ** 2 / norm ** 3, a0


def _irradiance(lk, P):
    """E(P) with the normal toward the lamp: quadrature of the lookup over the lamp's neighbourhood."""
    mi, dr = _mi()
    D, dw, nrm = _directions(P)
    n = len(D)
    p = mi.Vector3f(*(mi.Float(np.full(n, x, np.float32)) for x in P))
    d = mi.Vector3f(*(mi.Float(D[:, k].astype(np.float32)) for k in range(3)))
    L = np.array(lk.eval(p, d, mi.Bool(False), mi.Bool(True)).y)
    return float((L * np.clip(D @ nrm, 0, None) * dw).sum())


def _exact(P, card):
    D, dw, nrm = _directions(P, n=801)
    vis = _lamp_hits(P, D)
    if card:
        vis &= ~_card_blocks(P[None], D)
    return float((L_LAMP * vis * np.clip(D @ nrm, 0, None) * dw).sum())


@pytest.fixture(scope="module")
def clear_field():
    return lamp_field(card=False)


def test_a_lamp_above_the_plane_is_read_depth_corrected(clear_field):
    """Above the plane the plane lookup blends four probes' images of a lamp smaller than their pixels
    with weights that change across the lamp's image: its irradiance ripples with the probe spacing
    (here up to ~9 % low). Read at the triangulated lamp, the error stays at the pixels' level."""
    from iblkit.ilf.lookup import IlfLookup
    focus, plane = IlfLookup(clear_field), IlfLookup(clear_field, focus=False)
    assert focus.focus and not plane.focus
    errs_f, errs_p = [], []
    for q0 in (np.array([0.035, 0.002, 0.181]), np.array([0.05, 0.002, 0.17]), np.array([-0.02, 0.002, 0.1])):
        up = (LAMP - q0) / np.linalg.norm(LAMP - q0)
        for t in (0.05, 0.13, 0.25):
            P = q0 + t * up
            ex = _exact(P, card=False)
            errs_f.append(_irradiance(focus, P) / ex - 1)
            errs_p.append(_irradiance(plane, P) / ex - 1)
    errs_f, errs_p = np.abs(errs_f), np.abs(errs_p)
    assert errs_f.max() < 0.025
    assert errs_p.max() > 2 * errs_f.max()


def test_across_a_captured_cards_shadow_edge_only_probes_on_ps_side_are_blended():
    """A card below the lamp (captured: its shadow is in the field) casts an edge across the plane;
    at points above the plane near the edge, interpolating only the probes whose segment to the lamp
    meets the card as p's does follows the exact penumbra closer than blending all four."""
    from iblkit.ilf.geometry import captured_scene
    from iblkit.ilf.lookup import IlfLookup
    f = lamp_field(card=True)
    tri = captured_scene([{"captured": True, "polygon": CARD.tolist()}])
    aware, blind = IlfLookup(f, captured_scene=tri), IlfLookup(f)
    # the card's edge x = 0.1 seen from the lamp falls on y = 0.06 at x ≈ 0.035, with a penumbra
    # about 1.1 cm wide (the lamp's 7 cm × 0.09/0.55), sharper than the probes' 3 cm: points across it
    e_a, e_b, ex_all = [], [], []
    for x in np.linspace(-0.01, 0.08, 10):
        P = np.array([x, 0.06, -0.1])
        ex = _exact(P, card=True)
        ex_all.append(ex)
        e_a.append(_irradiance(aware, P) - ex)
        e_b.append(_irradiance(blind, P) - ex)
    scale = max(ex_all)
    assert min(ex_all) < 0.2 * scale < 0.8 * scale < max(ex_all)      # the points do cross the edge
    rms_a = np.sqrt(np.mean(np.square(e_a))) / scale
    rms_b = np.sqrt(np.mean(np.square(e_b))) / scale
    assert rms_a < 0.7 * rms_b
