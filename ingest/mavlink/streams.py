"""MAVLink messages → canonical stream columns (the field tables of :mod:`ingest.mavlink.tlog`).

Each builder takes decoded wire-layout arrays (see :mod:`ingest.mavlink.frames`) and returns a
DataFrame of canonical columns plus the warnings it raised. Vendor scales are applied here
and nowhere else: ``degE7`` × 1e-7 → deg, mm × 1e-3 → m, cm/s × 1e-2 → m/s, cdeg × 1e-2 →
deg, mG × 1e-3 × g0 → m/s², mrad/s × 1e-3 → rad/s.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.spatial.transform import Rotation, Slerp

from ingest.errors import IngestWarning, WarningKind
from ingest.flightlog import RES_COURSE_DEG, RES_GROUND_SPEED_MPS
from navbase.units import DEG_TO_RAD, G0_MPS2, NS_PER_MS, NS_PER_US

DEGE7_TO_DEG = 1e-7
MM_TO_M = 1e-3
CM_TO_M = 1e-2
CDEG_TO_DEG = 1e-2
MG_TO_MPS2 = 1e-3 * G0_MPS2
MRAD_TO_RAD = 1e-3
UINT16_UNKNOWN = 65535
UINT8_UNKNOWN = 255

#: Stream.resolution of the integer fields, LSB in the canonical column's unit (the scales
#: above): GLOBAL_POSITION_INT lat/lon degE7, alt mm, vx/vy/vz cm/s
GLOBAL_POSITION_INT_RESOLUTION = {
    "lat_deg": DEGE7_TO_DEG,
    "lon_deg": DEGE7_TO_DEG,
    "alt_m": MM_TO_M,
    "vel_n_mps": CM_TO_M,
    "vel_e_mps": CM_TO_M,
    "vel_d_mps": CM_TO_M,
}
#: GPS_RAW_INT / GPS2_RAW: lat/lon degE7, alt mm, ground speed ``vel`` cm/s and course ``cog``
#: cdeg (vel_n/vel_e are formed from them)
GPS_RAW_INT_RESOLUTION = {
    "lat_deg": DEGE7_TO_DEG,
    "lon_deg": DEGE7_TO_DEG,
    "alt_m": MM_TO_M,
    RES_GROUND_SPEED_MPS: CM_TO_M,
    RES_COURSE_DEG: CDEG_TO_DEG,
}

#: A ``time_usec`` at or above this (UNIX µs, 2001-09-09) is UNIX time; below, boot time.
UNIX_US_MIN = 1_000_000_000_000_000

#: ATTITUDE samples are interpolated to GLOBAL_POSITION_INT times only across gaps up to this
MAX_ATTITUDE_GAP_NS = 1_000_000_000


def boot_ms_to_ns(ms: np.ndarray) -> np.ndarray:
    return ms.astype(np.int64) * NS_PER_MS


def ins_columns(
    gpi: np.ndarray,
    att: np.ndarray | None,
    lpn: np.ndarray | None,
    path: str,
) -> tuple[pd.DataFrame, list[IngestWarning]]:
    """INS columns at the GLOBAL_POSITION_INT times.

    ``gpi``/``att``/``lpn`` are decoded GLOBAL_POSITION_INT, ATTITUDE and LOCAL_POSITION_NED
    records. Velocity is LOCAL_POSITION_NED's float m/s where a record has the same
    ``time_boot_ms`` (same EKF output, finer than GLOBAL_POSITION_INT's cm/s), else
    GLOBAL_POSITION_INT's. Attitude is ATTITUDE's at equal times, otherwise interpolated on
    the rotation group (slerp) between ATTITUDE samples at most 1 s apart, else NaN.
    """
    warnings: list[IngestWarning] = []
    t_ns = boot_ms_to_ns(gpi["time_boot_ms"])
    lat = gpi["lat"] * DEGE7_TO_DEG
    lon = gpi["lon"] * DEGE7_TO_DEG
    alt = gpi["alt"] * MM_TO_M
    nopos = (gpi["lat"] == 0) & (gpi["lon"] == 0)
    if nopos.any():
        lat[nopos] = np.nan
        lon[nopos] = np.nan
        alt[nopos] = np.nan
        warnings.append(
            IngestWarning(
                WarningKind.OTHER,
                f"GLOBAL_POSITION_INT: {int(nopos.sum())} of {len(gpi)} records report no "
                "position (lat = lon = 0); their position is NaN",
                path,
                index=int(np.flatnonzero(nopos)[0]),
                count=int(nopos.sum()),
            )
        )
    cols: dict[str, np.ndarray] = {
        "t_ns": t_ns,
        "lat_deg": lat,
        "lon_deg": lon,
        "alt_m": alt,
        "vel_n_mps": gpi["vx"] * CM_TO_M,
        "vel_e_mps": gpi["vy"] * CM_TO_M,
        "vel_d_mps": gpi["vz"] * CM_TO_M,
    }
    if lpn is not None and len(lpn):
        j, hit = _match(boot_ms_to_ns(lpn["time_boot_ms"]), t_ns)
        for src, dst in (("vx", "vel_n_mps"), ("vy", "vel_e_mps"), ("vz", "vel_d_mps")):
            with np.errstate(invalid="ignore"):  # a damaged frame's signalling NaN: NaN
                cols[dst] = np.where(hit, lpn[src][j].astype(np.float64), cols[dst])
    if att is not None and len(att):
        with np.errstate(invalid="ignore"):  # a damaged frame's signalling NaN: counted below
            euler = np.column_stack([att["yaw"], att["pitch"], att["roll"]]).astype(np.float64)
        bad = ~np.isfinite(euler).all(axis=1)
        if bad.any():
            warnings.append(
                IngestWarning(
                    WarningKind.DROPPED,
                    f"ATTITUDE: {int(bad.sum())} of {len(att)} records have a NaN or infinite "
                    "angle and were dropped (the attitude is interpolated across them)",
                    path,
                    index=int(np.flatnonzero(bad)[0]),
                    count=int(bad.sum()),
                )
            )
        cols.update(_attitude_at(att, t_ns))
    return pd.DataFrame(cols), warnings


def ins_resolution(gpi: np.ndarray, lpn: np.ndarray | None) -> dict[str, float]:
    """Stream.resolution of the INS columns :func:`ins_columns` builds from the same records:
    GLOBAL_POSITION_INT's, without the velocity when LOCAL_POSITION_NED's float velocity
    replaced it at every epoch."""
    res = dict(GLOBAL_POSITION_INT_RESOLUTION)
    if lpn is not None and len(lpn) and len(gpi):
        _, hit = _match(boot_ms_to_ns(lpn["time_boot_ms"]), boot_ms_to_ns(gpi["time_boot_ms"]))
        if hit.all():
            for c in ("vel_n_mps", "vel_e_mps", "vel_d_mps"):
                del res[c]
    return res


def _match(t_src: np.ndarray, t_dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each ``t_dst``, an index into ``t_src`` with an equal time and whether it exists."""
    if not len(t_src):
        return np.zeros(len(t_dst), np.int64), np.zeros(len(t_dst), bool)
    order = np.argsort(t_src, kind="stable")
    ts = t_src[order]
    k = np.clip(np.searchsorted(ts, t_dst), 0, max(len(ts) - 1, 0))
    hit = ts[k] == t_dst if len(ts) else np.zeros(len(t_dst), bool)
    return order[k], hit


def _attitude_at(att: np.ndarray, t_ns: np.ndarray) -> dict[str, np.ndarray]:
    """Euler angles, quaternion q_nb and body rates from ATTITUDE at times ``t_ns``."""
    ta = boot_ms_to_ns(att["time_boot_ms"])
    # strictly later than every earlier sample (a boot clock set back repeats earlier times)
    prev = np.concatenate(([np.iinfo(np.int64).min], np.maximum.accumulate(ta)[:-1]))
    with np.errstate(invalid="ignore"):  # a damaged frame's signalling NaN: NaN, refused below
        euler = np.column_stack([att["yaw"], att["pitch"], att["roll"]]).astype(np.float64)
    keep = (ta > prev) & np.isfinite(euler).all(axis=1)  # (a NaN angle is no attitude)
    att, ta, euler = att[keep], ta[keep], euler[keep]
    rates = np.column_stack([att["rollspeed"], att["pitchspeed"], att["yawspeed"]])
    n = len(t_ns)
    out_e = np.full((n, 3), np.nan)
    out_q = np.full((n, 4), np.nan)
    out_r = np.full((n, 3), np.nan)
    j, hit = _match(ta, t_ns)
    # interpolation between neighbours no more than MAX_ATTITUDE_GAP_NS apart
    k = np.searchsorted(ta, t_ns)
    inside = (k > 0) & (k < len(ta))
    near = np.zeros(n, dtype=bool)
    kk = np.clip(k, 1, max(len(ta) - 1, 1))
    if len(ta) >= 2:  # (one ATTITUDE sample has no neighbour to interpolate with)
        near = inside & ((ta[kk] - ta[kk - 1]) <= MAX_ATTITUDE_GAP_NS) & ~hit
    if len(ta) >= 2 and near.any():
        rot = Rotation.from_euler("ZYX", euler)
        r_i = Slerp(ta.astype(np.float64), rot)(t_ns[near].astype(np.float64))
        out_e[near] = r_i.as_euler("ZYX")
        w = (t_ns[near] - ta[kk[near] - 1]) / (ta[kk[near]] - ta[kk[near] - 1])
        out_r[near] = rates[kk[near] - 1] * (1 - w[:, None]) + rates[kk[near]] * w[:, None]
    out_e[hit] = euler[j[hit]]
    out_r[hit] = rates[j[hit]]
    ok = ~np.isnan(out_e[:, 0])
    if ok.any():
        xyzw = Rotation.from_euler("ZYX", out_e[ok]).as_quat()
        out_q[ok] = np.column_stack([xyzw[:, 3], xyzw[:, 0], xyzw[:, 1], xyzw[:, 2]])
        # one hemisphere (w >= 0) so that equal rotations give equal columns
        out_q[ok] *= np.where(out_q[ok, :1] < 0, -1.0, 1.0)
    return {
        "roll_rad": out_e[:, 2],
        "pitch_rad": out_e[:, 1],
        "yaw_rad": out_e[:, 0],
        "q_nb_w": out_q[:, 0],
        "q_nb_x": out_q[:, 1],
        "q_nb_y": out_q[:, 2],
        "q_nb_z": out_q[:, 3],
        "rate_b_x_radps": out_r[:, 0],
        "rate_b_y_radps": out_r[:, 1],
        "rate_b_z_radps": out_r[:, 2],
    }


def gnss_columns(
    gps: np.ndarray, name: str, path: str
) -> tuple[pd.DataFrame, bool, list[IngestWarning]]:
    """GNSS columns from GPS_RAW_INT or GPS2_RAW records (same field names).

    Returns (frame, on_unix_time, warnings). ``time_usec`` is the fix time: UNIX µs when
    ≥ :data:`UNIX_US_MIN`, else vehicle boot µs (ArduPilot sends the boot time of the last
    fix). Records with ``time_usec`` = 0 (no fix yet) have no time and are dropped; records
    on the minority clock when both appear are dropped. lat/lon are NaN without a fix
    (fix_type < 2), alt NaN without a 3-D fix; unknown eph/vel/cog (65535), satellites (255)
    and zero accuracies (not reported, or MAVLink 1 frames without the extension) are NaN.
    """
    warnings: list[IngestWarning] = []
    tu = gps["time_usec"].astype(np.int64)
    fix = gps["fix_type"].astype(np.int64)
    nofix = fix < 2
    if nofix.any():
        warnings.append(
            IngestWarning(
                WarningKind.NO_FIX,
                f"{name}: {int(nofix.sum())} of {len(gps)} records have no position fix "
                f"(fix_type < 2){'; the receiver never got a fix' if nofix.all() else ''}",
                path,
                index=int(np.flatnonzero(nofix)[0]),
                count=int(nofix.sum()),
            )
        )
    has_t = tu > 0
    unix = tu >= UNIX_US_MIN
    on_unix = bool(unix[has_t].sum() * 2 > has_t.sum())
    keep = has_t & (unix == on_unix)
    if (~has_t).any():
        warnings.append(
            IngestWarning(
                WarningKind.DROPPED,
                f"{name}: {int((~has_t).sum())} records have time_usec = 0 (no fix time); dropped",
                path,
                index=int(np.flatnonzero(~has_t)[0]),
                count=int((~has_t).sum()),
            )
        )
    odd = has_t & ~keep
    if odd.any():
        warnings.append(
            IngestWarning(
                WarningKind.DROPPED,
                f"{name}: {int(odd.sum())} records have time_usec on the "
                f"{'boot' if on_unix else 'UNIX'} clock while most are on the "
                f"{'UNIX' if on_unix else 'boot'} clock; dropped",
                path,
                index=int(np.flatnonzero(odd)[0]),
                count=int(odd.sum()),
            )
        )
    g = gps[keep]
    fix = fix[keep]
    lat = g["lat"] * DEGE7_TO_DEG
    lon = g["lon"] * DEGE7_TO_DEG
    alt = g["alt"] * MM_TO_M
    lat[fix < 2] = np.nan
    lon[fix < 2] = np.nan
    alt[fix < 3] = np.nan
    vel = np.where(g["vel"] == UINT16_UNKNOWN, np.nan, g["vel"] * CM_TO_M)
    cog = np.where(g["cog"] == UINT16_UNKNOWN, np.nan, g["cog"] * CDEG_TO_DEG * DEG_TO_RAD)
    cols: dict[str, np.ndarray] = {
        "t_ns": g["time_usec"].astype(np.int64) * NS_PER_US,
        "lat_deg": lat,
        "lon_deg": lon,
        "alt_m": alt,
        "fix_type": fix,
        "vel_n_mps": vel * np.cos(cog),
        "vel_e_mps": vel * np.sin(cog),
        "hdop": np.where(g["eph"] == UINT16_UNKNOWN, np.nan, g["eph"] / 100.0),
        "num_sats": np.where(
            g["satellites_visible"] == UINT8_UNKNOWN, np.nan, g["satellites_visible"] * 1.0
        ),
        "sigma_h_m": _positive(g["h_acc"]) * MM_TO_M,
        "sigma_v_m": _positive(g["v_acc"]) * MM_TO_M,
        "sigma_vel_mps": _positive(g["vel_acc"]) * MM_TO_M,
    }
    return pd.DataFrame(cols), on_unix, warnings


def _positive(x: np.ndarray) -> np.ndarray:
    return np.where(x > 0, x.astype(np.float64), np.nan)


def imu_columns(imu: np.ndarray, name: str) -> tuple[pd.DataFrame, bool]:
    """IMU columns from HIGHRES_IMU (SI floats) or SCALED_IMU* (mG, mrad/s).

    Returns (frame, on_unix_time). HIGHRES_IMU ``time_usec`` follows the same UNIX/boot
    rule as GPS_RAW_INT; where its ``fields_updated`` mask is non-zero, axes whose bit is
    clear are NaN. Axes are body FRD; accelerations are specific force.
    """
    if name == "HIGHRES_IMU":
        tu = imu["time_usec"].astype(np.int64)
        on_unix = bool(len(tu) and tu[0] >= UNIX_US_MIN)
        cols: dict[str, np.ndarray] = {"t_ns": tu * NS_PER_US}
        mask = imu["fields_updated"].astype(np.int64)
        for bit, (src, dst) in enumerate(
            (
                ("xacc", "accel_b_x_mps2"),
                ("yacc", "accel_b_y_mps2"),
                ("zacc", "accel_b_z_mps2"),
                ("xgyro", "gyro_b_x_radps"),
                ("ygyro", "gyro_b_y_radps"),
                ("zgyro", "gyro_b_z_radps"),
            )
        ):
            v = imu[src].astype(np.float64)
            cols[dst] = np.where((mask != 0) & ((mask >> bit) & 1 == 0), np.nan, v)
        return pd.DataFrame(cols), on_unix
    cols2: dict[str, np.ndarray] = {"t_ns": boot_ms_to_ns(imu["time_boot_ms"])}
    for ax in "xyz":
        cols2[f"gyro_b_{ax}_radps"] = imu[f"{ax}gyro"] * MRAD_TO_RAD
    for ax in "xyz":
        cols2[f"accel_b_{ax}_mps2"] = imu[f"{ax}acc"] * MG_TO_MPS2
    return pd.DataFrame(cols2), False
