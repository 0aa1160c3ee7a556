"""Recorder timestamps of a tlog being written: which instant of the log's clocks the recorder
stamps each record with (see :mod:`ingest.mavlink.write.tlog`, "Recorder timestamps").

Times in int64 ns on the named clock; recorder stamps in UNIX µs.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ingest.flightlog import ClockKind, FlightLog, Stream
from navbase.units import NS_PER_US

#: 2020-01-01T00:00:00Z: the recorder's start when no link relates the boot clock to UTC
DEFAULT_EPOCH_US = 1_577_836_800_000_000


def link_points(
    log: FlightLog,
    clock_id: str,
    kind: ClockKind | None,
    avoid_id: str | None = None,
    other_id: str | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(``clock_id`` ns, other ns) of the first link between ``clock_id`` and a clock of
    ``kind`` (any kind: None) or the clock ``other_id``; one to ``avoid_id`` only if no other."""
    for skip in (avoid_id, None) if avoid_id is not None else (None,):
        for lk in log.clock_links:
            for a, b, kb, ta, tb in (
                (lk.from_id, lk.to_id, lk.to_clock, lk.t_from_ns, lk.t_to_ns),
                (lk.to_id, lk.from_id, lk.from_clock, lk.t_to_ns, lk.t_from_ns),
            ):
                if a != clock_id or b == skip or not len(ta):
                    continue
                if (kind is None or kb is kind) and (other_id is None or b == other_id):
                    return ta.astype(np.int64), tb.astype(np.int64)
    return np.zeros(0, np.int64), np.zeros(0, np.int64)


RecorderMap = Callable[[np.ndarray], np.ndarray]


def gnss_arrival_us(log: FlightLog, gnss: Stream, boot_id: str, to_rec: RecorderMap) -> np.ndarray:
    """Recorder UNIX µs (n,) of GNSS records on a UTC clock: when each fix reached the recorder
    (see the module docstring)."""
    t = gnss.t_ns.astype(np.int64)
    for kind, other in ((ClockKind.BOOT, boot_id), (ClockKind.RECORDER, None)):
        tg, tx = link_points(log, gnss.clock_id, kind, other_id=other)
        if len(tg) >= 2:
            order = np.argsort(tg, kind="stable")
            x = np.interp(t.astype(np.float64), tg[order].astype(np.float64), tx[order])
            x_ns = np.round(x).astype(np.int64)
            return np.asarray(to_rec(x_ns) if kind is ClockKind.BOOT else x_ns // NS_PER_US)
    return t // NS_PER_US


def recorder_map(log: FlightLog, boot_id: str, avoid_id: str | None = None) -> RecorderMap:
    """A function boot ns (n,) → recorder UNIX µs (n,), int64 (see module docstring)."""
    tb, tr = link_points(log, boot_id, ClockKind.RECORDER, avoid_id)
    if not len(tb):
        tb, tr = link_points(log, boot_id, ClockKind.UTC, avoid_id)
    if len(tb):
        order = np.argsort(tb, kind="stable")
        # a monotone map keeps every stream's records in time order in the file
        tb, tr = tb[order], np.maximum.accumulate(tr[order])

        def via_link(t: np.ndarray) -> np.ndarray:
            inside = np.interp(t.astype(np.float64), tb.astype(np.float64), tr.astype(np.float64))
            out = np.where(t < tb[0], tr[0] + (t - tb[0]), inside)
            out = np.where(t > tb[-1], tr[-1] + (t - tb[-1]), out)
            return np.round(out / NS_PER_US).astype(np.int64)

        return via_link
    starts = [int(s.t_ns[0]) for s in (log.ins, log.imu) if s is not None and len(s)]
    t0 = min(starts) if starts else 0
    # no link: nothing relates the boot clock to UTC, and the recorder must not invent it
    epoch_us = DEFAULT_EPOCH_US

    def via_offset(t: np.ndarray) -> np.ndarray:
        return epoch_us + (t.astype(np.int64) - t0) // NS_PER_US

    return via_offset
