"""The composite's files: images, the summary and the figure (plate | irradiance | albedo | composite)."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np


def write_composite_outputs(res, out_dir: str | os.PathLike, *, figure: bool = True) -> dict:
    """Write composite.exr/.png, albedo.exr, irradiance.exr, object_mask.exr, the out-of-range mask,
    the two renders, composite.json and the figure plate | irradiance | albedo | composite."""
    from iblkit.io import tonemap_srgb, write_image, write_json
    from iblkit.io.preview import auto_exposure
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {}

    def put(role, name, arr, **kw):
        p = out / name
        write_image(p, arr, **kw)
        paths[role] = str(p)

    ev = auto_exposure(res.plate)
    put("composite", "composite.exr", res.composite)
    put("preview", "composite.png", tonemap_srgb(res.composite, ev))
    a = np.concatenate([res.albedo, res.coverage[..., None]], -1)
    put("albedo", "albedo.exr", a)
    put("irradiance", "irradiance.exr", np.concatenate([res.irradiance, res.coverage[..., None]], -1))
    put("object_mask", "object_mask.exr", res.object_mask[..., None])
    put("albedo_out_of_range", "albedo_out_of_range.png",
        np.repeat(res.albedo_range.mask[..., None].astype(np.float32), 3, -1))
    if res.relnoise is not None:
        # float32: (A − B)/(A + B) is unbounded where a differential composite's halves straddle 0
        # (a dark local-scene pixel), beyond half float's 65504
        put("relnoise", "composite_relnoise.exr", res.relnoise)
    put("render_with", "render_with_objects.exr", res.render_with)
    put("render_without", "render_without_objects.exr", res.render_without)
    if figure:
        p = out / "composite_figure.png"
        composite_figure(p, res.plate, res.irradiance, res.albedo, res.composite, res.coverage)
        paths["figure"] = str(p)
    res.outputs = paths
    write_json(out / "composite.json", res.summary())
    paths["summary"] = str(out / "composite.json")
    res.outputs = paths
    return paths


def composite_figure(path, plate, irradiance, albedo, composite, coverage) -> None:
    """Four panels side by side: plate | irradiance | albedo | composite (tone-mapped previews)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from iblkit.io import atomic_output, tonemap_srgb
    from iblkit.io.preview import auto_exposure, srgb_encode
    ev = auto_exposure(plate)
    cov = coverage > 0
    e_ev = auto_exposure(irradiance, mask=cov) if cov.any() else 0.0
    panels = [("plate", tonemap_srgb(plate, ev)), ("irradiance E (local scene)", tonemap_srgb(irradiance, e_ev)),
              ("albedo ρ = πL/E (magenta: outside [0, 1])", None), ("composite", tonemap_srgb(composite, ev))]
    alb = srgb_encode(np.clip(albedo, 0, 1))
    bad = cov & ((albedo > 1) | (albedo < 0)).any(-1)
    alb[bad] = (1.0, 0.0, 1.0)
    panels[2] = (panels[2][0], alb)
    h, w = plate.shape[:2]
    fig, axes = plt.subplots(1, 4, figsize=(16, 16 * h / w / 4 + 0.6), dpi=100)
    for ax, (title, img) in zip(axes, panels):
        ax.imshow(np.clip(img, 0, 1))
        ax.set_title(title, fontsize=9)
        ax.axis("off")
    fig.tight_layout()
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


