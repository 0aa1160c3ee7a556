"""How many cores one flight's work may use: the threads inside a stage, a forked renderer.

One flight on its own (``navcert process``) may use every core the process is allowed
(``os.sched_getaffinity``); a batch that already runs several flights at once gives each
worker its share (:func:`set_allowed`), so that the flights, not the threads inside one,
fill the machine. ``NAVCERT_CORES`` in the environment caps it (``1``: everything in one
thread, as a profile or a debugger wants). The number of cores never changes a result: the
work split across them is the same arithmetic on the same operands, in the same order.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys

#: the environment variable that caps the cores a flight may use (a positive integer)
ENV = "NAVCERT_CORES"

_allowed: int | None = None


def available() -> int:
    """Cores this process may run on (its CPU affinity; ``os.cpu_count`` where unknown)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - platforms without affinity
        return max(1, os.cpu_count() or 1)


def allowed() -> int:
    """Cores one flight may use: :func:`set_allowed`'s share, capped by ``NAVCERT_CORES``."""
    n = _allowed if _allowed is not None else available()
    cap = os.environ.get(ENV, "").strip()
    if cap:
        with contextlib.suppress(ValueError):  # a malformed cap is ignored
            n = min(n, max(1, int(cap)))
    return max(1, n)


def set_allowed(n: int | None) -> None:
    """Give each flight of this process ``n`` cores (None: every available core)."""
    global _allowed
    _allowed = None if n is None else max(1, int(n))


#: glibc's mallopt parameter M_ARENA_MAX
_M_ARENA_MAX = -8


def limit_malloc_arenas(n: int = 1) -> bool:
    """Let the threads of this process share at most ``n`` glibc malloc arenas (True when set).

    By default every thread that allocates while another does gets an arena of its own (up to
    8 per core), and what a thread frees stays in its arena: the short-lived threads of the
    estimate stage (each allocating and freeing arrays of a few MB to tens of MB) would leave
    ~150 MB of freed-but-held memory at a 3-hour flight's peak (one arena: 890 → 750 MiB, no
    slower: the threads allocate few, large arrays). Elsewhere than glibc: no-op."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None)
        return bool(libc.mallopt(_M_ARENA_MAX, max(1, int(n))))
    except (OSError, AttributeError):
        return False


__all__ = ["ENV", "allowed", "available", "limit_malloc_arenas", "set_allowed"]
