"""iblkit: image-based lighting from real photographs to physically correct composites.

Importing the package only makes sure Dr.Jit can find a usable shared libLLVM
(see :mod:`iblkit._mitsuba`); Mitsuba itself is imported lazily by the stages
that render.
"""
from iblkit._mitsuba import ensure_libllvm as _ensure_libllvm
from iblkit.errors import IblkitError

__all__ = ["IblkitError", "__version__"]
__version__ = "0.1.0"

_ensure_libllvm()
