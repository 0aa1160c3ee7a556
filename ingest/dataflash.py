"""ArduPilot DataFlash (.bin) logs: reader and writer (format module ``"dataflash"``).

Reading (:func:`read`)
    The file is indexed and decoded in bulk by :mod:`ingest.dataflash_scan`. Streams:

    * INS: the EKF solution, the first of ``XKF1 > NKF1 > EKF1 > AHR2 > ATT`` with records
      (roll/pitch/yaw, velocity NED), position from ``POS`` (else ``AHR2``) interpolated
      linearly onto the EKF record times, quaternion ``q_nb`` from ``XKQ``/``NKQ1`` (same
      TimeUS as the EKF record; ``AHR2`` carries its own). Where ``XKF1``/``XKQ`` carry a
      core index ``C``, the primary core is taken, from ``XKF4.PI`` at each record's time
      (core 0 when there is no ``XKF4``).
    * GNSS: ``GPS`` (instance 0) with ``GPA`` accuracies at the same TimeUS. Position and
      velocity are NaN in records without a fix (Status < 2), altitude and vertical speed
      also in 2-D fixes. ``HAcc``/``VAcc``/``SAcc`` of 0 (not reported) become NaN.
    * IMU: ``IMU`` (instance 0).

    Time: ``t_ns = TimeUS·1000`` (or old ``TimeMS·10⁶``) on the boot clock
    (``ClockKind.BOOT``, clock id ``"<path>:boot"``). GPS records with week and ms of week
    give ``t_gps_ns = week·604800 s + ms`` (pure GPS time, no leap seconds) and a
    :class:`ClockLink` boot → GPS. Old (3.3-era) GPS records have GPS ``TimeMS``/``Week``
    and no ``TimeUS``; their boot time comes from their ``T`` field (boot ms). A GPS layout
    with neither puts the GNSS stream on ``ClockKind.GPS`` (``t_ns = t_gps_ns``), dropping
    (with a warning) records that have no GPS time. ``t_gps_ns`` is int64 when every record
    has GPS time, else the pandas nullable ``Int64`` with ``<NA>`` where the week is 0.

Writing (:func:`write`, in :mod:`ingest.dataflash_write`)
    A modern-layout log (FMT, FMTU/UNIT/MULT, MSG, GPS+GPA, XKF1+XKQ+POS, IMU). See that
    module for the clock mapping and the quantisation of each field.
"""

from __future__ import annotations

import contextlib
import hashlib
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ingest.cleanup import finalize_stream
from ingest.dataflash_scan import FMT_TYPE, HEADER, ScanResult, decode, open_buffer, scan
from ingest.dataflash_write import MARKER_PREFIX, write
from ingest.errors import IngestWarning, MissingStreamError, RoleSelectionError, WarningKind
from ingest.flightlog import (
    T_GPS_NS,
    T_NS,
    AltitudeDatum,
    ClockKind,
    ClockLink,
    FlightLog,
    Role,
    SourceInfo,
    Stream,
)
from ingest.registry import RoleOverrides
from ingest.units import DEG_TO_RAD, NS_PER_MS, NS_PER_S, NS_PER_US, S_PER_WEEK

__all__ = ["FORMAT", "read", "sniff", "write"]

FORMAT = "dataflash"


@dataclass(frozen=True, slots=True)
class Field:
    """One vendor field → canonical column: ``dst = src · scale`` (src as pymavlink scales it)."""

    src: str
    dst: str
    scale: float = 1.0


EULER = (
    Field("Roll", "roll_rad", DEG_TO_RAD),
    Field("Pitch", "pitch_rad", DEG_TO_RAD),
    Field("Yaw", "yaw_rad", DEG_TO_RAD),
)
VEL_NED = (Field("VN", "vel_n_mps"), Field("VE", "vel_e_mps"), Field("VD", "vel_d_mps"))
POSITION = (Field("Lat", "lat_deg"), Field("Lng", "lon_deg"), Field("Alt", "alt_m"))
QUATERNION = (
    Field("Q1", "q_nb_w"),
    Field("Q2", "q_nb_x"),
    Field("Q3", "q_nb_y"),
    Field("Q4", "q_nb_z"),
)
#: navcert's NCF1 (written by :mod:`ingest.dataflash_write`): INS specific force and rate
INS_INERTIAL = (
    Field("FX", "fsp_b_x_mps2"),
    Field("FY", "fsp_b_y_mps2"),
    Field("FZ", "fsp_b_z_mps2"),
    Field("RX", "rate_b_x_radps"),
    Field("RY", "rate_b_y_radps"),
    Field("RZ", "rate_b_z_radps"),
)
INS_INERTIAL_MSG = "NCF1"
GPS_FIELDS = (
    *POSITION,
    Field("Status", "fix_type"),  # ArduPilot GPS_Status uses the MAVLink GPS_FIX_TYPE numbers
    Field("NSats", "num_sats"),
    Field("HDop", "hdop"),
)
GPA_FIELDS = (
    Field("HAcc", "sigma_h_m"),
    Field("VAcc", "sigma_v_m"),
    Field("SAcc", "sigma_vel_mps"),
)
IMU_FIELDS = (
    Field("GyrX", "gyro_b_x_radps"),
    Field("GyrY", "gyro_b_y_radps"),
    Field("GyrZ", "gyro_b_z_radps"),
    Field("AccX", "accel_b_x_mps2"),
    Field("AccY", "accel_b_y_mps2"),
    Field("AccZ", "accel_b_z_mps2"),
)


def _src(*tables: tuple[Field, ...]) -> tuple[str, ...]:
    return tuple(f.src for t in tables for f in t)


#: fields decoded for each use (time and instance fields are always added: ALWAYS)
ALWAYS = ("TimeUS", "TimeMS", "T", "I", "C")
INS_FIELDS = _src(EULER, VEL_NED, POSITION, QUATERNION)
GNSS_FIELDS = (*_src(GPS_FIELDS), "Spd", "GCrs", "VZ", "GWk", "GMS", "Week")

#: default message choices per role, best first
INS_PRIMARY = ("XKF1", "NKF1", "EKF1", "AHR2", "ATT")
INS_POSITION = ("POS", "AHR2")
INS_QUATERNION = {"XKF1": "XKQ", "NKF1": "NKQ1", "AHR2": "AHR2"}
GNSS_DEFAULT = ("GPS",)
GNSS_ACCURACY = {"GPS": "GPA", "GPS2": "GPA2"}
IMU_DEFAULT = ("IMU",)
#: (field, ns per unit) of the boot-clock time, per role; old GPS 'TimeMS' is GPS time
BOOT_TIME = (("TimeUS", NS_PER_US), ("TimeMS", NS_PER_MS))
GNSS_BOOT_TIME = (("TimeUS", NS_PER_US), ("T", NS_PER_MS))
#: (week field, ms-of-week field) of GPS time
GPS_TIME = (("GWk", "GMS"), ("Week", "TimeMS"))
#: instance / core fields: records of the first instance (primary EKF core) are kept
INSTANCE_FIELDS = ("I", "C")
#: messages with no navigation payload whose times do not count towards the data duration
METADATA = frozenset({"FMT", "FMTU", "UNIT", "MULT", "PARM", "MSG", "VER", "FILE", "ORGN"})
#: a POS/AHR2 position sample farther than this many median steps from the next is a gap
MAX_INTERP_GAP_STEPS = 3.0
UNKNOWN_HDOP = 655.35  # GPS_UNKNOWN_DOP (UINT16_MAX) × 0.01

_FIRMWARE_RE = re.compile(r"^((?:Ardu|APM:)\w+)\s+V\S+")


def sniff(path: Path, head: bytes) -> bool:
    """True when the content starts with a DataFlash FMT record (suffix is not trusted)."""
    if len(head) < 9 or head[:2] != HEADER or head[2] != FMT_TYPE:
        return False
    name = head[5:9].split(b"\0", 1)[0]
    return head[4] >= 3 and bool(name) and name.isalnum()


# ---- decoding helpers -----------------------------------------------------------------------


class _Log:
    """Decoded messages of one file, decoded on first use."""

    def __init__(self, path: Path, buf: np.ndarray, result: ScanResult) -> None:
        self.path = path
        self.buf = buf
        self.result = result
        self.available = {
            result.formats[t].name: c
            for t, c in result.counts.items()
            if t in result.formats and result.formats[t].decodable
        }
        self._cache: dict[str, dict[str, np.ndarray]] = {}
        self.messages = self._texts()
        self.marker = _marker(self.messages)

    def _texts(self) -> list[str]:
        if not self.has("MSG") or "Message" not in self.fields("MSG"):
            return []
        return [b.decode("utf-8", "replace") for b in self.get("MSG", ["Message"])["Message"]]

    def has(self, name: str) -> bool:
        return self.available.get(name, 0) > 0 and self.result.type_id(name) in self.result.offsets

    def fields(self, name: str) -> tuple[str, ...]:
        t = self.result.type_id(name)
        return self.result.formats[t].columns if t is not None else ()

    def release(self) -> None:
        """Forget the decoded columns (after a stream has been built from them)."""
        self._cache.clear()

    def get(self, name: str, fields: Iterable[str]) -> dict[str, np.ndarray]:
        """The named fields (those the message has) of every record of ``name``."""
        cache = self._cache.setdefault(name, {})
        want = [f for f in (*fields, *ALWAYS) if f in self.fields(name)]
        todo = [f for f in want if f not in cache]
        if todo:
            t = self.result.type_id(name)
            assert t is not None
            fmt = self.result.formats[t]
            cache.update(decode(self.buf, self.result.offsets[t], fmt, todo))
        return {f: cache[f] for f in dict.fromkeys(want)}


def _boot_time(m: Mapping[str, np.ndarray], fields: tuple[tuple[str, int], ...]) -> np.ndarray:
    for f, scale in fields:
        if f in m:
            return m[f].astype(np.int64) * scale
    raise KeyError("no boot-clock time field")


def _has_boot_time(log: _Log, name: str, fields: tuple[tuple[str, int], ...]) -> bool:
    cols = log.fields(name)
    return any(f in cols for f, _ in fields)


def _select(m: dict[str, np.ndarray], mask: np.ndarray) -> dict[str, np.ndarray]:
    return {k: v[mask] for k, v in m.items()}


def _first_instance(log: _Log, name: str, fields: Iterable[str]) -> dict[str, np.ndarray]:
    """``fields`` of ``name`` from instance 0 (IMU/GPS ``I``) or the primary EKF core (``C``)."""
    m = log.get(name, fields)
    if "C" in m and len(m["C"]):
        keep = _primary_core(log, m)
    elif "I" in m and len(m["I"]):
        inst = m["I"]
        keep = inst == (0 if (inst == 0).any() else inst.min())
    else:
        return m
    return m if bool(keep.all()) else _select(m, keep)


def _primary_core(log: _Log, m: Mapping[str, np.ndarray]) -> np.ndarray:
    """Mask of the records of the primary EKF core (XKF4.PI at each record's time)."""
    core = m["C"]
    if log.has("XKF4") and {"PI", "TimeUS"} <= set(log.fields("XKF4")) and "TimeUS" in m:
        x4 = log.get("XKF4", ["PI"])
        order = np.argsort(x4["TimeUS"], kind="stable")
        t4, pi = x4["TimeUS"][order], x4["PI"][order]
        k = np.clip(np.searchsorted(t4, m["TimeUS"], side="right") - 1, 0, len(t4) - 1)
        return np.asarray(core == pi[k])
    return np.asarray(core == (0 if (core == 0).any() else core.min()))


def _columns(m: Mapping[str, np.ndarray], table: tuple[Field, ...]) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for f in table:
        if f.src in m:
            v = m[f.src]
            out[f.dst] = v.astype(np.float64) * f.scale if f.scale != 1.0 else v
    return out


def _interp(t: np.ndarray, ts: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Linear interpolation of samples (ts, v) at times t; NaN outside or across gaps."""
    out = np.full(len(t), np.nan)
    ok_src = np.isfinite(v)
    ts, v = ts[ok_src], v[ok_src]
    if len(ts) == 0:
        return out
    if len(ts) == 1:
        out[t == ts[0]] = v[0]
        return out
    step = float(np.median(np.diff(ts)))
    k = np.clip(np.searchsorted(ts, t, side="right") - 1, 0, len(ts) - 2)
    t0, t1 = ts[k], ts[k + 1]
    w = (t - t0).astype(np.float64) / np.maximum(t1 - t0, 1).astype(np.float64)
    inside = (t >= ts[0]) & (t <= ts[-1]) & ((t1 - t0) <= MAX_INTERP_GAP_STEPS * max(step, 1.0))
    exact = t == t0
    val = np.where(exact, v[k], v[k] + w * (v[k + 1] - v[k]))
    out[inside | (t == ts[-1])] = np.where(t == ts[-1], v[-1], val)[inside | (t == ts[-1])]
    return out


def _match(t: np.ndarray, ts: np.ndarray) -> np.ndarray:
    """Index into ``ts`` of the sample at exactly each time in ``t``, -1 where there is none."""
    order = np.argsort(ts, kind="stable")
    s = ts[order]
    k = np.clip(np.searchsorted(s, t), 0, max(len(s) - 1, 0))
    if len(s) == 0:
        return np.full(len(t), -1)
    return np.where(s[k] == t, order[k], -1)


def _wrap_pi(a: np.ndarray) -> np.ndarray:
    """Angle into (−π, π]."""
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


# ---- role resolution ------------------------------------------------------------------------


def _resolve(log: _Log, role: Role, names: tuple[str, ...] | None) -> tuple[str, ...] | None:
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


def _ins(log: _Log, names: tuple[str, ...] | None, warns: list[IngestWarning]) -> Stream | None:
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
        if not usable or not _has_boot_time(log, primary, BOOT_TIME):
            raise RoleSelectionError(
                log.path,
                f"INS message {primary} has no time, attitude, velocity or position fields "
                f"(fields: {', '.join(log.fields(primary))})",
            )
    m = _first_instance(log, primary, INS_FIELDS)
    t = _boot_time(m, BOOT_TIME)
    cols: dict[str, np.ndarray] = {T_NS: t}
    cols.update(_columns(m, EULER))
    cols.update(_columns(m, VEL_NED))
    used = [primary]
    if pos_src is None:
        warns.append(
            IngestWarning(
                WarningKind.OTHER,
                f"no position message (POS/AHR2) for the INS from {primary}; INS stream omitted",
                str(log.path),
            )
        )
        return None
    pm = _first_instance(log, pos_src, _src(POSITION))
    pt = _boot_time(pm, BOOT_TIME)
    nopos = (pm["Lat"] == 0) & (pm["Lng"] == 0)  # position not yet initialised
    for f in POSITION:
        v = np.where(nopos, np.nan, pm[f.src].astype(np.float64))
        cols[f.dst] = v if pos_src == primary else _interp(t, pt, v)
    if pos_src != primary:
        used.append(pos_src)
    if q_src is not None:
        qm = _first_instance(log, q_src, _src(QUATERNION))
        k = np.arange(len(t)) if q_src == primary else _match(t, _boot_time(qm, BOOT_TIME))
        for f in QUATERNION:
            v = qm[f.src].astype(np.float64)
            cols[f.dst] = np.where(k >= 0, v[np.maximum(k, 0)], np.nan) if len(v) else v
        q_nan = (k >= 0) & np.isnan(cols["q_nb_w"])  # an invalid attitude: Euler invalid too
        for c in ("roll_rad", "pitch_rad", "yaw_rad"):
            if c in cols:
                cols[c] = np.where(q_nan, np.nan, cols[c])
        if q_src != primary:
            used.append(q_src)
    if log.has(INS_INERTIAL_MSG) and _has_boot_time(log, INS_INERTIAL_MSG, BOOT_TIME):
        fm = _first_instance(log, INS_INERTIAL_MSG, _src(INS_INERTIAL))
        k = _match(t, _boot_time(fm, BOOT_TIME))
        for dst, v in _columns(fm, INS_INERTIAL).items():
            cols[dst] = np.where(k >= 0, v.astype(np.float64)[np.maximum(k, 0)], np.nan)
        used.append(INS_INERTIAL_MSG)
    if "yaw_rad" in cols:
        cols["yaw_rad"] = _wrap_pi(cols["yaw_rad"])
    source = "+".join(used)
    df = pd.DataFrame(cols)
    del cols, m, pm  # only the frame is needed now: keep peak memory near the stream's size
    log.release()
    return _stream(log, Role.INS, df, source, warns)


def _gnss(
    log: _Log, names: tuple[str, ...] | None, warns: list[IngestWarning]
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
    m = _first_instance(log, gps, GNSS_FIELDS)
    cols: dict[str, np.ndarray] = _columns(m, GPS_FIELDS)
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
    if _has_boot_time(log, gps, GNSS_BOOT_TIME):
        t = _boot_time(m, GNSS_BOOT_TIME)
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
        m = _select(m, keep)
        t_gps = t_gps[keep]
        fix = fix[keep]
        t, clock = t_gps, ClockKind.GPS
    else:
        raise MissingStreamError(log.path, f"{gps} records carry neither boot nor GPS time")
    cols[T_NS] = t
    if acc_name is not None and clock == ClockKind.BOOT:
        am = _first_instance(log, acc_name, _src(GPA_FIELDS))
        k = _match(t, _boot_time(am, BOOT_TIME))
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
    stream = _stream(log, Role.GNSS, df, "+".join(used), warns, clock=clock)
    return stream, _clock_link(stream)


def _clock_link(s: Stream | None) -> ClockLink | None:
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


def _imu(log: _Log, names: tuple[str, ...] | None, warns: list[IngestWarning]) -> Stream | None:
    name = (names or IMU_DEFAULT)[0]
    if names is None and not log.has(name):
        return None
    if not {f.src for f in IMU_FIELDS} <= set(log.fields(name)):
        raise RoleSelectionError(
            log.path, f"IMU message {name} lacks GyrX..AccZ (fields: {log.fields(name)})"
        )
    m = _first_instance(log, name, _src(IMU_FIELDS))
    cols = {T_NS: _boot_time(m, BOOT_TIME), **_columns(m, IMU_FIELDS)}
    df = pd.DataFrame(cols)
    del cols, m
    log.release()
    return _stream(log, Role.IMU, df, name, warns)


def _stream(
    log: _Log,
    role: Role,
    df: pd.DataFrame,
    source: str,
    warns: list[IngestWarning],
    *,
    clock: ClockKind = ClockKind.BOOT,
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
    return Stream(role, out, clock, clock_id, source, datum)


def _marker(messages: list[str]) -> dict[str, str]:
    """``key=value`` pairs of the navcert writer's MSG records (clock, t0_ns, alt_datum)."""
    out: dict[str, str] = {}
    for text in messages:
        if text.startswith(MARKER_PREFIX):
            for item in text[len(MARKER_PREFIX) :].split():
                key, _, value = item.partition("=")
                if key.startswith("absent_") and key in out:
                    value = f"{out[key]},{value}"
                out[key] = value
    return out


def _details(log: _Log) -> dict[str, str]:
    """Vehicle, firmware, board and frame from VER and MSG records, where present."""
    d: dict[str, str] = {}
    if log.has("VER") and "FWS" in log.fields("VER"):
        fws = log.get("VER", ["FWS"])["FWS"]
        if len(fws):
            d["firmware"] = fws[0].decode("utf-8", "replace")
    for text in log.messages:
        fw = _FIRMWARE_RE.match(text)
        if fw and "firmware" not in d:
            d["firmware"] = text
        if text.startswith("Frame:"):
            d["frame"] = text.split(":", 1)[1].strip()
        if text.startswith(MARKER_PREFIX):
            d["writer"] = "navcert"
    fw = _FIRMWARE_RE.match(d.get("firmware", ""))
    if fw:
        d["vehicle"] = fw.group(1)
    return d


def _duration_s(result: ScanResult, used: set[str]) -> float:
    """Span (s) of the leading time field of the messages used for the streams.

    Falls back to every data message (metadata such as PARM/FMT/MSG excluded) when no used
    message has a leading time field. One-off records (EV, ORGN) logged long after the data
    (spark404: at 510 s, data 402–453 s) do not stretch the duration.
    """
    names = {t: result.formats[t].name for t in result.first_time}
    chosen = [t for t, n in names.items() if n in used]
    if not chosen:
        chosen = [t for t, n in names.items() if n not in METADATA]
    if not chosen:
        return 0.0
    return (
        max(result.last_time[t] for t in chosen) - min(result.first_time[t] for t in chosen)
    ) / 1e6


def _wanted(roles: RoleOverrides) -> set[str]:
    names = {*INS_PRIMARY, *INS_POSITION, *INS_QUATERNION.values(), *GNSS_DEFAULT}
    names |= {*GNSS_ACCURACY.values(), *IMU_DEFAULT, "XKF4", "MSG", "VER", INS_INERTIAL_MSG}
    for r in (roles.ins, roles.gnss, roles.imu):
        names |= set(r or ())
    return names


def read(path: Path, roles: RoleOverrides) -> FlightLog:
    """Read a DataFlash log into a :class:`FlightLog` (see the module docstring)."""
    path = Path(path)
    buf, mm = open_buffer(path)
    try:
        result = scan(path, buf, _wanted(roles))
        log = _Log(path, buf, result)
        ins_names = _resolve(log, Role.INS, roles.ins)
        gnss_names = _resolve(log, Role.GNSS, roles.gnss)
        imu_names = _resolve(log, Role.IMU, roles.imu)
        warns = list(result.warnings)
        ins = _ins(log, ins_names, warns)
        gnss, link = _gnss(log, gnss_names, warns)
        imu = _imu(log, imu_names, warns)
        sha = hashlib.sha256(mm if mm is not None else bytes(buf)).hexdigest()
        details = _details(log)
    finally:
        del buf
        if mm is not None:
            # a decoded view may still refer to the map; then the GC closes it
            with contextlib.suppress(BufferError):
                mm.close()
    role_map = {
        r.value: s.source for r, s in ((Role.INS, ins), (Role.GNSS, gnss), (Role.IMU, imu)) if s
    }
    used = {n for s in role_map.values() for n in s.split("+")}
    messages = {
        result.formats[t].name: c for t, c in sorted(result.counts.items()) if t in result.formats
    }
    info = SourceInfo(
        path=str(path),
        format=FORMAT,
        size_bytes=result.size_bytes,
        duration_s=_duration_s(result, used),
        messages=messages,
        roles=role_map,
        ignored=tuple(sorted(n for n in messages if n not in used)),
        sha256=sha,
        details=details,
    )
    return FlightLog(
        ins=ins,
        gnss=gnss,
        imu=imu,
        sources=(info,),
        clock_links=(link,) if link is not None else (),
        warnings=tuple(warns),
    )
