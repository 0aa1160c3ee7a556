"""What the ROS 1, ROS 2 and MCAP writers share: one pipeline from a FlightLog to a container.

:func:`write_container` refuses what cannot be written (:func:`check_target`), turns the
log's streams into topics (:mod:`ingest.ros.write.encode`, or
:mod:`ingest.ros.write.encode_json` for JSON), registers them with the container, stores the
navcert metadata (:mod:`ingest.ros.meta`) and writes every message in time order
(:mod:`ingest.ros.write.merge`). A format supplies only its :class:`Sink`: how the container
is opened and closed, how a topic is registered, where the metadata goes and how one
message is written.
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import AbstractContextManager
from pathlib import Path
from typing import Protocol, TypeVar

from rosbags.typesys.store import Typestore

from ingest.errors import IngestError
from ingest.flightlog import FlightLog
from ingest.ros.fields import Encoding
from ingest.ros.meta import meta_json
from ingest.ros.typestore import navcert_typestore
from ingest.ros.write.encode import OutTopic, navcert_metadata, ros_topics
from ingest.ros.write.encode_json import json_topics
from ingest.ros.write.merge import merged

H = TypeVar("H")


class Sink(Protocol[H]):
    """An opened container being written; ``H`` is its handle of a registered topic."""

    def add(self, topic: OutTopic) -> H:
        """Register ``topic`` (in the order of the topics); its handle."""
        ...

    def metadata(self, text: str) -> None:
        """Store the navcert metadata JSON ``text`` (after every topic is registered)."""
        ...

    def write(self, handle: H, t_ns: int, raw: bytes | memoryview) -> None:
        """Write one serialised message of the topic of ``handle`` (in time order)."""
        ...


def check_target(log: FlightLog, path: Path) -> None:
    """Refuse to overwrite, and refuse a log with nothing to write."""
    if path.exists():
        raise IngestError(path, "already exists; navcert writers do not overwrite")
    if log.ins is None and log.gnss is None and log.imu is None:
        raise IngestError(path, "the FlightLog has no ins, gnss or imu stream to write")
    if not path.parent.is_dir():
        raise IngestError(path, f"parent folder {path.parent} does not exist")


def write_container(
    log: FlightLog,
    path: Path,
    encoding: Encoding,
    opened: Callable[[Typestore | None], AbstractContextManager[Sink[H]]],
) -> None:
    """Write ``log`` at ``path`` with messages in ``encoding``: ROS 1 or ROS 2 (``cdr``)
    serialisation of the ROS topics, or ``json`` (navcert's JSON topics, MCAP only).

    ``opened(typestore)`` opens the container (the typestore is None for JSON) and closes it
    when its context ends.
    """
    check_target(log, path)
    store = None if encoding == "json" else navcert_typestore(1 if encoding == "ros1" else 2)
    topics = json_topics(log) if store is None else ros_topics(log)
    if store is None:
        serialize = None
    else:
        serialize = store.serialize_ros1 if encoding == "ros1" else store.serialize_cdr
    with opened(store) as sink:
        handles = [sink.add(t) for t in topics]
        sink.metadata(meta_json(navcert_metadata(log)))
        for t_ns, k, raw in merged(topics, store, serialize, None if store is None else encoding):
            sink.write(handles[k], t_ns, raw)
