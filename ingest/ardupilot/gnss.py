"""Building the GNSS stream of a DataFlash log (``GPS`` + ``GPA``) and its boot → GPS
:class:`ClockLink`.

The message choices, field tables and time rules are in :mod:`ingest.ardupilot.fields`; the
behaviour is described in :mod:`ingest.ardupilot.dataflash`.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ingest.ardupilot.fields import (
    BOOT_TIME,
    GNSS_ACCURACY,
    GNSS_BOOT_TIME,
    GNSS_DEFAULT,
    GNSS_FIELDS,
    GPA_FIELDS,
    GPS_FIELDS,
    GPS_TIME,
    POSITION,
    UNKNOWN_HDOP,
    DecodedLog,
    Field,
    boot_time,
    first_instance,
    has_boot_time,
    match_times,
    select,
    sources_of,
    to_columns,
)
from ingest.ardupilot.streams import finish_stream, resolution_of
from ingest.errors import IngestWarning, MissingStreamError, RoleSelectionError, WarningKind
from ingest.flightlog import (
    RES_COURSE_DEG,
    RES_GROUND_SPEED_MPS,
    T_GPS_NS,
    T_NS,
    ClockKind,
    ClockLink,
    Role,
    Stream,
)
from navbase.units import DEG_TO_RAD, NS_PER_MS, NS_PER_S, S_PER_WEEK

#: GPS ground speed and course (vel_n/vel_e are formed from them) and climb rate
_GPS_VELOCITY = (Field("Spd", RES_GROUND_SPEED_MPS), Field("GCrs", RES_COURSE_DEG))
_GPS_VZ = (Field("VZ", "vel_d_mps"),)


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
    df = pd.DataFrame(cols, copy=False)  # the columns as they are: no block copy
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
