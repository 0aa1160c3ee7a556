"""The compiled helpers of the DataFlash reader (``ingest/ardupilot/_walk.c``, built with the
package), each with the NumPy code it stands in for as the fallback.

- the record walk of an undamaged log (:mod:`ingest.ardupilot.walk`);
- :func:`find`: the offsets of record headers (``A3 95`` and a type byte), one pass of SSE2
  compares over the file instead of NumPy's whole-file comparisons (the FMT search of a
  3-hour flight's 144 MB: ~90 → ~20 ms).

Each gives None where the module is not built (no C compiler at install) or is switched off
(:data:`NO_WALK_ENV`): the caller then runs its NumPy code, whose results are the same
(``tests/test_dataflash_walk.py``). (Gathering the records' bytes in C as well was measured and
left out: it is bound by the cache misses of reading records spread over the file, ~0.13 s
either way for a 3-hour flight.)
"""

from __future__ import annotations

import os
import sys
from types import ModuleType

import numpy as np

#: set (to anything) to leave every file to the NumPy code (the scanner and the header search)
NO_WALK_ENV = "NAVCERT_NO_WALK"
#: find()'s first guess of how many headers it meets (asked again with room for all)
_FIRST_ROOM = 4096


def _load() -> ModuleType | None:
    try:
        from ingest.ardupilot import _walk  # type: ignore[attr-defined]
    except ImportError:
        return None
    return _walk  # type: ignore[no-any-return]


#: the compiled module (the C code reads little-endian times: not used on big-endian hosts)
MODULE = _load() if sys.byteorder == "little" else None


def available() -> bool:
    """True when the compiled module is built and not switched off (:data:`NO_WALK_ENV`)."""
    return MODULE is not None and not os.environ.get(NO_WALK_ENV)


def _bytes(buf: np.ndarray) -> bool:
    return buf.dtype == np.uint8 and buf.ndim == 1 and bool(buf.flags.c_contiguous)


def find(buf: np.ndarray, lo: int, hi: int, third: int | None) -> np.ndarray | None:
    """Offsets p in [lo, hi) where ``A3 95`` and, unless None, the byte ``third`` start, with
    p + 2 inside ``buf`` (uint8, C-contiguous), int64 in order; None without the module."""
    if not available() or not _bytes(buf):
        return None
    assert MODULE is not None
    code = -1 if third is None else int(third)
    out = np.empty(_FIRST_ROOM, np.int64)
    n = MODULE.find(buf, lo, hi, code, out)
    if n > len(out):
        out = np.empty(n, np.int64)
        n = MODULE.find(buf, lo, hi, code, out)
    return out[:n].copy() if n < len(out) // 2 else out[:n]


__all__ = ["MODULE", "NO_WALK_ENV", "available", "find"]
