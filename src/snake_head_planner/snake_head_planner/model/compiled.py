"""Compiled kernels where numba can build them, the numpy / SciPy twins where it cannot.

The hot loops of the core (the modified method's window fit, the judge's cheap path) have a
compiled kernel and a pure-numpy (or SciPy) twin: the twin is the reference each kernel is
tested against, and the path that runs wherever the kernel cannot be built or loaded (no
numba wheel for the platform, a broken llvmlite, ``SNAKE_HEAD_COMPILED=0``). One log line
says so, once; the answers do not depend on which path ran beyond rounding (see each kernel).

Kernels are compiled with ``cache=True``: the machine code is kept on disk next to the module
(or in ``NUMBA_CACHE_DIR``), so a node's start-up pays the compilation once per installation,
and later processes only load it.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable

import numpy as np

_log = logging.getLogger(__name__)

# "0" turns the kernels off (the twins run): for a platform where a kernel misbehaves, and
# for timing the twins beside them
_SWITCH = "SNAKE_HEAD_COMPILED"

_numba_module = None
_WHY = ""
_tried = False


def _numba():
    """numba, imported on first use (a kernel module's import, not the core's: ~0.3 s), or None."""
    global _numba_module, _WHY, _tried
    if not _tried:
        _tried = True
        try:
            if os.environ.get(_SWITCH, "1") == "0":
                raise ImportError(f"{_SWITCH}=0")
            import numba
        except Exception as exc:  # ImportError, or an llvmlite that cannot load its library
            _WHY = f"{type(exc).__name__}: {exc}"
        else:
            _numba_module = numba
    return _numba_module


_broken: dict[str, str] = {}  # kernel name -> why it could not be built or loaded
_said = False


def kernel(fn: Callable) -> Callable:
    """``numba.njit(cache=True)`` of ``fn`` where numba imports; ``fn`` itself otherwise (plain
    Python: callers then run their twin, see :func:`available`)."""
    numba = _numba()
    if numba is None:
        return fn
    return numba.njit(cache=True, nogil=True)(fn)


def plain(a, dtype=float):
    """``a`` as a writable C-contiguous array of ``dtype`` (a copy only when it is not one):
    numba compiles one specialization per array type, read-only and strided arrays are other
    types, so every caller hands a kernel the same kind (the cached one)."""
    a = np.asarray(a, dtype=dtype)
    if a.flags.writeable and a.flags.c_contiguous:
        return a
    return np.array(a, dtype=dtype, order="C")


def available(name: str, warm: Callable[[], object] | None = None) -> bool:
    """Whether the compiled path ``name`` can run here: numba imports and ``warm()`` (a first
    call of its kernels on a small case, which compiles or loads them) raised nothing. Decided
    once per name; a failure is logged once and the twin runs from then on."""
    global _said
    if _numba() is None:
        if not _said:
            _log.info("compiled kernels off, the numpy/SciPy twins run (%s)", _WHY)
            _said = True
        return False
    if name in _broken:
        return False
    if warm is not None and name not in _warmed:
        try:
            warm()
        except Exception as exc:  # numba's typing/lowering errors, or a cache it cannot read
            _broken[name] = f"{type(exc).__name__}: {exc}"
            _log.warning("compiled %s unavailable, its numpy/SciPy twin runs (%s)", name, _broken[name])
            return False
        _warmed.add(name)
    return True


_warmed: set[str] = set()


_modules: dict[str, object] = {}  # kernel name -> its module, once available


def kernel_module(name: str, module: str, warm: Callable[[], object]):
    """The kernel module ``module`` (a dotted path, imported on the first call) where
    :func:`available` ``(name, warm)``, else None: each compiled path's switch, so that its
    callers run the twin. Asked on every call of a kernel's caller: ~0.1 us once found."""
    found = _modules.get(name)
    if found is None:
        if not available(name, warm):
            return None
        import importlib

        found = _modules[name] = importlib.import_module(module)
    return found
