"""Rendering: a Mitsuba 3 path tracer for image-based lighting with explicit distant disk lights.

Public API::

    scene  = load_scene("scene.json")          # or a dict (arrays allowed for files)
    result = render(scene, spp=256, seed=0)    # RenderResult(.image, .aovs, ...)
    write_render(result, "render.exr", preview="render.png")

The integrator (``iblpath``, :mod:`iblkit.render.integrator`) is registered with
Mitsuba on first use; the scene format is documented in ``docs/scene-format.md``.
"""
from iblkit.render.api import DEFAULT_AOVS, RenderResult, Scene, load_scene, render, render_pass_schedule, write_render
from iblkit.render.envmap import mitsuba_texel_directions, paint_disk, to_mitsuba_bitmap
from iblkit.render.integrator import DiskLight

__all__ = ["DEFAULT_AOVS", "RenderResult", "Scene", "load_scene", "render", "render_pass_schedule", "write_render",
           "DiskLight", "mitsuba_texel_directions",
           "paint_disk", "to_mitsuba_bitmap"]
