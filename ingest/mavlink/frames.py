"""Byte level of MAVLink telemetry logs (.tlog): frame scan, vectorised decode and CRC.

A tlog is a sequence of records ``[8-byte big-endian UNIX µs recorder time][MAVLink frame]``.
MAVLink 1 frames are ``FE len seq sys comp msgid payload crc16``; MAVLink 2 frames are
``FD len incompat compat seq sys comp msgid(3 B, little-endian) payload crc16
[13-byte signature if incompat & 1]``. The CRC is X.25 (CRC-16/MCRF4XX) over every byte after
the magic up to the end of the payload, followed by the message's ``crc_extra``.

:func:`scan` walks the records once, looking only at the headers, and returns their offsets
as numpy arrays; :func:`decode` turns every record of one message ID into columns (a numpy
structured array in the message's wire order, MAVLink 2 truncated payloads zero-padded) and
checks their CRCs in bulk. Message layouts come from pymavlink's ``ardupilotmega`` dialect
classes (``unpacker.format``, ``ordered_fieldnames``, ``crc_extra``); nothing here parses
messages one by one.
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

MAGIC_V1 = 0xFE
MAGIC_V2 = 0xFD
TS_BYTES = 8
HDR_V1 = 6  # magic len seq sys comp msgid
HDR_V2 = 10  # magic len incompat compat seq sys comp msgid*3
CRC_BYTES = 2
SIG_BYTES = 13
INCOMPAT_SIGNED = 0x01

#: plausible recorder timestamps: 2000-01-01 .. 2100-01-01 in UNIX µs. In big-endian form
#: their first byte is 0 and their second byte lies in 0x03..0x0E.
TS_MIN_US = 946_684_800_000_000
TS_MAX_US = 4_102_444_800_000_000

#: a byte pattern where a record may start: plausible timestamp bytes, then a frame magic
RECORD_START = re.compile(rb"\x00[\x03-\x0e][\x00-\xff]{6}[\xfd\xfe]", re.DOTALL)


@functools.cache
def dialect() -> ModuleType:
    """pymavlink's ardupilotmega MAVLink 2 dialect (imported on first use)."""
    from pymavlink.dialects.v20 import ardupilotmega

    mod: ModuleType = ardupilotmega
    return mod


def message_class(msgid: int) -> Any | None:
    """The pymavlink message class for ``msgid``, or None when the dialect lacks it."""
    return dialect().mavlink_map.get(msgid)


def message_id(name: str) -> int | None:
    """The numeric ID of message ``name`` (e.g. ``"GPS_RAW_INT"``), None if unknown."""
    value = getattr(dialect(), f"MAVLINK_MSG_ID_{name}", None)
    return int(value) if value is not None else None


def message_name(msgid: int) -> str:
    cls = message_class(msgid)
    return str(cls.msgname) if cls is not None else f"UNKNOWN_{msgid}"


_STRUCT_TO_NUMPY = {
    "Q": "<u8",
    "q": "<i8",
    "I": "<u4",
    "i": "<i4",
    "H": "<u2",
    "h": "<i2",
    "B": "u1",
    "b": "i1",
    "f": "<f4",
    "d": "<f8",
    "c": "S1",
}


@functools.cache
def wire_dtype(msgid: int) -> np.dtype[np.void]:
    """numpy dtype of the full (untruncated) payload of ``msgid``, fields in wire order."""
    cls = message_class(msgid)
    if cls is None:
        raise KeyError(msgid)
    codes = re.findall(r"(\d*)([a-zA-Z])", cls.unpacker.format.lstrip("<"))
    fields: list[tuple[Any, ...]] = []
    for name, (count, code) in zip(cls.ordered_fieldnames, codes, strict=True):
        n = int(count) if count else 1
        if code == "s":
            fields.append((name, f"S{n}"))
        elif n > 1:
            fields.append((name, _STRUCT_TO_NUMPY[code], (n,)))
        else:
            fields.append((name, _STRUCT_TO_NUMPY[code]))
    dt = np.dtype(fields)
    assert dt.itemsize == cls.unpacker.size
    return dt


@dataclass(frozen=True, slots=True)
class Scan:
    """Every record found in a tlog, as parallel arrays of shape (n,).

    ``offset`` is the byte offset of the record (its 8-byte timestamp), ``ts_us`` the
    recorder timestamp (UNIX µs), ``msgid``/``sysid``/``compid`` from the frame header,
    ``payload_off``/``payload_len`` where the (possibly truncated) payload lies, and
    ``v2`` whether the frame is MAVLink 2. ``garbage`` lists (offset, n_bytes) of skipped
    regions; ``truncated_at`` is the offset of an incomplete last record, if any.
    """

    offset: np.ndarray
    ts_us: np.ndarray
    msgid: np.ndarray
    sysid: np.ndarray
    compid: np.ndarray
    payload_off: np.ndarray
    payload_len: np.ndarray
    v2: np.ndarray
    garbage: tuple[tuple[int, int], ...]
    truncated_at: int | None

    def __len__(self) -> int:
        return len(self.offset)


def _record_len(buf: bytes, p: int, n: int) -> int:
    """Length of the record starting at ``p``; 0 if no record starts there, -1 if cut off."""
    if p + TS_BYTES + 2 > n:
        return -1 if p < n else 0
    if buf[p] != 0 or not 3 <= buf[p + 1] <= 14:
        return 0
    magic = buf[p + 8]
    if magic == MAGIC_V2:
        if p + TS_BYTES + 3 > n:
            return -1
        size = TS_BYTES + HDR_V2 + buf[p + 9] + CRC_BYTES
        if buf[p + 10] & INCOMPAT_SIGNED:
            size += SIG_BYTES
    elif magic == MAGIC_V1:
        size = TS_BYTES + HDR_V1 + buf[p + 9] + CRC_BYTES
    else:
        return 0
    return size if p + size <= n else -1


def _frame_crc_ok(buf: bytes, p: int, size: int) -> bool | None:
    """CRC of the single record at ``p`` (None when its message ID is unknown)."""
    v2 = buf[p + 8] == MAGIC_V2
    hdr = HDR_V2 if v2 else HDR_V1
    plen = buf[p + 9]
    msgid = (buf[p + 15] | (buf[p + 16] << 8) | (buf[p + 17] << 16)) if v2 else buf[p + 13]
    cls = message_class(msgid)
    if cls is None:
        return None
    body = np.frombuffer(buf, np.uint8, hdr - 1 + plen, p + 9)[None, :]
    crc = x25_crc(body, np.array([hdr - 1 + plen]), int(cls.crc_extra))
    end = p + TS_BYTES + hdr + plen
    return int(crc[0]) == buf[end] | (buf[end + 1] << 8)


def valid_start(buf: bytes, p: int, n: int) -> int:
    """Size of the record at ``p`` if one that checks out (its CRC when the message ID is
    known, else a plausible following record) starts there, else 0."""
    size = _record_len(buf, p, n)
    if size <= 0:
        return 0
    ok = _frame_crc_ok(buf, p, size)
    if ok is None:
        q = p + size
        ok = q == n or _record_len(buf, q, n) != 0
    return size if ok else 0


def _resync(buf: bytes, p: int, n: int) -> int:
    """Offset of the next valid record start after ``p`` (``n`` when there is none)."""
    for m in RECORD_START.finditer(buf, p + 1):
        if valid_start(buf, m.start(), n):
            return m.start()
    return n


#: bytes examined at once when looking for record starts (bounds the temporary masks)
CANDIDATE_BLOCK = 1 << 23


def _candidates(arr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Offsets where a record header could start (timestamp bytes plausible, frame magic at
    +8, header inside the buffer) and the offset right after that record, int64 (k,)."""
    n = len(arr)
    found: list[np.ndarray] = []
    for lo in range(0, max(n - 10, 0), CANDIDATE_BLOCK):
        hi = min(lo + CANDIDATE_BLOCK, n - 10)
        magic = arr[lo + 8 : hi + 8]
        ok = (arr[lo:hi] == 0) & ((magic == MAGIC_V2) | (magic == MAGIC_V1))
        second = arr[lo + 1 : hi + 1]
        ok &= (second >= 3) & (second <= 14)
        found.append(np.flatnonzero(ok) + lo)
    c = np.concatenate(found) if found else np.zeros(0, np.int64)
    v2 = arr[c + 8] == MAGIC_V2
    signed = (arr[c + 10] & INCOMPAT_SIGNED).astype(bool) & v2
    size = np.where(v2, 20, 16) + arr[c + 9].astype(np.int64) + np.where(signed, SIG_BYTES, 0)
    return c.astype(np.int64), c + size


def scan(buf: bytes) -> Scan:
    """Find every record in ``buf`` (a whole tlog), resynchronising over garbage.

    Candidate record starts are found in bulk; the records are then the chain of candidates
    reached by stepping over each record's length from the start of the file. Where the chain
    breaks (garbage, a bad length byte) the scan resynchronises on the next record that checks
    out (:func:`valid_start`)."""
    n = len(buf)
    arr = np.frombuffer(buf, dtype=np.uint8)
    cand, after = _candidates(arr)
    k = np.searchsorted(cand, after)
    linked = (k < len(cand)) & (cand[np.minimum(k, max(len(cand) - 1, 0))] == after)
    nxt = np.where(linked, k, -1).tolist()
    after_l = after.tolist()
    chain: list[int] = []
    append = chain.append
    garbage: list[tuple[int, int]] = []
    truncated_at: int | None = None
    p = 0
    while p < n:
        i = int(np.searchsorted(cand, p))
        if i < len(cand) and cand[i] == p and after_l[i] <= n:
            while True:  # follow the chain of records
                append(i)
                j = nxt[i]
                if j < 0 or after_l[j] > n:
                    break
                i = j
            p = after_l[i]
            continue
        size = _record_len(buf, p, n)
        if size < 0:
            # a record header that runs past the end: truncated, unless it is garbage
            truncated_at = p
            break
        q = _resync(buf, p, n)
        garbage.append((p, q - p))
        p = q
    starts = cand[np.asarray(chain, dtype=np.int64)] if chain else np.zeros(0, np.int64)
    off = starts
    v2 = arr[off + 8] == MAGIC_V2 if len(off) else np.zeros(0, bool)
    ts_bytes = arr[off[:, None] + np.arange(TS_BYTES)] if len(off) else np.zeros((0, 8), np.uint8)
    ts_us = ts_bytes.copy().view(">u8").ravel().astype(np.int64)
    plen = arr[off + 9].astype(np.int64) if len(off) else np.zeros(0, np.int64)
    msgid = np.where(
        v2,
        _gather(arr, off + 15) | (_gather(arr, off + 16) << 8) | (_gather(arr, off + 17) << 16),
        _gather(arr, off + 13),
    )
    sysid = np.where(v2, _gather(arr, off + 13), _gather(arr, off + 11))
    compid = np.where(v2, _gather(arr, off + 14), _gather(arr, off + 12))
    payload_off = off + TS_BYTES + np.where(v2, HDR_V2, HDR_V1)
    return Scan(
        offset=off,
        ts_us=ts_us,
        msgid=msgid.astype(np.int64),
        sysid=sysid.astype(np.int64),
        compid=compid.astype(np.int64),
        payload_off=payload_off.astype(np.int64),
        payload_len=plen,
        v2=v2,
        garbage=tuple(garbage),
        truncated_at=truncated_at,
    )


def _gather(arr: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """``arr[idx]`` as int64, with indices past the end read as 0 (v1 frames are short)."""
    safe = np.minimum(idx, len(arr) - 1) if len(arr) else idx
    return np.where(idx < len(arr), arr[safe].astype(np.int64), 0) if len(idx) else idx


def x25_crc(body: np.ndarray, length: np.ndarray, crc_extra: int) -> np.ndarray:
    """X.25 CRC of each row of ``body`` (uint8, (n, w)) over its first ``length[i]`` bytes,
    then ``crc_extra``; returns uint16 (n,). Vectorised over rows, one pass per column."""
    crc = np.full(body.shape[0], 0xFFFF, dtype=np.uint32)

    def step(crc: np.ndarray, byte: np.ndarray) -> np.ndarray:
        tmp = (byte.astype(np.uint32) ^ (crc & 0xFF)) & 0xFF
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        return np.asarray(((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF)

    full = length >= body.shape[1]
    uniform = bool(np.all(length == body.shape[1]))
    for j in range(body.shape[1]):
        new = step(crc, body[:, j])
        crc = new if uniform or bool(full.all()) else np.where(j < length, new, crc)
    crc = step(crc, np.full(body.shape[0], crc_extra, dtype=np.uint8))
    return crc.astype(np.uint16)


@dataclass(frozen=True, slots=True)
class Decoded:
    """All records of one message ID whose CRC passed.

    ``values`` is a structured array (n,) in the message's wire layout; ``index`` the
    positions of those records in the :class:`Scan`; ``bad_crc`` the scan positions whose
    CRC failed (skipped).
    """

    msgid: int
    values: np.ndarray
    index: np.ndarray
    bad_crc: np.ndarray


#: rows gathered at once when decoding (bounds the temporary index arrays to ~40 MB)
DECODE_CHUNK = 65_536


def decode(buf: bytes, sc: Scan, msgid: int, sysid: int | None = None) -> Decoded:
    """Decode every record of ``msgid`` (from ``sysid`` when given), checking CRCs."""
    cls = message_class(msgid)
    if cls is None:
        raise KeyError(msgid)
    dt = wire_dtype(msgid)
    sel = sc.msgid == msgid
    if sysid is not None:
        sel &= sc.sysid == sysid
    idx = np.flatnonzero(sel)
    arr = np.frombuffer(buf, dtype=np.uint8)
    parts: list[np.ndarray] = []
    oks: list[np.ndarray] = []
    for lo in range(0, len(idx), DECODE_CHUNK):
        v, ok = _decode_chunk(arr, sc, idx[lo : lo + DECODE_CHUNK], dt, int(cls.crc_extra))
        parts.append(v)
        oks.append(ok)
    values = np.concatenate(parts) if parts else np.zeros(0, dtype=dt)
    ok_all = np.concatenate(oks) if oks else np.zeros(0, dtype=bool)
    return Decoded(msgid=msgid, values=values, index=idx[ok_all], bad_crc=idx[~ok_all])


def _take(arr: np.ndarray, start: np.ndarray, length: np.ndarray, width: int) -> np.ndarray:
    """Rows ``arr[start[i] : start[i] + length[i]]`` zero-padded to ``width``: uint8 (n, width)."""
    out = np.zeros((len(start), width), np.uint8)
    if width == 0 or not len(start):
        return out
    fits = start + width <= len(arr)
    if fits.any():  # one row copy per record from a strided view of the buffer
        out[fits] = np.lib.stride_tricks.sliding_window_view(arr, width)[start[fits]]
    for r in np.flatnonzero(~fits):  # the last records of the file only
        row = arr[start[r] : start[r] + width]
        out[r, : len(row)] = row
    cols = np.arange(width, dtype=np.int64)
    out[cols[None, :] >= length[:, None]] = 0
    return out


def _decode_chunk(
    arr: np.ndarray, sc: Scan, idx: np.ndarray, dt: np.dtype[np.void], crc_extra: int
) -> tuple[np.ndarray, np.ndarray]:
    """Decode the records at scan positions ``idx``; returns (values of good rows, crc ok)."""
    plen_sent = sc.payload_len[idx]
    hdr = np.where(sc.v2[idx], HDR_V2, HDR_V1)
    # CRC span: from the byte after the magic to the end of the payload as sent
    crc_start = sc.offset[idx] + TS_BYTES + 1
    crc_len = hdr - 1 + plen_sent
    body = _take(arr, crc_start, crc_len, int(crc_len.max()))
    crc = x25_crc(body, crc_len, crc_extra)
    crc_at = crc_start + crc_len
    stored = arr[crc_at].astype(np.uint16) | (arr[crc_at + 1].astype(np.uint16) << 8)
    ok = crc == stored
    # payloads, zero-padded to the full length (MAVLink 2 drops trailing zero bytes)
    good = idx[ok]
    plen = np.minimum(plen_sent[ok], dt.itemsize)
    raw = _take(arr, sc.payload_off[good], plen, dt.itemsize)
    return np.ascontiguousarray(raw).view(dt).ravel(), ok
