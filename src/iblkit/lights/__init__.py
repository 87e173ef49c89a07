"""Light extraction: environments to clusters of lights, concentrated sources to area lights (§6.2.1, §6.2.3).

All functions take a lat-long radiance map (H, W, 3) in iblkit's convention
(:mod:`iblkit.probe.latlong`) and return :class:`Lights`; other probe formats
are resampled first (:func:`load_latlong`).
"""
from iblkit.lights.accuracy import accuracy_table, colour_hdri_variance_minimization, format_table
from iblkit.lights._common import Lights, concatenate, lights_from_labels, luminance, map_power
from iblkit.lights.export import (lights_document, mitsuba_text, radiance_text, read_lights_json, write_labels,
                                  write_lights_json, write_mitsuba, write_radiance, export_lights)
from iblkit.lights.extract import (METHODS, Extraction, Probe, extract_lights, load_latlong, regions_to_latlong,
                                   sample_lights)
from iblkit.lights.irradiance import fibonacci_sphere, irradiance_error, lights_irradiance, map_irradiance
from iblkit.lights.kmeans import kmeans_Cohen2001
from iblkit.lights.median_cut import median_cut_Debevec2005
from iblkit.lights.sources import (extract_sources, fill_regions, mean_luminance, polygon_regions, read_regions_json,
                                   spherical_components, threshold_regions)
from iblkit.lights.variance import variance_minimization_Viriyothai2009

__all__ = ["accuracy_table", "colour_hdri_variance_minimization", "format_table", "METHODS", "Extraction", "Lights", "concatenate", "export_lights", "extract_lights",
           "lights_document", "load_latlong", "Probe", "regions_to_latlong", "mitsuba_text", "radiance_text", "read_lights_json", "sample_lights",
           "write_labels", "write_lights_json", "write_mitsuba", "write_radiance", "extract_sources", "fibonacci_sphere", "fill_regions",
           "irradiance_error", "kmeans_Cohen2001", "lights_from_labels", "lights_irradiance", "luminance",
           "map_irradiance", "map_power", "mean_luminance", "median_cut_Debevec2005", "polygon_regions",
           "read_regions_json", "spherical_components", "threshold_regions", "variance_minimization_Viriyothai2009"]
