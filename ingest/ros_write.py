"""Shared writer plumbing: serialise each :class:`OutTopic` and merge topics in time order."""

from __future__ import annotations

import heapq
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

from rosbags.typesys.store import Typestore

from ingest.errors import IngestError
from ingest.flightlog import FlightLog
from ingest.ros_encode import OutTopic

Serialize = Callable[[object, str], bytes | memoryview]


def merged(
    topics: Sequence[OutTopic], store: Typestore | None, serialize: Serialize | None
) -> Iterator[tuple[int, int, bytes | memoryview]]:
    """``(t_ns, topic index, serialised message)`` of every topic, in time order.

    ``serialize(msg, msgtype)`` turns a typed message into bytes; ``None`` means the topic's
    messages already are bytes (JSON).
    """

    def one(k: int, ot: OutTopic) -> Iterator[tuple[int, int, bytes | memoryview]]:
        for t, msg in zip(ot.t_ns.tolist(), ot.make(store), strict=True):
            yield t, k, (msg if serialize is None else serialize(msg, ot.msgtype))

    return heapq.merge(*(one(k, ot) for k, ot in enumerate(topics)), key=lambda x: x[0])


def check_target(log: FlightLog, path: Path) -> None:
    """Refuse to overwrite, and refuse a log with nothing to write."""
    if path.exists():
        raise IngestError(path, "already exists; navcert writers do not overwrite")
    if log.ins is None and log.gnss is None and log.imu is None:
        raise IngestError(path, "the FlightLog has no ins, gnss or imu stream to write")
    if not path.parent.is_dir():
        raise IngestError(path, f"parent folder {path.parent} does not exist")
