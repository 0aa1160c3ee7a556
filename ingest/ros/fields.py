"""Message types navcert decodes and encodes, and their numeric fields (one table).

:data:`FIELDS` lists, per ROS message type, its numeric fields in serialisation order as
``(attribute path, numpy dtype, count)``; :data:`JSON_FIELDS` the flat columns of the
navcert/Foxglove JSON schemas; :data:`KEEP` the columns navcert actually uses.
"""

from __future__ import annotations

from typing import Literal

Encoding = Literal["cdr", "ros1", "json"]

IMU = "sensor_msgs/msg/Imu"
NAVSATFIX = "sensor_msgs/msg/NavSatFix"
TWIST = "geometry_msgs/msg/TwistStamped"
TWIST_COV = "geometry_msgs/msg/TwistWithCovarianceStamped"
ODOMETRY = "nav_msgs/msg/Odometry"
STRING = "std_msgs/msg/String"
TIME_REF = "sensor_msgs/msg/TimeReference"
#: navcert's own message for what NavSatFix cannot carry (definition: NAVCERT_MSGS)
GNSS_STATUS = "navcert_msgs/msg/GnssStatus"
J_LOCATION_FIX = "foxglove.LocationFix"
J_INS = "navcert.InsSolution"
J_IMU = "navcert.Imu"
J_GNSS_VEL = "navcert.GnssVelocity"


def _vec(prefix: str, axes: str = "xyz") -> list[tuple[str, str, int]]:
    return [(f"{prefix}.{a}", "f8", 1) for a in axes]


#: message type → its numeric fields in serialisation order: (attribute path, dtype, count).
FIELDS: dict[str, list[tuple[str, str, int]]] = {
    IMU: [
        *_vec("orientation", "xyzw"),
        ("orientation_covariance", "f8", 9),
        *_vec("angular_velocity"),
        ("angular_velocity_covariance", "f8", 9),
        *_vec("linear_acceleration"),
        ("linear_acceleration_covariance", "f8", 9),
    ],
    NAVSATFIX: [
        ("status.status", "i1", 1),
        ("status.service", "u2", 1),
        ("latitude", "f8", 1),
        ("longitude", "f8", 1),
        ("altitude", "f8", 1),
        ("position_covariance", "f8", 9),
        ("position_covariance_type", "u1", 1),
    ],
    TWIST: [*_vec("twist.linear"), *_vec("twist.angular")],
    TWIST_COV: [
        *_vec("twist.twist.linear"),
        *_vec("twist.twist.angular"),
        ("twist.covariance", "f8", 36),
    ],
    ODOMETRY: [
        *_vec("pose.pose.position"),
        *_vec("pose.pose.orientation", "xyzw"),
        ("pose.covariance", "f8", 36),
        *_vec("twist.twist.linear"),
        *_vec("twist.twist.angular"),
        ("twist.covariance", "f8", 36),
    ],
}
FIELDS[TIME_REF] = [("time_ref.sec", "i4", 1), ("time_ref.nanosec", "u4", 1)]
FIELDS[GNSS_STATUS] = [("fix_type", "u1", 1), ("num_sats", "i2", 1), ("hdop", "f8", 1)]

#: .msg definitions of navcert's own types, registered in every typestore navcert uses
NAVCERT_MSGS = {
    GNSS_STATUS: (
        "# GNSS receiver status that sensor_msgs/NavSatFix cannot carry (navcert)\n"
        "std_msgs/Header header\n"
        "uint8 fix_type  # MAVLink GPS_FIX_TYPE: 0 none, 1 no fix, 2 2-D, 3 3-D, 4 DGPS, "
        "5 RTK float, 6 RTK fixed\n"
        "int16 num_sats  # satellites used, -1 unknown\n"
        "float64 hdop  # horizontal dilution of precision, NaN unknown\n"
    ),
}

#: types whose bytes are a fixed layout once header.frame_id's length is known.
BULK_TYPES = frozenset({IMU, NAVSATFIX, TWIST, TWIST_COV, GNSS_STATUS})

#: JSON schema name → flat column names (missing keys decode as NaN).
JSON_FIELDS: dict[str, list[str]] = {
    J_LOCATION_FIX: [
        "latitude",
        "longitude",
        "altitude",
        *[f"position_covariance.{i}" for i in range(9)],
        "position_covariance_type",
        "fix_type",
    ],
    J_INS: [
        "lat_deg",
        "lon_deg",
        "alt_m",
        *[f"vel_ned_mps.{i}" for i in range(3)],
        *[f"q_nb_wxyz.{i}" for i in range(4)],
        *[f"rpy_rad.{i}" for i in range(3)],
        *[f"fsp_b_mps2.{i}" for i in range(3)],
        *[f"rate_b_radps.{i}" for i in range(3)],
    ],
    J_IMU: [*[f"gyro_b_radps.{i}" for i in range(3)], *[f"accel_b_mps2.{i}" for i in range(3)]],
    J_GNSS_VEL: [*[f"vel_ned_mps.{i}" for i in range(3)], "sigma_vel_mps"],
}
JSON_FIELDS[J_LOCATION_FIX] += ["num_sats", "hdop", "gps_time.sec", "gps_time.nsec"]
JSON_FIELDS[J_INS] += ["gps_time.sec", "gps_time.nsec"]

SUPPORTED_TYPES = frozenset(FIELDS) | frozenset(JSON_FIELDS)


def flat_names(msgtype: str) -> list[str]:
    """Names of the flat columns of ``msgtype``: ``path`` or ``path.i`` for arrays."""
    if msgtype in JSON_FIELDS:
        return list(JSON_FIELDS[msgtype])
    out: list[str] = []
    for path, _, count in FIELDS[msgtype]:
        out.extend([path] if count == 1 else [f"{path}.{i}" for i in range(count)])
    return out


def _xyz(prefix: str, axes: str = "xyz") -> list[str]:
    return [f"{prefix}.{a}" for a in axes]


#: the flat columns navcert uses, per type (all others are dropped after each batch so
#: that a 1 M-message IMU topic costs 13, not 37, float64 columns); JSON types keep all.
KEEP: dict[str, list[str]] = {
    IMU: [
        *_xyz("orientation", "xyzw"),
        "orientation_covariance.0",
        *_xyz("angular_velocity"),
        "angular_velocity_covariance.0",
        *_xyz("linear_acceleration"),
        "linear_acceleration_covariance.0",
    ],
    NAVSATFIX: [
        "status.status",
        "latitude",
        "longitude",
        "altitude",
        "position_covariance.0",
        "position_covariance.4",
        "position_covariance.8",
        "position_covariance_type",
    ],
    TWIST: _xyz("twist.linear"),
    TWIST_COV: [*_xyz("twist.twist.linear"), *[f"twist.covariance.{i}" for i in (0, 7, 14)]],
    ODOMETRY: [
        *_xyz("pose.pose.orientation", "wxyz"),
        *_xyz("twist.twist.linear"),
        *[f"twist.covariance.{i}" for i in (0, 7, 14)],
    ],
}


def kept_names(msgtype: str) -> list[str]:
    """The flat columns a decoded :class:`TopicData` of ``msgtype`` holds, in order."""
    return KEEP.get(msgtype, flat_names(msgtype))


def width(msgtype: str) -> int:
    """Number of flat float columns of ``msgtype``."""
    if msgtype in JSON_FIELDS:
        return len(JSON_FIELDS[msgtype])
    return sum(c for _, _, c in FIELDS[msgtype])
