"""Denoising (``--denoise``, OIDN): RMSE at 64 spp with and without, against our own converged render.

The reference is iblkit's own renderer at many more samples, not Cycles: against Cycles the
two renderers' differences (the sun disk in the mirror and glass spheres, their caustics,
Cycles' own fireflies) are larger than the 64-spp noise and hide what the denoiser does (our
256-spp render is ~10 % RMSE from Cycles, the 64-spp one ~2 % from ours).

The reference's own noise is taken out of the score: with two independent reference renders
A and B (other seeds, ``--ref-spp`` each) and an image x independent of both,
E[(x − A)(x − B)] = E[(x − μ)²], so

    RMSE(x) = sqrt(mean over pixels and channels of (x − A)(x − B)) / mean(μ)

is the RMSE against the converged image μ without the reference's noise (the plain
RMSE against (A + B)/2 is printed beside it). The sun disk seen in a mirror or glass sphere
(sun-dev's is 10⁵× the plate's mean) would be the whole score: the 0.1 % brightest pixels of
the reference are left out of every region (:func:`glints`).

1. render-xcheck, full frame, 64 spp (seed 1): the plain render; OIDN on the noisy part N only
   with the render's own E and S put back; and ``--denoise`` as shipped (E re-estimated on the
   mirror and glass pixels by the delta-emission pass). Regions: the whole frame, the pixels whose
   first hit is a non-specular surface, and those whose first hit is a mirror or glass.
2. A composite: sun-dev at 1/``--factor`` size (default 4: 160×90, its truth light, as
   tests/composite/test_sun_dev.py), 64 spp, with and without ``denoise``; reference: two composites
   at ``--ref-spp`` with other seeds. Over the pixels the objects affect (the ground and the
   objects apart); and the plate reproduced bit for bit elsewhere.

Run: ``python bench/denoise.py [--ref-spp 512] [--factor 4] [--skip-xcheck] [--skip-composite]``.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

_HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(_HERE))
sys.path.insert(0, str(_HERE.parent / "tests" / "composite"))
from _table import print_table  # noqa: E402

DATA = _HERE.parent / ".." / "shared" / "data" / "synthetic"
SPP = 64


def unbiased_rmse(x, A, B, sel, norm):
    """sqrt(mean((x − A)(x − B))) over *sel* / *norm* (see the module docstring); NaN if negative."""
    m = float(np.mean(((x - A) * (x - B))[sel]))
    return math.sqrt(m) / norm if m >= 0 else float("nan")


def glints(A, B):
    """The 0.1 % brightest pixels of (A + B)/2 (by their largest channel), H×W×3."""
    R = ((A + B) / 2).max(-1)
    return np.repeat((R > np.quantile(R, 0.999))[..., None], 3, axis=-1)


def _rows(images, A, B, regions):
    R = (A + B) / 2
    rows = []
    for name, x in images:
        row = [name]
        for _, sel in regions:
            norm = float(R[sel].mean())
            row += [f"{unbiased_rmse(x, A, B, sel, norm):.4f}",
                    f"{math.sqrt(np.mean(((x - R) ** 2)[sel])) / norm:.4f}"]
        rows.append(row)
    ratio = ["ratio (target ≥ 4)"]
    for k in range(len(regions)):
        a, b = float(rows[0][1 + 2 * k]), float(rows[-1][1 + 2 * k])
        ratio += [f"{a / b:.2f}×", ""]
    rows.append(ratio)
    return rows


def xcheck(ref_spp: int):
    from iblkit.io import read_image
    from iblkit.render import load_scene, render
    from iblkit.render.denoise import GUIDE_AOVS, delta_emission_pass, denoise_split, emission_spp
    sc = load_scene(DATA / "render-xcheck" / "scene.json")
    refs = [render(sc, spp=ref_spp, seed=s, aovs=()).image.astype(np.float64) for s in (101, 102)]
    res = render(sc, spp=SPP, seed=1, aovs=GUIDE_AOVS)
    t = time.perf_counter()
    own = denoise_split(res.image, res.aovs).astype(np.float64)
    t_oidn = time.perf_counter() - t
    t = time.perf_counter()
    E, where = delta_emission_pass(sc, res.aovs, emission_spp(SPP), seed=1)
    t_pass = time.perf_counter() - t
    den = denoise_split(res.image, res.aovs, E).astype(np.float64)
    x = res.image.astype(np.float64)
    w, spec = res.aovs["denoise_weight"], res.aovs["denoise_specular"]
    sel3 = lambda m: np.repeat(m[..., None], 3, axis=-1)  # noqa: E731
    g = ~glints(*refs)
    regions = [("whole frame", g), ("non-specular first hit", sel3(w >= 1.0) & g),
               ("mirror, glass", sel3(spec > 0) & g)]
    head = ["image"] + [f"{r} {k}" for r, _ in regions for k in ("RMSE", "vs (A+B)/2")]
    rows = _rows([("render", x), ("render --denoise", den)], *refs, regions)
    rows.insert(1, _rows([("render", x), ("OIDN on N, the render's own E", own)], *refs, regions)[1])
    print_table(f"render-xcheck 480×270 at {SPP} spp vs iblkit 2 × {ref_spp} spp: relative RMSE "
                f"(render {res.seconds:.1f} s; --denoise adds the delta-emission pass at {emission_spp(SPP)} spp "
                f"over {int(where.sum())} mirror/glass pixels, {t_pass:.1f} s, and OIDN, {t_oidn:.1f} s)", head, rows)
    cyc = read_image(DATA / "render-xcheck" / "cycles_render.exr").astype(np.float64)
    R = (refs[0] + refs[1]) / 2
    print(f"(our reference vs Cycles' 4096 spp, glints out: relative RMSE "
          f"{np.sqrt(np.mean(((R - cyc) ** 2)[g])) / cyc[g].mean():.3f}, "
          f"{np.mean(w >= 1.0):.1%} of the pixels have a non-specular first hit, {np.mean(spec > 0):.1%} a mirror "
          "or glass)")


def composite(ref_spp: int, factor: int = 4, shoot_name: str = "sun-dev"):
    from _fixtures import downsampled_scene, truth_lighting
    from iblkit.composite import composite_scene
    from iblkit.composite.differential import render_difference
    shoot = DATA / shoot_name if (DATA / shoot_name).is_dir() else _HERE / "shoots" / shoot_name
    lighting = truth_lighting(shoot)

    def run(spp, seed, denoise=False):
        cs = downsampled_scene(shoot, factor, lighting)
        cs.seed = seed
        t = time.perf_counter()
        r = composite_scene(cs, None, spp=spp, figure=False, denoise=denoise)
        return r, time.perf_counter() - t

    refs = [run(ref_spp, s)[0].composite.astype(np.float64) for s in (101, 102)]
    plain, t0 = run(SPP, 1)
    den, t1 = run(SPP, 1, denoise=True)
    affected = (render_difference(plain.render_with, plain.render_without) != 0).any(-1) | (plain.object_mask > 0)
    sel = np.repeat(affected[..., None], 3, axis=-1) & ~glints(*refs)
    obj = np.repeat((plain.object_mask > 0)[..., None], 3, axis=-1)
    regions = [("affected", sel), ("ground", sel & ~obj), ("objects", sel & obj)]
    rows = _rows([("composite", plain.composite.astype(np.float64)),
                  ("composite --denoise", den.composite.astype(np.float64))], *refs, regions)
    h, w = plain.plate.shape[:2]
    print_table(f"{shoot_name} composite {w}×{h} at {SPP} spp vs iblkit 2 × {ref_spp} spp, over the {int(affected.sum())} "
                f"pixels the objects affect: relative RMSE (times: {t0:.0f} s, with --denoise {t1:.0f} s)",
                ["image"] + [f"{r} {k}" for r, _ in regions for k in ("RMSE", "vs (A+B)/2")], rows)
    none = (render_difference(den.render_with, den.render_without) == 0).all(-1) & (den.object_mask <= 0)
    same = np.array_equal(den.composite[none], den.plate[none])
    print(f"plate reproduced bit for bit where the objects have no effect (denoised run): {same} "
          f"({int(none.sum())} of {none.size} pixels)")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ref-spp", type=int, default=512, help="samples of each of the two reference renders")
    ap.add_argument("--skip-xcheck", action="store_true")
    ap.add_argument("--skip-composite", action="store_true")
    ap.add_argument("--factor", type=int, default=4, help="the composite at 1/factor of the shoot's size")
    ap.add_argument("--shoot", default="sun-dev", help="sun-dev (shared data) or glass-dev (bench/shoots), same layout")
    a = ap.parse_args(argv)
    if not a.skip_xcheck:
        xcheck(a.ref_spp)
    if not a.skip_composite:
        composite(a.ref_spp, a.factor, a.shoot)


if __name__ == "__main__":
    main()
