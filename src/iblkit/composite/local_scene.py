"""The local scene: the surfaces the new objects interact with, projectively texture-mapped (§6.2.2).

Each surface has a *mode* (the chapter's three roles):

* ``albedo`` — Lambertian, its reflectance texture-mapped from the plate by
  projective texture mapping and recovered as plate radiance / irradiance;
  receives shadows, interreflects with the objects.
* ``radiance`` — the chapter's billboard: emissive, showing the plate's
  radiance as recorded, unaffected by the objects (but lighting them).
* ``distant`` — not modelled: left to the light probe.

Projective texture mapping (Segal et al. 1992) is done by *construction of
the mesh*: for planar surfaces (the ground plane, polygons) the mesh
vertices are the back-projections of the plate's pixel corners onto the
plane, so every quad of the mesh is exactly the footprint of one plate
pixel and its texture coordinates are that pixel's corners. The texture is
the plate-grid image itself (albedo for ``albedo`` surfaces, plate radiance
for ``radiance`` ones) looked up with nearest filtering, so a render from the
plate camera reproduces the plate pixel for pixel, with no
perspective-interpolation error (a plane's image is a homography; linear
interpolation of projected coordinates over large triangles is not). General
meshes are subdivided until their projected edges are shorter than a pixel
and get per-vertex projected coordinates.

Texture coordinates are returned in *image* convention: (x / W, y / H), v
down, as the plate's rows; :func:`iblkit.composite.pipeline` converts to the
renderer's convention.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from iblkit.composite.camera import Camera
from iblkit.errors import IblkitError

from iblkit.render.schema.keys import LOCAL_MODES as MODES  # noqa: E402,F401  (albedo, radiance, distant)


@dataclass
class LocalSurface:
    """One surface of the local scene.

    kind : ``plane`` (point, normal, radius, center), ``polygon`` (vertices (N, 3),
        planar, convex or not), or ``mesh`` (vertices (V, 3), faces (F, 3)).
    mode : one of ``albedo``, ``radiance``, ``distant``.
    name : for messages and outputs.
    """

    kind: str
    mode: str = "albedo"
    name: str = "ground"
    point: np.ndarray | None = None
    normal: np.ndarray | None = None
    radius: float | None = None
    center: np.ndarray | None = None
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None
    extra: dict = field(default_factory=dict)


@dataclass
class SurfaceMesh:
    """A tessellated local surface ready to render.

    vertices (V, 3), faces (F, 3) int32, uv (V, 2) in image convention (x/W, y/H),
    normals (V, 3); ``pixel_cover`` (H, W) bool: plate pixels whose whole
    footprint lies on this surface (planar surfaces; None for meshes).
    """

    name: str
    mode: str
    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray
    normals: np.ndarray
    pixel_cover: np.ndarray | None = None
    face_cell: np.ndarray | None = None   # (F,) cell index of each face (planar surfaces)
    cell_rc: np.ndarray | None = None     # (C, 2) grid (row, col) of each cell
    cell_depth: np.ndarray | None = None  # (C,) mean ray parameter of the cell's corners


def drop_hidden_cells(meshes: list[SurfaceMesh]) -> list[SurfaceMesh]:
    """Where two planar surfaces cover the same pixel, keep the cell of the nearer one only.

    The texture of a pixel belongs to the surface the camera sees there; a
    cell hidden behind another local surface would otherwise receive that
    surface's texels.
    """
    planar = [m for m in meshes if m.cell_rc is not None and m.pixel_cover is not None]
    if len(planar) < 2:
        return meshes
    h, w = planar[0].pixel_cover.shape
    best = np.full((h, w), np.inf)
    for m in planar:
        r, c = m.cell_rc[:, 0], m.cell_rc[:, 1]
        np.minimum.at(best, (r, c), m.cell_depth)
    out = []
    for m in meshes:
        if m not in planar:
            out.append(m)
            continue
        r, c = m.cell_rc[:, 0], m.cell_rc[:, 1]
        keep_cell = m.cell_depth <= best[r, c]
        keep_face = keep_cell[m.face_cell]
        cover = np.zeros_like(m.pixel_cover)
        cover[r[keep_cell], c[keep_cell]] = True
        out.append(SurfaceMesh(m.name, m.mode, m.vertices, m.faces[keep_face], m.uv, m.normals, cover,
                               m.face_cell[keep_face], m.cell_rc, m.cell_depth))
    return out


def parse_local_surface(d: dict, where: str, *, base=None, src=None) -> LocalSurface:
    """One entry of the scene file's ``local_scene`` list → :class:`LocalSurface` (checked by the scene schema)."""
    from iblkit.render.schema.objects import local_surface
    return local_surface_from_spec(local_surface(d, base, src, where))


def local_surface_from_spec(v: dict) -> LocalSurface:
    """A validated local surface (:func:`iblkit.render.schema.objects.local_surface`) → :class:`LocalSurface`."""
    s = LocalSurface(kind=v["type"], mode=v["mode"], name=v["name"])
    arr = (lambda x: None if x is None else np.asarray(x, float))
    s.point, s.normal, s.center = arr(v.get("point")), arr(v.get("normal")), arr(v.get("center"))
    s.radius = v.get("radius")
    if v.get("vertices") is not None:
        s.vertices = np.asarray(v["vertices"], float).reshape(-1, 3)
    if v.get("faces") is not None:
        s.faces = np.asarray(v["faces"], np.int64).reshape(-1, 3)
    if v.get("mesh") is not None:
        s.extra["mesh"] = v["mesh"]
    return s


# --- geometry ---------------------------------------------------------------

def _corner_grid(camera: Camera, step: int):
    xs = np.arange(0, camera.width + 1, step, dtype=float)
    ys = np.arange(0, camera.height + 1, step, dtype=float)
    if xs[-1] != camera.width:
        xs = np.r_[xs, camera.width]
    if ys[-1] != camera.height:
        ys = np.r_[ys, camera.height]
    X, Y = np.meshgrid(xs, ys)
    return X, Y


def _plane_basis(n):
    a = np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = np.cross(n, a)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(n, e1)


def _points_in_polygon(p2: np.ndarray, poly2: np.ndarray) -> np.ndarray:
    """Even–odd rule, vectorised over points (N, 2) for one polygon (M, 2)."""
    x, y = p2[:, 0:1], p2[:, 1:2]
    x0, y0 = poly2[:, 0][None], poly2[:, 1][None]
    x1, y1 = np.roll(poly2[:, 0], -1)[None], np.roll(poly2[:, 1], -1)[None]
    with np.errstate(divide="ignore", invalid="ignore"):
        cross = ((y0 > y) != (y1 > y)) & (x < (x1 - x0) * (y - y0) / (y1 - y0) + x0)
    return (np.count_nonzero(cross, axis=1) % 2) == 1


def planar_surface_mesh(camera: Camera, surface: LocalSurface, *, step: int = 1,
                        default_radius: float | None = None, default_center=None) -> SurfaceMesh:
    """Projective texture mapping of the plate onto a plane or polygon, by pixel-footprint tessellation.

    The rays through the plate's pixel corners (every ``step`` pixels) are
    intersected with the surface's plane: X = C + t d with
    t = ((P₀ − C)·n) / (d·n) > 0. A cell (one pixel for step 1) is kept when
    all four corners hit the surface (inside the polygon, or within
    ``radius`` of ``center`` for a plane). Its vertices get the texture
    coordinates of the corners, (x/W, y/H), so the texel of pixel (i, j) is
    exactly the part of the surface that pixel sees.
    """
    C = np.asarray(camera.position, float)
    n = np.asarray(surface.normal, float)
    p0 = np.asarray(surface.point, float)
    side = float(np.dot(C - p0, n))
    if abs(side) < 1e-9:
        raise IblkitError(f"the camera lies in the plane of local surface {surface.name!r}",
                          hint="move the camera or the surface")
    if surface.kind != "plane" and side < 0:
        # a polygon faces the camera (a billboard emits, and is lit, on the camera's side)
        n, side = -n, -side
    if surface.kind == "plane" and side < 0:
        raise IblkitError(f"the camera is below the ground plane {surface.name!r} (normal {n.round(3).tolist()})",
                          hint="flip the ground plane's normal towards the camera, or check the camera position")
    X, Y = _corner_grid(camera, step)
    d = camera.rays(np.stack([X, Y], -1))
    dn = d @ n
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((p0 - C) @ n) / dn
    hit = np.isfinite(t) & (t > 0)
    P = C + np.where(hit[..., None], t[..., None], 0.0) * d
    if surface.kind == "plane":
        radius = surface.radius if surface.radius is not None else default_radius
        center = surface.center if surface.center is not None else default_center
        if radius is not None:
            c = p0 if center is None else np.asarray(center, float)
            c = c - np.dot(c - p0, n) * n  # centre projected into the plane
            hit &= np.linalg.norm(P - c, axis=-1) <= radius
        else:
            # rays nearly parallel to the plane give huge cells at the horizon: without a
            # radius, stop at 1000 × the camera's height above the plane
            hit &= t <= 1000.0 * abs(side)
    else:
        e1, e2 = _plane_basis(n)
        poly2 = np.c_[(surface.vertices - p0) @ e1, (surface.vertices - p0) @ e2]
        q = P.reshape(-1, 3) - p0
        inside = _points_in_polygon(np.c_[q @ e1, q @ e2], poly2).reshape(hit.shape)
        hit &= inside
    cell = hit[:-1, :-1] & hit[1:, :-1] & hit[:-1, 1:] & hit[1:, 1:]
    tc = np.where(hit, t, np.inf)
    depth = 0.25 * (tc[:-1, :-1] + tc[1:, :-1] + tc[:-1, 1:] + tc[1:, 1:])
    return _cells_to_mesh(camera, surface, X, Y, P, cell, n, step, depth)


def _cells_to_mesh(camera, surface, X, Y, P, cell, n, step, depth) -> SurfaceMesh:
    gh, gw = X.shape
    used = np.zeros((gh, gw), bool)
    used[:-1, :-1] |= cell
    used[1:, :-1] |= cell
    used[:-1, 1:] |= cell
    used[1:, 1:] |= cell
    idx = -np.ones((gh, gw), np.int64)
    idx[used] = np.arange(int(used.sum()))
    ci, cj = np.nonzero(cell)
    a, b = idx[ci, cj], idx[ci, cj + 1]
    c, dd = idx[ci + 1, cj], idx[ci + 1, cj + 1]
    # counter-clockwise seen from the camera side of the plane (normal towards the camera)
    faces = np.concatenate([np.stack([a, c, b], 1), np.stack([b, c, dd], 1)]).astype(np.int32)
    V = P[used]
    uv = np.stack([X[used] / camera.width, Y[used] / camera.height], 1)
    # orient faces so that their geometric normal agrees with n
    if len(faces):
        e = np.cross(V[faces[0, 1]] - V[faces[0, 0]], V[faces[0, 2]] - V[faces[0, 0]])
        if np.dot(e, n) < 0:
            faces = faces[:, [0, 2, 1]]
    normals = np.broadcast_to(n, V.shape).copy()
    cover = None
    if step == 1:
        cover = cell.copy()
    else:
        cover = np.zeros((camera.height, camera.width), bool)
        ys = Y[:, 0].astype(int)
        xs = X[0].astype(int)
        for i, j in zip(ci, cj):  # only for step > 1 (coarse previews); cells are few
            cover[ys[i]:ys[i + 1], xs[j]:xs[j + 1]] = True
    nc = len(ci)
    return SurfaceMesh(surface.name, surface.mode, V.astype(np.float64), faces, uv, normals, cover,
                       face_cell=np.r_[np.arange(nc), np.arange(nc)], cell_rc=np.stack([ci, cj], 1),
                       cell_depth=depth[ci, cj])


def subdivided_mesh(camera: Camera, surface: LocalSurface, vertices: np.ndarray, faces: np.ndarray, *,
                    max_edge_px: float = 1.0, max_triangles: int = 4_000_000) -> SurfaceMesh:
    """Projective texture coordinates for a general mesh: midpoint-subdivide, then project each vertex.

    Every triangle is split into 4 (edge midpoints) until the longest
    projected edge is under ``max_edge_px``, so the affine interpolation of
    the projected coordinates inside a triangle is within a small fraction
    of a pixel of the true perspective projection.
    """
    V = np.asarray(vertices, float)
    F = np.asarray(faces, np.int64)
    for _ in range(12):
        xy, z = camera.project(V)
        e = np.max(np.stack([np.linalg.norm(xy[F[:, k]] - xy[F[:, (k + 1) % 3]], axis=1) for k in range(3)]), axis=0)
        e = np.where(np.isfinite(e), e, 0.0)
        if e.max(initial=0.0) <= max_edge_px or 4 * len(F) > max_triangles:
            break
        V, F = _subdivide(V, F)
    xy, z = camera.project(V)
    uv = np.stack([xy[:, 0] / camera.width, xy[:, 1] / camera.height], 1)
    fn = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    vn = np.zeros_like(V)
    for k in range(3):
        np.add.at(vn, F[:, k], fn)
    vn /= np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-30)
    return SurfaceMesh(surface.name, surface.mode, V, F.astype(np.int32), uv, vn, None)


def _subdivide(V, F):
    """One level of midpoint subdivision (shared edges get one midpoint)."""
    edges = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    key = np.sort(edges, axis=1)
    uniq, inv = np.unique(key, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    mid = 0.5 * (V[uniq[:, 0]] + V[uniq[:, 1]])
    m = len(V) + inv
    nf = len(F)
    m01, m12, m20 = m[:nf], m[nf:2 * nf], m[2 * nf:]
    a, b, c = F[:, 0], F[:, 1], F[:, 2]
    F2 = np.concatenate([np.stack([a, m01, m20], 1), np.stack([m01, b, m12], 1),
                         np.stack([m20, m12, c], 1), np.stack([m01, m12, m20], 1)])
    return np.concatenate([V, mid]), F2


def default_ground_extent(object_bounds: list[tuple[np.ndarray, np.ndarray]], plane_point, plane_normal,
                          sun_direction=None) -> tuple[np.ndarray, float]:
    """Centre and radius of the modelled ground patch around the objects.

    The patch must hold everything the objects change on the ground: their
    contact, interreflection (a few object sizes) and shadows, whose length
    is height / tan(sun elevation). Radius = max(4 r, 1.5 × shadow reach + r),
    r the objects' bounding radius, capped at 60 r so that a grazing sun does
    not turn the whole horizon into "ground". Beyond the patch the plane is
    left to the probe (``distant``), which is how the chapter's Fig. 6.20
    uses it; keeping the patch tight also keeps distant scenery that stands
    on the plane (a building's wall seen above the ground) out of it.
    """
    lo = np.min([b[0] for b in object_bounds], axis=0)
    hi = np.max([b[1] for b in object_bounds], axis=0)
    c = 0.5 * (lo + hi)
    n = np.asarray(plane_normal, float)
    n = n / np.linalg.norm(n)
    r = 0.5 * float(np.linalg.norm(hi - lo))
    height = float(np.max([np.dot(b[1] - plane_point, n) for b in object_bounds]))
    reach = 0.0
    if sun_direction is not None:
        s = np.asarray(sun_direction, float)
        s = s / np.linalg.norm(s)
        sin_el = float(np.dot(s, n))
        if sin_el > 1e-3:
            cos_el = math.sqrt(max(1 - sin_el ** 2, 0))
            reach = height * cos_el / sin_el
    radius = min(max(4.0 * r, 1.5 * reach + r), 60.0 * r)
    centre = c - np.dot(c - plane_point, n) * n
    return centre, max(radius, 1e-3)
