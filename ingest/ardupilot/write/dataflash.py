"""Write a :class:`FlightLog` as a modern-layout ArduPilot DataFlash log (vectorised).

Records written: FMT (one per type, first), FMTU/UNIT/MULT (units and multipliers, so
that pymavlink and log viewers show units), MSG (a firmware line and the ``navcert:``
markers below), then the data interleaved in time order: ``GPS`` + ``GPA`` for the GNSS
stream, ``XKF1`` + ``XKQ`` + ``POS`` (core/instance 0) for the INS, ``IMU`` (instance 0)
for the IMU. Any stream may be None. Each message type is built as one numpy structured
array and the file is assembled with one scatter per type (no Python loop per record).

Clock mapping
    All streams must be on one clock kind (a DataFlash log has one ``TimeUS`` clock);
    otherwise :class:`IngestError`. On ``ClockKind.BOOT``: ``TimeUS = round(t_ns / 1000)``
    (t_ns ≥ 0). On any other clock (GPS, UTC, …): ``TimeUS = round((t_ns − t0) / 1000)``
    with ``t0`` the earliest sample floored to a whole second, and MSG markers
    ``navcert: clock=<kind>``, ``navcert: t0_ns=<t0>`` (and ``clock_id=``) let the reader
    restore the clock and the times. GNSS records with ``t_gps_ns`` get ``GWk`` and ``GMS``
    from it (GPS ms rounded, no leap seconds); on ``ClockKind.GPS`` without ``t_gps_ns``
    the sample time itself is GPS time; otherwise week and ms are 0 (no GPS time).

Quantisation (what ``read(write(x))`` returns, per field)
    times 1 µs (round); ``t_gps_ns`` 1 ms; INS/GNSS ``lat_deg``/``lon_deg`` 1e-7°
    (int32); GNSS ``alt_m`` 1 cm (int32 cm); INS ``alt_m`` float32; INS roll/pitch/yaw
    0.01° (int16/uint16 centidegrees); ``q_nb_*``, velocities, IMU gyro/accel float32;
    GNSS velocity as float32 speed and course (≈1e-7 relative); ``hdop`` 0.01 (≤ 655.34);
    ``sigma_h_m``/``sigma_v_m``/``sigma_vel_mps`` 1 cm (0.01 … 655.35, clipped);
    ``fix_type``/``num_sats`` uint8. Euler angles are derived from ``q_nb`` when only the
    quaternion is given and vice versa. INS ``fsp_b_*``/``rate_b_*`` float32 (``NCF1``).
    Columns the input lacks are listed in ``navcert: absent_<role>=…`` markers and dropped
    again by the reader. ``navcert: ins_solution=<kind>`` records the INS solution kind the
    log's INS source states (:mod:`ingest.provenance`). INS ``t_gps_ns`` has no place in
    these messages and is not written.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ingest import provenance
from ingest.ardupilot.write.records import (
    ALL_DEFS,
    FIRMWARE_LINE,
    FMTU_DEF,
    GPA_DEF,
    GPS_DEF,
    IMU_DEF,
    MSG_DEF,
    MSG_TEXT_BYTES,
    MULT_DEF,
    MULTS,
    NCF1_DEF,
    POS_DEF,
    UNIT_DEF,
    UNITS,
    XKF1_DEF,
    XKQ_DEF,
    MessageDef,
    encode_fmt,
    euler_from_quat,
    quat_from_euler,
    records,
)
from ingest.errors import IngestError
from ingest.flightlog import T_GPS_NS, T_NS, ClockKind, FlightLog, Role, Stream
from ingest.provenance import MARKER_PREFIX
from navbase.units import NS_PER_MS, NS_PER_S, NS_PER_US, RAD_TO_DEG, S_PER_WEEK

#: canonical columns the reader returns per role from what this writer writes
CARRIED = {
    Role.INS: (
        "lat_deg", "lon_deg", "alt_m", "vel_n_mps", "vel_e_mps", "vel_d_mps",
        "roll_rad", "pitch_rad", "yaw_rad", "q_nb_w", "q_nb_x", "q_nb_y", "q_nb_z",
        "fsp_b_x_mps2", "fsp_b_y_mps2", "fsp_b_z_mps2",
        "rate_b_x_radps", "rate_b_y_radps", "rate_b_z_radps",
    ),
    Role.GNSS: (
        "lat_deg", "lon_deg", "alt_m", "fix_type", "num_sats", "hdop", "vel_n_mps",
        "vel_e_mps", "vel_d_mps", "sigma_h_m", "sigma_v_m", "sigma_vel_mps", "t_gps_ns",
    ),
    Role.IMU: (),
}  # fmt: skip
EULER_COLS = ("roll_rad", "pitch_rad", "yaw_rad")
QUAT_COLS = ("q_nb_w", "q_nb_x", "q_nb_y", "q_nb_z")
FSP_COLS = ("fsp_b_x_mps2", "fsp_b_y_mps2", "fsp_b_z_mps2")
RATE_COLS = ("rate_b_x_radps", "rate_b_y_radps", "rate_b_z_radps")
UINT16_MAX = 65535


# ---- record building ------------------------------------------------------------------------


@dataclass(slots=True)
class _Part:
    time_us: np.ndarray  # (n,) int64; -1 for the metadata written first
    rows: np.ndarray  # (n, length) uint8
    priority: int  # order among records with the same TimeUS


def _part(d: MessageDef, time_us: np.ndarray, values: dict[str, object], priority: int) -> _Part:
    arr = records(d, len(time_us), {"TimeUS": np.maximum(time_us, 0), **values})
    return _Part(time_us, arr.view(np.uint8).reshape(len(arr), -1), priority)


def _col(s: Stream, name: str, default: float = np.nan) -> np.ndarray:
    if name in s.data.columns:
        return np.asarray(s.data[name].to_numpy(dtype=np.float64, na_value=np.nan))
    return np.full(len(s.data), default)


def _int(v: np.ndarray, scale: float, lo: int, hi: int, fill: int = 0) -> np.ndarray:
    """round(v·scale) clipped to [lo, hi]; NaN → fill. int64 (n,)."""
    x = np.round(v * scale)
    return np.where(np.isfinite(x), np.clip(np.nan_to_num(x), lo, hi), fill).astype(np.int64)


def _time_us(s: Stream, t0_ns: int, path: Path) -> np.ndarray:
    t = s.data[T_NS].to_numpy(dtype=np.int64) - t0_ns
    if len(t) and t.min() < 0:
        raise IngestError(
            path,
            f"{s.role} stream has negative times on its clock ({t.min()} ns); TimeUS is unsigned",
        )
    return np.asarray((t + NS_PER_US // 2) // NS_PER_US)


def _gnss_parts(s: Stream, t0_ns: int, path: Path) -> list[_Part]:
    t_us = _time_us(s, t0_ns, path)
    n = len(t_us)
    fix = _col(s, "fix_type", 0)
    lat, lon = _col(s, "lat_deg"), _col(s, "lon_deg")
    bad = (fix >= 2) & ~(np.isfinite(lat) & np.isfinite(lon))
    if bad.any():
        raise IngestError(
            path, f"GNSS record {int(np.flatnonzero(bad)[0])} has a fix but no lat/lon"
        )
    if T_GPS_NS in s.data.columns:
        g = s.data[T_GPS_NS]
        has_g = g.notna().to_numpy()
        t_gps = np.where(has_g, g.fillna(0).to_numpy(dtype=np.int64), 0)
    elif s.clock == ClockKind.GPS:
        t_gps, has_g = s.data[T_NS].to_numpy(dtype=np.int64), np.ones(n, bool)
    else:
        t_gps, has_g = np.zeros(n, np.int64), np.zeros(n, bool)
    ms_total = (t_gps + NS_PER_MS // 2) // NS_PER_MS
    week = np.where(has_g, ms_total // (S_PER_WEEK * 1000), 0)
    gms = np.where(has_g, ms_total - week * (S_PER_WEEK * 1000), 0)
    vn, ve, vd = _col(s, "vel_n_mps"), _col(s, "vel_e_mps"), _col(s, "vel_d_mps")
    crs = np.mod(np.arctan2(ve, vn) * RAD_TO_DEG, 360.0)
    gps = {
        "I": 0,
        "Status": np.clip(fix, 0, 255).astype(np.int64),
        "GMS": gms,
        "GWk": week,
        "NSats": _int(_col(s, "num_sats", 0), 1, 0, 255),
        "HDop": _int(_col(s, "hdop"), 100, 0, UINT16_MAX - 1, UINT16_MAX),
        "Lat": _int(lat, 1e7, -(2**31), 2**31 - 1),
        "Lng": _int(lon, 1e7, -(2**31), 2**31 - 1),
        "Alt": _int(_col(s, "alt_m"), 100, -(2**31), 2**31 - 1),
        "Spd": np.hypot(vn, ve),
        "GCrs": crs,
        "VZ": vd,
        "U": 1,
    }
    delta_ms = np.diff(t_us, prepend=t_us[:1]) // 1000 if n else t_us
    gpa = {
        "I": 0,
        "HAcc": _int(_col(s, "sigma_h_m"), 100, 1, UINT16_MAX),
        "VAcc": _int(_col(s, "sigma_v_m"), 100, 1, UINT16_MAX),
        "SAcc": _int(_col(s, "sigma_vel_mps"), 100, 1, UINT16_MAX),
        "VV": int(s.has("vel_d_mps")),
        "SMS": gms,
        "Delta": np.clip(delta_ms, 0, UINT16_MAX),
    }
    return [_part(GPS_DEF, t_us, gps, 1), _part(GPA_DEF, t_us, gpa, 2)]


def _attitude(s: Stream) -> tuple[np.ndarray, np.ndarray] | None:
    """(euler (n, 3) rad, q_nb (n, 4)) from whichever the stream has, or None."""
    if s.has(*QUAT_COLS):
        q = np.stack([_col(s, c) for c in QUAT_COLS], axis=1)
        q = q / np.linalg.norm(q, axis=1, keepdims=True)
        e = np.stack(euler_from_quat(q), axis=1)
        if s.has(*EULER_COLS):
            e = np.stack([_col(s, c) for c in EULER_COLS], axis=1)
        return e, q
    if s.has(*EULER_COLS):
        e = np.stack([_col(s, c) for c in EULER_COLS], axis=1)
        return e, quat_from_euler(e[:, 0], e[:, 1], e[:, 2])
    return None


def _ins_parts(s: Stream, t0_ns: int, path: Path) -> list[_Part]:
    t_us = _time_us(s, t0_ns, path)
    att = _attitude(s)
    xkf1: dict[str, object] = {
        "C": 0,
        "VN": _col(s, "vel_n_mps"),
        "VE": _col(s, "vel_e_mps"),
        "VD": _col(s, "vel_d_mps"),
        "dPD": np.nan,
        "PN": np.nan,
        "PE": np.nan,
        "PD": np.nan,
    }
    parts = []
    if att is not None:
        e_deg, q = att[0] * RAD_TO_DEG, att[1]
        xkf1["Roll"] = _int(e_deg[:, 0], 100, -32767, 32767)
        xkf1["Pitch"] = _int(e_deg[:, 1], 100, -32767, 32767)
        xkf1["Yaw"] = _int(np.mod(e_deg[:, 2], 360.0), 100, 0, 36000) % 36000
        parts.append(_part(XKQ_DEF, t_us, {"C": 0, **{f"Q{i + 1}": q[:, i] for i in range(4)}}, 4))
    parts.insert(0, _part(XKF1_DEF, t_us, xkf1, 3))
    alt = _col(s, "alt_m")
    pos = {
        "Lat": _int(_col(s, "lat_deg"), 1e7, -(2**31), 2**31 - 1),
        "Lng": _int(_col(s, "lon_deg"), 1e7, -(2**31), 2**31 - 1),
        "Alt": alt,
        "RelHomeAlt": alt - (alt[0] if len(alt) else 0.0),
        "RelOriginAlt": alt - (alt[0] if len(alt) else 0.0),
    }
    parts.append(_part(POS_DEF, t_us, pos, 5))
    if s.has(*FSP_COLS) or s.has(*RATE_COLS):
        v: dict[str, object] = {"C": 0}
        for i, a in enumerate("XYZ"):
            v[f"F{a}"] = _col(s, FSP_COLS[i])
            v[f"R{a}"] = _col(s, RATE_COLS[i])
        parts.append(_part(NCF1_DEF, t_us, v, 6))
    return parts


def _imu_parts(s: Stream, t0_ns: int, path: Path) -> list[_Part]:
    t_us = _time_us(s, t0_ns, path)
    rate = round(s.rate_hz) if len(s) > 1 else 0
    v: dict[str, object] = {"I": 0, "GH": 1, "AH": 1, "GHz": rate, "AHz": rate}
    for axis in "xyz":
        v[f"Gyr{axis.upper()}"] = _col(s, f"gyro_b_{axis}_radps")
        v[f"Acc{axis.upper()}"] = _col(s, f"accel_b_{axis}_mps2")
    return [_part(IMU_DEF, t_us, v, 0)]


def _texts(d: MessageDef, field: str, texts: Sequence[str], extra: dict[str, object]) -> _Part:
    raw = [t.encode("utf-8")[:MSG_TEXT_BYTES] for t in texts]
    return _part(d, np.full(len(raw), -1, np.int64), {field: raw, **extra}, -1)


def _metadata(markers: list[str]) -> list[_Part]:
    defs = ALL_DEFS
    fmt = np.frombuffer(encode_fmt(defs), np.uint8).reshape(len(defs), -1)
    minus = np.full(len(defs), -1, np.int64)
    parts = [_Part(minus - 3, fmt, -1)]
    fmtu = {
        "FmtType": [d.type_id for d in defs],
        "UnitIds": [d.units.encode() for d in defs],
        "MultIds": [d.mults.encode() for d in defs],
    }
    parts.append(_part(FMTU_DEF, minus - 2, fmtu, -1))
    u_ids = [ord(u) for u, _ in UNITS]
    parts.append(
        _part(
            UNIT_DEF,
            np.full(len(UNITS), -2),
            {"Id": u_ids, "Label": [lbl.encode() for _, lbl in UNITS]},
            -1,
        )
    )
    m_ids = [ord(m) for m, _ in MULTS]
    parts.append(
        _part(MULT_DEF, np.full(len(MULTS), -2), {"Id": m_ids, "Mult": [v for _, v in MULTS]}, -1)
    )
    parts.append(_texts(MSG_DEF, "Message", [FIRMWARE_LINE, *markers], {}))
    return parts


def _markers(streams: list[Stream], clock: ClockKind, t0_ns: int) -> list[str]:
    out = [f"{MARKER_PREFIX}clock={clock.value}", f"{MARKER_PREFIX}t0_ns={t0_ns}"]
    cid = streams[0].clock_id
    if clock != ClockKind.BOOT and cid and " " not in cid and len(cid) <= 48:
        out.append(f"{MARKER_PREFIX}clock_id={cid}")
    for s in streams:
        out.append(f"{MARKER_PREFIX}alt_{s.role.value}={s.alt_datum.value}")
        have = {c for c in CARRIED[s.role] if s.has(c)}
        if s.role == Role.INS and (s.has(*EULER_COLS) or s.has(*QUAT_COLS)):
            have |= {*EULER_COLS, *QUAT_COLS}
        absent = [c for c in CARRIED[s.role] if c not in have]
        line = ""
        for c in absent:  # split into MSG records of at most 64 bytes
            key = f"{MARKER_PREFIX}absent_{s.role.value}="
            if len(key) + len(line) + len(c) + 1 > MSG_TEXT_BYTES and line:
                out.append(key + line)
                line = ""
            line = f"{line},{c}" if line else c
        if line:
            out.append(f"{MARKER_PREFIX}absent_{s.role.value}={line}")
    return out


def write(log: FlightLog, path: Path) -> None:
    """Write ``log``'s streams to ``path`` as a DataFlash log (see the module docstring)."""
    path = Path(path)
    streams = [s for s in (log.ins, log.gnss, log.imu) if s is not None and len(s)]
    if not streams:
        raise IngestError(path, "the FlightLog has no non-empty stream to write")
    clocks = {s.clock for s in streams}
    if len(clocks) > 1:
        kinds = ", ".join(f"{s.role}: {s.clock}" for s in streams)
        raise IngestError(
            path,
            f"streams are on different clocks ({kinds}); a DataFlash log has one TimeUS "
            f"clock: put them on one clock before writing",
        )
    clock = clocks.pop()
    t0_ns = 0
    if clock != ClockKind.BOOT:
        t0_ns = min(int(s.data[T_NS].min()) for s in streams) // NS_PER_S * NS_PER_S
    markers = _markers(streams, clock, t0_ns)
    kind = provenance.stated_kind(log)  # the INS solution kind, as the log's source states it
    if kind is not None:
        markers.append(provenance.marker_text(kind))
    parts = _metadata(markers)
    for s in streams:
        build = {Role.INS: _ins_parts, Role.GNSS: _gnss_parts, Role.IMU: _imu_parts}[s.role]
        parts.extend(build(s, t0_ns, path))
    data = _assemble(parts)
    part = path.with_name(path.name + ".part")  # complete file or none: write, then rename
    try:
        data.tofile(part)
        part.replace(path)
    except OSError as err:
        part.unlink(missing_ok=True)
        raise IngestError(path, f"cannot write: {err.strerror or err}") from err


def _assemble(parts: list[_Part]) -> np.ndarray:
    """One byte array with the records interleaved in (TimeUS, priority) order."""
    # each stream keeps its own record order (a backwards step stays where it is): sort on
    # the running maximum of its times
    t = np.concatenate([np.maximum.accumulate(p.time_us) for p in parts])
    prio = np.concatenate([np.full(len(p.time_us), p.priority) for p in parts])
    length = np.concatenate([np.full(len(p.time_us), p.rows.shape[1]) for p in parts])
    order = np.lexsort((prio, t))
    starts_sorted = np.concatenate(([0], np.cumsum(length[order])[:-1]))
    start = np.empty_like(starts_sorted)
    start[order] = starts_sorted
    out = np.empty(int(length.sum()), np.uint8)
    i = 0
    for p in parts:
        n, width = p.rows.shape
        out[start[i : i + n, None] + np.arange(width)] = p.rows
        i += n
    return out
