"""FlightLog → ROS messages (rosbags typed classes), per topic, and the navcert metadata.

Topics written (ROS encodings, ROS 1 and ROS 2 alike):

* INS: ``/ins/fix`` NavSatFix (status FIX, covariance unknown), ``/ins/velocity``
  TwistStamped (linear = velocity in ENU, frame ``enu``), ``/ins/imu`` Imu (orientation
  FLU → ENU from ``q_nb`` or roll/pitch/yaw; the INS's rates and specific force in FLU, or
  covariance[0] = −1 where the INS has none);
* GNSS: ``/gnss/fix`` NavSatFix (status from ``fix_type``, diagonal ENU covariance
  ``diag(σh², σh², σv²)`` when σ are known), ``/gnss/velocity``
  TwistWithCovarianceStamped (ENU, linear variances σ_vel²), ``/gnss/status``
  ``navcert_msgs/GnssStatus`` (exact fix_type, num_sats, hdop; definition stored in the
  file) and, where the stream has ``t_gps_ns``, ``/gnss/time_reference``
  ``sensor_msgs/TimeReference`` (``time_ref`` = GPS time); likewise
  ``/ins/time_reference`` for the INS;
* raw IMU: ``/imu/data`` Imu (orientation covariance[0] = −1, body FLU).

The JSON encoding for single MCAP files is :mod:`ingest.ros.write.encode_json`.

Each topic is an :class:`OutTopic`: its times (int64 ns, also the header stamps) and a
function producing the messages for a given typestore (ROS 1 headers have ``seq``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
from rosbags.typesys.store import Typestore

from ingest import provenance
from ingest.flightlog import FlightLog, Stream
from ingest.ros.convert import euler_to_quat_nb, frd_to_flu, ned_to_enu, quat_nb_to_ros
from ingest.ros.fields import (
    GNSS_STATUS,
    IMU,
    NAVSATFIX,
    TIME_REF,
    TWIST,
    TWIST_COV,
    width,
)

#: MAVLink fix_type → NavSatStatus.status
FIX_TO_STATUS = {0: -1, 1: -1, 2: 0, 3: 0, 4: 1, 5: 2, 6: 2}
SERVICE_GPS = 1
FRAME_BODY = "base_link"
FRAME_ENU = "enu"
FRAME_GNSS = "gnss"


@dataclass(frozen=True, slots=True)
class OutTopic:
    """One topic to write: ``t_ns`` (int64, shape (n,)) and ``make(typestore)`` → messages.

    ``make`` builds rosbags typed messages (or JSON bytes) one by one from the same
    ``values`` that :func:`ingest.ros.write.layout.encode_bulk` serialises in bulk.
    """

    topic: str
    msgtype: str
    t_ns: np.ndarray
    make: Callable[[Typestore | None, range | None], Iterator[Any]]
    #: (n, k) numeric fields in ingest.ros.fields.FIELDS order, for bulk encoding (ROS only)
    values: np.ndarray | None = None
    frame_id: str = ""


def column(s: Stream, name: str) -> np.ndarray:
    if name in s.data.columns:
        return s.data[name].to_numpy(dtype=np.float64)
    return np.full(len(s), np.nan)


def columns(s: Stream, names: list[str]) -> np.ndarray:
    return np.stack([column(s, n) for n in names], axis=1)


def has_columns(s: Stream, names: list[str]) -> bool:
    return all(n in s.data.columns for n in names) and bool(np.isfinite(columns(s, names)).any())


def attitude_q_nb(s: Stream) -> np.ndarray | None:
    """(n, 4) q_nb from the q_nb_* columns, else from roll/pitch/yaw; None when absent."""
    q_names = [f"q_nb_{c}" for c in "wxyz"]
    if has_columns(s, q_names):
        return columns(s, q_names)
    rpy_names = ["roll_rad", "pitch_rad", "yaw_rad"]
    if has_columns(s, rpy_names):
        return euler_to_quat_nb(columns(s, rpy_names))
    return None


class _Ros:
    """Typed-class message builders for one typestore (ROS 1 or ROS 2 flavour)."""

    def __init__(self, store: Typestore) -> None:
        t = store.types
        self.Header = t["std_msgs/msg/Header"]
        self.Time = t["builtin_interfaces/msg/Time"]
        self.Vector3 = t["geometry_msgs/msg/Vector3"]
        self.Quaternion = t["geometry_msgs/msg/Quaternion"]
        self.Twist = t["geometry_msgs/msg/Twist"]
        self.TwistStamped = t[TWIST]
        self.TwistWithCovariance = t["geometry_msgs/msg/TwistWithCovariance"]
        self.TwistWithCovarianceStamped = t[TWIST_COV]
        self.NavSatStatus = t["sensor_msgs/msg/NavSatStatus"]
        self.NavSatFix = t[NAVSATFIX]
        self.Imu = t[IMU]
        self.TimeReference = t[TIME_REF]
        self.GnssStatus = t.get(GNSS_STATUS)
        self.has_seq = "seq" in getattr(self.Header, "__dataclass_fields__", {})

    def header(self, t_ns: int, frame_id: str, seq: int) -> Any:
        sec, nsec = divmod(int(t_ns), 1_000_000_000)
        stamp = self.Time(sec=sec, nanosec=nsec)
        if self.has_seq:
            return self.Header(seq=seq, stamp=stamp, frame_id=frame_id)
        return self.Header(stamp=stamp, frame_id=frame_id)

    def vec3(self, v: np.ndarray) -> Any:
        return self.Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _fix_topic(s: Stream, topic: str, gnss: bool) -> OutTopic:
    t = s.t_ns
    n = len(t)
    vals = np.zeros((n, width(NAVSATFIX)))
    if gnss:
        fix = s.data["fix_type"].to_numpy()
        vals[:, 0] = [FIX_TO_STATUS.get(int(f), -1) for f in fix]
        sh, sv = column(s, "sigma_h_m"), column(s, "sigma_v_m")
        known = np.isfinite(sh) & np.isfinite(sv)
        vals[:, 5] = vals[:, 9] = np.where(known, sh**2, 0.0)
        vals[:, 13] = np.where(known, sv**2, 0.0)
        vals[:, 14] = np.where(known, 2, 0)  # COVARIANCE_TYPE_DIAGONAL_KNOWN / UNKNOWN
    vals[:, 1] = SERVICE_GPS
    vals[:, 2], vals[:, 3], vals[:, 4] = (
        column(s, "lat_deg"),
        column(s, "lon_deg"),
        column(s, "alt_m"),
    )
    frame = FRAME_GNSS if gnss else FRAME_BODY

    def make(store: Typestore | None, rows: range | None = None) -> Iterator[Any]:
        assert store is not None
        r = _Ros(store)
        for i in range(n) if rows is None else rows:
            v = vals[i]
            yield r.NavSatFix(
                header=r.header(t[i], frame, i),
                status=r.NavSatStatus(status=int(v[0]), service=int(v[1])),
                latitude=float(v[2]),
                longitude=float(v[3]),
                altitude=float(v[4]),
                position_covariance=v[5:14].copy(),
                position_covariance_type=int(v[14]),
            )

    return OutTopic(topic, NAVSATFIX, t, make, vals, frame)


def _velocity_topic(s: Stream, topic: str, with_cov: bool) -> OutTopic:
    t = s.t_ns
    n = len(t)
    msgtype = TWIST_COV if with_cov else TWIST
    vals = np.zeros((n, width(msgtype)))
    vals[:, 0:3] = ned_to_enu(columns(s, ["vel_n_mps", "vel_e_mps", "vel_d_mps"]))
    if with_cov:
        sig = column(s, "sigma_vel_mps")
        vals[:, 6] = vals[:, 13] = vals[:, 20] = np.where(np.isfinite(sig), sig**2, 0.0)

    def make(store: Typestore | None, rows: range | None = None) -> Iterator[Any]:
        assert store is not None
        r = _Ros(store)
        for i in range(n) if rows is None else rows:
            v = vals[i]
            tw = r.Twist(linear=r.vec3(v[0:3]), angular=r.vec3(v[3:6]))
            if not with_cov:
                yield r.TwistStamped(header=r.header(t[i], FRAME_ENU, i), twist=tw)
                continue
            yield r.TwistWithCovarianceStamped(
                header=r.header(t[i], FRAME_ENU, i),
                twist=r.TwistWithCovariance(twist=tw, covariance=v[6:42].copy()),
            )

    return OutTopic(topic, msgtype, t, make, vals, FRAME_ENU)


def _imu_topic(
    t: np.ndarray,
    topic: str,
    q_nb: np.ndarray | None,
    rate_frd: np.ndarray | None,
    fsp_frd: np.ndarray | None,
) -> OutTopic:
    """Imu values: orientation xyzw [0:4], cov [4:13], rate [13:16], cov [16:25], accel
    [25:28], cov [28:37]; a quantity that is absent (or NaN) gets covariance[0] = −1."""
    n = len(t)
    vals = np.zeros((n, width(IMU)))
    vals[:, 3] = 1.0  # identity quaternion where there is no orientation
    if q_nb is not None:
        q_ros = quat_nb_to_ros(q_nb)
        ok = np.isfinite(q_ros).all(axis=1)
        vals[ok, 0:3] = q_ros[ok, 1:4]
        vals[ok, 3] = q_ros[ok, 0]
        vals[~ok, 4] = -1.0
    else:
        vals[:, 4] = -1.0
    for src, col, cov in ((rate_frd, 13, 16), (fsp_frd, 25, 28)):
        if src is None:
            vals[:, cov] = -1.0
            continue
        flu = frd_to_flu(src)
        ok = np.isfinite(flu).all(axis=1)
        vals[ok, col : col + 3] = flu[ok]
        vals[~ok, cov] = -1.0

    def make(store: Typestore | None, rows: range | None = None) -> Iterator[Any]:
        assert store is not None
        r = _Ros(store)
        for i in range(n) if rows is None else rows:
            v = vals[i]
            yield r.Imu(
                header=r.header(t[i], FRAME_BODY, i),
                orientation=r.Quaternion(x=v[0], y=v[1], z=v[2], w=v[3]),
                orientation_covariance=v[4:13].copy(),
                angular_velocity=r.vec3(v[13:16]),
                angular_velocity_covariance=v[16:25].copy(),
                linear_acceleration=r.vec3(v[25:28]),
                linear_acceleration_covariance=v[28:37].copy(),
            )

    return OutTopic(topic, IMU, t, make, vals, FRAME_BODY)


def _time_ref_topic(s: Stream, topic: str) -> OutTopic:
    """sensor_msgs/TimeReference: header stamp = t_ns, time_ref = t_gps_ns, source "gps"."""
    t = s.t_ns
    t_gps = s.data["t_gps_ns"].to_numpy(dtype=np.int64)

    def make(store: Typestore | None, rows: range | None = None) -> Iterator[Any]:
        assert store is not None
        r = _Ros(store)
        for i in range(len(t)) if rows is None else rows:
            sec, nsec = divmod(int(t_gps[i]), 1_000_000_000)
            yield r.TimeReference(
                header=r.header(t[i], FRAME_GNSS, i),
                time_ref=r.Time(sec=sec, nanosec=nsec),
                source="gps",
            )

    return OutTopic(topic, TIME_REF, t, make)


def _status_topic(s: Stream, topic: str) -> OutTopic:
    """navcert_msgs/GnssStatus: the exact fix_type, num_sats (−1 unknown), hdop (NaN)."""
    t = s.t_ns
    vals = np.zeros((len(t), width(GNSS_STATUS)))
    vals[:, 0] = s.data["fix_type"].to_numpy()
    sats = column(s, "num_sats")
    vals[:, 1] = np.where(np.isfinite(sats), sats, -1)
    vals[:, 2] = column(s, "hdop")

    def make(store: Typestore | None, rows: range | None = None) -> Iterator[Any]:
        assert store is not None
        r = _Ros(store)
        assert r.GnssStatus is not None, "typestore lacks navcert_msgs/msg/GnssStatus"
        for i in range(len(t)) if rows is None else rows:
            v = vals[i]
            yield r.GnssStatus(
                header=r.header(t[i], FRAME_GNSS, i),
                fix_type=int(v[0]),
                num_sats=int(v[1]),
                hdop=float(v[2]),
            )

    return OutTopic(topic, GNSS_STATUS, t, make, vals, FRAME_GNSS)


def has_gps_times(s: Stream) -> bool:
    return "t_gps_ns" in s.data.columns and bool(s.data["t_gps_ns"].notna().all())


def optional_columns(s: Stream, names: list[str]) -> np.ndarray | None:
    return columns(s, names) if has_columns(s, names) else None


RATE = [f"rate_b_{a}_radps" for a in "xyz"]
FSP = [f"fsp_b_{a}_mps2" for a in "xyz"]
GYRO = [f"gyro_b_{a}_radps" for a in "xyz"]
ACCEL = [f"accel_b_{a}_mps2" for a in "xyz"]
VEL = ["vel_n_mps", "vel_e_mps", "vel_d_mps"]


def ros_topics(log: FlightLog) -> list[OutTopic]:
    """The ROS topics (see module doc) for ``log``'s streams."""
    out: list[OutTopic] = []
    if (s := log.ins) is not None:
        if has_columns(s, ["lat_deg", "lon_deg"]):
            out.append(_fix_topic(s, "/ins/fix", gnss=False))
        if has_columns(s, VEL):
            out.append(_velocity_topic(s, "/ins/velocity", with_cov=False))
        q, rate, fsp = attitude_q_nb(s), optional_columns(s, RATE), optional_columns(s, FSP)
        if q is not None or rate is not None or fsp is not None:
            out.append(_imu_topic(s.t_ns, "/ins/imu", q, rate, fsp))
        if has_gps_times(s):
            out.append(_time_ref_topic(s, "/ins/time_reference"))
    if (s := log.gnss) is not None:
        out.append(_fix_topic(s, "/gnss/fix", gnss=True))
        if has_columns(s, VEL):
            out.append(_velocity_topic(s, "/gnss/velocity", with_cov=True))
        out.append(_status_topic(s, "/gnss/status"))
        if has_gps_times(s):
            out.append(_time_ref_topic(s, "/gnss/time_reference"))
    if (s := log.imu) is not None:
        out.append(_imu_topic(s.t_ns, "/imu/data", None, columns(s, GYRO), columns(s, ACCEL)))
    return out


def navcert_metadata(log: FlightLog) -> dict[str, Any]:
    """Clock kinds, clock ids, altitude datum and sources of each stream (restored on read)."""
    streams = {}
    for name, s in (("ins", log.ins), ("gnss", log.gnss), ("imu", log.imu)):
        if s is not None:
            streams[name] = {
                "clock": str(s.clock),
                "clock_id": s.clock_id,
                "alt_datum": str(s.alt_datum),
                "source": s.source,
            }
    meta: dict[str, Any] = {"navcert_metadata_version": 1, "streams": streams}
    kind = provenance.stated_kind(log)  # the INS solution kind the log's source states
    if kind is not None:
        meta[provenance.KEY] = kind
    return meta
