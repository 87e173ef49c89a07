"""Export the recovered light to the tools artists use: OpenUSD (``usd-core``).

:func:`export_usd` reads what the stages wrote into a run folder (sun.json,
probe_nosun.exr, lights.json, the shoot's scene file, composite.json) and
writes one stage: the sun as a ``UsdLux.DistantLight``, the environment
without the sun as a ``DomeLight`` (lat-long, OpenEXR convention), extracted
lights as distant lights, the scene's area lights as Rect/Disk/Sphere/mesh
lights, Fiat Lux lights (lights.json version 2) as Rect/Sphere/mesh lights,
a Fiat Lux proxy environment as its baked proxy (an emissive textured mesh),
an ILF as its nearest probe's dome (with a warning), the local scene and objects as meshes and the plate camera as a
``UsdGeom.Camera``; units and frames in the layer's metadata.
"""
from iblkit.export.usd import UNITS_NOTE, export_usd
from iblkit.export.usd_lights import cone_angle_deg, cone_solid_angle

__all__ = ["UNITS_NOTE", "cone_angle_deg", "cone_solid_angle", "export_usd"]
