"""What a recording itself says about the kind of INS solution it carries (provenance).

Some message types are, by definition, the output of a filter that fuses the GNSS the INS is
then judged against; a verdict that assumes an unaided INS does not apply to them. The readers
record what the recording says in the :class:`~ingest.flightlog.SourceInfo` ``details`` of the
file that holds the INS stream:

``ins_solution``        ``"fused"``, ``"free"`` or ``"corrected"`` (:data:`KINDS`)
``ins_solution_reason`` one sentence naming the evidence (message type, autopilot, marker,
                        publisher, topic)

No key: the recording says nothing; ``estimate.solution`` then judges from the data. The
rules, per format:

DataFlash (.bin)
    The INS of an ArduPilot log is always an AHRS output: ``XKF1``/``NKF1``/``EKF1`` (EKF3,
    EKF2, EKF1), ``POS`` (the AHRS position), ``AHR2`` (the DCM, which takes the GPS position
    directly): *fused*.
MAVLink (.tlog)
    ``GLOBAL_POSITION_INT`` / ``LOCAL_POSITION_NED`` from a vehicle whose HEARTBEAT names
    the ArduPilot or PX4 autopilot are their EKF's output: *fused*. Other autopilots: no
    statement.
PX4 ULog (.ulg)
    ``vehicle_global_position`` / ``vehicle_local_position`` / ``vehicle_attitude`` are
    EKF2's outputs (the estimator fuses the GPS): *fused*.
ROS / MCAP
    A topic published by a known fusion node (the ROS 1 connection's ``callerid``, or MCAP
    channel metadata: robot_localization's ``ekf``/``ukf``/``navsat_transform`` nodes,
    MAVROS, fuse), a known fusion output topic (``/odometry/filtered``, ``/odometry/gps``,
    ``/gps/filtered``, MAVROS ``global_position``/``local_position``), or a topic named as a
    filter's output (tokens ``ekf``, ``ukf``, ``fused``, ``filtered``): *fused*.

navcert's own writers (the simulator's sample logs) use these same message types as a
container. Their logs carry a marker naming the writer (DataFlash ``MSG`` and MAVLink
``STATUSTEXT`` texts ``navcert: …``; ROS/MCAP navcert metadata), so the message type says
nothing about them; only their explicit marker ``navcert: ins_solution=<kind>`` (metadata key
``ins_solution``) does, written from the INS source's ``details["ins_solution"]`` (the
simulator states the kind it simulated). A navcert log without that marker (written before
the marker existed) has no provenance.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping

from ingest.flightlog import FlightLog

KEY = "ins_solution"
REASON_KEY = "ins_solution_reason"
FUSED = "fused"
FREE = "free"
CORRECTED = "corrected"
KINDS = (FREE, CORRECTED, FUSED)
#: the navcert writers' text-marker prefix (DataFlash MSG, MAVLink STATUSTEXT)
MARKER_PREFIX = "navcert: "

#: DataFlash INS messages that are AHRS/EKF outputs -> what they are
DATAFLASH_FUSED = {
    "XKF1": "EKF3 output",
    "NKF1": "EKF2 output",
    "NKF6": "EKF2 second-core output",
    "EKF1": "EKF1 output",
    "POS": "AHRS position",
    "AHR2": "DCM attitude and GPS position",
}
#: MAVLink INS messages that are the autopilot's EKF output
TLOG_FUSED_MESSAGES = ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED")
#: HEARTBEAT autopilots whose position messages are their EKF's output
TLOG_FUSING_AUTOPILOTS = {
    "MAV_AUTOPILOT_ARDUPILOTMEGA": "ArduPilot",
    "MAV_AUTOPILOT_PX4": "PX4",
}
#: PX4 ULog INS topics that are EKF2 outputs -> what they are
ULOG_FUSED = {
    "vehicle_global_position": "EKF2 global position",
    "vehicle_local_position": "EKF2 local position and velocity",
    "vehicle_attitude": "EKF2 attitude",
}
#: ROS publishers (node names) of fusion filters
ROS_FUSION_NODE = re.compile(
    r"ekf|ukf|robot_localization|navsat_transform|mavros|(^|[/_])fuse([/_]|$)", re.IGNORECASE
)
#: default output topics of known fusion nodes -> the node
ROS_FUSION_TOPICS = {
    "/odometry/filtered": "robot_localization ekf/ukf node",
    "/odometry/filtered_map": "robot_localization ekf/ukf node",
    "/odometry/gps": "robot_localization navsat_transform node",
    "/gps/filtered": "robot_localization navsat_transform node",
    "/mavros/global_position/global": "MAVROS (the autopilot's EKF)",
    "/mavros/global_position/local": "MAVROS (the autopilot's EKF)",
    "/mavros/local_position/odom": "MAVROS (the autopilot's EKF)",
    "/mavros/local_position/pose": "MAVROS (the autopilot's EKF)",
    "/mavros/local_position/velocity_local": "MAVROS (the autopilot's EKF)",
}
#: topic-name tokens that name a filter's output
ROS_FILTER_TOKENS = frozenset({"ekf", "ukf", "fused", "filtered"})


def statement(kind: str, reason: str) -> dict[str, str]:
    """The ``details`` entries of a provenance statement."""
    if kind not in KINDS:
        raise ValueError(f"unknown INS solution kind {kind!r}; one of {', '.join(KINDS)}")
    return {KEY: kind, REASON_KEY: reason}


def marker_text(kind: str) -> str:
    """The navcert writers' text marker for ``kind`` (DataFlash MSG, MAVLink STATUSTEXT)."""
    return f"{MARKER_PREFIX}{KEY}={kind}"


def marker_kind(texts: Iterable[str]) -> str | None:
    """The kind named by a navcert ``ins_solution`` text marker among ``texts``, if any."""
    for text in texts:
        if not text.startswith(MARKER_PREFIX):
            continue
        for item in text[len(MARKER_PREFIX) :].split():
            key, _, value = item.partition("=")
            if key == KEY and value in KINDS:
                return value
    return None


def stated_kind(log: FlightLog) -> str | None:
    """The INS solution kind the log's INS source states (for the writers' marker), if any."""
    sources = sorted(log.sources, key=lambda s: "ins" not in s.roles)
    for s in sources:
        kind = s.details.get(KEY)
        if kind in KINDS:
            return kind
    return None


def _writer_marker(kind: str, where: str) -> dict[str, str]:
    return statement(
        kind,
        f"written by navcert, whose {where} states the INS solution is {kind} "
        f"('{marker_text(kind)}')",
    )


def dataflash(ins_source: str, texts: Iterable[str], navcert_written: bool) -> dict[str, str]:
    """Provenance of a DataFlash INS stream whose source reads e.g. ``"XKF1+POS+XKQ"``."""
    texts = list(texts)
    kind = marker_kind(texts)
    if kind is not None:
        return _writer_marker(kind, "MSG marker")
    if navcert_written or not ins_source:
        return {}
    names = re.split(r"[+/]", ins_source)
    what = [f"{n} ({DATAFLASH_FUSED[n]})" for n in names if n in DATAFLASH_FUSED]
    if not what:
        return {}
    return statement(
        FUSED,
        f"ArduPilot DataFlash INS from {', '.join(what)}: an AHRS/EKF solution that already "
        "fuses the GPS it is judged against",
    )


def tlog(ins_source: str, autopilot: str, texts: Iterable[str]) -> dict[str, str]:
    """Provenance of a tlog INS stream (``ins_source`` e.g. ``"GLOBAL_POSITION_INT+…"``)."""
    texts = list(texts)
    kind = marker_kind(texts)
    if kind is not None:
        return _writer_marker(kind, "STATUSTEXT marker")
    if any(t.startswith(MARKER_PREFIX) for t in texts) or not ins_source:
        return {}
    names = [n for n in ins_source.split("+") if n in TLOG_FUSED_MESSAGES]
    who = TLOG_FUSING_AUTOPILOTS.get(autopilot)
    if not names or who is None:
        return {}
    return statement(
        FUSED,
        f"MAVLink {'/'.join(names)} from a vehicle running {who} (HEARTBEAT autopilot "
        f"{autopilot}): "
        f"{who}'s EKF output, which already fuses the GPS it is judged against",
    )


def ulog(ins_source: str) -> dict[str, str]:
    """Provenance of a PX4 ULog INS stream (``ins_source`` e.g. ``"vehicle_global_position+…"``)."""
    what = [f"{n} ({ULOG_FUSED[n]})" for n in ins_source.split("+") if n in ULOG_FUSED]
    if not what:
        return {}
    return statement(
        FUSED,
        f"PX4 ULog INS from {', '.join(what)}: EKF2's output, which already fuses the GPS it "
        "is judged against",
    )


def ros(
    ins_topics: Iterable[str],
    publishers: Mapping[str, str],
    frames: Mapping[str, str],
    meta: Mapping[str, object] | None,
) -> dict[str, str]:
    """Provenance of a ROS/MCAP INS assembled from ``ins_topics``.

    ``publishers``: topic -> publishing node (ROS 1 ``callerid``), where the container says;
    ``frames``: topic -> ``header.frame_id`` of its messages (quoted in the reason);
    ``meta``: the navcert metadata of a file navcert wrote (None for any other file).
    """
    if meta is not None:
        kind = meta.get(KEY)
        if isinstance(kind, str) and kind in KINDS:
            return _writer_marker(kind, "metadata")
        return {}
    for topic in ins_topics:
        frame = f", frame {frames[topic]!r}" if frames.get(topic) else ""
        node = publishers.get(topic, "")
        if node and ROS_FUSION_NODE.search(node):
            return statement(
                FUSED,
                f"ROS topic {topic} is published by {node!r}{frame}, a fusion filter's node "
                "(robot_localization / MAVROS / fuse): its output fuses the GNSS",
            )
        if topic in ROS_FUSION_TOPICS:
            return statement(
                FUSED,
                f"ROS topic {topic}{frame} is the default output of the "
                f"{ROS_FUSION_TOPICS[topic]}, a filter that fuses the GNSS",
            )
        toks = {t for t in re.split(r"[/_\-.]+", topic.lower()) if t}
        if toks & ROS_FILTER_TOKENS:
            return statement(
                FUSED,
                f"ROS topic {topic}{frame} is named as a filter's output "
                f"({', '.join(sorted(toks & ROS_FILTER_TOKENS))}): assumed to fuse the GNSS",
            )
    return {}
