"""ROS 2 bags: a directory with ``metadata.yaml`` and sqlite3 (``.db3``) or MCAP storage.

Recognised (``sniff``) as: a directory holding ``metadata.yaml`` or ``.db3``/``.mcap``
files, or a single ``.db3`` file (``SQLite format 3\\0``). A directory of ``.mcap`` files
without ``metadata.yaml`` is refused with a message telling the user to open the ``.mcap``
files directly (each is then format ``mcap``); a single ``.mcap`` file is format ``mcap``.
``metadata.yaml`` is checked first (:mod:`ingest.ros.bag2_meta`: field types; only CDR
serialisation). Any exception of rosbags or its storage plugins while opening is an
:class:`~ingest.errors.IngestError` naming the damaged storage file (and, for MCAP, the
offset).

Reading goes through ``rosbags.rosbag2.Reader``; decoding, roles and conversions are shared
with ROS 1 and MCAP (:mod:`ingest.ros.container`). navcert's writer
(:mod:`ingest.ros.write.bag2`) stores its metadata in ``custom_data`` (:mod:`ingest.ros.meta`).
"""

from __future__ import annotations

from pathlib import Path

from rosbags.rosbag2 import Reader

from ingest.errors import CorruptRecordError, IngestError, one_line
from ingest.flightlog import FlightLog
from ingest.roles import RoleOverrides
from ingest.ros.bag2_meta import check_metadata
from ingest.ros.container import (
    bag_container,
    connection_messages,
    connection_rows,
    read_container,
    reader_duration_s,
)
from ingest.ros.meta import META_KEY, parse_meta

FORMAT = "ros2"
SQLITE_MAGIC = b"SQLite format 3\x00"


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
            from ingest.ros.mcapfile import damage_info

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
    defs = [
        (c.msgtype, c.msgdef.data) for c in conns if c.msgdef.data and c.msgdef.format.name == "MSG"
    ]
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
    ident = "mcap" if any(f.suffix == ".mcap" for f in files) else "sqlite3"
    details = {
        "storage": ident,
        "serialization": "cdr",
        "ros_distro": str(reader.ros_distro or "unknown"),
        "compression": str(reader.compression_mode or "none"),
    }
    container = bag_container(
        path,
        FORMAT,
        connection_rows(reader),
        defs,
        # sqlite3/mcap storage plugins raise their own exception types on damaged files
        connection_messages(path, reader, conns, Exception, "cannot read bag messages: {err}"),
        ros_version=2,
        details=details,
        files=files,
        duration_s=reader_duration_s(reader),
    )
    container.meta = parse_meta(custom[META_KEY]) if META_KEY in custom else None
    return read_container(container, roles)
