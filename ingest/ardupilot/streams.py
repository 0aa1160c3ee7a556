"""Building the INS, GNSS and IMU streams of a DataFlash log from its decoded messages.

The message choices, field tables and time rules are in :mod:`ingest.ardupilot.fields`; the
behaviour is described in :mod:`ingest.ardupilot.dataflash`.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ingest.ardupilot.fields import (
    BOOT_TIME,
    DCM_POSITION,
    EKF2_PRIMARY,
    EKF2_SECOND_CORE,
    EULER,
    GNSS_ACCURACY,
    GNSS_BOOT_TIME,
    GNSS_DEFAULT,
    GNSS_FIELDS,
    GPA_FIELDS,
    GPS_FIELDS,
    GPS_TIME,
    IMU_DEFAULT,
    IMU_FIELDS,
    INS_FIELDS,
    INS_INERTIAL,
    INS_INERTIAL_MSG,
    INS_POSITION,
    INS_PRIMARY,
    INS_QUATERNION,
    POSITION,
    QUATERNION,
    UNKNOWN_HDOP,
    VEL_NED,
    DecodedLog,
    Field,
    boot_time,
    first_instance,
    has_boot_time,
    interp_at,
    match_times,
    select,
    sources_of,
    to_columns,
    wrap_pi,
)
from ingest.cleanup import finalize_stream
from ingest.errors import IngestWarning, MissingStreamError, RoleSelectionError, WarningKind
from ingest.flightlog import (
    RES_COURSE_DEG,
    RES_GROUND_SPEED_MPS,
    T_GPS_NS,
    T_NS,
    AltitudeDatum,
    ClockKind,
    ClockLink,
    Role,
    Stream,
)
from navbase.units import DEG_TO_RAD, NS_PER_MS, NS_PER_S, S_PER_WEEK

# ---- role resolution ------------------------------------------------------------------------


def resolve_names(
    log: DecodedLog, role: Role, names: tuple[str, ...] | None
) -> tuple[str, ...] | None:
    """User-given names checked against the file (RoleSelectionError), else None."""
    if names is None:
        return None
    missing = [n for n in names if not log.has(n)]
    if missing:
        avail = ", ".join(f"{k} ({v})" for k, v in sorted(log.available.items()))
        raise RoleSelectionError(
            log.path,
            f"{role} message(s) {missing} not in this log (or without records); "
            f"messages available: {avail}",
        )
    return names


def ins_stream(
    log: DecodedLog, names: tuple[str, ...] | None, warns: list[IngestWarning]
) -> Stream | None:
    if names is None:
        primary = next((n for n in INS_PRIMARY if log.has(n)), None)
        if primary is None:
            return None
        pos_src = next((n for n in INS_POSITION if log.has(n)), None)
        q_src = INS_QUATERNION.get(primary)
        q_src = q_src if q_src is not None and log.has(q_src) else None
    else:
        primary = names[0]
        pos_src = next((n for n in names if {"Lat", "Lng", "Alt"} <= set(log.fields(n))), None)
        q_src = next((n for n in names if {"Q1", "Q2", "Q3", "Q4"} <= set(log.fields(n))), None)
        usable = {"Roll", "VN", "Lat"} & set(log.fields(primary))
        if not usable or not has_boot_time(log, primary, BOOT_TIME):
            raise RoleSelectionError(
                log.path,
                f"INS message {primary} has no time, attitude, velocity or position fields "
                f"(fields: {', '.join(log.fields(primary))})",
            )
    m = first_instance(log, primary, INS_FIELDS)
    t = boot_time(m, BOOT_TIME)
    cols: dict[str, np.ndarray] = {T_NS: t}
    cols.update(to_columns(m, EULER))
    cols.update(to_columns(m, VEL_NED))
    used = [primary + _second_core(log, primary, t, cols, (*EULER, *VEL_NED))]
    if pos_src is None:
        warns.append(
            IngestWarning(
                WarningKind.OTHER,
                f"no position message (POS/AHR2) for the INS from {primary}; INS stream omitted",
                str(log.path),
            )
        )
        return None
    pm = first_instance(log, pos_src, sources_of(POSITION))
    pt = boot_time(pm, BOOT_TIME)
    nopos = (pm["Lat"] == 0) & (pm["Lng"] == 0)  # position not yet initialised
    for f in POSITION:
        v = np.where(nopos, np.nan, pm[f.src].astype(np.float64))
        if f.src == "Alt" and pos_src == DCM_POSITION:
            v = _dcm_alt_before_home(log, pt, v, warns)
        cols[f.dst] = v if pos_src == primary else interp_at(t, pt, v)
    if pos_src != primary:
        used.append(pos_src)
    if q_src is not None:
        qm = first_instance(log, q_src, sources_of(QUATERNION))
        k = np.arange(len(t)) if q_src == primary else match_times(t, boot_time(qm, BOOT_TIME))
        for f in QUATERNION:
            v = qm[f.src].astype(np.float64)
            at_k = v[np.maximum(k, 0)] if len(v) else np.nan  # no records: k is all -1
            cols[f.dst] = np.where(k >= 0, at_k, np.nan)
        q_nan = (k >= 0) & np.isnan(cols["q_nb_w"])  # an invalid attitude: Euler invalid too
        for c in ("roll_rad", "pitch_rad", "yaw_rad"):
            if c in cols:
                cols[c] = np.where(q_nan, np.nan, cols[c])
        q_used = q_src + _second_core(log, q_src, t, cols, QUATERNION)
        if q_src != primary:
            used.append(q_used)
    if log.has(INS_INERTIAL_MSG) and has_boot_time(log, INS_INERTIAL_MSG, BOOT_TIME):
        fm = first_instance(log, INS_INERTIAL_MSG, sources_of(INS_INERTIAL))
        k = match_times(t, boot_time(fm, BOOT_TIME))
        for dst, v in to_columns(fm, INS_INERTIAL).items():
            at_k = v.astype(np.float64)[np.maximum(k, 0)] if len(v) else np.nan
            cols[dst] = np.where(k >= 0, at_k, np.nan)
        used.append(INS_INERTIAL_MSG)
    if "yaw_rad" in cols:
        cols["yaw_rad"] = wrap_pi(cols["yaw_rad"])
    source = "+".join(used)
    df = pd.DataFrame(cols)
    del cols, m, pm  # only the frame is needed now: keep peak memory near the stream's size
    log.release()
    res = resolution_of(log, primary, VEL_NED) | resolution_of(log, pos_src, POSITION)
    return finish_stream(log, Role.INS, df, source, warns, resolution=res)


def _second_core(
    log: DecodedLog, name: str, t: np.ndarray, cols: dict[str, np.ndarray], table: tuple[Field, ...]
) -> str:
    """EKF2 logs core 0 as NKF1/NKQ1 and core 1 as NKF6/NKQ2, the primary in NKF4.PI: where
    core 1 is primary, its record at the same TimeUS replaces core 0's in ``cols`` (NaN when
    it has none). Returns ``"/<second message>"`` when it was used, else ``""``."""
    second = EKF2_SECOND_CORE.get(name)
    if second is None or not log.has(second) or not log.has(EKF2_PRIMARY[0]):
        return ""
    if not {EKF2_PRIMARY[1], "TimeUS"} <= set(log.fields(EKF2_PRIMARY[0])):
        return ""
    x4 = log.get(EKF2_PRIMARY[0], [EKF2_PRIMARY[1]])
    t4 = boot_time(x4, BOOT_TIME)
    order = np.argsort(t4, kind="stable")
    t4, pi = t4[order], x4[EKF2_PRIMARY[1]][order]
    on_second = pi[np.clip(np.searchsorted(t4, t, side="right") - 1, 0, len(t4) - 1)] == 1
    if not on_second.any():
        return ""
    m2 = log.get(second, sources_of(table))
    k = match_times(t, boot_time(m2, BOOT_TIME))
    for dst, v in to_columns(m2, table).items():
        if dst in cols:
            at_k = np.where(k >= 0, v.astype(np.float64)[np.maximum(k, 0)], np.nan)
            cols[dst] = np.where(on_second, at_k, cols[dst])
    return f"/{second}"


def _dcm_alt_before_home(
    log: DecodedLog, t_ns: np.ndarray, alt_m: np.ndarray, warns: list[IngestWarning]
) -> np.ndarray:
    """AHR2 (DCM) altitude is home-relative until home is set: NaN before the home CMD.

    ArduPilot writes the home location as mission item 0 (``CMD`` with ``CNum`` 0) when home
    is set; before that the DCM's ``Alt`` is barometric altitude above the boot point, not
    AMSL (dronekit log171: ≈0 m for 16 s after the first fix, then 589 m).
    """
    if not log.has("CMD") or not has_boot_time(log, "CMD", BOOT_TIME):
        return alt_m
    cmd = log.get("CMD", ["CNum"])
    home = boot_time(cmd, BOOT_TIME)[cmd["CNum"] == 0] if "CNum" in cmd else []
    if len(home) == 0:
        return alt_m
    before = (t_ns < int(np.min(home))) & np.isfinite(alt_m)
    if before.any():
        warns.append(
            IngestWarning(
                WarningKind.OTHER,
                f"{DCM_POSITION} altitude before home was set (t < {np.min(home) / 1e9:.3f} s "
                f"boot) is home-relative, not AMSL; {int(before.sum())} values set to NaN",
                str(log.path),
                index=int(np.flatnonzero(before)[0]),
                count=int(before.sum()),
            )
        )
    return np.where(before, np.nan, alt_m)


def gnss_stream(
    log: DecodedLog, names: tuple[str, ...] | None, warns: list[IngestWarning]
) -> tuple[Stream | None, ClockLink | None]:
    gps = (names or GNSS_DEFAULT)[0]
    if names is None and not log.has(gps):
        warns.append(IngestWarning(WarningKind.NO_FIX, "no GPS messages in the log", str(log.path)))
        return None, None
    if not {"Lat", "Lng", "Status"} <= set(log.fields(gps)):
        raise RoleSelectionError(
            log.path,
            f"GNSS message {gps} lacks Lat/Lng/Status (fields: {', '.join(log.fields(gps))})",
        )
    m = first_instance(log, gps, GNSS_FIELDS)
    cols: dict[str, np.ndarray] = to_columns(m, GPS_FIELDS)
    fix = m["Status"].astype(np.int64)
    cols["fix_type"] = fix
    if "num_sats" in cols:
        cols["num_sats"] = cols["num_sats"].astype(np.int64)
    if "hdop" in cols:
        cols["hdop"] = np.where(cols["hdop"] >= UNKNOWN_HDOP, np.nan, cols["hdop"])
    if {"Spd", "GCrs"} <= m.keys():
        crs = m["GCrs"] * DEG_TO_RAD
        cols["vel_n_mps"] = m["Spd"] * np.cos(crs)
        cols["vel_e_mps"] = m["Spd"] * np.sin(crs)
    if "VZ" in m:
        cols["vel_d_mps"] = m["VZ"].astype(np.float64)
    for c in ("lat_deg", "lon_deg", "alt_m", "vel_n_mps", "vel_e_mps", "vel_d_mps"):
        if c in cols:
            bad = fix < 2 if c in ("lat_deg", "lon_deg", "vel_n_mps", "vel_e_mps") else fix < 3
            cols[c] = np.where(bad, np.nan, cols[c].astype(np.float64))
    used = [gps]
    acc = (names[1:] if names else ()) or (GNSS_ACCURACY.get(gps),)
    acc_name = next((a for a in acc if a is not None and log.has(a)), None)
    t_gps: np.ndarray | None = None
    for wk, ms in GPS_TIME:
        if wk in m and ms in m:
            week = m[wk].astype(np.int64)
            t_gps = week * (S_PER_WEEK * NS_PER_S) + m[ms].astype(np.int64) * NS_PER_MS
            t_gps = np.where(week > 0, t_gps, -1)
            break
    if has_boot_time(log, gps, GNSS_BOOT_TIME):
        t = boot_time(m, GNSS_BOOT_TIME)
        clock = ClockKind.BOOT
    elif t_gps is not None:
        keep = t_gps >= 0
        if not keep.all():
            warns.append(
                IngestWarning(
                    WarningKind.DROPPED,
                    f"{gps} has no boot time; {int((~keep).sum())} records without GPS time "
                    f"dropped (the stream is on GPS time)",
                    str(log.path),
                    count=int((~keep).sum()),
                )
            )
        cols = {k: v[keep] for k, v in cols.items()}
        m = select(m, keep)
        t_gps = t_gps[keep]
        fix = fix[keep]
        t, clock = t_gps, ClockKind.GPS
    else:
        raise MissingStreamError(log.path, f"{gps} records carry neither boot nor GPS time")
    cols[T_NS] = t
    if acc_name is not None and clock == ClockKind.BOOT:
        am = first_instance(log, acc_name, sources_of(GPA_FIELDS))
        k = match_times(t, boot_time(am, BOOT_TIME))
        for f in GPA_FIELDS:
            if f.src in am:
                v = am[f.src].astype(np.float64)
                v = np.where(v > 0, v, np.nan)  # 0: not reported by the receiver
                cols[f.dst] = np.where(k >= 0, v[np.maximum(k, 0)], np.nan)
        used.append(acc_name)
    if t_gps is not None and (t_gps >= 0).any():
        cols[T_GPS_NS] = t_gps
    df = pd.DataFrame(cols)
    if T_GPS_NS in df and (df[T_GPS_NS] < 0).any():
        df[T_GPS_NS] = df[T_GPS_NS].astype("Int64").mask(df[T_GPS_NS] < 0)
    if not (fix >= 2).any():
        warns.append(
            IngestWarning(
                WarningKind.NO_FIX,
                f"{gps}: none of {len(fix)} records has a position fix (Status ≥ 2)",
                str(log.path),
                count=len(fix),
            )
        )
    del cols, m
    log.release()
    res = resolution_of(log, gps, POSITION) | resolution_of(log, gps, _GPS_VZ)
    if {"vel_n_mps", "vel_e_mps"} <= set(df.columns):
        res |= resolution_of(log, gps, _GPS_VELOCITY)
    stream = finish_stream(log, Role.GNSS, df, "+".join(used), warns, clock=clock, resolution=res)
    return stream, clock_link_of(stream)


def clock_link_of(s: Stream | None) -> ClockLink | None:
    if s is None or s.clock == ClockKind.GPS or T_GPS_NS not in s.data:
        return None
    g = s.data[T_GPS_NS]
    ok = g.notna().to_numpy()
    if not ok.any():
        return None
    return ClockLink(
        from_id=s.clock_id,
        from_clock=s.clock,
        to_id="gps",
        to_clock=ClockKind.GPS,
        t_from_ns=s.data[T_NS].to_numpy(np.int64)[ok],
        t_to_ns=g.to_numpy()[ok].astype(np.int64),
        source=f"{s.source.split('+')[0]} TimeUS ↔ week/ms",
        resolution_ns=NS_PER_MS,
    )


def imu_stream(
    log: DecodedLog, names: tuple[str, ...] | None, warns: list[IngestWarning]
) -> Stream | None:
    name = (names or IMU_DEFAULT)[0]
    if names is None and not log.has(name):
        return None
    if not {f.src for f in IMU_FIELDS} <= set(log.fields(name)):
        raise RoleSelectionError(
            log.path, f"IMU message {name} lacks GyrX..AccZ (fields: {log.fields(name)})"
        )
    m = first_instance(log, name, sources_of(IMU_FIELDS))
    cols = {T_NS: boot_time(m, BOOT_TIME), **to_columns(m, IMU_FIELDS)}
    df = pd.DataFrame(cols)
    del cols, m
    log.release()
    return finish_stream(log, Role.IMU, df, name, warns)


def resolution_of(log: DecodedLog, name: str, table: tuple[Field, ...]) -> dict[str, float]:
    """Stream.resolution of the columns ``table`` maps from integer fields of ``name``: LSB ×
    the field's scale (``ingest.ardupilot.layout.INTEGER_LSB``), under the canonical column."""
    t = log.result.type_id(name)
    if t is None:
        return {}
    fmt = log.result.formats[t]
    lsb = {f: fmt.lsb(f.src) for f in table}
    return {f.dst: v * abs(f.scale) for f, v in lsb.items() if v}


#: GPS ground speed and course (vel_n/vel_e are formed from them) and climb rate
_GPS_VELOCITY = (Field("Spd", RES_GROUND_SPEED_MPS), Field("GCrs", RES_COURSE_DEG))
_GPS_VZ = (Field("VZ", "vel_d_mps"),)


def finish_stream(
    log: DecodedLog,
    role: Role,
    df: pd.DataFrame,
    source: str,
    warns: list[IngestWarning],
    *,
    clock: ClockKind = ClockKind.BOOT,
    resolution: dict[str, float] | None = None,
) -> Stream:
    for c in df.columns:
        if not isinstance(df[c].dtype, np.dtype):  # nullable Int64 t_gps_ns
            continue
        if df[c].dtype.kind in "ui" and c != T_NS:
            df[c] = df[c].astype(np.int64)
        elif df[c].dtype.kind == "f":
            df[c] = df[c].astype(np.float64)
    marker = log.marker
    t_offset = 0
    clock_id = f"{log.path}:boot"
    if clock == ClockKind.BOOT and marker.get("clock"):
        clock = ClockKind(marker["clock"])
        t_offset = int(marker.get("t0_ns", "0"))
        clock_id = marker.get("clock_id", f"{log.path}:{clock}")
    elif clock == ClockKind.GPS:
        clock_id = "gps"
    if t_offset:
        df[T_NS] = df[T_NS].astype(np.int64) + t_offset
    absent = [c for c in marker.get(f"absent_{role.value}", "").split(",") if c in df.columns]
    df = df.drop(columns=absent)
    out, w = finalize_stream(df, role, log.path, source)
    warns.extend(w)
    datum = AltitudeDatum(marker.get(f"alt_{role.value}", AltitudeDatum.MSL.value))
    known = {*out.columns, RES_GROUND_SPEED_MPS, RES_COURSE_DEG}  # of columns still present
    res = {c: v for c, v in (resolution or {}).items() if c in known}
    return Stream(role, out, clock, clock_id, source, datum, res)
