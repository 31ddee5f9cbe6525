"""Make glibc's malloc keep freed memory for reuse instead of handing big blocks back to the OS.

By default glibc serves every block above its mmap threshold (128 KiB, raised as blocks are
freed, at most 32 MiB) with a fresh mmap and unmaps it on free, and gives the top of the heap
back to the OS once more than the trim threshold is free there. A training update allocates and
frees the same tensors every time, some over 100 MB (imagination's features of the paper_12m
preset, [1024, 16, 2304] floats), so every update page-faults them in again. A learner trains
in a thread of its own, whose malloc arena maps any block over 64 MiB for itself whatever the
settings say, so the learner also keeps to the main arena (one arena). Measured on one thread,
paper_12m state only, medians of 3 interleaved runs: fp32 7.3 s -> 6.0 s per update trained
in the main thread, 6.4 s -> 5.5 s in a thread; bf16 2.9 s -> 2.1 s; minor page faults 4-5x
fewer; peak memory 2.4 GiB either way (+2%). The cpu preset: 12.1 -> 12.7 updates/s in bf16,
unchanged in fp32.

`keep_freed_memory()` sets M_MMAP_MAX 0 (no mmap'd blocks), M_TRIM_THRESHOLD "never" and
M_ARENA_MAX 1 for the whole process, once, before the training thread starts. It is a no-op
where the C library is not glibc (musl, macOS, Windows), which has other allocators.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import logging
import platform

log = logging.getLogger(__name__)

# mallopt parameter numbers of glibc's <malloc.h>
M_TRIM_THRESHOLD = -1
M_MMAP_MAX = -4
M_ARENA_MAX = -8
# (parameter, value): no mmap'd blocks, never trim the heap (-1 is SIZE_MAX there), one arena
SETTINGS = ((M_MMAP_MAX, 0), (M_TRIM_THRESHOLD, -1), (M_ARENA_MAX, 1))

_applied: bool | None = None


def _glibc() -> ctypes.CDLL | None:
    """The process's glibc, or None where the C library is another."""
    if platform.libc_ver()[0] != "glibc":
        return None
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
    except OSError:
        return None
    if not hasattr(libc, "mallopt"):
        return None
    libc.mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    libc.mallopt.restype = ctypes.c_int
    return libc


def keep_freed_memory() -> bool:
    """Apply SETTINGS to this process's malloc (once); whether they are in force."""
    global _applied
    if _applied is not None:
        return _applied
    libc = _glibc()
    if libc is None:
        log.debug("keep_freed_memory: not glibc, the C library's allocator is left as it is")
        _applied = False
        return False
    _applied = all(libc.mallopt(param, value) == 1 for param, value in SETTINGS)
    if not _applied:
        log.warning("keep_freed_memory: glibc refused a mallopt setting; freed memory may go "
                    "back to the OS")
    return _applied
