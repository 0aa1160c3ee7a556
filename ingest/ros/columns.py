"""Decoded ROS / MCAP messages → canonical columns (NED/FRD), one function per kind.

Field rules (frame conversions are :mod:`ingest.ros.convert`'s):

* ``NavSatFix``: latitude/longitude (deg), altitude (m above the WGS-84 ellipsoid, per the
  message definition). ``status`` → ``fix_type``: NO_FIX(−1) → 1, FIX(0) → 3 (3-D),
  SBAS_FIX(1) → 4 (DGPS), GBAS_FIX(2) → 5 (RTK float: ROS does not tell float from fixed,
  so the weaker is assumed; a ``navcert_msgs/GnssStatus`` topic, as navcert writes, gives
  the exact fix_type, num_sats and hdop, and a ``sensor_msgs/TimeReference`` topic the
  ``t_gps_ns``). When ``position_covariance_type`` > 0 (covariance in ENU, m²):
  ``sigma_h_m = sqrt((C_ee + C_nn) / 2)`` (per-axis RMS) and ``sigma_v_m = sqrt(C_uu)``;
  NaN otherwise.
* ``Imu``: orientation (FLU → ENU) → ``q_nb`` and 3-2-1 roll/pitch/yaw; angular velocity
  FLU → FRD ``rate_b_*`` / ``gyro_b_*``; linear acceleration (the accelerometer's specific
  force, +g up at rest) FLU → FRD ``fsp_b_*`` / ``accel_b_*``. A covariance whose first
  element is −1 (REP-145: "not provided"), or an all-zero quaternion, makes that quantity
  NaN.
* ``TwistStamped`` / ``TwistWithCovarianceStamped``: ``twist.linear`` is taken as the
  velocity in ENU (REP-103 world frame) → NED. ``sigma_vel_mps`` = sqrt(mean of the three
  linear variances) when they are positive.
* ``Odometry``: ``twist`` is in the child (body) frame and ``pose`` in the parent frame
  (``header.frame_id``, e.g. ``odom``). Velocity = R(pose orientation) · twist.linear, i.e.
  in the parent frame, which is *assumed ENU* (REP-103/REP-105); a warning says so, because
  a wheel-odometry ``odom`` frame is not geo-referenced. σ from the trace of the linear twist
  covariance (invariant under the rotation).
"""

from __future__ import annotations

import numpy as np

from ingest.ros.convert import (
    enu_to_ned,
    euler_to_quat_nb,
    flu_to_frd,
    quat_nb_to_euler,
    quat_ros_to_nb,
)
from ingest.ros.decode import TopicData
from ingest.ros.fields import (
    IMU,
    J_GNSS_VEL,
    J_IMU,
    J_LOCATION_FIX,
    NAVSATFIX,
    ODOMETRY,
    TWIST,
    TWIST_COV,
)
from navbase import rotation

#: NavSatStatus.status → MAVLink GPS_FIX_TYPE numbering (see module doc)
STATUS_TO_FIX = {-1: 1, 0: 3, 1: 4, 2: 5}

Cols = dict[str, np.ndarray]
TWIST_VAR = [f"twist.covariance.{i}" for i in (0, 7, 14)]


def _xyz(prefix: str, axes: str = "xyz") -> list[str]:
    return [f"{prefix}.{a}" for a in axes]


def _sigma_from_diag(var: np.ndarray) -> np.ndarray:
    """sqrt(mean of the rows' variances) where all are positive and finite, else NaN."""
    ok = np.all(np.isfinite(var) & (var > 0), axis=1)
    with np.errstate(invalid="ignore"):
        return np.where(ok, np.sqrt(np.mean(var, axis=1)), np.nan)


def position_cols(td: TopicData) -> Cols:
    """NavSatFix / LocationFix → lat_deg, lon_deg, alt_m, fix_type, sigma_h_m, sigma_v_m."""
    if td.msgtype == NAVSATFIX:
        status = td.col("status.status").astype(np.int64)
        fix = np.array([STATUS_TO_FIX.get(int(s), 0) for s in status], dtype=np.int64)
        lat, lon, alt = td.col("latitude"), td.col("longitude"), td.col("altitude")
        cov = td.cols(*[f"position_covariance.{i}" for i in (0, 4, 8)])
        ctype = td.col("position_covariance_type")
    elif td.msgtype == J_LOCATION_FIX:
        lat, lon, alt = td.col("latitude"), td.col("longitude"), td.col("altitude")
        cov = td.cols(*[f"position_covariance.{i}" for i in (0, 4, 8)])
        ctype = td.col("position_covariance_type")
        given = td.col("fix_type")
        default = np.where(np.isfinite(lat) & np.isfinite(lon), 3, 0)
        fix = np.where(np.isfinite(given), given, default).astype(np.int64)
    else:
        raise ValueError(td.msgtype)
    known = np.nan_to_num(ctype) > 0
    with np.errstate(invalid="ignore"):
        sh = np.where(known, np.sqrt((cov[:, 0] + cov[:, 1]) / 2.0), np.nan)
        sv = np.where(known, np.sqrt(cov[:, 2]), np.nan)
    out: Cols = {
        "lat_deg": lat,
        "lon_deg": lon,
        "alt_m": alt,
        "fix_type": fix,
        "sigma_h_m": sh,
        "sigma_v_m": sv,
    }
    if td.msgtype == J_LOCATION_FIX:  # navcert extensions, where present
        for k in ("num_sats", "hdop"):
            if np.isfinite(td.col(k)).any():
                out[k] = int_if_whole(td.col(k)) if k == "num_sats" else td.col(k)
        t_gps = gps_ns(td.col("gps_time.sec"), td.col("gps_time.nsec"))
        if t_gps is not None:
            out["t_gps_ns"] = t_gps
    return out


def velocity_cols(td: TopicData) -> Cols:
    """Twist*/Odometry/GnssVelocity → vel_{n,e,d}_mps and sigma_vel_mps."""
    if td.msgtype in (TWIST, TWIST_COV):
        lin = "twist.linear" if td.msgtype == TWIST else "twist.twist.linear"
        ned = enu_to_ned(td.cols(*_xyz(lin)))
        sig = _sigma_from_diag(td.cols(*TWIST_VAR)) if td.msgtype == TWIST_COV else None
    elif td.msgtype == ODOMETRY:
        q_wxyz = rotation.normalize(td.cols(*_xyz("pose.pose.orientation", "wxyz")))
        ned = enu_to_ned(rotation.rotate(q_wxyz, td.cols(*_xyz("twist.twist.linear"))))
        sig = _sigma_from_diag(td.cols(*TWIST_VAR))
    elif td.msgtype == J_GNSS_VEL:
        ned = td.cols(*[f"vel_ned_mps.{i}" for i in range(3)])
        sig = td.col("sigma_vel_mps")
    else:
        raise ValueError(td.msgtype)
    out = {"vel_n_mps": ned[:, 0], "vel_e_mps": ned[:, 1], "vel_d_mps": ned[:, 2]}
    if sig is not None:
        out["sigma_vel_mps"] = sig
    return out


def _provided(cov0: np.ndarray) -> np.ndarray:
    return np.asarray(cov0 != -1.0)


def attitude_cols(td: TopicData) -> Cols:
    """Imu → q_nb_*, roll/pitch/yaw_rad, rate_b_*_radps, fsp_b_*_mps2 (NaN where absent)."""
    q = td.cols(*_xyz("orientation", "wxyz"))
    # an orientation given (covariance[0] ≠ −1) and a unit quaternion: a damaged record's
    # (a flipped exponent) is left out rather than normalised into a wrong attitude
    q_ok = _provided(td.col("orientation_covariance.0")) & rotation.is_unit(q)
    q_nb = np.where(q_ok[:, None], quat_ros_to_nb(np.where(q_ok[:, None], q, 1.0)), np.nan)
    rate_ok = _provided(td.col("angular_velocity_covariance.0"))[:, None]
    rate = np.where(rate_ok, flu_to_frd(td.cols(*_xyz("angular_velocity"))), np.nan)
    fsp_ok = _provided(td.col("linear_acceleration_covariance.0"))[:, None]
    fsp = np.where(fsp_ok, flu_to_frd(td.cols(*_xyz("linear_acceleration"))), np.nan)
    out = quat_cols(q_nb)
    for i, ax in enumerate("xyz"):
        out[f"rate_b_{ax}_radps"] = rate[:, i]
        out[f"fsp_b_{ax}_mps2"] = fsp[:, i]
    return out


def quat_cols(q_nb: np.ndarray) -> Cols:
    """q_nb (n, 4) → q_nb_* and roll/pitch/yaw_rad columns."""
    rpy = quat_nb_to_euler(q_nb)
    out = {f"q_nb_{c}": q_nb[:, i] for i, c in enumerate("wxyz")}
    out.update(roll_rad=rpy[:, 0], pitch_rad=rpy[:, 1], yaw_rad=rpy[:, 2])
    return out


def imu_cols(td: TopicData) -> Cols:
    """Imu / navcert.Imu → gyro_b_*_radps, accel_b_*_mps2 (FRD)."""
    if td.msgtype == IMU:
        rate_ok = _provided(td.col("angular_velocity_covariance.0"))[:, None]
        gyro = np.where(rate_ok, flu_to_frd(td.cols(*_xyz("angular_velocity"))), np.nan)
        acc_ok = _provided(td.col("linear_acceleration_covariance.0"))[:, None]
        acc = np.where(acc_ok, flu_to_frd(td.cols(*_xyz("linear_acceleration"))), np.nan)
        return {
            **{f"gyro_b_{ax}_radps": gyro[:, i] for i, ax in enumerate("xyz")},
            **{f"accel_b_{ax}_mps2": acc[:, i] for i, ax in enumerate("xyz")},
        }
    if td.msgtype == J_IMU:
        return {
            **{f"gyro_b_{ax}_radps": td.col(f"gyro_b_radps.{i}") for i, ax in enumerate("xyz")},
            **{f"accel_b_{ax}_mps2": td.col(f"accel_b_mps2.{i}") for i, ax in enumerate("xyz")},
        }
    raise ValueError(td.msgtype)


def solution_cols(td: TopicData) -> Cols:
    """navcert.InsSolution → canonical INS columns.

    ``q_nb`` from ``q_nb_wxyz``, else from ``rpy_rad``; roll/pitch/yaw as given where given,
    else from ``q_nb``.
    """
    out: Cols = {c: td.col(c) for c in ("lat_deg", "lon_deg", "alt_m")}
    for i, c in enumerate("ned"):
        out[f"vel_{c}_mps"] = td.col(f"vel_ned_mps.{i}")
    q = td.cols(*[f"q_nb_wxyz.{i}" for i in range(4)])
    rpy = td.cols(*[f"rpy_rad.{i}" for i in range(3)])
    has_q = np.isfinite(q).all(axis=1)
    has_rpy = np.isfinite(rpy).all(axis=1)
    if has_q.any() or has_rpy.any():
        from_rpy = euler_to_quat_nb(np.nan_to_num(rpy))
        qq = np.where(has_q[:, None], q, np.where(has_rpy[:, None], from_rpy, np.nan))
        att = quat_cols(rotation.normalize(qq))
        for i, name in enumerate(("roll_rad", "pitch_rad", "yaw_rad")):
            att[name] = np.where(has_rpy, rpy[:, i], att[name])
        out.update(att)
    for i, ax in enumerate("xyz"):
        out[f"fsp_b_{ax}_mps2"] = td.col(f"fsp_b_mps2.{i}")
        out[f"rate_b_{ax}_radps"] = td.col(f"rate_b_radps.{i}")
    t_gps = gps_ns(td.col("gps_time.sec"), td.col("gps_time.nsec"))
    if t_gps is not None:
        out["t_gps_ns"] = t_gps
    return out


def gps_ns(sec: np.ndarray, nsec: np.ndarray) -> np.ndarray | None:
    """int64 ns from float sec/nsec columns (exact below 2**53 s), None if any is missing."""
    if len(sec) == 0 or not (np.isfinite(sec).all() and np.isfinite(nsec).all()):
        return None
    return np.asarray(sec.astype(np.int64) * 1_000_000_000 + nsec.astype(np.int64))


def int_if_whole(col: np.ndarray) -> np.ndarray:
    """int64 when every value is finite, else the float column (NaN = absent)."""
    return col.astype(np.int64) if np.isfinite(col).all() else col
