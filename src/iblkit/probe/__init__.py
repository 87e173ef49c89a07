"""Panoramic probe mappings: direction ↔ pixel for each format, solid angles, resampling."""
from iblkit.probe.latlong import latlong_direction, latlong_directions, latlong_solid_angles, latlong_st
from iblkit.probe.mirrorball import (mirrorball_coverage, mirrorball_direction, mirrorball_directions,
                                     mirrorball_pixel_uv, mirrorball_solid_angles, mirrorball_uv,
                                     mirrorball_uv_to_pixel)

__all__ = ["latlong_direction", "latlong_directions", "latlong_solid_angles", "latlong_st",
           "mirrorball_coverage", "mirrorball_direction", "mirrorball_directions",
           "mirrorball_pixel_uv", "mirrorball_solid_angles", "mirrorball_uv", "mirrorball_uv_to_pixel"]
