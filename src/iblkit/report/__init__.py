"""The run report: one self-contained HTML page showing what each stage wrote into a folder.

:func:`write_report` reads the stages' JSON and images (capture, sun,
composite, lights, ILF, Fiat Lux), never their internals, and writes
``report.html`` with every picture embedded: HDR images with an exposure
control and a false-colour log-luminance view, the composite with a
before/after slider, the ILF mosaic with its probe grid and a probe picker,
the Fiat Lux proxy's coverage by probe, and every number a stage measured
with its warnings.
"""
from iblkit.report.encode import pack_hdr, unpack_hdr
from iblkit.report.page import build_report, write_report
from iblkit.report.sections import Found, discover

__all__ = ["Found", "build_report", "discover", "pack_hdr", "unpack_hdr", "write_report"]
