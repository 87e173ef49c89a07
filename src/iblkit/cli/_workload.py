"""What a run will cost, said before it starts; runaway runs refused (docs/cli.md, "Workload limit").

Each estimate is a lower bound built from the workload (pixels × samples,
output pixels × sub-samples, points × clusters) and deliberately optimistic
rates, so a refusal means that even the optimistic run would be over the
limit:

* over :data:`TIME_LIMIT_S` (1 hour) or over :data:`MEMORY_SHARE` (75 %) of the
  memory available now: refused unless ``--force``;
* over the machine's whole memory: refused, ``--force`` or not (it cannot run).

Runs estimated over :data:`ANNOUNCE_S` seconds print the estimate on stderr
(unless ``--quiet``/``--json``).
"""
from __future__ import annotations

import os
import sys
from dataclasses import dataclass

from iblkit.errors import IblkitError

TIME_LIMIT_S = 3600.0
MEMORY_SHARE = 0.75
ANNOUNCE_S = 10.0

#: Optimistic rates (per CPU core) the estimates divide by: path-traced samples per second (measured on a
#: shared 2-core machine: 0.2 M/s per core for a 128² diffuse sphere under an environment, 256 spp), resampled
#: sub-samples per second (measured: 0.15 M/s per core, lat-long 256×512 → cube 256), point-to-cluster
#: queries per second (k-means of a 256×512 map into 8192 or 32768 lights: about 5 s, estimated 6 s and 9 s).
#: The first two are several times what was measured, so those estimates are lower bounds.
RENDER_SAMPLES_PER_S = 2.0e6
RESAMPLE_SAMPLES_PER_S = 2.0e6
KMEANS_QUERIES_PER_S = 2.0e7
#: Bytes a render keeps per pixel (film, AOVs, the float32 result and its copies) and per sample in
#: flight (Dr.Jit's wavefront state for one pass).
RENDER_BYTES_PER_PIXEL = 96
RENDER_BYTES_PER_SAMPLE = 48


@dataclass
class Workload:
    """An estimate: what is done, in seconds and bytes (lower bounds)."""

    what: str
    seconds: float
    bytes: float
    flag: str  # the flag to change to shrink the run

    def text(self) -> str:
        return f"{self.what}: about {_duration(self.seconds)} and {_size(self.bytes)} of memory"


def _duration(s: float) -> str:
    if s < 90:
        return f"{s:.0f} s"
    if s < 5400:
        return f"{s / 60:.0f} min"
    if s < 2 * 86400:
        return f"{s / 3600:.1f} h"
    if s < 2 * 365 * 86400:
        return f"{s / 86400:.0f} days"
    return f"{s / (365 * 86400):.3g} years"


def _size(b: float) -> str:
    for unit, k in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if b >= k:
            return f"{b / k:.3g} {unit}"
    return f"{b / 1e3:.3g} kB"


def cores() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def memory() -> tuple[float, float]:
    """(available, total) bytes of memory now (from /proc/meminfo; psutil-free)."""
    avail = total = None
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                k, v = line.split(":", 1)
                if k == "MemAvailable":
                    avail = float(v.split()[0]) * 1024
                elif k == "MemTotal":
                    total = float(v.split()[0]) * 1024
    except OSError:
        pass
    if total is None:
        try:
            total = float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
        except (ValueError, OSError, AttributeError):
            total = float("inf")
    return (avail if avail is not None else total), total


def check(w: Workload, args) -> Workload:
    """Refuse *w* past the limits (see the module docstring); announce a long run. Returns *w*."""
    force = bool(getattr(args, "force", False))
    avail, total = memory()
    if w.bytes > total:
        raise IblkitError(f"too large for this machine: {w.text()}, more than its {_size(total)} of memory",
                          path=w.flag, hint=f"make it smaller ({w.flag})")
    over = []
    if w.seconds > TIME_LIMIT_S:
        over.append(f"over {TIME_LIMIT_S / 3600:g} hour on {cores()} cores")
    if w.bytes > MEMORY_SHARE * avail:
        over.append(f"over {MEMORY_SHARE:.0%} of the {_size(avail)} of memory available")
    if over and not force:
        raise IblkitError(f"{w.text()} ({', '.join(over)})", path=w.flag,
                          hint=f"make it smaller ({w.flag}), or pass --force to run it anyway")
    if (w.seconds > ANNOUNCE_S or over) and not (getattr(args, "quiet", False) or getattr(args, "json", False)):
        print(f"iblkit: estimate: {w.text()}", file=sys.stderr)
    return w


def render_workload(width: int, height: int, spp: int, *, renders: float = 1.0, flag: str = "--spp",
                    pass_spp: int = 16) -> Workload:
    """A path-traced render of width × height pixels at *spp* (times *renders* renders of that size)."""
    npix = float(width) * float(height)
    samples = npix * float(spp) * renders
    per_pass = max(min(float(spp), max(pass_spp, (1 << 22) / max(npix, 1.0))), 1.0) * npix
    return Workload(what=f"{int(width)}×{int(height)} px at {int(spp)} spp"
                         + (f" ({renders:g} renders)" if renders != 1 else ""),
                    seconds=samples / (RENDER_SAMPLES_PER_S * cores()),
                    bytes=npix * RENDER_BYTES_PER_PIXEL + min(per_pass, npix * spp) * RENDER_BYTES_PER_SAMPLE,
                    flag=flag)


def resample_workload(out_pixels: float, channels: int, supersample: int | None, *, flag: str = "--size") -> Workload:
    """A panorama resampled to *out_pixels* (K×K sub-samples each; automatic K taken as 2)."""
    k = supersample or 2
    return Workload(what=f"{out_pixels / 1e6:.3g} Mpx output, {k}×{k} sub-samples",
                    seconds=out_pixels * k * k / (RESAMPLE_SAMPLES_PER_S * cores()),
                    # output, its mask and directions (float64 xyz), one float32 copy while writing
                    bytes=out_pixels * (channels * 4 * 2 + 1 + 24), flag=flag)


def kmeans_workload(pixels: float, count: int, iterations: int = 30) -> Workload:
    """k-means of *pixels* directions into *count* clusters (median-cut seeding + Lloyd iterations)."""
    import math
    queries = pixels * iterations * max(1.0, math.log2(max(count, 2)))
    return Workload(what=f"k-means of {pixels / 1e6:.3g} Mpx into {count} lights",
                    seconds=queries / KMEANS_QUERIES_PER_S + count * 1e-4,
                    bytes=pixels * 64 + count * 1e3, flag="--count")
