"""Single MCAP files (magic ``\\x89MCAP0\\r\\n``): ROS 2 CDR, ROS 1 and JSON channels.

Each channel is decoded by its encodings: ``cdr`` (schema ``ros2msg``) with a ROS 2
typestore, ``ros1`` (schema ``ros1msg``) with a ROS 1 typestore (both built from the
file's schemas over bundled definitions), ``json`` with navcert's JSON schemas
(``docs/mcap_json_schema.md``; ``foxglove.LocationFix`` too). Channels of other types or
encodings are listed as ignored.

Messages are read sequentially (``mcap.stream_reader.StreamReader``), so a file without
summary section reads fine. The inventory comes from the summary when present, else from a
first pass over the data. A file cut short or damaged part-way keeps every message before
the damage and gets a ``TRUNCATED`` warning with the byte offset; damage before the first
message is an error.

A folder of ``.mcap`` files is a ROS 2 bag (:mod:`ingest.ros.bag2`), not this format.
"""

from __future__ import annotations

import io
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from ingest.decompress import DecompressionError, chunk_limit, decompress
from ingest.errors import CorruptRecordError, IngestWarning, WarningKind, one_line
from ingest.flightlog import FlightLog
from ingest.roles import RoleOverrides
from ingest.ros.container import Container, read_container, span_s, topic_table
from ingest.ros.fields import SUPPORTED_TYPES, Encoding
from ingest.ros.meta import META_KEY, parse_meta
from ingest.ros.typestore import typestore_for

FORMAT = "mcap"
MAGIC = b"\x89MCAP0\r\n"


def sniff(path: Path, head: bytes) -> bool:
    """A single MCAP file by its magic."""
    return path.is_file() and head.startswith(MAGIC)


def normalize_type(name: str) -> str:
    """``sensor_msgs/Imu`` → ``sensor_msgs/msg/Imu``; other names unchanged."""
    parts = name.split("/")
    return f"{parts[0]}/msg/{parts[1]}" if len(parts) == 2 else name


@dataclass
class _Scan:
    header: Header | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    counts: dict[int, int] = field(default_factory=dict)
    t_min: int | None = None
    t_max: int | None = None
    meta: dict[str, str] | None = None
    damage: str | None = None
    damage_offset: int | None = None
    #: chunks skipped because their CRC or compression failed: (byte offset, reason)
    bad_chunks: list[tuple[int, str]] = field(default_factory=list)


#: what the mcap library raises on damaged bytes (besides its own McapError)
RECORD_ERRORS = (
    McapError,
    DecompressionError,
    ValueError,
    OSError,
    EOFError,
    MemoryError,
    KeyError,
    IndexError,
    struct.error,
    OverflowError,
    RuntimeError,
)


def _inflated(chunk: Chunk) -> Chunk:
    """``chunk`` with its records decompressed within the limits of :mod:`ingest.decompress`
    (the library would trust the declared size and expand without bound)."""
    limit = chunk_limit(len(chunk.data), chunk.uncompressed_size)
    data = decompress(chunk.compression, chunk.data, limit, exact=True)
    return replace(chunk, compression="", data=data)


def _records(
    fh: io.BufferedReader, scan: _Scan, path: Path
) -> Iterator[Header | Schema | Channel | Message | Metadata]:
    """Yield the records of interest.

    A chunk whose CRC or decompression fails is skipped and noted in ``scan.bad_chunks``;
    a broken record framing (truncation, garbage between records) ends the file there and
    is noted in ``scan.damage``.
    """
    size = path.stat().st_size
    reader = StreamReader(fh, emit_chunks=True, record_size_limit=max(size, 1))
    it = reader.records
    good = fh.tell()
    while True:
        start = good
        try:
            rec = next(it)
        except StopIteration:
            return
        except RECORD_ERRORS as err:
            scan.damage = f"{type(err).__name__}: {one_line(err)}"
            scan.damage_offset = good
            return
        good = fh.tell()
        if isinstance(rec, Chunk):
            try:
                inner = breakup_chunk(_inflated(rec), validate_crc=True)
            except RECORD_ERRORS as err:
                scan.bad_chunks.append((start, f"{type(err).__name__}: {one_line(err)}"))
                continue
            for r in inner:
                if isinstance(r, Schema | Channel | Message):
                    yield r
        elif isinstance(rec, Header | Schema | Channel | Message | Metadata):
            yield rec


def _scan_summary(path: Path) -> _Scan | None:
    """Inventory from the summary section (no pass over the data), or None without one."""
    try:
        with path.open("rb") as fh:
            reader = make_reader(fh)
            header = reader.get_header()
            summary = reader.get_summary()
            if summary is None or summary.statistics is None:
                return None
            stats = summary.statistics
            scan = _Scan(header=header, schemas=dict(summary.schemas))
            scan.channels = dict(summary.channels)
            scan.counts = dict(stats.channel_message_counts)
            if any(n and cid not in scan.channels for cid, n in scan.counts.items()) or (
                stats.message_count and not scan.counts
            ):
                # Statistics count messages of channels the summary does not describe (a
                # summary without Channel records is legal): take the inventory from the data
                return None
            if stats.message_count:
                scan.t_min, scan.t_max = stats.message_start_time, stats.message_end_time
            for m in reader.iter_metadata():
                if m.name == META_KEY:
                    scan.meta = dict(m.metadata)
            return scan
    except RECORD_ERRORS:
        return None


def _scan(path: Path) -> _Scan:
    """Inventory from the summary when the file has one, else from a pass over the data."""
    return _scan_summary(path) or _scan_records(path)


def _scan_records(path: Path) -> _Scan:
    scan = _Scan()
    with path.open("rb") as fh:
        for rec in _records(fh, scan, path):  # type: ignore[arg-type]
            if isinstance(rec, Message):
                scan.counts[rec.channel_id] = scan.counts.get(rec.channel_id, 0) + 1
                t = rec.log_time
                scan.t_min = t if scan.t_min is None else min(scan.t_min, t)
                scan.t_max = t if scan.t_max is None else max(scan.t_max, t)
            elif isinstance(rec, Schema):
                scan.schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                scan.channels[rec.id] = rec
            elif isinstance(rec, Header):
                scan.header = rec
            elif isinstance(rec, Metadata) and rec.name == META_KEY:
                scan.meta = dict(rec.metadata)
    return scan


def damage_info(path: Path) -> tuple[int, int] | None:
    """(byte offset after the last good record, messages before it) when ``path`` is
    damaged or truncated, else None."""
    scan = _scan_records(path)
    if scan.damage is None or scan.damage_offset is None:
        return None
    return scan.damage_offset, sum(scan.counts.values())


def _encoding(ch: Channel, sc: Schema | None) -> Encoding | None:
    if ch.message_encoding == "cdr":
        return "cdr"
    if ch.message_encoding == "ros1":
        return "ros1"
    if ch.message_encoding == "json" and sc is not None:
        return "json"
    return None


def read(path: Path, roles: RoleOverrides) -> FlightLog:
    """Read one MCAP file into a FlightLog."""
    path = Path(path)
    scan = _scan(path)
    if scan.header is None:
        raise CorruptRecordError(path, f"no MCAP header record ({scan.damage})", offset=0)
    warnings: list[IngestWarning] = []
    if scan.damage is not None:
        if not scan.counts:
            raise CorruptRecordError(
                path, f"damaged before the first message ({scan.damage})", offset=scan.damage_offset
            )
        warnings.append(
            IngestWarning(
                WarningKind.TRUNCATED,
                f"MCAP file ends or is damaged after {sum(scan.counts.values())} messages "
                f"({scan.damage}); the messages before it are kept",
                str(path),
                offset=scan.damage_offset,
            )
        )
    rows: list[tuple[str, str, int]] = []
    encodings: dict[str, Encoding] = {}
    chan_topic: dict[int, str] = {}
    defs: dict[int, list[tuple[str, str]]] = {1: [], 2: []}
    for cid, ch in scan.channels.items():
        sc = scan.schemas.get(ch.schema_id)
        msgtype = normalize_type(sc.name) if sc else "(no schema)"
        enc = _encoding(ch, sc)
        # a topic is decodable only with a known type and encoding
        label = msgtype if enc is not None else f"{msgtype} [{ch.message_encoding}]"
        rows.append((ch.topic, label, scan.counts.get(cid, 0)))
        if enc is not None and msgtype in SUPPORTED_TYPES:
            encodings[ch.topic] = enc
            chan_topic[cid] = ch.topic
        if sc is not None and sc.encoding in ("ros1msg", "ros2msg"):
            defs[1 if sc.encoding == "ros1msg" else 2].append(
                (msgtype, sc.data.decode("utf-8", "replace"))
            )
    store1, _ = typestore_for(defs[1], 1) if defs[1] else (None, [])
    store2, _ = typestore_for(defs[2], 2) if defs[2] else (None, [])
    stores = {t: (store1 if e == "ros1" else store2) for t, e in encodings.items() if e != "json"}

    def messages(wanted: set[str]) -> Iterator[tuple[str, int, bytes | memoryview]]:
        sub = _Scan()
        with path.open("rb") as fh:
            for rec in _records(fh, sub, path):  # type: ignore[arg-type]
                if isinstance(rec, Message):
                    topic = chan_topic.get(rec.channel_id)
                    if topic is not None and topic in wanted:
                        yield topic, rec.log_time, rec.data
        for off, why in sub.bad_chunks:
            warnings.append(
                IngestWarning(
                    WarningKind.CRC,
                    f"MCAP chunk is damaged ({why}); its messages are skipped, the rest kept",
                    str(path),
                    offset=off,
                )
            )
        if sub.damage is not None and scan.damage is None:  # seen only now (summary path)
            warnings.append(
                IngestWarning(
                    WarningKind.TRUNCATED,
                    f"MCAP data section is damaged ({sub.damage}); the messages before it are kept",
                    str(path),
                    offset=sub.damage_offset,
                )
            )

    header = scan.header
    profile = header.profile or "(none)"
    details = {
        "storage": "mcap",
        "profile": profile,
        "library": header.library,
        "serialization": ", ".join(sorted({ch.message_encoding for ch in scan.channels.values()})),
        "ros_distro": "unknown",
    }
    meta = parse_meta(scan.meta.get("json", "")) if scan.meta else None
    container = Container(
        path,
        FORMAT,
        [path],
        list(topic_table(rows).values()),
        encodings,
        None,
        messages,
        details,
        warnings,
        meta,
        span_s(scan.t_min, scan.t_max),
    )
    container.topic_stores = {t: s for t, s in stores.items() if s is not None}
    container.publishers = {  # ROS 1 conversions keep the publisher's callerid
        ch.topic: str(ch.metadata["callerid"])
        for ch in scan.channels.values()
        if (ch.metadata or {}).get("callerid")
    }
    return read_container(container, roles)
