"""One BLAS thread for the per-frame products, set per calling thread.

A frame's matrix products are small (about a million multiply-adds); OpenBLAS may
still hand the larger ones (256 x 256 vertices) to its thread pool, and on a busy
machine waking those threads costs far more than the work (measured here: 17 ms
instead of 1.6 ms per frame). OpenBLAS >= 0.3.27 has a thread-local setting,
`openblas_set_num_threads_local`, so this changes nothing for other threads. Where
the library or the symbol is not found the context manager does nothing.
"""

from __future__ import annotations

import ctypes
import glob
import os
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from _ctypes import CFuncPtr  # ctypes._CFuncPtr, which typeshed does not export


def _find_setter() -> CFuncPtr | None:
    candidates = []
    if os.path.exists("/proc/self/maps"):
        with open("/proc/self/maps") as maps:
            candidates += sorted({line.split()[-1] for line in maps if "openblas" in line.lower()})
    libs = os.path.join(os.path.dirname(os.path.dirname(np.__file__)), "numpy.libs")
    candidates += glob.glob(os.path.join(libs, "*openblas*"))
    for path in candidates:
        try:
            lib = ctypes.CDLL(path)
            setter = lib.openblas_set_num_threads_local
        except (OSError, AttributeError):
            continue
        setter.argtypes = [ctypes.c_int]
        setter.restype = ctypes.c_int
        return setter
    return None


_SETTER = _find_setter()


@contextmanager
def one_blas_thread() -> Iterator[None]:
    if _SETTER is None:
        yield
        return
    previous = _SETTER(1)
    try:
        yield
    finally:
        _SETTER(previous)
