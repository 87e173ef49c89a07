"""Incident light fields (chapter §6.2.4): capture, store, render.

* :class:`IncidentLightField` — the plane, the probe grid and every probe's fisheye image;
* :func:`read_ilf` / :func:`write_ilf` — the manifest + mosaic layout (docs/conventions.md);
* :func:`assemble_from_positions` — a folder of probe images with a CSV of positions (or brackets);
* :func:`assemble_from_sphere_array` — one photograph of an array of mirrored spheres;
* :class:`IlfLookup` / :func:`lookups` — the renderer's light lookup for ``"environment": {"ilf": …}``.
"""
from __future__ import annotations

import numpy as np

from iblkit.ilf.capture import assemble_from_positions, grid_from_positions, read_positions_csv
from iblkit.ilf.field import IncidentLightField, check_field
from iblkit.ilf.manifest import read_ilf, read_manifest, write_ilf, write_probe_folder
from iblkit.ilf.spheres import assemble_from_sphere_array


def captured_in(manifest, obj: dict) -> bool:
    """Whether a scene object (mesh arrays or a vertex list) lies wholly on the light side of the ILF's plane.

    Such geometry was present when the field was captured (a card, a wall): its shadow and its look are
    in the recorded light, so a render lit by the field lets only camera rays see it. Geometry below
    the plane (the table) is real local geometry: the light it reflects up is not in the field.
    """
    g = read_manifest(manifest)
    mesh = obj.get("mesh")
    if isinstance(mesh, dict) and "vertices" in mesh:
        V = np.asarray(mesh["vertices"], np.float64).reshape(-1, 3)
    elif "polygon" in obj:
        V = np.asarray(obj["polygon"], np.float64).reshape(-1, 3)
    else:
        return False
    n = g["normal"] / np.linalg.norm(g["normal"])
    return bool(len(V) and np.all((V - g["origin"]) @ n > 0))


def lookups(env: dict, spec: dict) -> list:
    """The renderer's factory for ILF environments (see :func:`iblkit.ilf.lookup.lookups`)."""
    from iblkit.ilf.lookup import lookups as _lookups
    return _lookups(env, spec)


__all__ = ["IncidentLightField", "assemble_from_positions", "assemble_from_sphere_array", "captured_in",
           "check_field", "grid_from_positions", "lookups", "read_ilf", "read_manifest", "read_positions_csv",
           "write_ilf", "write_probe_folder"]
