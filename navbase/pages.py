"""How a short-lived worker process takes memory from the kernel: freed memory kept for reuse,
ordinary (4 KiB) pages for NumPy's arrays.

A forked worker that reads and aligns a long flight (:mod:`navcert.stages`) allocates and frees
hundreds of large temporaries (each a few MB to ~100 MB). glibc returns every allocation above
its mmap threshold to the kernel when it is freed, so each new temporary is first-touched again:
~80 000 page faults and ~0.9 s of kernel time for a 3-hour flight, on the stage's critical path.
:func:`keep_freed_memory` makes glibc keep what the process frees and hand it out again (the
peak grows only by freed blocks that cannot be reused: the 10-hour flight's reading child
1333 → 1513 MiB with 1 GiB kept; blocks over :data:`KEEP_BYTES` still go back);
:func:`small_pages` stops NumPy asking for transparent huge pages, whose first touch costs
~2 ms per 2 MiB page on a virtual machine whose host backs guest memory lazily (most of that
kernel time) and which gain little once freed memory is reused. Both are process-wide:
meant for a worker that exits when its job is done (the forked readers and models, and the
``navcert process`` console command's own process: :func:`navcert.cli.run`). Measured:
``benchmarks/process.py``; README "Cores, threads and memory".
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys

#: glibc's mallopt parameters
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
#: freed memory kept below this (and allocations served from the heap up to it) [bytes]
KEEP_BYTES = 256 << 20
#: NumPy's own switch for huge-page advice (``NUMPY_MADVISE_HUGEPAGE``): when the user set it,
#: :func:`small_pages` leaves NumPy as told
NUMPY_HUGEPAGE_ENV = "NUMPY_MADVISE_HUGEPAGE"


def keep_freed_memory(limit_bytes: int = KEEP_BYTES) -> bool:
    """Let glibc keep up to ``limit_bytes`` of freed memory for reuse instead of returning it
    to the kernel, and serve allocations up to that size from its heap (True when set).
    Elsewhere than glibc: no-op, False."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None)
        trim = libc.mallopt(_M_TRIM_THRESHOLD, int(limit_bytes))
        mmap = libc.mallopt(_M_MMAP_THRESHOLD, int(limit_bytes))
    except (OSError, AttributeError):
        return False
    return bool(trim and mmap)


def small_pages() -> bool:
    """Stop NumPy advising the kernel to back its large arrays with transparent huge pages
    (True when changed; False when ``NUMPY_MADVISE_HUGEPAGE`` is set, or NumPy lacks the
    switch)."""
    if os.environ.get(NUMPY_HUGEPAGE_ENV, "").strip():
        return False
    with contextlib.suppress(ImportError, AttributeError):
        from numpy._core.multiarray import _set_madvise_hugepage  # type: ignore[attr-defined]

        _set_madvise_hugepage(False)
        return True
    return False


__all__ = ["KEEP_BYTES", "NUMPY_HUGEPAGE_ENV", "keep_freed_memory", "small_pages"]
