"""What the ROS 1, ROS 2 and MCAP readers share: one pipeline from a container to a FlightLog.

A reader opens its container and describes it as a :class:`Container` (topics with types
and counts, per-topic encoding, a typestore, a message iterator, details for the
inventory); the rosbags-based readers (:mod:`ingest.ros.bag1`, :mod:`ingest.ros.bag2`)
build it with :func:`bag_container`, MCAP (:mod:`ingest.ros.mcapfile`) per channel.
:func:`read_container` then chooses the roles (:mod:`ingest.ros.roles`), decodes only the
chosen topics (:mod:`ingest.ros.decode`), assembles the streams
(:mod:`ingest.ros.assemble`) and fills the :class:`SourceInfo`.

A file with no navigation topic at all (e.g. the rosbag2 ``talker`` samples) is not an
error here: the FlightLog has no streams, its inventory lists every topic as ignored and an
``OTHER`` warning says that nothing navigational was found. Stages that need a stream raise
:class:`MissingStreamError` themselves; :func:`require` does it with the topic list.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rosbags.typesys.store import Typestore

from ingest import provenance
from ingest.errors import CorruptRecordError, IngestWarning, MissingStreamError, WarningKind
from ingest.flightlog import FlightLog, Role, SourceInfo, Stream
from ingest.roles import RoleOverrides
from ingest.ros.assemble import assemble_streams
from ingest.ros.decode import DecodeError, TopicData, TopicDecoder
from ingest.ros.fields import Encoding
from ingest.ros.meta import META_TOPIC
from ingest.ros.roles import TopicInfo, describe_topics, select_roles
from ingest.ros.typestore import typestore_for
from navbase.files import sha256_files

MessageIter = Callable[[set[str]], Iterator[tuple[str, int, bytes | memoryview]]]


@dataclass
class Container:
    """An opened ROS/MCAP container, described for :func:`read_container`.

    ``messages(topics)`` yields ``(topic, t_recv_ns, raw)`` for the given topics in file
    order; ``warnings`` collects what the container reader found (e.g. truncation);
    ``meta`` is the navcert metadata (:mod:`ingest.ros.meta`), when present.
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


def topic_table(rows: Iterable[tuple[str, str, int]]) -> dict[str, TopicInfo]:
    """``(topic, type, count)`` rows of a container's connections or channels → one
    :class:`TopicInfo` per topic: the counts of the rows sharing a topic are summed (the
    last row's type is kept), in the order the topics first appear."""
    topics: dict[str, TopicInfo] = {}
    for topic, msgtype, count in rows:
        prev = topics.get(topic)
        topics[topic] = TopicInfo(topic, msgtype, count + (prev.count if prev else 0))
    return topics


def span_s(t_min: int | None, t_max: int | None) -> float:
    """Seconds from the first to the last message time [ns] (0 when unknown)."""
    return (t_max - t_min) / 1e9 if t_min is not None and t_max is not None else 0.0


def bag_container(
    path: Path,
    fmt: str,
    rows: Iterable[tuple[str, str, int]],
    defs: Sequence[tuple[str, str]],
    messages: MessageIter,
    *,
    ros_version: int,
    details: dict[str, str],
    files: Sequence[Path] | None = None,
    warnings: list[IngestWarning] | None = None,
    duration_s: float = 0.0,
) -> Container:
    """The :class:`Container` of a ROS bag: every topic in the ROS ``ros_version``
    serialisation, one typestore from the message definitions ``defs`` found in the bag
    (over the bundled ones; those that do not parse are named in ``details``)."""
    topics = topic_table(rows)
    store, skipped = typestore_for(defs, ros_version=ros_version)
    if skipped:
        details["definitions_not_parsed"] = ", ".join(skipped)
    encoding: Encoding = "ros1" if ros_version == 1 else "cdr"
    return Container(
        path,
        fmt,
        [path] if files is None else files,
        list(topics.values()),
        dict.fromkeys(topics, encoding),
        store,
        messages,
        details,
        [] if warnings is None else warnings,
        duration_s=duration_s,
    )


def connection_rows(reader: Any) -> list[tuple[str, str, int]]:
    """The ``(topic, type, count)`` rows of an opened rosbags reader's connections."""
    return [(c.topic, c.msgtype, c.msgcount) for c in reader.connections]


def reader_duration_s(reader: Any) -> float:
    """The span of an opened rosbags reader's messages [s] (0 without messages)."""
    return float(reader.duration / 1e9) if reader.message_count else 0.0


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
        for t in sorted(topics)  # one order run to run (the warnings, the details)
    }
    bad: dict[str, list[DecodeError]] = {t: [] for t in decoders}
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
    if not roles.read_imu and plan.imu is not None:
        # left unread, unless the same topic gives the INS its attitude (the plan keeps it
        # for that decision: the raw IMU stands in only with an orientation)
        plan = dataclasses.replace(plan, imu=None) if plan.imu != plan.ins_att else plan
    used = plan.topics()
    data = _decode(c, used, warnings)
    ins, gnss, imu = assemble_streams(plan, data, path, c.meta, warnings, roles.read_imu)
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
        roles={r: t for r, t in plan.role_topics().items() if roles.read_imu or r != "imu"},
        ignored=ignored,
        sha256=sha256_files(c.files),
        details=details,
    )
    return FlightLog(ins, gnss, imu, (info,), (), tuple(warnings))
