"""ROS 1 bags (format 2.0, magic ``#ROSBAG V2.0\\n``), read and written through rosbags.

Message definitions stored in the bag's connection records are used to decode (bundled
Noetic definitions as fallback); decoding, roles and conversions are shared with ROS 2 and
MCAP (:mod:`ingest.ros_common`). A bag whose index is missing (recording interrupted) is
read by scanning its chunks (:mod:`ingest.ros1_recover`): every complete chunk is kept and
a ``TRUNCATED`` warning gives the byte offset where the data stops; when nothing can be
recovered, the error names the file and the offset (``rosbag reindex`` repairs such bags).
The navcert metadata message sits in the first chunk and is recovered with it.

The writer produces an uncompressed bag with the topics of :mod:`ingest.ros_encode` and
one ``/navcert/metadata`` ``std_msgs/String`` message (JSON: clocks, altitude datum) that
the reader uses to restore the streams' clocks.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Literal

from rosbags.rosbag1 import Reader, ReaderError, Writer
from rosbags.typesys.store import Typestore

from ingest.errors import CorruptRecordError, IngestError, IngestWarning, WarningKind, one_line
from ingest.flightlog import FlightLog
from ingest.registry import RoleOverrides
from ingest.ros1_chunks import bound_chunks, tolerant_messages
from ingest.ros1_recover import RECORD_ERRORS, Recovered, scan
from ingest.ros_common import (
    META_TOPIC,
    Container,
    MessageIter,
    meta_json,
    navcert_typestore,
    parse_meta,
    read_container,
    typestore_for,
)
from ingest.ros_encode import navcert_metadata, ros_topics
from ingest.ros_fields import STRING, Encoding
from ingest.ros_roles import TopicInfo
from ingest.ros_write import check_target, merged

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
    topics: dict[str, TopicInfo] = {}
    for c in conns:
        prev = topics.get(c.topic)
        topics[c.topic] = TopicInfo(c.topic, c.msgtype, c.msgcount + (prev.count if prev else 0))
    store, skipped = typestore_for([(c.msgtype, c.msgdef.data) for c in conns], ros_version=1)

    warnings: list[IngestWarning] = []
    messages = tolerant_messages(path, reader, conns, warnings)
    meta = _meta(messages, topics, store)
    details = {"storage": "rosbag1", "serialization": "ros1", "ros_distro": "ros1"}
    publishers = {c.topic: str(getattr(c.ext, "callerid", "") or "") for c in conns}
    if skipped:
        details["definitions_not_parsed"] = ", ".join(skipped)
    encodings: dict[str, Encoding] = dict.fromkeys(topics, "ros1")
    dur = reader.duration / 1e9 if reader.message_count else 0.0
    container = Container(
        path,
        FORMAT,
        [path],
        list(topics.values()),
        encodings,
        store,
        messages,
        details,
        warnings,
        meta,
        dur,
    )
    container.publishers = {t: p for t, p in publishers.items() if p}
    return read_container(container, roles)


def _meta(messages: MessageIter, topics: dict[str, TopicInfo], store: Typestore) -> Any:
    """The navcert metadata of the bag's ``/navcert/metadata`` message, or None."""
    info = topics.get(META_TOPIC)
    if info is None or info.msgtype != STRING:
        return None
    for _, _, raw in messages({META_TOPIC}):
        try:
            return parse_meta(getattr(store.deserialize_ros1(bytes(raw), STRING), "data", ""))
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
    topics: dict[str, TopicInfo] = {}
    conns_of: dict[str, set[int]] = {}
    for cid, c in rec.connections.items():
        prev = topics.get(c.topic)
        n = rec.counts.get(cid, 0) + (prev.count if prev else 0)
        topics[c.topic] = TopicInfo(c.topic, c.msgtype, n)
        conns_of.setdefault(c.topic, set()).add(cid)
    defs = [(c.msgtype, c.msgdef) for c in rec.connections.values() if c.msgdef]
    store, skipped = typestore_for(defs, ros_version=1)

    def messages(wanted: set[str]) -> Iterator[tuple[str, int, bytes | memoryview]]:
        ids = {cid for t in wanted for cid in conns_of.get(t, set())}
        for cid, t, raw in scan(path, Recovered(), wanted=ids):
            yield rec.connections[cid].topic, t, raw

    meta = _meta(messages, topics, store)
    bad = [
        IngestWarning(
            WarningKind.CRC,
            f"ROS 1 bag chunk skipped (damaged: {why}); the other chunks are kept",
            str(path),
            offset=off,
        )
        for off, why in rec.bad_chunks
    ]
    warning = IngestWarning(
        WarningKind.TRUNCATED,
        f"ROS 1 bag without index ({where[1]}): {sum(rec.counts.values())} messages "
        f"recovered from its complete chunks; the data after the last one is lost "
        f"({rec.stop_reason})",
        str(path),
        offset=rec.stop_offset,
    )
    details = {"storage": "rosbag1 (unindexed, recovered)", "serialization": "ros1"}
    if skipped:
        details["definitions_not_parsed"] = ", ".join(skipped)
    dur = (rec.t_max - rec.t_min) / 1e9 if rec.t_min is not None and rec.t_max is not None else 0.0
    encodings: dict[str, Encoding] = dict.fromkeys(topics, "ros1")
    container = Container(
        path,
        FORMAT,
        [path],
        list(topics.values()),
        encodings,
        store,
        messages,
        details,
        [*bad, warning],
        meta,
        dur,
    )
    return read_container(container, roles)


def write(
    log: FlightLog,
    path: Path,
    *,
    compression: Literal["none", "bz2", "lz4"] = "none",
    chunk_bytes: int = 1 << 20,
) -> None:
    """Write ``log`` as a ROS 1 bag at ``path`` (which must not exist).

    ``chunk_bytes`` (uncompressed) bounds what an interrupted recording loses.
    """
    path = Path(path)
    check_target(log, path)
    store = navcert_typestore(1)
    topics = ros_topics(log)
    writer = Writer(path)
    writer.chunk_threshold = chunk_bytes
    if compression != "none":
        fmt = {"bz2": Writer.CompressionFormat.BZ2, "lz4": Writer.CompressionFormat.LZ4}
        writer.set_compression(fmt[compression])
    writer.open()
    try:
        conns = [writer.add_connection(t.topic, t.msgtype, typestore=store) for t in topics]
        meta_conn = writer.add_connection(META_TOPIC, STRING, typestore=store)
        t_first = min(int(t.t_ns[0]) for t in topics if len(t.t_ns)) if topics else 0
        text = store.types[STRING](data=meta_json(navcert_metadata(log)))
        writer.write(meta_conn, max(t_first, 0), store.serialize_ros1(text, STRING))
        for t, k, raw in merged(topics, store, store.serialize_ros1, "ros1"):
            writer.write(conns[k], t, raw)
    finally:
        writer.close()
