"""Turn decoded ROS / MCAP topics into canonical INS, GNSS and IMU streams (NED/FRD).

Field rules (frame conversions are :mod:`ingest.ros_convert`'s):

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
* Time: header stamp (ClockKind.ROS, UNIX-like) or, where a stamp is zero, the container's
  receive time (a warning counts them).

INS assembly: the INS epochs are those of its position topic (else attitude, else velocity
topic); the other topics are interpolated onto them — linearly for vectors, slerp for
quaternions — only between two samples at most :data:`MAX_GAP_FACTOR` × that topic's median
step apart (an exact time match is always taken); elsewhere the values are NaN. The GNSS
velocity is put on the GNSS position epochs in the same way.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from ingest.cleanup import finalize_stream
from ingest.errors import IngestWarning, WarningKind
from ingest.flightlog import AltitudeDatum, ClockKind, Role, Stream
from ingest.ros_convert import (
    enu_to_ned,
    euler_to_quat_nb,
    flu_to_frd,
    quat_nb_to_euler,
    quat_ros_to_nb,
)
from ingest.ros_decode import TopicData
from ingest.ros_fields import (
    IMU,
    J_GNSS_VEL,
    J_IMU,
    J_INS,
    J_LOCATION_FIX,
    NAVSATFIX,
    ODOMETRY,
    TWIST,
    TWIST_COV,
)
from ingest.ros_roles import RolePlan
from navbase import rotation

MAX_GAP_FACTOR = 2.5
#: NavSatStatus.status → MAVLink GPS_FIX_TYPE numbering (see module doc)
STATUS_TO_FIX = {-1: 1, 0: 3, 1: 4, 2: 5}

Cols = dict[str, np.ndarray]
TWIST_VAR = [f"twist.covariance.{i}" for i in (0, 7, 14)]


def _xyz(prefix: str, axes: str = "xyz") -> list[str]:
    return [f"{prefix}.{a}" for a in axes]


def topic_times(td: TopicData, path: str, warnings: list[IngestWarning]) -> np.ndarray:
    """Header stamps, with the receive time where a stamp is zero (warned), int64 ns (n,)."""
    t = td.t_stamp_ns.copy()
    zero = (t == 0) & (td.t_recv_ns != 0)  # a stamp of 0 logged at time 0 is just time 0
    if zero.any():
        t[zero] = td.t_recv_ns[zero]
        warnings.append(
            IngestWarning(
                WarningKind.OTHER,
                f"{td.topic}: {int(zero.sum())} messages have a zero header stamp; "
                "their receive time is used instead",
                path,
                index=int(np.flatnonzero(zero)[0]),
                count=int(zero.sum()),
            )
        )
    return t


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
        t_gps = _gps_ns(td.col("gps_time.sec"), td.col("gps_time.nsec"))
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
    q_ok = _provided(td.col("orientation_covariance.0")) & (np.linalg.norm(q, axis=1) > 0)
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
    t_gps = _gps_ns(td.col("gps_time.sec"), td.col("gps_time.nsec"))
    if t_gps is not None:
        out["t_gps_ns"] = t_gps
    return out


def median_step(t_ns: np.ndarray) -> float:
    """The median of the positive steps of ``t_ns`` [ns] (0 when there is none): a topic
    whose messages were recorded twice has steps of 0 half the time, which must not make
    the interpolation tolerance 0."""
    d = np.diff(t_ns)
    d = d[d > 0]
    return float(np.median(d)) if len(d) else 0.0


def interp_onto(t_to: np.ndarray, t_from: np.ndarray, cols: Cols, quat: bool) -> Cols:
    """Resample columns given at ``t_from`` onto ``t_to`` (int64 ns), NaN outside tolerance.

    Exact time matches are copied; otherwise the two bracketing samples must be at most
    MAX_GAP_FACTOR × median step apart. With ``quat`` the ``q_nb_*`` columns are slerped and
    roll/pitch/yaw recomputed from the result; all other columns interpolate linearly.
    """
    n = len(t_to)
    if len(t_from) == 0:
        return {k: np.full(n, np.nan) for k in cols}
    step = median_step(t_from)
    max_gap = MAX_GAP_FACTOR * step
    i1 = np.searchsorted(t_from, t_to, side="left")
    exact = (i1 < len(t_from)) & (t_from[np.minimum(i1, len(t_from) - 1)] == t_to)
    i1c = np.clip(i1, 1, max(len(t_from) - 1, 1))
    i0c = i1c - 1
    inside = (i1 > 0) & (i1 < len(t_from))
    if len(t_from) > 1:
        gap = (t_from[i1c] - t_from[i0c]).astype(np.float64)
        inside &= gap <= max_gap
        frac = np.where(gap > 0, (t_to - t_from[i0c]) / np.where(gap > 0, gap, 1.0), 0.0)
    else:
        inside &= False
        frac = np.zeros(n)
    j = np.minimum(i1, len(t_from) - 1)
    out: Cols = {}
    qnames = [f"q_nb_{c}" for c in "wxyz"]
    for k, col in cols.items():
        if quat and (k in qnames or k in ("roll_rad", "pitch_rad", "yaw_rad")):
            continue
        c = np.asarray(col, dtype=np.float64)
        lin = c[i0c] + frac * (c[i1c] - c[i0c]) if len(c) > 1 else np.full(n, np.nan)
        out[k] = np.where(exact, c[j], np.where(inside, lin, np.nan))
    if quat and all(q in cols for q in qnames):
        q = np.stack([cols[q] for q in qnames], axis=1)
        qi = rotation.slerp(q[i0c], q[i1c], frac) if len(q) > 1 else np.full((n, 4), np.nan)
        qi = np.where(exact[:, None], q[j], np.where(inside[:, None], qi, np.nan))
        out.update(quat_cols(qi))
    return out


def _gps_ns(sec: np.ndarray, nsec: np.ndarray) -> np.ndarray | None:
    """int64 ns from float sec/nsec columns (exact below 2**53 s), None if any is missing."""
    if len(sec) == 0 or not (np.isfinite(sec).all() and np.isfinite(nsec).all()):
        return None
    return np.asarray(sec.astype(np.int64) * 1_000_000_000 + nsec.astype(np.int64))


def gps_time_onto(t_to: np.ndarray, td: TopicData, t_from: np.ndarray) -> np.ndarray | None:
    """``t_gps_ns`` (int64) at ``t_to`` from a TimeReference topic stamped ``t_from``.

    The offset t_gps − t is taken at exact stamp matches and interpolated linearly (as
    :func:`interp_onto`) elsewhere; None unless every epoch gets a value.
    """
    t_gps = _gps_ns(td.col("time_ref.sec"), td.col("time_ref.nanosec"))
    if t_gps is None:
        return None
    off = t_gps - t_from
    base = int(off[0])
    rel = interp_onto(t_to, t_from, {"rel": (off - base).astype(np.float64)}, quat=False)["rel"]
    if not np.isfinite(rel).all():
        return None
    return np.asarray(t_to + base + np.round(rel).astype(np.int64))


def status_onto(t_to: np.ndarray, td: TopicData, t_from: np.ndarray) -> Cols:
    """fix_type, num_sats, hdop from a GnssStatus topic: the nearest message at most half a
    median step away (exact matches for navcert's own files), else absent (NaN)."""
    n = len(t_to)
    out = {k: np.full(n, np.nan) for k in ("fix_type", "num_sats", "hdop")}
    if len(t_from) == 0:
        return out
    step = median_step(t_from)
    j = np.clip(np.searchsorted(t_from, t_to), 0, len(t_from) - 1)
    jl = np.maximum(j - 1, 0)
    j = np.where(np.abs(t_from[jl] - t_to) < np.abs(t_from[j] - t_to), jl, j)
    ok = np.abs(t_from[j] - t_to) <= 0.5 * step
    for k in out:
        out[k] = np.where(ok, td.col(k)[j], np.nan)
    out["num_sats"] = np.where(out["num_sats"] < 0, np.nan, out["num_sats"])
    return out


def int_if_whole(col: np.ndarray) -> np.ndarray:
    """int64 when every value is finite, else the float column (NaN = absent)."""
    return col.astype(np.int64) if np.isfinite(col).all() else col


def make_stream(
    role: Role,
    cols: Mapping[str, np.ndarray],
    path: str,
    source: str,
    clock: ClockKind,
    clock_id: str,
    datum: AltitudeDatum,
    warnings: list[IngestWarning],
) -> Stream:
    """Validated :class:`Stream` from canonical columns (``t_ns`` first)."""
    df = pd.DataFrame(dict(cols))
    df, w = finalize_stream(df, role, Path(path), source)
    warnings.extend(w)
    return Stream(role, df, clock, clock_id, source, datum)


def all_nan(cols: Cols, names: list[str]) -> bool:
    return all(n not in cols or not np.isfinite(cols[n]).any() for n in names)


def assemble_ins(
    plan: RolePlan, data: Mapping[str, TopicData], times: Mapping[str, np.ndarray]
) -> tuple[np.ndarray, Cols, str] | None:
    """INS columns on its epochs (see module doc), or None when no INS topic has data."""
    parts: list[tuple[str, Cols, bool]] = []
    if plan.ins_pos:
        td = data[plan.ins_pos]
        cols = solution_cols(td) if td.msgtype == J_INS else position_cols(td)
        if td.msgtype != J_INS:
            cols = {k: cols[k] for k in ("lat_deg", "lon_deg", "alt_m")}
        parts.append((plan.ins_pos, cols, True))
    if plan.ins_att:
        a = attitude_cols(data[plan.ins_att])
        # the raw IMU topic stands in for the INS only when it carries an orientation
        needed = (
            ["q_nb_w"] if plan.ins_att == plan.imu else ["q_nb_w", "rate_b_x_radps", "fsp_b_x_mps2"]
        )
        if not all_nan(a, needed):
            parts.append((plan.ins_att, a, True))
    if plan.ins_vel:
        parts.append((plan.ins_vel, velocity_cols(data[plan.ins_vel]), False))
    parts = [p for p in parts if len(times[p[0]])]
    if not parts:
        return None
    order = sorted(
        parts, key=lambda p: 0 if p[0] == plan.ins_pos else (1 if p[0] == plan.ins_att else 2)
    )
    base_topic = order[0][0]
    t0 = times[base_topic]
    out: Cols = {"t_ns": t0}
    for topic, cols, is_quat in order:
        if topic == base_topic:
            out.update(cols)
        else:
            out.update(interp_onto(t0, times[topic], cols, quat=is_quat))
    if "lat_deg" not in out:
        for c in ("lat_deg", "lon_deg", "alt_m"):
            out[c] = np.full(len(t0), np.nan)
    source = "+".join(dict.fromkeys(p[0] for p in order))
    return t0, out, source
