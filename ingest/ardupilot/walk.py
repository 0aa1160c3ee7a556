"""The fast path of :func:`ingest.ardupilot.scan.scan`: the record chain of an undamaged log,
walked record by record in compiled code (``ingest/ardupilot/_walk.c``, built with the package).

In a log without damage each record's successor is at offset + length[type], so the chain is
one walk over the records (~3.4 million in a 3-hour flight's 144 MB: ~30 ms against ~0.45 s for
the NumPy scanner, which links every candidate header chunk by chunk so that it can skip
damage). :func:`walk` gives up at the first thing that is not a complete record of a known type
(garbage, a truncated last record, bytes before the first FMT record, a record too short for its
leading time field) and returns None: the NumPy scanner then reads the whole file, with its
warnings. On a log it completes, it gives exactly the NumPy scanner's counts, offsets, first and
last leading times and end offset (``tests/test_dataflash_walk.py``). Without the compiled module
(no C compiler at install, ``NAVCERT_NO_WALK`` set, a big-endian host) the NumPy scanner does
every file.
"""

from __future__ import annotations

from collections.abc import Collection

import numpy as np

from ingest.ardupilot.layout import FMT_LEN, FMT_TYPE, MessageFormat
from ingest.ardupilot.native import MODULE as _WALK
from ingest.ardupilot.native import NO_WALK_ENV, available


def lengths(formats: dict[int, MessageFormat]) -> np.ndarray:
    """Record length [bytes] per type id (int64, 257; 0: unknown type), FMT's own included."""
    lens = np.zeros(257, np.int64)
    for t, f in formats.items():
        lens[t] = f.length
    lens[FMT_TYPE] = FMT_LEN
    return lens


def leading_times(formats: dict[int, MessageFormat]) -> np.ndarray:
    """Per type id (int8, 256): 1 a leading TimeUS (uint64 µs), 2 a leading TimeMS (uint32 ms),
    0 neither."""
    lead = np.zeros(256, np.int8)
    for t, f in formats.items():
        if f.columns and f.columns[0] == "TimeUS" and f.format[:1] == "Q":
            lead[t] = 1
        elif f.columns and f.columns[0] == "TimeMS" and f.format[:1] == "I":
            lead[t] = 2
    return lead


def tallies() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Empty per-type tallies (int64, 256 each): record counts, and the min and max leading
    time [µs] (at the int64 extremes until a record sets them)."""
    return (
        np.zeros(256, np.int64),
        np.full(256, np.iinfo(np.int64).max, np.int64),
        np.full(256, np.iinfo(np.int64).min, np.int64),
    )


def walk(
    buf: np.ndarray,
    lens: np.ndarray,
    lead: np.ndarray,
    keep_ids: Collection[int],
    start: int,
    tally: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> tuple[dict[int, np.ndarray], int] | None:
    """The record chain of ``buf`` (uint8, the whole file) from byte 0, with ``lens``
    (:func:`lengths`) and ``lead`` (:func:`leading_times`): the int64 offsets of each type of
    ``keep_ids`` in file order, and the offset just past the last record; the counts and
    leading-time bounds added to ``tally`` (:func:`tallies`). None where the log is not one
    undamaged chain from its first byte to its last, or the compiled walk is unavailable
    (``tally`` is then to be thrown away)."""
    if not available() or start != 0 or len(buf) == 0:
        return None
    assert _WALK is not None
    counts, tmin, tmax = tally
    status, end = _WALK.count(buf, 0, lens, lead, counts, tmin, tmax)
    if status:
        return None
    kept = sorted(keep_ids)
    slot = np.full(256, -1, np.int64)
    slot[kept] = np.arange(len(kept))
    sizes = counts[kept]
    ends = np.cumsum(sizes)
    cursor = ends - sizes
    out = np.empty(int(ends[-1]) if len(kept) else 0, np.int64)
    if _WALK.fill(buf, 0, lens, slot, cursor, out) or not np.array_equal(cursor, ends):
        return None  # the file changed between the two passes
    offsets = {t: out[e - s : e].copy() for t, s, e in zip(kept, sizes, ends, strict=True)}
    return offsets, int(end)


__all__ = ["NO_WALK_ENV", "available", "leading_times", "lengths", "tallies", "walk"]
