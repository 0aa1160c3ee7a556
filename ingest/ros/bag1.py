"""ROS 1 bags (format 2.0, magic ``#ROSBAG V2.0\\n``), read through rosbags.

Message definitions stored in the bag's connection records are used to decode (bundled
Noetic definitions as fallback); decoding, roles and conversions are shared with ROS 2 and
MCAP (:mod:`ingest.ros.container`). A bag whose index is missing (recording interrupted) is
read by scanning its chunks (:mod:`ingest.ros.bag1_recover`): every complete chunk is kept and
a ``TRUNCATED`` warning gives the byte offset where the data stops; when nothing can be
recovered, the error names the file and the offset (``rosbag reindex`` repairs such bags).
The navcert metadata message sits in the first chunk and is recovered with it.

navcert's writer (:mod:`ingest.ros.write.bag1`) adds one ``/navcert/metadata``
``std_msgs/String`` message (JSON: clocks, altitude datum) that the reader uses to restore
the streams' clocks (:mod:`ingest.ros.meta`).
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from rosbags.rosbag1 import Reader, ReaderError

from ingest.errors import CorruptRecordError, IngestError, IngestWarning, WarningKind, one_line
from ingest.flightlog import FlightLog
from ingest.roles import RoleOverrides
from ingest.ros.bag1_chunks import bound_chunks, tolerant_messages
from ingest.ros.bag1_recover import RECORD_ERRORS, Recovered, scan
from ingest.ros.container import (
    Container,
    bag_container,
    connection_rows,
    read_container,
    reader_duration_s,
    span_s,
)
from ingest.ros.fields import STRING
from ingest.ros.meta import META_TOPIC, parse_meta

FORMAT = "ros1"
MAGIC = b"#ROSBAG V2.0\n"
#: what rosbags raises while opening a damaged bag (besides its ReaderError)
OPEN_ERRORS = (ReaderError, AssertionError, MemoryError, OverflowError, *RECORD_ERRORS)


def sniff(path: Path, head: bytes) -> bool:
    """ROS 1 bag version 2.0 by its first line."""
    return head.startswith(MAGIC)


def _index_problem(path: Path) -> tuple[int, str] | None:
    """(offset, reason) when the bag header's index position is missing or past the end."""
    size = path.stat().st_size
    with path.open("rb") as fh:
        head = fh.read(4096 + len(MAGIC))
    body = head[len(MAGIC) :]
    if len(body) < 4:
        return len(head), "file ends inside the bag header"
    hlen = struct.unpack_from("<I", body)[0]
    fields = body[4 : 4 + hlen]
    pos = 0
    index_pos = None
    while pos + 4 <= len(fields):
        flen = struct.unpack_from("<I", fields, pos)[0]
        name, _, value = fields[pos + 4 : pos + 4 + flen].partition(b"=")
        if name == b"index_pos" and len(value) == 8:
            index_pos = struct.unpack("<Q", value)[0]
        pos += 4 + flen
    if index_pos is None:
        return len(MAGIC), "bag header has no index_pos field"
    if index_pos == 0:
        return len(MAGIC), "bag has no index (index_pos is 0)"
    if index_pos >= size:
        return size, f"index expected at byte offset {index_pos} but the file has {size} bytes"
    return None


def read(path: Path, roles: RoleOverrides) -> FlightLog:
    """Read a ROS 1 bag into a FlightLog."""
    path = Path(path)
    try:
        reader = Reader(path)
        reader.open()
    except PermissionError as err:
        raise IngestError(path, f"cannot open ROS 1 bag: {err}") from err
    except OPEN_ERRORS as err:
        # a missing or damaged index: recover what the chunks hold
        where = _index_problem(path) or (
            len(MAGIC),
            f"bag index is damaged ({type(err).__name__}: {one_line(err)})",
        )
        log = _read_unindexed(path, roles, where)
        if log is not None:
            return log
        hint = "; the recording was probably interrupted, `rosbag reindex` can repair it"
        raise CorruptRecordError(
            path, f"cannot open ROS 1 bag: {where[1]}{hint}", offset=where[0]
        ) from err
    try:
        bound_chunks(reader)
        return _read_open(path, reader, roles)
    finally:
        reader.close()


def _read_open(path: Path, reader: Reader, roles: RoleOverrides) -> FlightLog:
    conns = reader.connections
    warnings: list[IngestWarning] = []
    container = bag_container(
        path,
        FORMAT,
        connection_rows(reader),
        [(c.msgtype, c.msgdef.data) for c in conns],
        tolerant_messages(path, reader, conns, warnings),
        ros_version=1,
        details={"storage": "rosbag1", "serialization": "ros1", "ros_distro": "ros1"},
        warnings=warnings,
        duration_s=reader_duration_s(reader),
    )
    container.meta = _meta(container)
    publishers = {c.topic: str(getattr(c.ext, "callerid", "") or "") for c in conns}
    container.publishers = {t: p for t, p in publishers.items() if p}
    return read_container(container, roles)


def _meta(c: Container) -> Any:
    """The navcert metadata of the bag's ``/navcert/metadata`` message, or None."""
    info = next((t for t in c.topics if t.topic == META_TOPIC), None)
    if info is None or info.msgtype != STRING or c.typestore is None:
        return None
    for _, _, raw in c.messages({META_TOPIC}):
        try:
            return parse_meta(getattr(c.typestore.deserialize_ros1(bytes(raw), STRING), "data", ""))
        except Exception:  # rosbags raises several types on damaged bytes
            return None
    return None


def _read_unindexed(path: Path, roles: RoleOverrides, where: tuple[int, str]) -> FlightLog | None:
    """The messages of the complete chunks of a bag without index, with a TRUNCATED
    warning; None when no message could be recovered."""
    rec = Recovered()
    for _ in scan(path, rec, wanted=set()):
        pass
    if not rec.counts:
        return None
    conns_of: dict[str, set[int]] = {}
    for cid, c in rec.connections.items():
        conns_of.setdefault(c.topic, set()).add(cid)

    def messages(wanted: set[str]) -> Iterator[tuple[str, int, bytes | memoryview]]:
        ids = {cid for t in wanted for cid in conns_of.get(t, set())}
        for cid, t, raw in scan(path, Recovered(), wanted=ids):
            yield rec.connections[cid].topic, t, raw

    bad = [
        IngestWarning(
            WarningKind.CRC,
            f"ROS 1 bag chunk skipped (damaged: {why}); the other chunks are kept",
            str(path),
            offset=off,
        )
        for off, why in rec.bad_chunks
    ]
    container = bag_container(
        path,
        FORMAT,
        [(c.topic, c.msgtype, rec.counts.get(cid, 0)) for cid, c in rec.connections.items()],
        [(c.msgtype, c.msgdef) for c in rec.connections.values() if c.msgdef],
        messages,
        ros_version=1,
        details={"storage": "rosbag1 (unindexed, recovered)", "serialization": "ros1"},
        duration_s=span_s(rec.t_min, rec.t_max),
    )
    container.meta = _meta(container)
    container.warnings = [
        *bad,
        IngestWarning(
            WarningKind.TRUNCATED,
            f"ROS 1 bag without index ({where[1]}): {sum(rec.counts.values())} messages "
            f"recovered from its complete chunks; the data after the last one is lost "
            f"({rec.stop_reason})",
            str(path),
            offset=rec.stop_offset,
        ),
    ]
    return read_container(container, roles)
