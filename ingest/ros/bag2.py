"""ROS 2 bags: a directory with ``metadata.yaml`` and sqlite3 (``.db3``) or MCAP storage.

Recognised (``sniff``) as: a directory holding ``metadata.yaml`` or ``.db3``/``.mcap``
files, or a single ``.db3`` file (``SQLite format 3\\0``). A directory of ``.mcap`` files
without ``metadata.yaml`` is refused with a message telling the user to open the ``.mcap``
files directly (each is then format ``mcap``); a single ``.mcap`` file is format ``mcap``.
``metadata.yaml`` is checked first (:mod:`ingest.ros2_meta`: field types; only CDR
serialisation). Any exception of rosbags or its storage plugins while opening is an
:class:`~ingest.errors.IngestError` naming the damaged storage file (and, for MCAP, the
offset).

Reading goes through ``rosbags.rosbag2.Reader``; decoding, roles and conversions are shared
with ROS 1 and MCAP (:mod:`ingest.ros_common`). Writing (:func:`write`) produces a rosbag2
version-9 bag with the topics of :mod:`ingest.ros_encode` and the navcert metadata in
``custom_data``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from rosbags.rosbag2 import Reader, StoragePlugin, Writer

from ingest.errors import CorruptRecordError, IngestError, one_line
from ingest.flightlog import FlightLog
from ingest.registry import RoleOverrides
from ingest.ros2_meta import check_metadata
from ingest.ros_common import (
    META_KEY,
    Container,
    connection_messages,
    meta_json,
    navcert_typestore,
    parse_meta,
    read_container,
    typestore_for,
)
from ingest.ros_encode import navcert_metadata, ros_topics
from ingest.ros_fields import Encoding
from ingest.ros_roles import TopicInfo
from ingest.ros_write import check_target, merged

FORMAT = "ros2"
SQLITE_MAGIC = b"SQLite format 3\x00"
Storage = Literal["sqlite3", "mcap"]


def sniff(path: Path, head: bytes) -> bool:
    """A bag directory (metadata.yaml or storage files) or a ``.db3`` sqlite file."""
    if path.is_dir():
        return (path / "metadata.yaml").is_file() or any(
            p.suffix in (".db3", ".mcap") for p in path.iterdir()
        )
    return head.startswith(SQLITE_MAGIC)


def _open_error(path: Path, err: Exception) -> IngestError:
    """Name the damaged storage file (and, for MCAP, the offset of the damage)."""
    files = sorted(path.iterdir()) if path.is_dir() else [path]
    for f in files:
        if f.suffix == ".mcap":
            from ingest.mcapfile import damage_info

            try:
                info = damage_info(f)
            except OSError:
                info = None
            if info is not None:
                off, kept = info
                hint = (
                    f"; open the .mcap file directly (format mcap) to keep the {kept} "
                    "messages before the damage"
                    if kept
                    else "; no complete message precedes the damage"
                )
                return CorruptRecordError(
                    f,
                    f"MCAP storage file of bag {path.name} is damaged or truncated ({err}){hint}",
                    offset=off,
                )
        if f.suffix == ".db3" and "malformed" in str(err):
            return CorruptRecordError(f, f"sqlite3 storage of bag {path.name} is damaged ({err})")
    return IngestError(path, f"cannot open ROS 2 bag: {type(err).__name__}: {one_line(err)}")


def read(path: Path, roles: RoleOverrides) -> FlightLog:
    """Read a ROS 2 bag directory (or a ``.db3`` file) into a FlightLog."""
    path = Path(path)
    if path.is_dir():
        check_metadata(path)
    try:
        reader = Reader(path)
        reader.open()
    except Exception as err:  # rosbags and its storage plugins raise many types on damage
        raise _open_error(path, err) from err
    try:
        return _read_open(path, reader, roles)
    finally:
        reader.close()


def _read_open(path: Path, reader: Reader, roles: RoleOverrides) -> FlightLog:
    conns = reader.connections
    topics: dict[str, TopicInfo] = {}
    for c in conns:
        prev = topics.get(c.topic)
        topics[c.topic] = TopicInfo(c.topic, c.msgtype, c.msgcount + (prev.count if prev else 0))
    defs = [
        (c.msgtype, c.msgdef.data) for c in conns if c.msgdef.data and c.msgdef.format.name == "MSG"
    ]
    store, skipped = typestore_for(defs, ros_version=2)
    storage = reader.storage
    files = [Path(p) for p in getattr(storage, "paths", [])] or (
        sorted(
            p for p in path.iterdir() if p.suffix in (".db3", ".mcap") or p.name == "metadata.yaml"
        )
        if path.is_dir()
        else [path]
    )
    md = getattr(storage, "metadata", None)
    custom = getattr(md, "custom", None) or {}
    meta = parse_meta(custom[META_KEY]) if META_KEY in custom else None
    ident = "mcap" if any(f.suffix == ".mcap" for f in files) else "sqlite3"
    details = {
        "storage": ident,
        "serialization": "cdr",
        "ros_distro": str(reader.ros_distro or "unknown"),
        "compression": str(reader.compression_mode or "none"),
    }
    if skipped:
        details["definitions_not_parsed"] = ", ".join(skipped)
    # sqlite3/mcap storage plugins raise their own exception types on damaged files
    messages = connection_messages(
        path, reader, conns, Exception, "cannot read bag messages: {err}"
    )

    encodings: dict[str, Encoding] = dict.fromkeys(topics, "cdr")
    dur = reader.duration / 1e9 if reader.message_count else 0.0
    container = Container(
        path,
        FORMAT,
        files,
        list(topics.values()),
        encodings,
        store,
        messages,
        details,
        [],
        meta,
        dur,
    )
    return read_container(container, roles)


def write(log: FlightLog, path: Path, storage: Storage | None = None) -> None:
    """Write ``log`` as a ROS 2 bag directory at ``path`` (which must not exist).

    ``storage`` "sqlite3" (default) or "mcap"; when None, a path ending in ``.mcap`` or
    ``_mcap`` selects MCAP storage. Topics: see :mod:`ingest.ros_encode`.
    """
    path = Path(path)
    check_target(log, path)
    if storage is None:
        storage = "mcap" if path.suffix == ".mcap" or path.name.endswith("_mcap") else "sqlite3"
    plugin = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}[storage]
    store = navcert_typestore(2)
    topics = ros_topics(log)
    writer = Writer(path, version=9, storage_plugin=plugin)
    writer.set_custom_data(META_KEY, meta_json(navcert_metadata(log)))
    writer.open()
    try:
        conns = [writer.add_connection(t.topic, t.msgtype, typestore=store) for t in topics]
        for t, k, raw in merged(topics, store, store.serialize_cdr, "cdr"):
            writer.write(conns[k], t, raw)
    finally:
        writer.close()
