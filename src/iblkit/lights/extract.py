"""The light-extraction pipeline behind ``iblkit lights``: read a probe, make the lights, write them."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from iblkit.errors import IblkitError
from iblkit.lights._common import Lights, check_map, concatenate, map_power
from iblkit.lights.kmeans import kmeans_Cohen2001
from iblkit.lights.median_cut import median_cut_Debevec2005
from iblkit.lights.sources import extract_sources, read_regions_json, threshold_regions
from iblkit.lights.variance import variance_minimization_Viriyothai2009

#: ``--method`` names → functions (radiance, count) → Lights.
METHODS = {
    "median-cut": median_cut_Debevec2005,
    "variance": variance_minimization_Viriyothai2009,
    "kmeans": kmeans_Cohen2001,
}


def sample_lights(radiance, count: int, method: str = "median-cut") -> Lights:
    """Exactly *count* distant lights of a lat-long map by *method* (a key of :data:`METHODS`)."""
    try:
        fn = METHODS[method]
    except KeyError:
        raise IblkitError(f"unknown method {method!r}", path="--method",
                          hint="choose one of: " + ", ".join(METHODS)) from None
    return fn(radiance, count)


@dataclass
class Probe:
    """A probe read for light extraction.

    radiance : (H, W, 3) float64 iblkit lat-long radiance.
    mapping : the format it came in, ``"latlong:iblkit"``, ``"latlong:openexr"``, ``"mirrorball"`` …
    source_shape : (rows, columns) of the image as stored (where ``--regions`` polygons are drawn).
    """

    radiance: np.ndarray
    mapping: str
    source_shape: tuple


def load_latlong(path, fmt: str | None = None, convention: str | None = None) -> Probe:
    """Read a probe and return it as iblkit lat-long radiance (:class:`Probe`).

    *fmt* / *convention* name the probe's format (``iblkit.probe.FORMATS``,
    e.g. ``latlong``, ``mirrorball``, ``cube``, ``openexr`` = ImfEnvmap
    lat-long); None detects it (:func:`iblkit.probe.detect_format`: iblkit's
    tags, OpenEXR ``envmap``, then the aspect ratio). Anything but an iblkit
    lat-long is resampled (power-preserving, :func:`iblkit.probe.resample`).
    """
    from iblkit.io import load_image
    from iblkit.probe import check_shape, detect_format, resample, resolve
    img = load_image(path)
    px = img.pixels
    px = px[:, :, :3] if px.shape[2] >= 3 else np.repeat(px[:, :, :1], 3, axis=2)
    check_map(px, name=str(path))      # NaN / negative / empty before any resampling spreads them
    m = resolve(fmt, convention) if fmt else detect_format(img)
    name = m.fmt + (f":{m.convention}" if m.convention else "")
    check_shape(m.fmt, *px.shape[:2], m.convention)
    if (m.fmt, m.convention) == ("latlong", "iblkit"):
        return Probe(px.astype(np.float64), name, px.shape[:2])
    ll = resample(px, m.fmt, "latlong", src_convention=m.convention, dst_convention="iblkit")
    return Probe(check_map(np.asarray(ll, dtype=np.float64), name=str(path)), name, px.shape[:2])


def regions_to_latlong(labels, mapping: str, h: int, w: int) -> np.ndarray:
    """Region labels drawn on a probe image of *mapping* → labels (h, w) of iblkit's lat-long (nearest pixel)."""
    from iblkit.probe import direction_to_pixel, latlong_directions, parse_mapping
    m = parse_mapping(mapping)
    if (m.fmt, m.convention) == ("latlong", "iblkit") and labels.shape == (h, w):
        return labels
    sh, sw = labels.shape
    x, y = direction_to_pixel(m.fmt, latlong_directions(h, w), sh, sw, m.convention)
    j = np.clip(np.rint(x).astype(np.int64) % sw if m.fmt == "latlong" else np.rint(x).astype(np.int64), 0, sw - 1)
    i = np.clip(np.rint(y).astype(np.int64), 0, sh - 1)
    return labels[i, j]


@dataclass
class Extraction:
    """What :func:`extract_lights` made: the lights, the residual map (sources) and bookkeeping."""

    lights: Lights
    residual: np.ndarray | None
    residual_in_json: bool
    map_power: np.ndarray
    cluster_labels: np.ndarray | None = None

    @property
    def power_error(self) -> float:
        """Largest relative difference per channel between (lights + residual) and the map's power."""
        total = self.lights.total_power
        if self.residual is not None and self.residual_in_json:
            total = total + map_power(self.residual)
        ref = self.map_power
        return float(np.max(np.abs(total - ref) / np.where(ref > 0, ref, 1.0)))


def extract_lights(radiance, *, method: str = "median-cut", count: int | None = None, sources: bool = False,
                   threshold: float | None = None, relative_threshold: float | None = None,
                   regions: str | Path | None = None, regions_mapping: str = "latlong:iblkit",
                   regions_shape: tuple | None = None, fill: str = "harmonic", min_pixels: int = 1,
                   grow: int = 0) -> Extraction:
    """Lights of a lat-long map (H, W, 3): clusters, concentrated sources, or both.

    * neither *sources* nor *regions*: *count* (default 16) lights by *method*;
    * *sources* (threshold, connected components) or *regions* (a regions JSON
      of polygons): one area light per region plus the residual map; with
      *count* as well, the residual is in turn sampled into *count* lights by
      *method* (then the lights stand for the whole map and ``residual_map`` is null).

    *regions* polygons are in pixels of the probe image as stored: give its
    ``regions_mapping`` and ``regions_shape`` (rows, columns) when that was not
    an iblkit lat-long (:class:`Probe` has both).
    """
    for name, v, lo in (("min_pixels", min_pixels, 1), ("grow", grow, 0)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
            raise IblkitError(f"{name} must be an integer ≥ {lo}, got {v!r}")
    a = check_map(radiance)
    total = map_power(a)
    if not sources and regions is None:
        lights = sample_lights(a, 16 if count is None else count, method)
        return Extraction(lights, None, False, total)
    if regions is not None:
        shape = a.shape[:2] if regions_shape is None else tuple(regions_shape)
        labels = regions_to_latlong(read_regions_json(regions, shape), regions_mapping, *a.shape[:2])
    else:
        kw = {} if relative_threshold is None else {"relative": relative_threshold}
        labels = threshold_regions(a, threshold, min_pixels=min_pixels, grow=grow, **kw)
    src, residual = extract_sources(a, labels, fill=fill)
    if count is None:
        return Extraction(src, residual, True, total)
    rest = sample_lights(residual, count, method)
    both = concatenate(src, rest, method=f"sources+{rest.method}")
    return Extraction(both, residual, False, total, cluster_labels=rest.labels)
