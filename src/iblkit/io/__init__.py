"""Image I/O for every format the pipeline reads and writes.

Plain functions over ``numpy`` arrays of shape (H, W, C), float32, linear.
"""
from iblkit.io.images import (Image, ImageInfo, atomic_output, load_image, read_header, read_image,
                              write_image, RAW_EXTENSIONS, SUPPORTED_READ, SUPPORTED_WRITE)
from iblkit.io.atomic import atomic_output_set, termination_as_interrupt
from iblkit.io.jsonio import dumps as json_dumps, read_json, to_jsonable, write_json
from iblkit.io.preview import tonemap_srgb, write_preview

__all__ = ["Image", "ImageInfo", "atomic_output", "atomic_output_set", "termination_as_interrupt", "load_image", "read_header", "read_image", "write_image",
           "RAW_EXTENSIONS", "SUPPORTED_READ", "SUPPORTED_WRITE", "json_dumps", "read_json", "to_jsonable", "tonemap_srgb", "write_json", "write_preview"]
