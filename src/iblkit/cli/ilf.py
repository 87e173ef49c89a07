"""``iblkit ilf``: build an incident light field (chapter §6.2.4), or unpack one into a probe folder.

    iblkit ilf assemble --positions probes/positions.csv --projection equidistant --out ilf.json
    iblkit ilf assemble --spheres array.exr --grid 12x12 --spacing 0.0254 --radius 0.0127 --vfov 40 \\
        --camera-position 0,0.6,0.2 --look-at 0,0,0 --out ilf.json
    iblkit ilf folder ilf.json probes/

Input formats: docs/ilf.md; the manifest + mosaic layout written: docs/conventions.md.
"""
from __future__ import annotations

from pathlib import Path

from iblkit.cli import add_output_flags, report
from iblkit.errors import IblkitError


def _vec3(text, flag):
    try:
        v = [float(x) for x in str(text).split(",")]
    except ValueError:
        v = []
    if len(v) != 3:
        raise IblkitError(f"{flag} must be three comma-separated numbers, got {text!r}")
    return v


def register(subparsers) -> None:
    p = subparsers.add_parser("ilf", help="incident light fields: assemble from captures, unpack to a folder",
                              description="Build an incident light field (a planar grid of fisheye probes, "
                                          "chapter §6.2.4) from a folder of probe images with a CSV of positions "
                                          "(brackets allowed), or from one photograph of a mirrored-sphere array; "
                                          "or write an ILF's probes as a folder (docs/ilf.md).")
    sub = p.add_subparsers(dest="ilf_command", metavar="ACTION")
    a = sub.add_parser("assemble", help="build ilf.json + mosaic from a capture")
    src = a.add_mutually_exclusive_group(required=True)
    src.add_argument("--positions", metavar="CSV", help="CSV with columns file,x,y,z[,exposure_s] (world frame, m)")
    src.add_argument("--spheres", metavar="HDR", help="one HDR photograph of an array of mirrored spheres")
    a.add_argument("--out", required=True, help="the manifest to write (the mosaic goes beside it)")
    a.add_argument("--projection", default="equidistant",
                   help="--positions: the probe images' projection: equidistant | equisolid (fisheye along the "
                        "plane normal) | mirrorball | angular | latlong (world-frame maps, resampled)")
    a.add_argument("--convention", help="--positions: lat-long convention of latlong probes (default iblkit)")
    a.add_argument("--fov", type=float, default=180.0, help="fisheye field of view in degrees (default 180)")
    a.add_argument("--right", default="1,0,0", help="world direction of fisheye image right (default 1,0,0)")
    a.add_argument("--up", default="0,0,-1", help="world direction of fisheye image up (default 0,0,-1)")
    a.add_argument("--tile", type=int, help="tile size in px for resampled probes (default: half the input's "
                                            "height; --spheres: 32)")
    a.add_argument("--grid", metavar="NIxNJ", help="--spheres: spheres per row × per column in the photograph")
    a.add_argument("--spacing", type=float, help="--spheres: centre-to-centre spacing (m)")
    a.add_argument("--radius", type=float, help="--spheres: sphere radius (m)")
    a.add_argument("--vfov", type=float, help="--spheres: the camera's vertical field of view (degrees)")
    a.add_argument("--camera-position", help="--spheres: camera position x,y,z in the world (default 0,0,0)")
    a.add_argument("--look-at", help="--spheres: a point the camera looks at (default 0,0,-1)")
    a.add_argument("--camera-up", default="0,1,0", help="--spheres: the camera's up (default 0,1,0)")
    a.add_argument("--reflectivity", default="1", help="--spheres: mirror reflectance, r or r,g,b (default 1)")
    a.add_argument("--threshold", type=float, help="--spheres: blob threshold (default 5 %% of the median)")
    add_output_flags(a)
    a.set_defaults(func=run_assemble)
    fo = sub.add_parser("folder", help="write an ILF's probes as one image each + positions.csv")
    fo.add_argument("manifest", help="ilf.json")
    fo.add_argument("folder", help="output folder")
    add_output_flags(fo)
    fo.set_defaults(func=run_folder)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def _check_out(out: Path, inputs):
    """Before any work: a .json manifest in an existing folder, neither it nor its mosaic an input."""
    from iblkit.cli import _args
    _args.check_suffix(out, (".json",), "--out", "manifest")
    _args.check_outputs(files={"--out": out, "--out (mosaic)": out.with_name(f"{out.stem}_mosaic.exr")},
                        inputs=inputs)


def run_assemble(args) -> int:
    from iblkit.ilf import write_ilf
    out = Path(args.out)
    _check_out(out, [args.positions, args.spheres])
    if args.positions:
        from iblkit.ilf import assemble_from_positions
        f = assemble_from_positions(args.positions, args.projection, fov_deg=args.fov,
                                    image_right=_vec3(args.right, "--right"), image_up=_vec3(args.up, "--up"),
                                    tile=args.tile, convention=args.convention)
        extra = {}
    else:
        for k in ("grid", "spacing", "radius", "vfov"):
            if getattr(args, k) is None:
                raise IblkitError(f"--spheres needs --{k}")
        try:
            ni, nj = (int(x) for x in args.grid.lower().split("x"))
        except ValueError:
            raise IblkitError(f"--grid must look like 12x12, got {args.grid!r}") from None
        from iblkit.ilf import assemble_from_sphere_array
        from iblkit.io import read_image
        cam = None
        if args.camera_position or args.look_at:
            cam = {"position": _vec3(args.camera_position or "0,0,0", "--camera-position"),
                   "look_at": _vec3(args.look_at or "0,0,-1", "--look-at"), "up": _vec3(args.camera_up, "--camera-up")}
        refl = [float(x) for x in args.reflectivity.split(",")]
        f, extra = assemble_from_sphere_array(read_image(args.spheres, normalize=False), n_i=ni, n_j=nj,
                                              spacing_m=args.spacing, sphere_radius_m=args.radius,
                                              vfov_deg=args.vfov, camera=cam, tile=args.tile or 32,
                                              reflectivity=refl if len(refl) == 3 else refl[0],
                                              threshold=args.threshold, src=args.spheres)
    write_ilf(f, out)
    summary = {"manifest": str(out), "grid": [f.n_i, f.n_j], "spacing_m": list(f.spacing), "tile_px": f.tile,
               "origin": f.origin.tolist(), "normal": f.normal.tolist(), "bytes_float32": f.nbytes, **extra}
    fov = extra.get("unoccluded_fov_deg")
    line = (f"wrote {out}: {f.n_i} × {f.n_j} probes, spacing {f.spacing[0]:.4g} × {f.spacing[1]:.4g} m, "
            f"{f.tile} px tiles" + (f"; unoccluded field of view ≥ {fov['min']:.1f}° (median {fov['median']:.1f}°)"
                                    if fov else ""))
    report(args, summary, line)
    return 0


def run_folder(args) -> int:
    from iblkit.cli import _args
    from iblkit.ilf import read_ilf, write_probe_folder
    f = read_ilf(args.manifest)                       # a bad field stops here, before any output
    _args.check_outputs(folders={"folder": args.folder}, inputs=[args.manifest])
    csv = write_probe_folder(f, args.folder)
    report(args, {"positions": str(csv), "probes": f.n_i * f.n_j},
           f"wrote {f.n_i * f.n_j} probes and {csv}")
    return 0
