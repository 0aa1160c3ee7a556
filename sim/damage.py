"""Damaged copies of a written log, as real recordings get damaged (for the reader's and the
pipeline's tests): cut short, hit by bursts of garbage, or with a vehicle clock that jumps.

Each function takes the bytes of a file and returns the damaged bytes; nothing is random
except through the given seed. :func:`boot_clock_jump` is specific to MAVLink 2 tlogs (as
:mod:`ingest.mavlink.write.tlog` writes them); the others work on any format.
"""

from __future__ import annotations

import numpy as np

from ingest.mavlink.frames import (
    HDR_V2,
    MAGIC_V2,
    TS_BYTES,
    message_class,
    message_name,
    scan,
    wire_dtype,
    x25_crc,
)
from navbase.units import NS_PER_MS, NS_PER_S
from sim.errors import SimError

#: messages whose ``time_boot_ms`` is the vehicle's boot clock (all but SYSTEM_TIME are data)
BOOT_FIELD = "time_boot_ms"


def truncate(data: bytes, keep_fraction: float) -> bytes:
    """The first ``keep_fraction`` (0 < f < 1) of the bytes, cut mid-record (a recorder that
    lost power): the last record is incomplete."""
    if not 0.0 < keep_fraction < 1.0:
        raise SimError(f"keep_fraction must be in (0, 1), got {keep_fraction}")
    return data[: int(len(data) * keep_fraction) + 3]


def corrupt_bursts(data: bytes, n_bursts: int, burst_bytes: int, seed: int) -> bytes:
    """``n_bursts`` bursts of ``burst_bytes`` random bytes written over the data at evenly
    spread places (10 % … 90 % of the file), each moved by up to a tenth of the spacing."""
    if n_bursts < 1 or burst_bytes < 1 or n_bursts * burst_bytes > len(data) // 2:
        raise SimError(f"{n_bursts} bursts of {burst_bytes} bytes do not fit {len(data)} bytes")
    rng = np.random.default_rng(seed)
    out = bytearray(data)
    spacing = 0.8 * len(data) / n_bursts
    for k in range(n_bursts):
        at = int(0.1 * len(data) + (k + 0.5) * spacing + rng.uniform(-0.1, 0.1) * spacing)
        out[at : at + burst_bytes] = rng.integers(0, 256, burst_bytes, dtype=np.uint8).tobytes()
    return bytes(out)


def boot_clock_jump(data: bytes, at_fraction: float, jump_s: float) -> bytes:
    """The vehicle boot clock steps by ``jump_s`` (e.g. −30: back 30 s) from the record at
    ``at_fraction`` of the file on: ``time_boot_ms`` of every later MAVLink 2 record that has
    one (data and SYSTEM_TIME alike) moves, CRCs recomputed; recorder stamps, UNIX times and
    everything else are unchanged. Raises :class:`SimError` if a time would become negative."""
    sc = scan(data)
    arr = np.frombuffer(data, np.uint8).copy()
    first = int(np.searchsorted(sc.offset, int(len(data) * at_fraction)))
    step_ms = round(jump_s * NS_PER_S / NS_PER_MS)
    for mid in np.unique(sc.msgid[first:]):
        dt = wire_dtype(int(mid))
        if dt.fields is None or BOOT_FIELD not in dt.fields:
            continue
        cls = message_class(int(mid))
        assert cls is not None
        idx = first + np.flatnonzero(sc.msgid[first:] == mid)
        if np.any(arr[sc.offset[idx] + TS_BYTES] != MAGIC_V2):
            raise SimError(f"{message_name(int(mid))}: only MAVLink 2 records can be edited")
        field_off = int(dt.fields[BOOT_FIELD][1])
        plen = sc.payload_len[idx].astype(np.int64)
        pay = sc.payload_off[idx].astype(np.int64)
        width = int(dt.itemsize)
        body = np.zeros((idx.size, width), np.uint8)
        cols = np.arange(width)
        inside = cols[None, :] < plen[:, None]
        body[inside] = arr[(pay[:, None] + cols[None, :])[inside]]
        ms = body[:, field_off : field_off + 4].copy().view("<u4")[:, 0].astype(np.int64)
        new = ms + step_ms
        if np.any(new < 0):
            raise SimError(f"a {jump_s:+g} s jump makes {message_name(int(mid))} time negative")
        body[:, field_off : field_off + 4] = new.astype("<u4").view(np.uint8).reshape(-1, 4)
        if np.any(body[~inside]):
            raise SimError(f"{message_name(int(mid))}: the new time does not fit the payload")
        arr[(pay[:, None] + cols[None, :])[inside]] = body[inside]
        hdr = sc.offset[idx].astype(np.int64) + TS_BYTES + 1  # from the length byte on
        span = HDR_V2 - 1 + width
        rows = np.zeros((idx.size, span), np.uint8)
        for j in range(span):
            ok = j < HDR_V2 - 1 + plen
            rows[ok, j] = arr[hdr[ok] + j]
        crc = x25_crc(rows, HDR_V2 - 1 + plen, int(cls.crc_extra))
        at = pay + plen
        arr[at] = crc & 0xFF
        arr[at + 1] = crc >> 8
    return arr.tobytes()
