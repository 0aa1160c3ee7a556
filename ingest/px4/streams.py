"""PX4 ULog topics → canonical stream columns (the field tables of :mod:`ingest.px4.ulog`).

Each builder takes pyulog's decoded columns (``ULog.Data.data``: one numpy array per field,
arrays as ``name[i]``) and returns a DataFrame. Vendor scales are applied here only: old
``sensor_gps`` layouts ``lat``/``lon`` degE7 × 1e-7 → deg and ``alt`` mm × 1e-3 → m; times
µs × 1000 → ns; ``vehicle_imu`` increments ÷ their ``*_dt`` (µs) → rates.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd
from scipy.spatial.transform import Rotation, Slerp

from navbase import rotation
from navbase.units import NS_PER_US

Columns = Mapping[str, np.ndarray]
DEGE7_TO_DEG = 1e-7
MM_TO_M = 1e-3
US_TO_S = 1e-6
#: samples of another topic are interpolated onto the INS times only across gaps up to this
MAX_GAP_NS = 1_000_000_000


def sample_ns(d: Columns) -> np.ndarray:
    """Sample times [ns, boot clock]: ``timestamp_sample`` where logged and non-zero, else
    ``timestamp`` (the publication time)."""
    t = d["timestamp"].astype(np.int64)
    if "timestamp_sample" in d:
        ts = d["timestamp_sample"].astype(np.int64)
        t = np.where(ts > 0, ts, t)
    return t * NS_PER_US


def _f(d: Columns, name: str) -> np.ndarray:
    return d[name].astype(np.float64) if name in d else np.full(len(d["timestamp"]), np.nan)


def gnss_columns(d: Columns) -> tuple[pd.DataFrame, dict[str, float]]:
    """``vehicle_gps_position`` / ``sensor_gps`` → GNSS columns and their resolution.

    Position NaN without a fix (fix_type < 2), altitude NaN without a 3-D fix; altitude
    above MSL; velocity NED only where ``vel_ned_valid``; ``eph``/``epv`` [m] → σ h/v,
    ``s_variance_m_s`` (a speed σ [m/s] despite its name) → ``sigma_vel_mps``.
    """
    fix = d["fix_type"].astype(np.int64)
    res: dict[str, float] = {}
    if "latitude_deg" in d:
        lat, lon, alt = _f(d, "latitude_deg"), _f(d, "longitude_deg"), _f(d, "altitude_msl_m")
    else:
        lat, lon = _f(d, "lat") * DEGE7_TO_DEG, _f(d, "lon") * DEGE7_TO_DEG
        alt = _f(d, "alt") * MM_TO_M
        res = {"lat_deg": DEGE7_TO_DEG, "lon_deg": DEGE7_TO_DEG, "alt_m": MM_TO_M}
    vel_ok = d["vel_ned_valid"].astype(bool) if "vel_ned_valid" in d else np.ones(len(fix), bool)
    cols = {
        "t_ns": sample_ns(d),
        "lat_deg": np.where(fix >= 2, lat, np.nan),
        "lon_deg": np.where(fix >= 2, lon, np.nan),
        "alt_m": np.where(fix >= 3, alt, np.nan),
        "fix_type": fix,
        "vel_n_mps": np.where(vel_ok, _f(d, "vel_n_m_s"), np.nan),
        "vel_e_mps": np.where(vel_ok, _f(d, "vel_e_m_s"), np.nan),
        "vel_d_mps": np.where(vel_ok, _f(d, "vel_d_m_s"), np.nan),
        "sigma_h_m": _positive(_f(d, "eph")),
        "sigma_v_m": _positive(_f(d, "epv")),
        "sigma_vel_mps": _positive(_f(d, "s_variance_m_s")),
        "num_sats": _f(d, "satellites_used"),
        "hdop": _f(d, "hdop"),
    }
    return pd.DataFrame(cols), res


def _positive(x: np.ndarray) -> np.ndarray:
    return np.where(np.isfinite(x) & (x > 0), x, np.nan)


def utc_link(d: Columns) -> tuple[np.ndarray, np.ndarray]:
    """(boot ns, receiver UTC ns) of the GNSS records with a UTC time: the UTC instant is at
    ``timestamp + timestamp_time_relative`` on the boot clock (PX4's definition)."""
    utc = d["time_utc_usec"].astype(np.int64)
    rel = d["timestamp_time_relative"].astype(np.int64) if "timestamp_time_relative" in d else 0
    boot = d["timestamp"].astype(np.int64) + rel
    ok = utc > 0
    return boot[ok] * NS_PER_US, utc[ok] * NS_PER_US


def _interp(t_src: np.ndarray, v: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Linear interpolation of ``v`` (n,) at ``t``; NaN outside and across gaps > 1 s."""
    if len(t_src) < 2:
        return np.full(len(t), np.nan)
    k = np.clip(np.searchsorted(t_src, t), 1, len(t_src) - 1)
    ok = (t >= t_src[0]) & (t <= t_src[-1]) & (t_src[k] - t_src[k - 1] <= MAX_GAP_NS)
    out = np.interp(t.astype(np.float64), t_src.astype(np.float64), v)
    return np.where(ok, out, np.nan)


def _increasing(t: np.ndarray) -> np.ndarray:
    prev = np.concatenate(([np.iinfo(np.int64).min], np.maximum.accumulate(t)[:-1]))
    return np.asarray(t > prev)


def ins_columns(
    gpos: Columns, lpos: Columns | None, att: Columns | None, rates: Columns | None
) -> pd.DataFrame:
    """INS columns at the ``vehicle_global_position`` times (lat/lon [deg], ``alt`` AMSL),
    with ``vehicle_local_position`` velocity NED (where ``v_xy_valid``/``v_z_valid``),
    ``vehicle_attitude`` ``q`` (body FRD → NED, scalar first: PX4's convention is navcert's
    ``q_nb``) slerped, and ``vehicle_angular_velocity`` body rates, interpolated."""
    t = sample_ns(gpos)
    cols: dict[str, np.ndarray] = {
        "t_ns": t,
        "lat_deg": _f(gpos, "lat"),
        "lon_deg": _f(gpos, "lon"),
        "alt_m": _f(gpos, "alt"),
    }
    if lpos is not None and len(lpos["timestamp"]):
        tl = sample_ns(lpos)
        keep = _increasing(tl)
        for src, dst, valid in (
            ("vx", "vel_n_mps", "v_xy_valid"),
            ("vy", "vel_e_mps", "v_xy_valid"),
            ("vz", "vel_d_mps", "v_z_valid"),
        ):
            v = _f(lpos, src)
            if valid in lpos:
                v = np.where(lpos[valid].astype(bool), v, np.nan)
            cols[dst] = _interp(tl[keep], v[keep], t)
    if att is not None and len(att["timestamp"]) >= 2:
        ta = sample_ns(att)
        keep = _increasing(ta)
        q = np.column_stack([_f(att, f"q[{i}]") for i in range(4)])[keep]
        ta = ta[keep]
        good = rotation.is_unit(q)  # a damaged record is left out, not normalised
        q, ta = q[good], ta[good]
        out = np.full((len(t), 4), np.nan)
        k = np.clip(np.searchsorted(ta, t), 1, max(len(ta) - 1, 1))
        inside = (t >= ta[0]) & (t <= ta[-1]) & (ta[k] - ta[k - 1] <= MAX_GAP_NS)
        if inside.any():
            rot = Slerp(ta.astype(np.float64), Rotation.from_quat(q[:, [1, 2, 3, 0]]))
            xyzw = rot(t[inside].astype(np.float64)).as_quat()
            out[inside] = xyzw[:, [3, 0, 1, 2]] * np.where(xyzw[:, 3:] < 0, -1.0, 1.0)
            e = np.full((len(t), 3), np.nan)
            e[inside] = rot(t[inside].astype(np.float64)).as_euler("ZYX")
            cols |= {"roll_rad": e[:, 2], "pitch_rad": e[:, 1], "yaw_rad": e[:, 0]}
        for i, c in enumerate("wxyz"):
            cols[f"q_nb_{c}"] = out[:, i]
    if rates is not None and len(rates["timestamp"]) >= 2:
        tr = sample_ns(rates)
        keep = _increasing(tr)
        for i, ax in enumerate("xyz"):
            cols[f"rate_b_{ax}_radps"] = _interp(tr[keep], _f(rates, f"xyz[{i}]")[keep], t)
    return pd.DataFrame(cols)


def imu_columns(d: Columns, topic: str) -> pd.DataFrame:
    """``sensor_combined`` (``gyro_rad``, ``accelerometer_m_s2``, at the gyro's
    ``timestamp``) or ``vehicle_imu`` (``delta_angle``/``delta_velocity`` over their ``dt``
    µs, at ``timestamp_sample``) → body FRD rates [rad/s] and specific force [m/s²]."""
    cols: dict[str, np.ndarray] = {"t_ns": sample_ns(d)}
    for i, ax in enumerate("xyz"):
        if topic == "sensor_combined":
            cols[f"gyro_b_{ax}_radps"] = _f(d, f"gyro_rad[{i}]")
        else:
            dt = _f(d, "delta_angle_dt") * US_TO_S
            cols[f"gyro_b_{ax}_radps"] = _f(d, f"delta_angle[{i}]") / np.where(dt > 0, dt, np.nan)
    for i, ax in enumerate("xyz"):
        if topic == "sensor_combined":
            cols[f"accel_b_{ax}_mps2"] = _f(d, f"accelerometer_m_s2[{i}]")
        else:
            dt = _f(d, "delta_velocity_dt") * US_TO_S
            cols[f"accel_b_{ax}_mps2"] = _f(d, f"delta_velocity[{i}]") / np.where(
                dt > 0, dt, np.nan
            )
    return pd.DataFrame(cols)
