"""What the ROS 1, ROS 2 and MCAP readers share: one pipeline from a container to a FlightLog.

A format module opens its container and describes it as a :class:`Container` (topics with
types and counts, per-topic encoding, a typestore, a message iterator, details for the
inventory). :func:`read_container` then chooses the roles (:mod:`ingest.ros_roles`),
decodes only the chosen topics (:mod:`ingest.ros_decode`), converts and assembles the
streams (:mod:`ingest.ros_assemble`) and fills the :class:`SourceInfo`.

A file with no navigation topic at all (e.g. the rosbag2 ``talker`` samples) is not an
error here: the FlightLog has no streams, its inventory lists every topic as ignored and an
``OTHER`` warning says that nothing navigational was found. Stages that need a stream raise
:class:`MissingStreamError` themselves; :func:`require` does it with the topic list.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from ingest import provenance
from ingest.errors import CorruptRecordError, IngestWarning, MissingStreamError, WarningKind
from ingest.flightlog import AltitudeDatum, ClockKind, FlightLog, Role, SourceInfo, Stream
from ingest.registry import RoleOverrides
from ingest.ros_assemble import (
    assemble_ins,
    gps_time_onto,
    imu_cols,
    int_if_whole,
    interp_onto,
    make_stream,
    position_cols,
    status_onto,
    topic_times,
    velocity_cols,
)
from ingest.ros_decode import DecodeError, TopicData, TopicDecoder
from ingest.ros_fields import J_INS, NAVCERT_MSGS, NAVSATFIX, SUPPORTED_TYPES, Encoding
from ingest.ros_roles import TopicInfo, describe_topics, select_roles
from navbase.files import sha256_files

#: topic of the navcert metadata message in ROS 1 bags (std_msgs/String, JSON text)
META_TOPIC = "/navcert/metadata"
META_KEY = "navcert"

#: altitude datum of each position type by its definition (navcert metadata overrides it)
DATUM_OF_TYPE = {NAVSATFIX: AltitudeDatum.ELLIPSOID, J_INS: AltitudeDatum.ELLIPSOID}

MessageIter = Callable[[set[str]], Iterator[tuple[str, int, bytes | memoryview]]]


def connection_messages(
    path: Path,
    reader: Any,
    connections: Sequence[Any],
    errors: type[BaseException] | tuple[type[BaseException], ...],
    reason: str,
) -> MessageIter:
    """A :data:`MessageIter` over a rosbags reader's connections, grouped by topic.

    A reader exception of type ``errors`` becomes a :class:`CorruptRecordError` naming the
    file; ``reason`` is its message, with ``{err}`` standing for the reader's own words.
    """
    by_topic: dict[str, list[Any]] = {}
    for c in connections:
        by_topic.setdefault(c.topic, []).append(c)

    def messages(wanted: set[str]) -> Iterator[tuple[str, int, bytes | memoryview]]:
        sel = [c for t in wanted for c in by_topic.get(t, [])]
        if not sel:
            return
        try:
            for conn, t, raw in reader.messages(connections=sel):
                yield conn.topic, t, raw
        except errors as err:
            raise CorruptRecordError(path, reason.format(err=err)) from err

    return messages


@dataclass
class Container:
    """An opened ROS/MCAP container, described for :func:`read_container`.

    ``messages(topics)`` yields ``(topic, t_recv_ns, raw)`` for the given topics in file
    order; ``warnings`` collects what the container reader found (e.g. truncation);
    ``meta`` is the navcert metadata written by :mod:`ingest.ros_encode`, when present.
    """

    path: Path
    fmt: str
    files: Sequence[Path]
    topics: list[TopicInfo]
    encodings: dict[str, Encoding]
    typestore: Typestore | None
    messages: MessageIter
    details: dict[str, str] = field(default_factory=dict)
    warnings: list[IngestWarning] = field(default_factory=list)
    meta: dict[str, Any] | None = None
    duration_s: float = 0.0
    #: per-topic typestores where topics need different ones (MCAP with ROS 1 and ROS 2)
    topic_stores: dict[str, Typestore] = field(default_factory=dict)
    #: topic -> publishing node where the container records it (ROS 1 ``callerid``)
    publishers: dict[str, str] = field(default_factory=dict)


def typestore_for(defs: Sequence[tuple[str, str]], ros_version: int) -> tuple[Typestore, list[str]]:
    """A typestore with the bundled definitions (Noetic / Humble) overlaid by ``defs``.

    ``defs`` are ``(msgtype, .msg text)`` pairs found in the file (ROS 1 connection
    definitions or MCAP ``ros1msg``/``ros2msg`` schemas). A definition that does not parse
    is skipped (the bundled one is used) and named in the returned list.
    """
    base = navcert_typestore(ros_version)
    typs = dict(base.fielddefs)
    skipped = []
    for msgtype, text in defs:
        try:
            typs.update(get_types_from_msg(text, msgtype))
        except Exception:  # rosbags' parser raises several types on foreign text
            skipped.append(msgtype)
    store = get_typestore(Stores.EMPTY)
    try:
        store.register(typs)
    except Exception:
        return base, [m for m, _ in defs]
    return store, skipped


def navcert_typestore(ros_version: int) -> Typestore:
    """Bundled Noetic (1) or Humble (2) definitions plus navcert's own message types."""
    store = get_typestore(Stores.ROS1_NOETIC if ros_version == 1 else Stores.ROS2_HUMBLE)
    for name, text in NAVCERT_MSGS.items():
        store.register(get_types_from_msg(text, name))
    return store


def require(log: FlightLog, role: Role) -> Stream:
    """The stream of ``role``, or :class:`MissingStreamError` naming the file's topics."""
    s = log.stream(role)
    if s is not None:
        return s
    src = log.sources[0] if log.sources else None
    topics = ", ".join(f"{k} ({n})" for k, n in src.messages.items()) if src else "none"
    raise MissingStreamError(
        src.path if src else "?", f"no {role} stream; topics in the file: {topics}"
    )


#: smallest stored size of one message [bytes] assumed when checking a declared count
MIN_MESSAGE_BYTES = 16


def _decode(c: Container, topics: set[str], warnings: list[IngestWarning]) -> dict[str, TopicData]:
    types = {t.topic: t.msgtype for t in c.topics}
    # a count from an index or summary only preallocates: never more than the files can hold
    cap = sum(f.stat().st_size for f in c.files if f.is_file()) // MIN_MESSAGE_BYTES
    counts = {t.topic: min(max(t.count, 0), cap) for t in c.topics}
    decoders = {
        t: TopicDecoder(
            t,
            types[t],
            c.encodings.get(t, "cdr"),
            c.topic_stores.get(t, c.typestore),
            expected=counts.get(t, 0),
        )
        for t in topics
    }
    bad: dict[str, list[DecodeError]] = {t: [] for t in topics}
    for topic, t_recv, raw in c.messages(topics):
        dec = decoders.get(topic)
        if dec is not None:
            dec.add(raw, t_recv)
    out = {}
    for t, dec in decoders.items():
        out[t] = dec.finish()
        bad[t] = dec.errors
    for t, errs in bad.items():
        if errs:
            warnings.append(
                IngestWarning(
                    WarningKind.UNDECODABLE,
                    f"{t}: {len(errs)} messages could not be decoded and were skipped "
                    f"(first: {errs[0]})",
                    str(c.path),
                    index=errs[0].index,
                    count=len(errs),
                )
            )
    return out


def _stream_meta(
    c: Container, role: Role, datum: AltitudeDatum
) -> tuple[ClockKind, str, AltitudeDatum]:
    default = (ClockKind.ROS, f"{c.path}:ros", datum)
    streams = (c.meta or {}).get("streams", {})
    m = streams.get(str(role)) if isinstance(streams, dict) else None
    if not isinstance(m, dict):
        return default
    try:
        return (
            ClockKind(m["clock"]),
            str(m["clock_id"]),
            AltitudeDatum(m.get("alt_datum", datum)),
        )
    except (KeyError, ValueError):
        return default


def read_container(c: Container, roles: RoleOverrides) -> FlightLog:
    """Roles → decode → streams → FlightLog (see module doc)."""
    path = str(c.path)
    warnings = c.warnings  # the container may add to it while its messages are read
    named = [t for t in c.topics if isinstance(t.topic, str) and isinstance(t.msgtype, str)]
    if len(named) < len(c.topics):  # a damaged index or database row: a topic without a name
        warnings.append(
            IngestWarning(
                WarningKind.UNDECODABLE,
                f"{len(c.topics) - len(named)} topic(s) without a name or message type "
                "ignored (a damaged topic table)",
                path,
                count=len(c.topics) - len(named),
            )
        )
        c = dataclasses.replace(c, topics=named)
    plan = select_roles(c.path, c.topics, roles)
    data = _decode(c, plan.topics(), warnings)
    times = {t: topic_times(td, path, warnings) for t, td in data.items()}
    datum_of = {t: DATUM_OF_TYPE.get(td.msgtype, AltitudeDatum.UNKNOWN) for t, td in data.items()}
    ins = gnss = imu = None
    got = assemble_ins(plan, data, times)
    if got is not None:
        t0, cols, source = got
        datum = datum_of.get(plan.ins_pos or "", AltitudeDatum.UNKNOWN)
        clock, cid, datum = _stream_meta(c, Role.INS, datum)
        if not np.isfinite(cols["lat_deg"]).any():
            warnings.append(
                IngestWarning(
                    WarningKind.OTHER,
                    f"INS ({source}) has no position topic: lat/lon/alt are NaN "
                    "(name one with --ins-topic, or RoleOverrides(ins=...) from Python)",
                    path,
                )
            )
        if plan.ins_vel and data[plan.ins_vel].msgtype == "nav_msgs/msg/Odometry":
            frame = data[plan.ins_vel].frame_id or "?"
            warnings.append(
                IngestWarning(
                    WarningKind.OTHER,
                    f"INS velocity from Odometry {plan.ins_vel}: pose orientation × twist, in "
                    f"frame {frame!r}, assumed ENU (REP-103); wrong if that frame is not "
                    "geo-referenced (e.g. wheel odometry)",
                    path,
                )
            )
        if plan.ins_time:
            t_gps = gps_time_onto(t0, data[plan.ins_time], times[plan.ins_time])
            if t_gps is not None:
                cols["t_gps_ns"] = t_gps
                source += "+" + plan.ins_time
        ins = make_stream(Role.INS, cols, path, source, clock, cid, datum, warnings)
    if plan.gnss_pos and len(times[plan.gnss_pos]):
        t0 = times[plan.gnss_pos]
        cols = {"t_ns": t0, **position_cols(data[plan.gnss_pos])}
        source = plan.gnss_pos
        if plan.gnss_vel:
            vel = velocity_cols(data[plan.gnss_vel])
            cols.update(interp_onto(t0, times[plan.gnss_vel], vel, quat=False))
            source += "+" + plan.gnss_vel
        if plan.gnss_status:
            st = status_onto(t0, data[plan.gnss_status], times[plan.gnss_status])
            got_fix = np.isfinite(st["fix_type"])
            cols["fix_type"] = np.where(got_fix, st["fix_type"], cols["fix_type"]).astype(np.int64)
            for k in ("num_sats", "hdop"):
                if np.isfinite(st[k]).any():
                    cols[k] = int_if_whole(st[k]) if k == "num_sats" else st[k]
            source += "+" + plan.gnss_status
        if plan.gnss_time:
            t_gps = gps_time_onto(t0, data[plan.gnss_time], times[plan.gnss_time])
            if t_gps is not None:
                cols["t_gps_ns"] = t_gps
                source += "+" + plan.gnss_time
        clock, cid, datum = _stream_meta(c, Role.GNSS, datum_of[plan.gnss_pos])
        gnss = make_stream(Role.GNSS, cols, path, source, clock, cid, datum, warnings)
    if plan.imu and len(times[plan.imu]):
        cols = {"t_ns": times[plan.imu], **imu_cols(data[plan.imu])}
        clock, cid, _ = _stream_meta(c, Role.IMU, AltitudeDatum.UNKNOWN)
        imu = make_stream(
            Role.IMU, cols, path, plan.imu, clock, cid, AltitudeDatum.UNKNOWN, warnings
        )
    used = plan.topics()
    ignored = tuple(
        f"{t.topic} ({t.msgtype})"
        for t in c.topics
        if t.topic not in used and t.topic != META_TOPIC
    )
    if ins is None and gnss is None and imu is None:
        warnings.append(
            IngestWarning(
                WarningKind.OTHER,
                "no navigation topics (NavSatFix, Imu, Odometry, Twist*, navcert/foxglove "
                f"JSON) found; topics: {describe_topics(c.topics)}",
                path,
            )
        )
    details = dict(c.details)
    details.update({f"type {t.topic}": t.msgtype for t in c.topics})
    details["decoder"] = ", ".join(
        f"{t}: {td.bulk_batches} bulk/{td.slow_batches} per-message batches"
        for t, td in data.items()
    )
    ins_topics = [t for t in (plan.ins_pos, plan.ins_vel) if t and ins is not None]
    frames = {t: data[t].frame_id for t in ins_topics if t in data}
    details.update(provenance.ros(ins_topics, c.publishers, frames, c.meta))
    size = sum(f.stat().st_size for f in c.files)
    info = SourceInfo(
        path=path,
        format=c.fmt,
        size_bytes=size,
        duration_s=c.duration_s,
        messages={t.topic: t.count for t in c.topics},
        roles=plan.role_topics(),
        ignored=ignored,
        sha256=sha256_files(c.files),
        details=details,
    )
    return FlightLog(ins, gnss, imu, (info,), (), tuple(warnings))


def supported(msgtype: str) -> bool:
    return msgtype in SUPPORTED_TYPES


def parse_meta(text: str | bytes) -> dict[str, Any] | None:
    """The navcert metadata dict from its JSON text, or None if it is not that."""
    try:
        obj = json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError, TypeError):
        return None
    return obj if isinstance(obj, dict) and "streams" in obj else None


def meta_json(meta: Mapping[str, Any]) -> str:
    return json.dumps(meta, sort_keys=True)
