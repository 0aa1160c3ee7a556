"""Write a FlightLog as one MCAP file: ROS 2 CDR channels (profile ``ros2``) or JSON channels.

CDR channels carry the topics of :mod:`ingest.ros.write.encode` with ``ros2msg`` schemas;
JSON channels those of :mod:`ingest.ros.write.encode_json` with the JSON schemas of
:mod:`ingest.ros.write.json_schema` (``docs/mcap_json_schema.md``). The navcert metadata is
a Metadata record (read back by :mod:`ingest.ros.mcapfile`). Chunks are zstd-compressed by
default.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Literal

from mcap.writer import CompressionType, Writer
from rosbags.typesys.store import Typestore

from ingest.errors import IngestError
from ingest.flightlog import FlightLog
from ingest.ros.fields import Encoding
from ingest.ros.meta import META_KEY
from ingest.ros.write.container import check_target, write_container
from ingest.ros.write.encode import OutTopic
from ingest.ros.write.json_schema import schema_bytes

McapEncoding = Literal["ros2", "json"]
Compression = Literal["zstd", "lz4", "none"]
#: MCAP encoding name -> the messages' encoding
ENCODINGS: dict[str, Encoding] = {"ros2": "cdr", "json": "json"}


class _File:
    """The :class:`~ingest.ros.write.container.Sink` of an MCAP writer (one channel a
    topic, one schema a message type)."""

    def __init__(self, writer: Writer, store: Typestore | None) -> None:
        self.writer, self.store = writer, store
        self.schema_ids: dict[str, int] = {}
        self.seq: dict[int, int] = {}

    def add(self, topic: OutTopic) -> int:
        w, store, msgtype = self.writer, self.store, topic.msgtype
        if msgtype not in self.schema_ids:
            if store is not None:
                text, _ = store.generate_msgdef(msgtype, ros_version=2)
                self.schema_ids[msgtype] = w.register_schema(msgtype, "ros2msg", text.encode())
            else:
                self.schema_ids[msgtype] = w.register_schema(
                    msgtype, "jsonschema", schema_bytes(msgtype)
                )
        channel = w.register_channel(
            topic.topic, "cdr" if store else "json", self.schema_ids[msgtype]
        )
        self.seq[channel] = 0
        return channel

    def metadata(self, text: str) -> None:
        self.writer.add_metadata(META_KEY, {"json": text})

    def write(self, handle: int, t_ns: int, raw: bytes | memoryview) -> None:
        seq = self.seq[handle]
        self.writer.add_message(
            handle, log_time=t_ns, data=bytes(raw), publish_time=t_ns, sequence=seq
        )
        self.seq[handle] = seq + 1


def write(
    log: FlightLog,
    path: Path,
    encoding: McapEncoding = "ros2",
    *,
    chunk_size: int = 1 << 20,
    compression: Compression = "zstd",
) -> None:
    """Write ``log`` as one MCAP file: ROS 2 CDR channels (profile ros2) or JSON channels.

    ``chunk_size`` (bytes, before compression) bounds what a truncation can lose;
    ``compression`` is the chunks' compression.
    """
    path = Path(path)
    if encoding not in ENCODINGS:
        check_target(log, path)  # (its refusals come first, as for a known encoding)
        raise IngestError(path, f"unknown MCAP encoding {encoding!r}; use 'ros2' or 'json'")

    @contextmanager
    def opened(store: Typestore | None) -> Iterator[_File]:
        with path.open("wb") as fh:
            kind = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}
            w = Writer(
                fh, chunk_size=chunk_size, compression=kind.get(compression, CompressionType.NONE)
            )
            w.start(profile="ros2" if store is not None else "", library="navcert")
            yield _File(w, store)
            w.finish()  # type: ignore[no-untyped-call]

    write_container(log, path, ENCODINGS[encoding], opened)
