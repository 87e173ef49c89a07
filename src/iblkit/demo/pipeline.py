"""The demo pipeline: make (or take) a shoot, then assemble → sun → composite.

Every step calls the public API of its stage, exactly as a user script would.
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

import numpy as np


def _rel(p: Path) -> str:
    try:
        return str(p.resolve().relative_to(Path.cwd()))
    except ValueError:
        return str(p)


def run_demo(out: str | Path, *, shoot: str | Path | None = None, spp: int | None = None, seed: int = 7,
             say: Callable[[str], None] = print) -> dict:
    """Run the demo into *out*; return a summary dict (what was written and measured)."""
    from iblkit.capture import assemble_shoot
    from iblkit.io import write_image, write_preview
    from iblkit.probe import resample

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    summary: dict = {"out": str(out)}
    t0 = time.perf_counter()
    if shoot is None:
        from iblkit.demo.synthetic import make_local_scene, make_shoot
        shoot = make_shoot(out / "shoot", seed=seed)
        make_local_scene(shoot, seed=seed)
        say(f"synthesised a sunlit shoot (mirror-ball + gray-sphere brackets, plate, local scene) in {_rel(shoot)}/")
    shoot = Path(shoot)
    summary["shoot"] = str(shoot)

    # 1. capture: HDR assembly + radiometric calibration
    sh = assemble_shoot(shoot)
    probe = sh.probe_plate_units()
    write_image(out / "probe.exr", probe)
    write_image(out / "never_recorded.png", sh.probe_never_recorded.astype(np.float32))
    n = probe.shape[0]
    latlong = resample(probe, "mirrorball", "latlong", n)
    write_image(out / "probe_latlong.exr", latlong, metadata={"envmap": "latlong"})
    # previews: expose for the sky, not the sun
    recorded = ~sh.probe_never_recorded
    ev = float(np.log2(0.18 / max(np.median(probe[recorded & (probe.sum(-1) > 0)]), 1e-30)))
    write_preview(out / "probe.png", probe, exposure=ev)
    write_preview(out / "probe_latlong.png", latlong, exposure=ev)
    summary["assemble"] = {"probe": str(out / "probe.exr"), "never_recorded_pixels": int(sh.probe_never_recorded.sum()),
                           "size": list(probe.shape[:2])}
    say(f"assembled {len(sh.meta.get('probe_frames', [])) or 'the'} probe brackets → {_rel(out / 'probe.exr')} "
        f"({n}×{n}, plate units), {int(sh.probe_never_recorded.sum())} never-recorded pixels → "
        f"{_rel(out / 'never_recorded.png')}, lat-long → {_rel(out / 'probe_latlong.exr')}, previews *.png")

    # 2. the sun
    from iblkit.sun import recover_sun_from_shoot, write_sun_outputs
    sun = recover_sun_from_shoot(shoot)
    files = write_sun_outputs(sun, out / "sun")
    summary["sun"] = {"found": bool(sun.found), "files": {k: str(v) for k, v in files.items()}}
    if sun.found:
        summary["sun"].update(direction=sun.direction.tolist(), radiance=np.asarray(sun.radiance).tolist(),
                              rms_error=sun.rms_error)
        say(f"sun: direction {np.round(sun.direction, 4).tolist()}, radiance {np.round(sun.radiance, -3).tolist()} "
            f"(plate units), verification RMS {100 * sun.rms_error:.2f} % → {_rel(out / 'sun')}/")
        if sun.truth_check:
            tc = sun.truth_check
            summary["sun"]["truth_check"] = tc
            parts = []
            if tc.get("radiance_ratio") is not None:
                parts.append("radiance / truth = (" + ", ".join(f"{r:.4f}" for r in tc["radiance_ratio"]) + ")")
            if tc.get("direction_error_deg") is not None:
                parts.append(f"direction error {tc['direction_error_deg']:.3f}°")
            if parts:
                say("   vs the shoot's truth: " + ", ".join(parts))
    else:
        say("sun: none found (overcast probe); the probe is used as it is")

    # 3. the composite
    if sh.plate_path is not None and sh.scene_path is not None:
        from iblkit.composite import composite_shoot
        kwargs = {} if spp is None else {"spp": spp}
        res = composite_shoot(shoot, out / "composite", **kwargs)
        summary["composite"] = res.summary() if hasattr(res, "summary") else {"out": str(out / "composite")}
        truth = (getattr(res, "stats", None) or {}).get("truth")
        if truth:
            say(f"   vs the shoot's truth composite: relative RMSE {100 * truth['rel_rmse_image']:.2f} % over the image, "
                f"{100 * truth['rel_rmse_shadow']:.2f} % in the shadows, ground albedo median error "
                f"{100 * truth['albedo_median_rel_error']:.2f} % ({truth['excluded_pixels']} noisy pixels excluded)")
        files = getattr(res, "outputs", None) or {}
        say(f"composite: {_rel(out / 'composite')}/ — " +
            (", ".join(sorted(Path(v).name for v in files.values())) if files else "composite.exr, composite.png"))
    else:
        say("composite: skipped (the shoot has no plate.exr / scene.json)")
    from iblkit.io import write_json
    from iblkit.report import write_report
    write_json(out / "demo.json", summary)  # the run's record: the report finds the shoot folder through it
    summary["report"] = str(write_report(out))
    say(f"report: {_rel(Path(summary['report']))} (open it in a browser)")
    summary["seconds"] = round(time.perf_counter() - t0, 2)
    say(f"done in {summary['seconds']} s; pictures in {_rel(out)}/")
    return summary
