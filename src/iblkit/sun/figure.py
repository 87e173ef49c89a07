"""The verification figure of Fig. 6.18: (a) real sphere | (b) rendered sphere | (c) difference."""
from __future__ import annotations

import os

import numpy as np


def write_verification_figure(path: str | os.PathLike, real: np.ndarray, rendered: np.ndarray,
                              mask: np.ndarray, *, rms: float | None = None,
                              rms_block: float | None = None, span: float | None = None) -> None:
    """Write the three-panel PNG atomically.

    (a) and (b) are tone-mapped with the same exposure (the real sphere's
    99th percentile at 0.9); (c) is the signed relative difference (rendered − real)/mean(real),
    averaged over the channels, in false colour (blue: render too dark, red:
    too bright), ±``span`` (default 4× the RMS, at least 2 %).
    """
    import matplotlib
    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from iblkit.io import atomic_output
    from iblkit.io.preview import auto_exposure, tonemap_srgb

    # expose so that the brightest percent of the real sphere sits just below white
    top = float(np.percentile(real[mask].mean(axis=-1), 99)) if mask.any() else 1.0
    ev = float(np.log2(0.9 / top)) if top > 0 else auto_exposure(real, mask=mask)
    a = tonemap_srgb(np.where(mask[..., None], real, 0.0), ev)
    b = tonemap_srgb(np.where(mask[..., None], rendered, 0.0), ev)
    mean = float(real[mask].mean()) if mask.any() else 1.0
    rel = ((rendered - real) / mean).mean(axis=-1)
    rel = np.where(mask, rel, np.nan)
    if span is None:
        span = max(0.02, 4.0 * (rms or float(np.sqrt(np.nanmean(rel ** 2)))))
    fig, axes = plt.subplots(1, 3, figsize=(12, 4.3), dpi=100)
    axes[0].imshow(a)
    axes[0].set_title("(a) real sphere (white-scaled)")
    axes[1].imshow(b)
    axes[1].set_title("(b) incomplete probe + recovered sun")
    cmap = matplotlib.colormaps["RdBu_r"].copy()
    cmap.set_bad("black")
    im = axes[2].imshow(rel, cmap=cmap, vmin=-span, vmax=span)
    title = "(c) (b − a) / mean(a)"
    if rms is not None:
        title += f"\nRMS {100 * rms:.2f} %/px"
        if rms_block is not None:
            title += f", {100 * rms_block:.2f} % on 4×4 means"
    axes[2].set_title(title)
    fig.colorbar(im, ax=axes[2], fraction=0.046, pad=0.04, format=lambda x, _: f"{100 * x:+.1f} %")
    for ax in axes:
        ax.set_xticks([])
        ax.set_yticks([])
    fig.tight_layout()
    with atomic_output(path, suffix=".png") as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
