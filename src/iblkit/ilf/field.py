"""The incident light field type: a planar grid of hemispherical probes (chapter §6.2.4).

An :class:`IncidentLightField` holds the capture plane Π (origin, two in-plane
axes, the normal light arrives along), the n_i × n_j grid of probe positions

    p(i, j) = origin + (i − (n_i − 1)/2) s_i axis_i + (j − (n_j − 1)/2) s_j axis_j,

and every probe's image in one float32 mosaic (probe (i, j) = rows
[j T, (j + 1) T), columns [i T, (i + 1) T)), each a fisheye of the same
projection (:mod:`iblkit.probe.fisheye`) whose optical axis, image right and
image up are world directions. docs/conventions.md ("Incident light field")
states the layout.

Memory: the mosaic is held once, float32 RGB: 12 n_i n_j T² bytes (ilf-dev:
7.7 MB; the chapter's 32 × 32 probes at 1024² would be 12.9 GB, so
:meth:`IncidentLightField.downsampled` box-filters tiles to a smaller T,
preserving each pixel's power, before rendering).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from iblkit.errors import IblkitError
from iblkit.probe.fisheye import FISHEYE_PROJECTIONS, fisheye_directions, fisheye_solid_angles

ORTHO_TOL = 1e-4


@dataclass
class IncidentLightField:
    """A planar grid of fisheye probes (see the module docstring); world frame, metres, linear radiance."""

    origin: np.ndarray            # (3,) centre of the grid on the plane
    axis_i: np.ndarray            # (3,) unit, direction of increasing i
    axis_j: np.ndarray            # (3,) unit, direction of increasing j
    normal: np.ndarray            # (3,) unit, the side of the plane the recorded light comes from
    n_i: int
    n_j: int
    spacing: tuple                # (s_i, s_j) metres
    mosaic: np.ndarray            # (n_j T, n_i T, 3) float32
    projection: str = "equidistant"
    fov_deg: float = 180.0
    optical_axis: np.ndarray = None   # (3,) world direction of the image centre (default: normal)
    image_right: np.ndarray = None    # (3,) world direction of +u (default: axis_i)
    image_up: np.ndarray = None       # (3,) world direction of +v (default: −axis_j)
    mask: np.ndarray | None = None    # (n_j T, n_i T) bool, False = no data (occluded), or None
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        self.origin = np.asarray(self.origin, np.float64).reshape(3)
        for k in ("axis_i", "axis_j", "normal"):
            setattr(self, k, np.asarray(getattr(self, k), np.float64).reshape(3))
        if self.optical_axis is None:
            self.optical_axis = self.normal.copy()
        if self.image_right is None:
            self.image_right = self.axis_i.copy()
        if self.image_up is None:
            self.image_up = -self.axis_j.copy()
        for k in ("optical_axis", "image_right", "image_up"):
            setattr(self, k, np.asarray(getattr(self, k), np.float64).reshape(3))
        if np.isscalar(self.spacing):
            self.spacing = (float(self.spacing), float(self.spacing))
        self.spacing = tuple(float(s) for s in self.spacing)
        self.n_i, self.n_j = int(self.n_i), int(self.n_j)

    # ------------------------------------------------------------------ geometry
    @property
    def tile(self) -> int:
        return self.mosaic.shape[0] // self.n_j

    @property
    def probe_frame(self) -> np.ndarray:
        """3×3 matrix whose columns are image right, image up, optical axis (local → world)."""
        return np.stack([self.image_right, self.image_up, self.optical_axis], axis=1)

    def positions(self) -> np.ndarray:
        """World positions of the probes, (n_j, n_i, 3)."""
        a = (np.arange(self.n_i) - (self.n_i - 1) / 2.0) * self.spacing[0]
        b = (np.arange(self.n_j) - (self.n_j - 1) / 2.0) * self.spacing[1]
        return (self.origin[None, None, :] + a[None, :, None] * self.axis_i[None, None, :]
                + b[:, None, None] * self.axis_j[None, None, :])

    def probe(self, i: int, j: int) -> np.ndarray:
        """The image of probe (i, j), (T, T, 3) (a view of the mosaic)."""
        T = self.tile
        return self.mosaic[j * T:(j + 1) * T, i * T:(i + 1) * T]

    def tiles(self) -> np.ndarray:
        """All probe images as (n_j, n_i, T, T, 3) (a view of the mosaic)."""
        T = self.tile
        return self.mosaic.reshape(self.n_j, T, self.n_i, T, 3).transpose(0, 2, 1, 3, 4)

    def local_directions(self) -> tuple[np.ndarray, np.ndarray]:
        """Pixel-centre directions in the probe frame (T, T, 3) and the inside-the-field mask (T, T)."""
        return fisheye_directions(self.tile, self.projection, self.fov_deg)

    def world_directions(self) -> tuple[np.ndarray, np.ndarray]:
        """Pixel-centre directions in the world frame (T, T, 3) and the inside mask (T, T)."""
        d, inside = self.local_directions()
        return d @ self.probe_frame.T, inside

    def solid_angles(self) -> np.ndarray:
        """Solid angle (sr) of each tile pixel, (T, T) (the same for every probe)."""
        return fisheye_solid_angles(self.tile, self.projection, self.fov_deg)

    def irradiance(self, normal=None) -> np.ndarray:
        """Irradiance E = Σ L cos θ Ω of every probe onto a surface of *normal* (default: the plane's), (n_j, n_i, 3).

        Pixels masked as no data count as zero.
        """
        n = self.normal if normal is None else np.asarray(normal, np.float64)
        d, inside = self.world_directions()
        w = np.clip(d @ n, 0.0, None) * self.solid_angles() * inside
        t = self.tiles()
        if self.mask is not None:
            T = self.tile
            m = self.mask.reshape(self.n_j, T, self.n_i, T).transpose(0, 2, 1, 3)
            return np.einsum("jiyxc,jiyx,yx->jic", t, m.astype(np.float32), w.astype(np.float32))
        return np.einsum("jiyxc,yx->jic", t, w.astype(np.float32))

    def nearest_probe(self, point) -> tuple[int, int]:
        """(i, j) of the probe nearest to *point* (projected onto the plane)."""
        q = np.asarray(point, np.float64) - self.origin
        a = q @ self.axis_i / self.spacing[0] + (self.n_i - 1) / 2.0
        b = q @ self.axis_j / self.spacing[1] + (self.n_j - 1) / 2.0
        return int(np.clip(np.rint(a), 0, self.n_i - 1)), int(np.clip(np.rint(b), 0, self.n_j - 1))

    def downsampled(self, tile: int) -> "IncidentLightField":
        """The same field with tiles box-filtered to *tile* px (T must be a multiple); power is preserved.

        Each new pixel is the solid-angle-weighted mean of the k × k pixels it covers.
        """
        T = self.tile
        if tile >= T:
            return self
        if T % tile:
            raise IblkitError(f"tile size {T} px is not a multiple of {tile}")
        k = T // tile
        om = self.solid_angles()
        t = self.tiles().astype(np.float64) * om[None, None, :, :, None]
        t = t.reshape(self.n_j, self.n_i, tile, k, tile, k, 3).sum(axis=(3, 5))
        small = replace(self, mosaic=None, mask=None)
        # divide by the coarse pixels' own solid angle, so Σ L Ω (with this field's solid angles) is kept
        om_new = fisheye_solid_angles(tile, self.projection, self.fov_deg)
        with np.errstate(invalid="ignore", divide="ignore"):
            L = np.where((om_new > 0)[None, None, :, :, None], t / om_new[None, None, :, :, None], 0.0)
        small.mosaic = np.ascontiguousarray(L.transpose(0, 2, 1, 3, 4).reshape(self.n_j * tile, self.n_i * tile, 3),
                                            dtype=np.float32)
        return small

    def probe_latlong(self, i: int, j: int, height: int = 128) -> np.ndarray:
        """Probe (i, j) as a world-frame lat-long map (iblkit convention, H × 2H, float32), bilinear;
        directions outside its field are 0. For using one probe as a distant map."""
        from iblkit import probe
        from iblkit.probe.fisheye import fisheye_uv
        d, _ = probe.directions("latlong", height, 2 * height)
        loc = d @ self.probe_frame
        u, v = fisheye_uv(loc.reshape(-1, 3), self.projection, self.fov_deg)
        T = self.tile
        img = self.probe(i, j).astype(np.float64)
        valid = np.ones((T, T)) if self.mask is None else \
            self.mask[j * T:(j + 1) * T, i * T:(i + 1) * T].astype(np.float64)
        c = (u + 1) * T / 2 - 0.5
        r = (1 - v) * T / 2 - 0.5
        ok = np.isfinite(c) & (u * u + v * v <= 1.0)
        c, r = np.where(ok, c, 0), np.where(ok, r, 0)
        c0, r0 = np.floor(c).astype(int), np.floor(r).astype(int)
        acc = np.zeros((len(c), 3))
        wsum = np.zeros(len(c))
        for dc, dr in ((0, 0), (1, 0), (0, 1), (1, 1)):
            cc, rr = c0 + dc, r0 + dr
            w = (1 - np.abs(c - cc)) * (1 - np.abs(r - rr))
            inb = (cc >= 0) & (cc < T) & (rr >= 0) & (rr < T)
            cc, rr = np.clip(cc, 0, T - 1), np.clip(rr, 0, T - 1)
            from iblkit.probe.fisheye import fisheye_pixel_uv
            pu, pv = fisheye_pixel_uv(T)
            w = np.where(inb, w * valid[rr, cc] * (pu[rr, cc] ** 2 + pv[rr, cc] ** 2 <= 1.0), 0.0)
            acc += w[:, None] * img[rr, cc]
            wsum += w
        out = np.where((ok & (wsum > 1e-8))[:, None], acc / np.maximum(wsum, 1e-8)[:, None], 0.0)
        return out.reshape(height, 2 * height, 3).astype(np.float32)

    @property
    def nbytes(self) -> int:
        return int(self.mosaic.nbytes + (self.mask.nbytes if self.mask is not None else 0))


def check_field(f: IncidentLightField, src=None) -> None:
    """Raise :class:`IblkitError` naming *src* for a field that cannot be right.

    Axes and the probe frame must be orthonormal, the normal orthogonal to both axes, the grid at
    least 1 × 1 with positive spacing, the mosaic (n_j T, n_i T, 3) with square tiles, and the
    radiance finite and non-negative.
    """
    if f.projection not in FISHEYE_PROJECTIONS:
        raise IblkitError(f"probe projection '{f.projection}' is not a fisheye ({', '.join(FISHEYE_PROJECTIONS)})",
                          path=src, hint="convert mirror-ball or lat-long probes with iblkit ilf assemble")
    if not 0 < f.fov_deg <= 360:
        raise IblkitError(f"fisheye field of view {f.fov_deg}° is not in (0, 360]", path=src)
    _orthonormal(("axis_i", "axis_j", "normal"), (f.axis_i, f.axis_j, f.normal), "plane", src)
    _orthonormal(("image_right", "image_up", "optical_axis"), (f.image_right, f.image_up, f.optical_axis),
                 "projection", src)
    if f.n_i < 1 or f.n_j < 1:
        raise IblkitError(f"grid {f.n_i} × {f.n_j}: needs at least one probe", path=src)
    if min(f.spacing) <= 0 or not np.all(np.isfinite(f.spacing)):
        raise IblkitError(f"grid spacing {f.spacing} m must be positive", path=src)
    m = f.mosaic
    if m.ndim != 3 or m.shape[2] != 3:
        raise IblkitError(f"mosaic must be RGB (H, W, 3), got shape {m.shape}", path=src)
    if m.shape[0] % f.n_j or m.shape[1] % f.n_i or m.shape[0] // f.n_j != m.shape[1] // f.n_i:
        raise IblkitError(f"mosaic {m.shape[1]} × {m.shape[0]} px is not a {f.n_i} × {f.n_j} grid of square tiles",
                          path=src)
    bad = ~np.isfinite(m)
    if bad.any():
        raise IblkitError(f"{int(bad.sum())} radiance values are NaN or infinite", path=src,
                          hint="radiance must be finite; re-export the mosaic")
    neg = m < 0
    if neg.any():
        raise IblkitError(f"{int(neg.sum())} radiance values are negative (smallest {float(m.min()):.4g})", path=src,
                          hint="radiance must be ≥ 0 (linear light); clip or re-export the mosaic")


def _orthonormal(names, vecs, where, src):
    for n, v in zip(names, vecs):
        if not np.all(np.isfinite(v)) or abs(np.linalg.norm(v) - 1.0) > ORTHO_TOL:
            raise IblkitError(f"{where}.{n} = {np.round(v, 6).tolist()} is not a unit vector", path=src,
                              hint="the plane axes and the normal must be orthonormal")
    for a in range(3):
        for b in range(a + 1, 3):
            c = float(vecs[a] @ vecs[b])
            if abs(c) > ORTHO_TOL:
                raise IblkitError(f"{where}.{names[a]} and {where}.{names[b]} are not orthogonal (dot {c:.3g})",
                                  path=src, hint="the plane axes and the normal must be orthonormal")
