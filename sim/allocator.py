"""Freed memory kept for reuse by the evaluation's signal-length temporaries.

glibc's ``malloc`` serves a block above its mmap threshold (dynamic, at most 32 MiB on
64-bit Linux) with a fresh ``mmap`` and unmaps it at ``free``, and it returns the free
top of its heap to the system above a trim threshold. The evaluation makes and drops
signal-length arrays all the time (every render, every fwSegSNR analysis chunk of
every scene); served that way, each one page-faults and is zeroed by the kernel page
by page again. Measured on the quick study's evaluation units (docs/measurements.md):
the same arithmetic ran 1.4x-2x faster once freed blocks were reused.
:func:`keep_freed_memory` has ``malloc`` serve every block from its heap
(``M_MMAP_MAX = 0``) and keep up to :data:`TRIM_THRESHOLD_BYTES` free at the heap's
top (``M_TRIM_THRESHOLD``), through ``mallopt`` (glibc only; elsewhere nothing
changes). A process's peak memory stays what its largest live arrays need; memory
freed below that peak is reused rather than returned.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools

__all__ = ["TRIM_THRESHOLD_BYTES", "keep_freed_memory"]

#: Free memory (bytes) the heap keeps at its top: a few of the full study's signals.
TRIM_THRESHOLD_BYTES = 1 << 29
#: glibc's mallopt parameters (malloc.h).
_M_TRIM_THRESHOLD, _M_MMAP_MAX = -1, -4


@functools.cache
def keep_freed_memory() -> bool:
    """Set this process's ``malloc`` to reuse freed blocks (see the module docstring).

    Idempotent; forked children inherit the setting. Returns True where glibc's
    ``mallopt`` accepted both parameters, False where there is no glibc (nothing
    changed).
    """
    name = ctypes.util.find_library("c")
    try:
        mallopt = ctypes.CDLL(name).mallopt
    except (OSError, AttributeError, TypeError):
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return bool(mallopt(_M_MMAP_MAX, 0)) and bool(
        mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES))
