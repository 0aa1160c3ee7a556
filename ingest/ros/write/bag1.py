"""Write a FlightLog as a ROS 1 bag (format 2.0) through rosbags.

The topics are those of :mod:`ingest.ros.write.encode`, plus one ``/navcert/metadata``
``std_msgs/String`` message (JSON: clocks, altitude datum) at the time of the first
message, which the reader (:mod:`ingest.ros.bag1`) uses to restore the streams' clocks.
Uncompressed by default; bz2 or lz4 chunks on request.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Literal

from rosbags.rosbag1 import Writer
from rosbags.typesys.store import Typestore

from ingest.flightlog import FlightLog
from ingest.ros.fields import STRING
from ingest.ros.meta import META_TOPIC
from ingest.ros.write.container import write_container
from ingest.ros.write.encode import OutTopic

Compression = Literal["none", "bz2", "lz4"]


class _Bag:
    """The :class:`~ingest.ros.write.container.Sink` of an open rosbags ROS 1 writer."""

    def __init__(self, writer: Writer, store: Typestore) -> None:
        self.writer, self.store = writer, store
        self.topics: list[OutTopic] = []

    def add(self, topic: OutTopic) -> Any:
        self.topics.append(topic)
        return self.writer.add_connection(topic.topic, topic.msgtype, typestore=self.store)

    def metadata(self, text: str) -> None:
        conn = self.writer.add_connection(META_TOPIC, STRING, typestore=self.store)
        topics = self.topics
        t_first = min(int(t.t_ns[0]) for t in topics if len(t.t_ns)) if topics else 0
        msg = self.store.types[STRING](data=text)
        self.writer.write(conn, max(t_first, 0), self.store.serialize_ros1(msg, STRING))

    def write(self, handle: Any, t_ns: int, raw: bytes | memoryview) -> None:
        self.writer.write(handle, t_ns, raw)


def write(
    log: FlightLog,
    path: Path,
    *,
    compression: Compression = "none",
    chunk_bytes: int = 1 << 20,
) -> None:
    """Write ``log`` as a ROS 1 bag at ``path`` (which must not exist).

    ``chunk_bytes`` (uncompressed) bounds what an interrupted recording loses.
    """

    @contextmanager
    def opened(store: Typestore | None) -> Iterator[_Bag]:
        assert store is not None
        writer = Writer(path)
        writer.chunk_threshold = chunk_bytes
        if compression != "none":
            fmt = {"bz2": Writer.CompressionFormat.BZ2, "lz4": Writer.CompressionFormat.LZ4}
            writer.set_compression(fmt[compression])
        writer.open()
        try:
            yield _Bag(writer, store)
        finally:
            writer.close()

    write_container(log, Path(path), "ros1", opened)
