"""Building the INS and IMU streams of a DataFlash log from its decoded messages, and what
every stream shares (:func:`finish_stream`); the GNSS stream is :mod:`ingest.ardupilot.gnss`'s.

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
    VEL_NED,
    DecodedLog,
    Field,
    boot_time,
    first_instance,
    has_boot_time,
    interp_many,
    match_times,
    sources_of,
    to_columns,
    wrap_pi,
)
from ingest.cleanup import finalize_stream
from ingest.errors import IngestWarning, RoleSelectionError, WarningKind
from ingest.flightlog import (
    RES_COURSE_DEG,
    RES_GROUND_SPEED_MPS,
    T_NS,
    AltitudeDatum,
    ClockKind,
    Role,
    Stream,
)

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
    at_pos: dict[str, np.ndarray] = {}
    for f in POSITION:
        v = np.where(nopos, np.nan, pm[f.src].astype(np.float64))
        if f.src == "Alt" and pos_src == DCM_POSITION:
            v = _dcm_alt_before_home(log, pt, v, warns)
        at_pos[f.dst] = v
    if pos_src != primary:  # to the primary's times
        at_pos = dict(zip(at_pos, interp_many(t, pt, list(at_pos.values())), strict=True))
        used.append(pos_src)
    cols.update(at_pos)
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
    df = pd.DataFrame(cols, copy=False)  # the columns as they are: no block copy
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
    df = pd.DataFrame(cols, copy=False)  # the columns as they are: no block copy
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
