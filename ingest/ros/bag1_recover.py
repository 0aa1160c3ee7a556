"""Recover the messages of a ROS 1 bag whose index is missing (recording cut short).

A bag 2.0 file is a sequence of records ``uint32 header_len, header, uint32 data_len,
data``; header fields are ``uint32 len, name=value``; the ``op`` field says what the record
is (0x03 bag header, 0x05 chunk, 0x07 connection, 0x02 message, 0x04/0x06 index). The
index sits at the end, so an interrupted recording has chunks but no index and rosbags
refuses it. :func:`scan` walks the records from the start, opens every complete chunk
(``none``, ``bz2`` or ``lz4`` compression, bounded by :mod:`ingest.decompress`; a damaged
chunk is skipped and listed) and yields its connection and message records,
stopping at the first record that is cut short or malformed; :class:`Recovered` says where.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from ingest.decompress import DecompressionError, chunk_limit, decompress
from ingest.errors import one_line

OP_MSG, OP_BAG_HEADER, OP_CHUNK, OP_CONNECTION = 0x02, 0x03, 0x05, 0x07
MAGIC_LEN = 13  # b"#ROSBAG V2.0\n"


@dataclass
class Connection1:
    """A connection record: id, topic, message type (``pkg/msg/Type``) and definition."""

    conn: int
    topic: str
    msgtype: str
    msgdef: str


@dataclass
class Recovered:
    """What :func:`scan` found: connections, counts per connection, where it stopped."""

    connections: dict[int, Connection1] = field(default_factory=dict)
    counts: dict[int, int] = field(default_factory=dict)
    t_min: int | None = None
    t_max: int | None = None
    stop_offset: int = 0
    stop_reason: str = ""
    #: chunks skipped because their data were damaged: (byte offset, reason)
    bad_chunks: list[tuple[int, str]] = field(default_factory=list)


def header_fields(buf: bytes) -> dict[str, bytes]:
    """The ``name=value`` fields of a record header; ValueError when they overrun it."""
    out = {}
    pos = 0
    while pos + 4 <= len(buf):
        (n,) = struct.unpack_from("<I", buf, pos)
        name, _, value = buf[pos + 4 : pos + 4 + n].partition(b"=")
        out[name.decode("ascii", "replace")] = value
        pos += 4 + n
    if pos != len(buf):
        raise ValueError("record header fields overrun")
    return out


def _records(data: bytes, start: int) -> Iterator[tuple[int, dict[str, bytes], bytes]]:
    """``(end offset, header fields, data)`` of complete records in ``data`` from ``start``."""
    pos = start
    while pos + 4 <= len(data):
        (hlen,) = struct.unpack_from("<I", data, pos)
        if pos + 8 + hlen > len(data):
            return
        header = header_fields(data[pos + 4 : pos + 4 + hlen])
        if "op" not in header:
            raise ValueError(f"record at byte {pos} of its block has no op field")
        (dlen,) = struct.unpack_from("<I", data, pos + 4 + hlen)
        end = pos + 8 + hlen + dlen
        if end > len(data):
            return
        yield end, header, data[pos + 8 + hlen : end]
        pos = end


def _normalize(msgtype: str) -> str:
    parts = msgtype.split("/")
    return f"{parts[0]}/msg/{parts[1]}" if len(parts) == 2 else msgtype


def _chunk_data(header: dict[str, bytes], payload: bytes) -> bytes:
    """A chunk's records, decompressed within the limits of :mod:`ingest.decompress`."""
    kind = header.get("compression", b"none").decode("ascii", "replace")
    size = header.get("size", b"")
    declared = struct.unpack("<I", size)[0] if len(size) == 4 else None
    limit = chunk_limit(len(payload), declared)
    return decompress(kind, payload, limit, exact=declared is not None)


def _chunk_messages(
    inner: bytes, rec: Recovered, wanted: set[int] | None
) -> Iterator[tuple[int, int, bytes]]:
    for _, h, d in _records(inner, 0):
        iop = h.get("op", b"\xff")[0]
        if iop == OP_CONNECTION:
            (cid,) = struct.unpack("<I", h["conn"])
            f = header_fields(d)
            rec.connections[cid] = Connection1(
                cid,
                h["topic"].decode(),
                _normalize(f["type"].decode()),
                f.get("message_definition", b"").decode("utf-8", "replace"),
            )
        elif iop == OP_MSG:
            (cid,) = struct.unpack("<I", h["conn"])
            sec, nsec = struct.unpack("<II", h["time"])
            t = sec * 1_000_000_000 + nsec
            rec.counts[cid] = rec.counts.get(cid, 0) + 1
            rec.t_min = t if rec.t_min is None else min(rec.t_min, t)
            rec.t_max = t if rec.t_max is None else max(rec.t_max, t)
            if wanted is None or cid in wanted:
                yield cid, t, d


#: what a damaged record raises while it is parsed
RECORD_ERRORS = (ValueError, KeyError, IndexError, struct.error, OSError, EOFError)


def scan(path: Path, rec: Recovered, wanted: set[int] | None) -> Iterator[tuple[int, int, bytes]]:
    """Yield ``(conn id, time ns, raw)`` of messages (of ``wanted`` connections, all if
    None) from the complete chunks; fill ``rec`` with connections, counts, the chunks that
    were skipped (damaged) and where the scan stopped."""
    data = path.read_bytes()
    pos = MAGIC_LEN
    rec.stop_offset, rec.stop_reason = len(data), "end of file"
    last_end = pos
    records = _records(data, pos)
    while True:
        try:
            got = next(records, None)
        except RECORD_ERRORS as err:
            rec.stop_offset, rec.stop_reason = last_end, f"malformed record ({one_line(err)})"
            return
        if got is None:
            break
        end, header, payload = got
        op = header.get("op", b"\xff")[:1] or b"\xff"
        if op[0] == OP_CHUNK:
            try:
                inner = _chunk_data(header, payload)
                yield from _chunk_messages(inner, rec, wanted)
            except (DecompressionError, *RECORD_ERRORS) as err:
                rec.bad_chunks.append((last_end, f"{type(err).__name__}: {one_line(err)}"))
        last_end = end
    if last_end < len(data):
        rec.stop_offset, rec.stop_reason = last_end, "record cut short"
