"""The sun (§6.2.1): recover a saturated sun from a diffuse gray sphere.

Detection (eq. 6.1–6.3 and a disk-footprint fit), the disk model and its
exact unit radiance, the diffuse sphere under the probe (exact irradiance
sums) and under the sun, the α solve (weighted least squares and the
chapter's region mean), verification (Fig. 6.18) and the outputs
(sun.json, sun.rad of Table 6.7, probe_complete / probe_nosun).
"""
from iblkit.sun.detect import (FootprintFit, SunDetection, angle_between_deg, centroid_direction, detect_sun,
                               disk_footprint, disk_footprint_fit, disk_footprint_mask, mirrorball_centroid,
                               saturated_plateau, saturated_regions, solar_direction)
from iblkit.sun.fill import harmonic_fill
from iblkit.sun.irradiance import (clamped_cosine_sh_coefficients, diffuse_irradiance, diffuse_irradiance_culled,
                                   diffuse_sphere_from_probe, diffuse_sphere_normals, mirrorball_pixel_directions,
                                   probe_flux_elements, sh_diffuse_irradiance, sphere_tiles)
from iblkit.sun.model import (SUN_DIAMETER_DEG, sun_diffuse_sphere, sun_disk_samples, sun_radiance,
                              sun_solid_angle, sun_unit_radiance, sun_unit_radiance_chapter)
from iblkit.sun.outputs import load_sun_json, read_sun_light, rotate_sun, sun_rad_text, write_sun_outputs
from iblkit.sun.paint import sun_disk_coverage, sun_probe_image
from iblkit.sun.result import SUN_JSON_KEYS, SunResult, truth_check
from iblkit.sun.recover import calibrate_sun_inputs, recover_sun, recover_sun_from_shoot
from iblkit.sun.solve import (Verification, alpha_region_mean, alpha_weighted_least_squares, shading_direction,
                              sun_fit_pixels, verify_sun)

__all__ = [
    "FootprintFit", "SUN_DIAMETER_DEG", "SUN_JSON_KEYS", "SunDetection", "SunResult", "Verification",
    "alpha_region_mean", "alpha_weighted_least_squares", "angle_between_deg", "calibrate_sun_inputs",
    "centroid_direction", "clamped_cosine_sh_coefficients", "detect_sun", "diffuse_irradiance",
    "diffuse_irradiance_culled", "diffuse_sphere_from_probe", "diffuse_sphere_normals", "disk_footprint",
    "disk_footprint_fit", "disk_footprint_mask", "harmonic_fill", "load_sun_json", "read_sun_light", "mirrorball_centroid",
    "mirrorball_pixel_directions", "probe_flux_elements", "recover_sun", "recover_sun_from_shoot",
    "rotate_sun", "saturated_plateau", "saturated_regions", "sh_diffuse_irradiance",
    "shading_direction", "solar_direction", "sphere_tiles", "sun_diffuse_sphere", "sun_disk_coverage",
    "sun_disk_samples", "sun_fit_pixels", "sun_probe_image", "sun_rad_text", "sun_radiance",
    "sun_solid_angle", "sun_unit_radiance", "sun_unit_radiance_chapter", "truth_check", "verify_sun",
    "write_sun_outputs",
]
