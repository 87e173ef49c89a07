"""libLLVM discovery and Mitsuba variant choice, in one place.

Dr.Jit's LLVM backend loads a shared ``libLLVM`` (>= 17) at run time. We look,
in order, for

1. an existing ``DRJIT_LIBLLVM_PATH`` that points at a loadable file,
2. the ``karellen-llvm-core`` wheel (installs ``libLLVM.so.N`` into ``<prefix>/lib``),
3. a system libLLVM (``ldconfig`` cache and the usual directories),

and export the first that loads as ``DRJIT_LIBLLVM_PATH`` *before* Dr.Jit is
imported. :func:`mitsuba` then picks ``cuda_ad_rgb`` where a GPU works,
``llvm_ad_rgb`` on the CPU, and falls back to ``scalar_rgb`` with one clear
warning when neither JIT backend works.
"""
from __future__ import annotations

import ctypes
import glob
import os
import re
import sys
import warnings

_MIN_LLVM = 17
_found_llvm: str | None = None
_variant: str | None = None


def _llvm_version(path: str) -> int:
    m = re.search(r"libLLVM(?:-|\.so\.)(\d+)", os.path.basename(path))
    if m:
        return int(m.group(1))
    return 0 if os.path.basename(path) == "libLLVM.so" else -1


def _loadable(path: str) -> bool:
    try:
        ctypes.CDLL(path, mode=getattr(os, "RTLD_LOCAL", 0))
        return True
    except OSError:
        return False


def _candidates() -> list[str]:
    out: list[str] = []
    env = os.environ.get("DRJIT_LIBLLVM_PATH")
    if env:
        out.append(env)
    # the karellen-llvm-core wheel installs into <prefix>/lib
    for prefix in dict.fromkeys([sys.prefix, sys.base_prefix, os.path.dirname(os.path.dirname(sys.executable))]):
        libs = sorted(glob.glob(os.path.join(prefix, "lib", "libLLVM.so.*")) +
                      glob.glob(os.path.join(prefix, "lib", "libLLVM-*.so")),
                      key=_llvm_version, reverse=True)
        out += libs
    # system copies, newest first
    system = glob.glob("/usr/lib/llvm-*/lib/libLLVM*.so*") + glob.glob("/usr/lib/*/libLLVM*.so*") + \
        glob.glob("/usr/lib64/libLLVM*.so*") + glob.glob("/usr/local/lib/libLLVM*.so*")
    out += sorted(system, key=_llvm_version, reverse=True)
    return out


def ensure_libllvm() -> str | None:
    """Point ``DRJIT_LIBLLVM_PATH`` at a usable libLLVM >= 17; return its path or None."""
    global _found_llvm
    if _found_llvm is not None:
        return _found_llvm
    env = os.environ.get("DRJIT_LIBLLVM_PATH")
    for path in _candidates():
        if not os.path.isfile(path):
            continue
        if path != env and 0 <= _llvm_version(path) < _MIN_LLVM:
            continue
        if _loadable(path):
            os.environ["DRJIT_LIBLLVM_PATH"] = path
            _found_llvm = path
            return path
    return None


def _try_variant(mi, name: str) -> bool:
    if name not in mi.variants():
        return False
    try:
        mi.set_variant(name)
        # a tiny kernel proves the backend really works (not only that it imports)
        import drjit as dr
        x = mi.Float([1.0, 2.0])
        dr.eval(x * 2.0)
        return float(dr.sum(x)[0] if hasattr(dr.sum(x), "__getitem__") else dr.sum(x)) == 3.0
    except Exception:  # noqa: BLE001 - any failure means "not this backend"
        return False


def mitsuba(prefer: str | None = None):
    """Import Mitsuba 3 with the best working variant and return the module.

    ``prefer`` (or the environment variable ``IBLKIT_VARIANT``) forces a
    variant, e.g. ``"llvm_ad_rgb"`` or ``"scalar_rgb"``.
    """
    global _variant
    ensure_libllvm()
    import mitsuba as mi
    if _variant is not None and prefer in (None, _variant):
        if mi.variant() != _variant:
            mi.set_variant(_variant)
        return mi
    wanted = prefer or os.environ.get("IBLKIT_VARIANT")
    order = [wanted] if wanted else []
    if not wanted:
        if os.environ.get("IBLKIT_NO_CUDA") != "1":
            order.append("cuda_ad_rgb")
        order.append("llvm_ad_rgb")
    for name in order:
        if _try_variant(mi, name):
            _variant = name
            return mi
    if wanted and wanted.startswith("scalar"):
        mi.set_variant(wanted)
        _variant = wanted
        return mi
    warnings.warn(
        "iblkit: no working Dr.Jit JIT backend (no usable libLLVM >= 17 and no CUDA GPU); "
        "falling back to Mitsuba's slow 'scalar_rgb' variant. Install the 'karellen-llvm-core' "
        "wheel or set DRJIT_LIBLLVM_PATH to a libLLVM.so >= 17.", RuntimeWarning, stacklevel=2)
    mi.set_variant("scalar_rgb")
    _variant = "scalar_rgb"
    return mi


def variant() -> str:
    """The Mitsuba variant :func:`mitsuba` chose (imports Mitsuba on first call)."""
    return mitsuba().variant()


def bind_modules(namespace: dict):
    """Put the Mitsuba module (:func:`mitsuba`) and Dr.Jit into *namespace* as ``mi`` and ``dr``,
    once, and return them. For modules whose ``@dr.syntax`` functions use them: those functions
    see module globals, not closures, and the variant is chosen at run time, not at import."""
    if namespace.get("mi") is None:
        import drjit
        namespace["mi"], namespace["dr"] = mitsuba(), drjit
    return namespace["mi"], namespace["dr"]
