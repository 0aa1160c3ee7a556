"""Write a FlightLog as a ROS 2 bag directory (rosbag2 version 9) through rosbags.

The topics are those of :mod:`ingest.ros.write.encode` (CDR), the navcert metadata goes in
``metadata.yaml``'s ``custom_data`` (read back by :mod:`ingest.ros.bag2`); sqlite3 or MCAP
storage.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Literal

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys.store import Typestore

from ingest.flightlog import FlightLog
from ingest.ros.meta import META_KEY
from ingest.ros.write.container import write_container
from ingest.ros.write.encode import OutTopic

Storage = Literal["sqlite3", "mcap"]


class _Bag:
    """The :class:`~ingest.ros.write.container.Sink` of an open rosbags ROS 2 writer."""

    def __init__(self, writer: Writer, store: Typestore) -> None:
        self.writer, self.store = writer, store

    def add(self, topic: OutTopic) -> Any:
        return self.writer.add_connection(topic.topic, topic.msgtype, typestore=self.store)

    def metadata(self, text: str) -> None:
        self.writer.set_custom_data(META_KEY, text)  # written to metadata.yaml on close

    def write(self, handle: Any, t_ns: int, raw: bytes | memoryview) -> None:
        self.writer.write(handle, t_ns, raw)


def write(log: FlightLog, path: Path, storage: Storage | None = None) -> None:
    """Write ``log`` as a ROS 2 bag directory at ``path`` (which must not exist).

    ``storage`` "sqlite3" (default) or "mcap"; when None, a path ending in ``.mcap`` or
    ``_mcap`` selects MCAP storage. Topics: see :mod:`ingest.ros.write.encode`.
    """
    path = Path(path)
    if storage is None:
        storage = "mcap" if path.suffix == ".mcap" or path.name.endswith("_mcap") else "sqlite3"
    chosen = storage

    @contextmanager
    def opened(store: Typestore | None) -> Iterator[_Bag]:
        assert store is not None
        plugin = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}[chosen]
        writer = Writer(path, version=9, storage_plugin=plugin)
        writer.open()
        try:
            yield _Bag(writer, store)
        finally:
            writer.close()

    write_container(log, path, "cdr", opened)
