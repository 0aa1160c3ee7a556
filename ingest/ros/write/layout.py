"""Byte layout of the fixed-layout ROS messages, for bulk decoding and bulk encoding.

Messages of :data:`ingest.ros.fields.BULK_TYPES` are a header (stamp + ``frame_id``) and
then numeric fields only (:data:`ingest.ros.fields.FIELDS`), so once the length of
``frame_id`` is known every field sits at a fixed offset:

* ROS 2 CDR (little-endian): 4-byte encapsulation ``00 01 00 00``; ``int32 sec``,
  ``uint32 nanosec``, ``uint32 len`` + ``frame_id`` + NUL; each following primitive aligned
  to its own size counted from the end of the encapsulation header (writers may pad the
  end to 4 bytes; the bulk decoder accepts up to 7 padding bytes, the encoder writes none,
  as rosbags does).
* ROS 1: ``uint32 seq``, ``uint32 secs``, ``uint32 nsecs``, ``uint32 len`` + ``frame_id``
  (no NUL), then the fields packed without padding.

:func:`encode_bulk` writes many messages at once from a (n, k) value matrix. The writers
check its first message against rosbags' own serialisation of the same typed message and
use the per-message path when they differ.
"""

from __future__ import annotations

import numpy as np

from ingest.ros.fields import FIELDS, Encoding


def field_offsets(
    msgtype: str, encoding: Encoding, strlen: int
) -> tuple[list[tuple[int, np.dtype[np.generic], int]], int]:
    """``[(offset, dtype, count)]`` of each numeric field and the unpadded end offset.

    ``strlen`` is the serialised length of ``frame_id`` (CDR: including the NUL).
    """
    pos = 16 + strlen
    out: list[tuple[int, np.dtype[np.generic], int]] = []
    for _, dt, count in FIELDS[msgtype]:
        item = np.dtype("<" + dt)
        if encoding == "cdr":
            rel = pos - 4
            pos = 4 + (rel + item.itemsize - 1) // item.itemsize * item.itemsize
        out.append((pos, item, count))
        pos += item.itemsize * count
    return out, pos


def encode_bulk(
    msgtype: str,
    encoding: Encoding,
    t_ns: np.ndarray,
    frame_id: str,
    values: np.ndarray,
    seq0: int = 0,
) -> tuple[bytes, int]:
    """Serialise n messages; returns (all bytes, size of one message).

    ``t_ns`` int64 (n,) header stamps; ``values`` (n, k) in :data:`FIELDS` order; ROS 1
    header ``seq`` counts from ``seq0``.
    """
    fid = frame_id.encode()
    strlen = len(fid) + (1 if encoding == "cdr" else 0)
    fields, end = field_offsets(msgtype, encoding, strlen)
    size = end  # rosbags does not pad the end of a CDR message; readers accept both
    n = len(t_ns)
    buf = np.zeros((n, size), dtype=np.uint8)
    sec, nsec = np.divmod(np.asarray(t_ns, dtype=np.int64), 1_000_000_000)
    if encoding == "cdr":
        buf[:, 1] = 1  # CDR_LE encapsulation
        buf[:, 4:8] = sec.astype("<i4").view(np.uint8).reshape(n, 4)
    else:
        buf[:, 0:4] = np.arange(seq0, seq0 + n, dtype="<u4").view(np.uint8).reshape(n, 4)  # seq
        buf[:, 4:8] = sec.astype("<u4").view(np.uint8).reshape(n, 4)
    buf[:, 8:12] = nsec.astype("<u4").view(np.uint8).reshape(n, 4)
    buf[:, 12:16] = np.frombuffer(np.uint32(strlen).astype("<u4").tobytes(), np.uint8)
    buf[:, 16 : 16 + len(fid)] = np.frombuffer(fid, np.uint8)
    col = 0
    for off, item, count in fields:
        v = np.ascontiguousarray(values[:, col : col + count]).astype(item)
        buf[:, off : off + item.itemsize * count] = v.view(np.uint8).reshape(n, -1)
        col += count
    return buf.tobytes(), size
