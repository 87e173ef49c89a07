"""Capture: HDR assembly of bracketed frames, camera response, alignment, radiometric calibration.

Public API (stable):

* :func:`assemble_shoot` (folder) → :class:`Shoot` — a shoot folder's probe and gray brackets.
* :func:`assemble_hdr` (frames, times, response=…) → :class:`HDRResult`; :func:`hdr_summary`.
* merges: :func:`merge_linear`, :func:`merge_debevec1997`, :func:`merge_robertson2003`;
  weights :func:`weight_hat`, :func:`weight_robertson`, :func:`weight_linear_noise`.
* responses: :func:`noise_aware_response` (8-bit default), :func:`debevec1997_response`, :func:`robertson2003_response`,
  :func:`save_response`, :func:`load_response`, :func:`plot_response`, :class:`Response`.
* alignment: :func:`ward2003_offset`, :func:`ward2003_align_stack`.
* calibration: :func:`apply_calibration`, :func:`load_calibration`, :func:`save_calibration`,
  :func:`calibration_scale`, :func:`lens_transmission_ratio`, :func:`sample_reflectance`,
  :func:`mirror_reflectivity`.
"""
from iblkit.capture.align import ward2003_align_stack, ward2003_offset
from iblkit.capture.assemble import assemble_hdr, hdr_summary, sample_stack, summary_line
from iblkit.capture.calibration import (MACBETH_WHITE, apply_calibration, calibration_from_dict,
                                        calibration_scale, lens_transmission_ratio, load_calibration,
                                        mirror_reflectivity, parse_region, parse_scale, region_mean,
                                        sample_reflectance, save_calibration)
from iblkit.capture.frames import (FrameInfo, frame_info, frames_from_arrays, parse_time, parse_times,
                                   read_frame_pixels, read_times_file, stack_info)
from iblkit.capture.merge import (HDRResult, detect_saturation, merge_debevec1997, merge_linear,
                                  merge_robertson2003, weight_linear_noise)
from iblkit.capture.response import (Response, debevec1997_gsolve, debevec1997_response,
                                     load_response, noise_aware_response, plot_response, robertson2003_response,
                                     save_response, weight_hat, weight_robertson)
from iblkit.capture.shoot import Shoot, assemble_shoot

__all__ = [
    "assemble_shoot", "Shoot", "assemble_hdr", "hdr_summary", "summary_line", "sample_stack", "HDRResult",
    "merge_linear", "merge_debevec1997", "merge_robertson2003", "weight_linear_noise", "detect_saturation",
    "weight_hat", "weight_robertson", "Response", "debevec1997_gsolve", "debevec1997_response",
    "robertson2003_response", "noise_aware_response", "save_response", "load_response", "plot_response",
    "ward2003_offset", "ward2003_align_stack",
    "apply_calibration", "calibration_from_dict", "calibration_scale", "load_calibration", "save_calibration",
    "lens_transmission_ratio", "sample_reflectance", "mirror_reflectivity", "region_mean", "parse_region",
    "parse_scale", "MACBETH_WHITE",
    "FrameInfo", "frame_info", "frames_from_arrays", "stack_info", "read_frame_pixels", "parse_time",
    "parse_times", "read_times_file",
]
