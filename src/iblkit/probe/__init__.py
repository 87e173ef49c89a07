"""Panoramic probe mappings: direction ↔ pixel for each format, solid angles, resampling.

Every format and convention is defined in docs/conventions.md, relative to the
mirror-ball frame (right-handed, +Y up, ball photographed along −Z from +Z).
The generic, vectorised interface (:mod:`iblkit.probe.mapping`) takes a format
name from ``FORMATS`` and, for ``latlong`` and ``cube``, a convention name.
"""
from iblkit.probe.ball import Circle, crop_ball, fill_hidden, find_ball, fit_circle, refine_circle
from iblkit.probe.angular import angular_direction, angular_jacobian, angular_uv
from iblkit.probe.cube import (CROSS_LAYOUT, FACE_NAMES, cube_face_coords, cube_face_direction,
                               face_solid_angles, rectangle_solid_angle)
from iblkit.probe.latlong import latlong_direction, latlong_directions, latlong_solid_angles, latlong_st
from iblkit.probe.mapping import (CONVENTIONS, CUBE_CONVENTIONS, FORMATS, LATLONG_CONVENTIONS, Mapping,
                                  as_rotation, check_shape, default_size, detect_format, direction_to_pixel,
                                  directions, envmap_metadata, integrate, parse_mapping, pixel_jacobian,
                                  pixel_to_direction, resample, resolve, rotation_matrix, sample, size_for,
                                  solid_angles)
from iblkit.probe.mirrorball import (mirrorball_coverage, mirrorball_direction, mirrorball_directions,
                                     mirrorball_pixel_uv, mirrorball_solid_angles, mirrorball_uv,
                                     mirrorball_uv_to_pixel)
from iblkit.probe.octahedral import (equal_area_sphere_to_square, equal_area_square_to_sphere, iblkit_to_pbrt,
                                     pbrt_to_iblkit)

__all__ = ["Circle", "crop_ball", "fill_hidden", "find_ball", "fit_circle", "refine_circle", "CONVENTIONS", "CROSS_LAYOUT", "CUBE_CONVENTIONS", "FACE_NAMES", "FORMATS", "LATLONG_CONVENTIONS",
           "Mapping", "angular_direction", "angular_jacobian", "angular_uv", "as_rotation", "check_shape",
           "cube_face_coords", "cube_face_direction", "default_size", "detect_format", "direction_to_pixel",
           "directions", "envmap_metadata", "equal_area_sphere_to_square", "equal_area_square_to_sphere",
           "face_solid_angles", "iblkit_to_pbrt", "integrate", "latlong_direction", "latlong_directions",
           "latlong_solid_angles", "latlong_st", "mirrorball_coverage", "mirrorball_direction",
           "mirrorball_directions", "mirrorball_pixel_uv", "mirrorball_solid_angles", "mirrorball_uv",
           "mirrorball_uv_to_pixel", "parse_mapping", "pbrt_to_iblkit", "pixel_jacobian", "pixel_to_direction",
           "rectangle_solid_angle", "resample", "resolve", "rotation_matrix", "sample", "size_for",
           "solid_angles"]
