"""Where a DataFlash log's record chain starts, when something precedes its first FMT record.

A log copied off a board, or cut out of a larger dump, may start with bytes that are not
records (64 bytes on a real log from a public repository). pymavlink reads such logs by
skipping to the first record; so does navcert: :func:`first_fmt_offset` finds, within the
first :data:`START_WINDOW` bytes, the first valid FMT record that is followed by another
record header. The scanner then reports the bytes before it as a ``GARBAGE`` warning
("… at the start of the file", offset 0, count = the skipped bytes).
"""

from __future__ import annotations

import numpy as np

from ingest.ardupilot.layout import FMT_LEN, FMT_TYPE, HEADER, parse_fmt

#: the first FMT record is looked for in this many leading bytes
START_WINDOW = 4096


def first_fmt_offset(buf: np.ndarray | bytes, window: int = START_WINDOW) -> int | None:
    """Offset of the first valid FMT record (followed by a record header) in the first
    ``window`` bytes of ``buf``; None when there is none."""
    arr = np.frombuffer(bytes(buf[: window + FMT_LEN + 2]), np.uint8)
    raw = arr.tobytes()
    pos = raw.find(HEADER + bytes((FMT_TYPE,)))
    while 0 <= pos < window:
        nxt = pos + FMT_LEN
        followed = nxt + 2 <= len(raw) and raw[nxt : nxt + 2] == HEADER
        if followed and not isinstance(parse_fmt(arr, pos), str):
            return pos
        pos = raw.find(HEADER + bytes((FMT_TYPE,)), pos + 1)
    return None
