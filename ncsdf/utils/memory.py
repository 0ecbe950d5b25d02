"""Process-wide memory setting that training relies on: keep freed memory for reuse (glibc's malloc)."""

from __future__ import annotations

import ctypes
import logging
import platform

log = logging.getLogger(__name__)

# glibc's mallopt parameters (malloc.h)
M_TRIM_THRESHOLD = -1
M_MMAP_MAX = -4
_LARGEST_INT = 2**31 - 1


def has_glibc_malloc() -> bool:
    """Whether this process's malloc is glibc's (Linux with glibc), the one `keep_freed_memory` configures."""
    return platform.system() == "Linux" and platform.libc_ver()[0] == "glibc"


def keep_freed_memory() -> bool:
    """Make glibc's malloc keep freed memory in the process for the next allocation instead of returning it to
    the OS; returns whether it applied (Linux with glibc; elsewhere nothing changes).

    glibc serves every allocation above 32 MiB with its own mmap and unmaps it when freed (a 65536 x 256 fp32
    activation of the paper-size batch is 64 MiB), so each training step the kernel zero-fills those pages again,
    one page fault per 4 KiB, which every new output of a copy, an activation or its backward paid: the paper-size
    fp32 step ran ~2x slower, bf16 1.1-1.3x (docs/results.md, "Freed memory kept for reuse").
    With mmap off (`M_MMAP_MAX` = 0) large blocks come from the heap, and with the largest trim threshold the
    heap keeps what is freed. Values are untouched (bit-identical training, tests/test_memory.py); the resident
    size stays at its high-water mark. It lasts for the process (glibc's dynamic thresholds cannot be restored).
    """
    if not has_glibc_malloc():
        log.debug("keep_freed_memory: not glibc (%s %s), malloc left as it is", platform.system(), platform.libc_ver())
        return False
    libc = ctypes.CDLL(None)
    mallopt = getattr(libc, "mallopt", None)
    if mallopt is None:
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return bool(mallopt(M_MMAP_MAX, 0)) and bool(mallopt(M_TRIM_THRESHOLD, _LARGEST_INT))
