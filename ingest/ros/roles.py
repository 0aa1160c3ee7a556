"""Which ROS / MCAP topics feed the INS, GNSS and IMU roles: documented defaults + overrides.

Topics are classified by **type** first:

* position: ``sensor_msgs/NavSatFix``, ``foxglove.LocationFix``; full INS solution:
  ``navcert.InsSolution``;
* velocity: ``geometry_msgs/TwistStamped``, ``TwistWithCovarianceStamped``,
  ``nav_msgs/Odometry``, ``navcert.GnssVelocity``;
* inertial: ``sensor_msgs/Imu`` (orientation, rates, specific force), ``navcert.Imu``.

and then by **name**: the topic is split at ``/ _ - .`` and its tokens compared with
:data:`INS_TOKENS` (``ins nav odom odometry filtered ekf ukf fused solution``) and
:data:`GNSS_TOKENS` (``gnss gps fix navsat rtk``); an INS token wins over a GNSS token
(``/ins/fix`` is the INS). Default rules, applied in this order:

1. INS position: a ``navcert.InsSolution`` topic, else a position topic with an INS token.
2. GNSS position: the remaining position topics, those with a GNSS token first, never one
   with an INS token. A single NavSatFix named ``/fix`` is therefore the GNSS.
3. INS velocity: a velocity topic with an INS token, else an Odometry topic without a GNSS
   token. GNSS velocity: a velocity topic with a GNSS token, else one with neither token
   (``/vel`` of nmea_navsat_driver), else a ``navcert.GnssVelocity`` topic.
4. IMU: an inertial topic without an INS token (``imu`` in the name first). INS attitude
   (and rates/specific force): an Imu topic with an INS token, else the IMU topic itself.
   GPS time (``t_gps_ns``): a ``sensor_msgs/TimeReference`` topic with an INS token for the
   INS; for the GNSS one without (a GNSS token first). GNSS fix type, satellites and HDOP:
   a ``navcert_msgs/GnssStatus`` topic without an INS token.
5. When several topics fit a rule, the one with the most messages is taken. Anything not
   chosen is listed as ignored in the inventory.

Every role can be overridden with :class:`ingest.roles.RoleOverrides` (topic names; for
the INS several topics of different kinds: position + velocity + attitude). An empty tuple
switches the role off. A name that is not in the file, or whose type cannot serve the
role, raises :class:`RoleSelectionError` listing the available topics with their types.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from ingest.errors import RoleSelectionError
from ingest.roles import RoleOverrides
from ingest.ros.fields import (
    GNSS_STATUS,
    IMU,
    J_GNSS_VEL,
    J_IMU,
    J_INS,
    J_LOCATION_FIX,
    NAVSATFIX,
    ODOMETRY,
    TIME_REF,
    TWIST,
    TWIST_COV,
)

INS_TOKENS = frozenset(
    {"ins", "nav", "odom", "odometry", "filtered", "ekf", "ukf", "fused", "solution"}
)
GNSS_TOKENS = frozenset({"gnss", "gps", "fix", "navsat", "rtk"})

POSITION_TYPES = frozenset({NAVSATFIX, J_LOCATION_FIX})
SOLUTION_TYPES = frozenset({J_INS})
VELOCITY_TYPES = frozenset({TWIST, TWIST_COV, ODOMETRY, J_GNSS_VEL})
ATTITUDE_TYPES = frozenset({IMU})
INERTIAL_TYPES = frozenset({IMU, J_IMU})
TIME_TYPES = frozenset({TIME_REF})
STATUS_TYPES = frozenset({GNSS_STATUS})


@dataclass(frozen=True, slots=True)
class TopicInfo:
    """One topic of a container: name, normalised type (``pkg/msg/Type``), message count."""

    topic: str
    msgtype: str
    count: int


@dataclass(frozen=True, slots=True)
class RolePlan:
    """The topics chosen for each part of each role (``None`` = not available)."""

    ins_pos: str | None = None
    ins_vel: str | None = None
    ins_att: str | None = None
    gnss_pos: str | None = None
    gnss_vel: str | None = None
    imu: str | None = None
    ins_time: str | None = None
    gnss_time: str | None = None
    gnss_status: str | None = None

    def topics(self) -> set[str]:
        """Every topic that must be decoded."""
        names = (
            self.ins_pos,
            self.ins_vel,
            self.ins_att,
            self.gnss_pos,
            self.gnss_vel,
            self.imu,
            self.ins_time,
            self.gnss_time,
            self.gnss_status,
        )
        return {t for t in names if t is not None}

    def role_topics(self) -> dict[str, str]:
        """role → comma-separated topics, for :class:`SourceInfo.roles`."""
        out = {}
        ins = [t for t in (self.ins_pos, self.ins_vel, self.ins_att, self.ins_time) if t]
        gnss = [t for t in (self.gnss_pos, self.gnss_vel, self.gnss_time, self.gnss_status) if t]
        if ins:
            out["ins"] = ",".join(dict.fromkeys(ins))
        if gnss:
            out["gnss"] = ",".join(gnss)
        if self.imu:
            out["imu"] = self.imu
        return out


def tokens(topic: str) -> set[str]:
    """Lower-case name tokens of a topic, split at ``/ _ - .``."""
    return {t for t in re.split(r"[/_\-.]+", topic.lower()) if t}


def is_ins_named(topic: str) -> bool:
    return bool(tokens(topic) & INS_TOKENS)


def is_gnss_named(topic: str) -> bool:
    return bool(tokens(topic) & GNSS_TOKENS) and not is_ins_named(topic)


def describe_topics(topics: Iterable[TopicInfo]) -> str:
    """``/a (type, n msgs); /b (...)`` for error messages."""
    return "; ".join(f"{t.topic} ({t.msgtype}, {t.count} msgs)" for t in topics) or "none"


def _best(cands: Sequence[TopicInfo]) -> str | None:
    if not cands:
        return None
    return max(cands, key=lambda t: (t.count, t.topic)).topic


def _lookup(
    path: Path, topics: Sequence[TopicInfo], role: str, names: Sequence[str]
) -> list[TopicInfo]:
    by_name = {t.topic: t for t in topics}
    out = []
    for name in names:
        if name not in by_name:
            raise RoleSelectionError(
                path,
                f"topic {name!r} asked for {role} is not in the file; available topics: "
                f"{describe_topics(topics)}",
            )
        out.append(by_name[name])
    return out


def _override(
    path: Path, topics: Sequence[TopicInfo], role: str, names: Sequence[str]
) -> dict[str, str]:
    """Classify user-chosen topics of ``role`` into parts (pos/vel/att/imu)."""
    allowed = {
        "ins": {
            "pos": POSITION_TYPES | SOLUTION_TYPES,
            "vel": VELOCITY_TYPES,
            "att": ATTITUDE_TYPES,
            "time": TIME_TYPES,
        },
        "gnss": {
            "pos": POSITION_TYPES,
            "vel": VELOCITY_TYPES,
            "time": TIME_TYPES,
            "status": STATUS_TYPES,
        },
        "imu": {"imu": INERTIAL_TYPES},
    }[role]
    parts: dict[str, str] = {}
    for info in _lookup(path, topics, role, names):
        part = next((p for p, types in allowed.items() if info.msgtype in types), None)
        if part is None:
            usable = sorted(set().union(*allowed.values()))
            raise RoleSelectionError(
                path,
                f"topic {info.topic!r} has type {info.msgtype}, which cannot serve as "
                f"{role} (usable types: {', '.join(usable)}); available topics: "
                f"{describe_topics(topics)}",
            )
        if part in parts:
            raise RoleSelectionError(
                path,
                f"topics {parts[part]!r} and {info.topic!r} both give the {role} {part}; "
                "choose one",
            )
        parts[part] = info.topic
    return parts


def select_roles(path: Path, topics: Sequence[TopicInfo], overrides: RoleOverrides) -> RolePlan:
    """Apply the user's overrides, then the default rules of the module doc to the rest."""
    chosen: dict[str, dict[str, str]] = {}
    for role in ("ins", "gnss", "imu"):
        names = getattr(overrides, role)
        if names is not None:
            chosen[role] = _override(path, topics, role, names)
    ins_named = set(chosen.get("ins", {}).values())
    both = sorted(ins_named & set(chosen.get("gnss", {}).values()))
    if both:  # the INS judged against itself: every difference would be zero
        raise RoleSelectionError(
            path, f"topic {', '.join(both)} is given for both the INS and the reference role"
        )
    claimed = {t for parts in chosen.values() for t in parts.values()}
    free = [t for t in topics if t.topic not in claimed and t.count > 0]

    def of(types: frozenset[str]) -> list[TopicInfo]:
        return [t for t in free if t.msgtype in types]

    ins = chosen.get("ins")
    if ins is None:
        ins = {}
        sol = _best(of(SOLUTION_TYPES))
        pos = sol or _best([t for t in of(POSITION_TYPES) if is_ins_named(t.topic)])
        if pos:
            ins["pos"] = pos
        if not sol:
            vel = _best([t for t in of(VELOCITY_TYPES) if is_ins_named(t.topic)]) or _best(
                [t for t in of(frozenset({ODOMETRY})) if not is_gnss_named(t.topic)]
            )
            if vel:
                ins["vel"] = vel
            att = _best([t for t in of(ATTITUDE_TYPES) if is_ins_named(t.topic)])
            if att:
                ins["att"] = att
        tref = _best([t for t in of(TIME_TYPES) if is_ins_named(t.topic)])
        if tref and ins:
            ins["time"] = tref
    used = set(ins.values())
    gnss = chosen.get("gnss")
    if gnss is None:
        gnss = {}
        rest = [t for t in of(POSITION_TYPES) if t.topic not in used and not is_ins_named(t.topic)]
        pos = _best([t for t in rest if is_gnss_named(t.topic)]) or _best(rest)
        if pos:
            gnss["pos"] = pos
            vels = [t for t in of(VELOCITY_TYPES) if t.topic not in used]
            vel = (
                _best([t for t in vels if is_gnss_named(t.topic)])
                or _best(
                    [
                        t
                        for t in vels
                        if t.msgtype in {TWIST, TWIST_COV} and not is_ins_named(t.topic)
                    ]
                )
                or _best([t for t in vels if t.msgtype == J_GNSS_VEL])
            )
            if vel:
                gnss["vel"] = vel
            for part, types in (("time", TIME_TYPES), ("status", STATUS_TYPES)):
                cands = [t for t in of(types) if t.topic not in used and not is_ins_named(t.topic)]
                best = _best([t for t in cands if is_gnss_named(t.topic)]) or _best(cands)
                if best:
                    gnss[part] = best
    used |= set(gnss.values())
    imu_parts = chosen.get("imu")
    if imu_parts is None:
        imu_parts = {}
        cands = [t for t in of(INERTIAL_TYPES) if t.topic not in used and not is_ins_named(t.topic)]
        best = _best([t for t in cands if "imu" in tokens(t.topic)]) or _best(cands)
        if best:
            imu_parts["imu"] = best
    imu = imu_parts.get("imu")
    # the raw IMU topic also gives the INS attitude when nothing else does (decided before
    # decoding; the attitude is dropped later if the messages carry no orientation)
    solutions = {t.topic for t in topics if t.msgtype in SOLUTION_TYPES}
    if (
        overrides.ins is None
        and "att" not in ins
        and ins.get("pos") not in solutions
        and imu is not None
        and _type_of(topics, imu) == IMU
    ):
        ins["att"] = imu
    return RolePlan(
        ins_pos=ins.get("pos"),
        ins_vel=ins.get("vel"),
        ins_att=ins.get("att"),
        gnss_pos=gnss.get("pos"),
        gnss_vel=gnss.get("vel"),
        imu=imu,
        ins_time=ins.get("time"),
        gnss_time=gnss.get("time"),
        gnss_status=gnss.get("status"),
    )


def _type_of(topics: Sequence[TopicInfo], name: str) -> str:
    return next(t.msgtype for t in topics if t.topic == name)
