"""Write a :class:`FlightLog` as a MAVLink 2 telemetry log (.tlog), vectorised.

What is written (system 1, component 1, sequence numbers in file order, valid CRCs,
trailing zero payload bytes truncated as MAVLink 2 does):

=====================  =====================================================================
HEARTBEAT              1 Hz over the boot-clock span (generic vehicle, MAV_STATE_ACTIVE)
SYSTEM_TIME            one per point of the log's boot → UTC ClockLink (if any)
GLOBAL_POSITION_INT    one per INS row: lat/lon degE7, alt mm, velocity cm/s, hdg cdeg
ATTITUDE               one per INS row with attitude (Euler from ``roll/pitch/yaw_rad``, or from
                       ``q_nb`` when only the quaternion is present; rates if present)
LOCAL_POSITION_NED     one per INS row with velocity: float32 m/s velocity (NaN kept), and
                       the NED position from the first INS fix (pymap3d)
HIGHRES_IMU            one per IMU row: SI float32, ``time_usec`` boot µs, ``fields_updated``
                       bits cleared for NaN axes
GPS_RAW_INT            one per GNSS row, with the MAVLink 2 extension h_acc/v_acc/vel_acc
STATUSTEXT             ``navcert: ins_solution=<kind>`` once, when the log's INS source states
                       its kind (:mod:`ingest.provenance`)
=====================  =====================================================================

Clocks: INS and IMU must be on one boot clock (ClockKind.BOOT): ``time_boot_ms`` =
round(t_ns / 1 ms), HIGHRES_IMU ``time_usec`` = round(t_ns / 1 µs). GNSS on that boot clock
or on UTC goes to ``time_usec`` (boot µs, or UNIX µs, which the reader tells apart by size).
Recorder timestamps: the log's boot → recorder ClockLink (interpolated, slope 1 outside,
made monotone), else its boot → UTC link, else the first boot sample at 2020-01-01T00:00Z
(deliberately not at the GNSS UTC time: that would invent a boot ↔ UTC relation). The
boot → UTC link comes back exactly (SYSTEM_TIME at its points); the boot → recorder link is
re-derived by the reader. GNSS records on UTC are stamped when they reached the recorder: through
a link between the GNSS clock and the boot clock (the boot time each fix arrived), else one to
a recorder clock, else at their own UTC time (SYSTEM_TIME is written from a boot → UTC link of
another UTC clock than the GNSS's when there is one).

Quantisation on the way back (read(write(x))): time 1 ms (INS), 1 µs (IMU, GNSS); lat/lon
1e-7°; alt 1 mm; INS velocity float32 (LOCAL_POSITION_NED); Euler angles and rates float32;
GNSS speed 1 cm/s and course 0.01° (so vel_n/vel_e to ~1 cm/s + speed × 8.7e-5); hdop 0.01;
σ 1 mm (mm/s). Not representable, so not written: GNSS ``vel_d_mps`` and ``t_gps_ns``, INS
``t_gps_ns`` and specific force. A NaN in an integer field is written as the field's
"unknown" value (65535, 255, or 0 for lat/lon/σ) which the reader maps back to NaN.
"""

from __future__ import annotations

import contextlib
import os
import uuid
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pymap3d
from scipy.spatial.transform import Rotation

from ingest import provenance
from ingest.errors import IngestError
from ingest.flightlog import AltitudeDatum, ClockKind, FlightLog, Stream
from ingest.mavlink.frames import (
    HDR_V2,
    MAGIC_V2,
    TS_BYTES,
    TS_MAX_US,
    TS_MIN_US,
    message_class,
    message_id,
    wire_dtype,
    x25_crc,
)
from ingest.mavlink.write.clocks import RecorderMap, gnss_arrival_us, link_points, recorder_map
from navbase.units import NS_PER_MS, NS_PER_S, NS_PER_US, RAD_TO_DEG

SYSID = 1
COMPID = 1
MAV_STATE_ACTIVE = 4
MAV_SEVERITY_INFO = 6
WRITE_CHUNK = 65_536  # messages framed at once (bounds the temporary arrays)


@dataclass
class _Batch:
    """Messages of one type: wire-layout values and their recorder µs, shape (n,)."""

    name: str
    values: np.ndarray
    rec_us: np.ndarray


def write(log: FlightLog, path: Path) -> None:
    """Write ``log`` to ``path`` as a tlog (atomically: temp file, then rename)."""
    path = Path(path)
    boot = [s for s in (log.ins, log.imu) if s is not None]
    gnss = log.gnss
    if not boot and gnss is None:
        raise IngestError(path, "nothing to write: the log has no INS, GNSS or IMU stream")
    for s in boot:
        if s.clock is not ClockKind.BOOT:
            raise IngestError(
                path, f"tlog stores {s.role} time as vehicle boot time; stream is on {s.clock}"
            )
    if len({s.clock_id for s in boot}) > 1:
        raise IngestError(path, "INS and IMU are on different boot clocks; a tlog has one")
    boot_id = boot[0].clock_id if boot else (gnss.clock_id if gnss is not None else "")
    if gnss is not None and not (
        gnss.clock is ClockKind.UTC or (gnss.clock is ClockKind.BOOT and gnss.clock_id == boot_id)
    ):
        raise IngestError(
            path,
            f"tlog GPS_RAW_INT time is UNIX or vehicle boot time; GNSS is on {gnss.clock} "
            f"({gnss.clock_id}); convert it first",
        )
    avoid = gnss.clock_id if gnss is not None and gnss.clock is ClockKind.UTC else None
    to_rec = recorder_map(log, boot_id, avoid)
    batches: list[_Batch] = []
    boot_times = [s.t_ns for s in boot]
    if gnss is not None and gnss.clock is ClockKind.BOOT:
        boot_times.append(gnss.t_ns)
    if boot_times:
        t_all = np.concatenate(boot_times)
        t0, t1 = int(t_all.min()), int(t_all.max())
        hb_t = np.arange(t0, t1 + 1, NS_PER_S, dtype=np.int64)
        batches.append(_heartbeat(hb_t, to_rec(hb_t)))
        batches += _system_time(log, boot_id, to_rec, avoid)
    elif gnss is not None:
        hb_t = np.arange(int(gnss.t_ns[0]), int(gnss.t_ns[-1]) + 1, NS_PER_S, dtype=np.int64)
        batches.append(_heartbeat(hb_t, hb_t // NS_PER_US))
    batches += _solution_marker(log, batches[0].rec_us[:1])  # with the first HEARTBEAT
    if log.ins is not None:
        batches += _ins(log.ins, to_rec(log.ins.t_ns))
    if log.imu is not None:
        batches.append(_highres_imu(log.imu, to_rec(log.imu.t_ns)))
    if gnss is not None:
        rec = (
            to_rec(gnss.t_ns)
            if gnss.clock is ClockKind.BOOT
            else gnss_arrival_us(log, gnss, boot_id, to_rec)
        )
        batches.append(_gps_raw_int(gnss, rec))
    data = _serialise(batches, path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tmp.open("wb") as fh:
            data.tofile(fh)
        tmp.replace(path)
    except BaseException as err:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
        if isinstance(err, OSError):
            raise IngestError(path, f"cannot write the tlog: {err}") from err
        raise


def _empty(name: str, n: int) -> np.ndarray:
    mid = message_id(name)
    assert mid is not None
    return np.zeros(n, dtype=wire_dtype(mid))


def _col(s: Stream, name: str) -> np.ndarray:
    if name in s.data.columns:
        return s.data[name].to_numpy(dtype=np.float64)
    return np.full(len(s), np.nan)


def _int(x: np.ndarray, scale: float, unknown: int, lo: int, hi: int) -> np.ndarray:
    """round(x × scale) clipped to [lo, hi], NaN → ``unknown``; int64."""
    v = np.round(np.nan_to_num(x * scale, nan=0.0))
    return np.where(np.isnan(x), unknown, np.clip(v, lo, hi)).astype(np.int64)


def _boot_ms(t_ns: np.ndarray) -> np.ndarray:
    return np.asarray((t_ns + NS_PER_MS // 2) // NS_PER_MS)


def _heartbeat(t_ns: np.ndarray, rec: np.ndarray) -> _Batch:
    v = _empty("HEARTBEAT", len(t_ns))
    v["system_status"] = MAV_STATE_ACTIVE
    v["mavlink_version"] = 3
    return _Batch("HEARTBEAT", v, rec)


def _system_time(
    log: FlightLog, boot_id: str, to_rec: RecorderMap, avoid_id: str | None = None
) -> list[_Batch]:
    tb, tu = link_points(log, boot_id, ClockKind.UTC, avoid_id)
    if not len(tb):
        return []
    v = _empty("SYSTEM_TIME", len(tb))
    v["time_boot_ms"] = _boot_ms(tb)
    v["time_unix_usec"] = (tu + NS_PER_US // 2) // NS_PER_US
    return [_Batch("SYSTEM_TIME", v, to_rec(tb))]


def _ins(s: Stream, rec: np.ndarray) -> list[_Batch]:
    n = len(s)
    ms = _boot_ms(s.t_ns)
    lat, lon, alt = _col(s, "lat_deg"), _col(s, "lon_deg"), _col(s, "alt_m")
    vn, ve, vd = _col(s, "vel_n_mps"), _col(s, "vel_e_mps"), _col(s, "vel_d_mps")
    roll, pitch, yaw = _col(s, "roll_rad"), _col(s, "pitch_rad"), _col(s, "yaw_rad")
    if np.isnan(roll).all() and s.has("q_nb_w", "q_nb_x", "q_nb_y", "q_nb_z"):
        q = np.column_stack([_col(s, c) for c in ("q_nb_x", "q_nb_y", "q_nb_z", "q_nb_w")])
        ok = ~np.isnan(q).any(axis=1)
        e = np.full((n, 3), np.nan)
        e[ok] = Rotation.from_quat(q[ok]).as_euler("ZYX")
        yaw, pitch, roll = e[:, 0], e[:, 1], e[:, 2]
    g = _empty("GLOBAL_POSITION_INT", n)
    g["time_boot_ms"] = ms
    g["lat"] = _int(lat, 1e7, 0, -900_000_000, 900_000_000)
    g["lon"] = _int(lon, 1e7, 0, -1_800_000_000, 1_800_000_000)
    g["alt"] = _int(alt, 1e3, 0, -(2**31), 2**31 - 1)
    first_alt = alt[~np.isnan(alt)][0] if (~np.isnan(alt)).any() else 0.0
    g["relative_alt"] = _int(alt - first_alt, 1e3, 0, -(2**31), 2**31 - 1)
    for f, v in (("vx", vn), ("vy", ve), ("vz", vd)):
        g[f] = _int(v, 100.0, 0, -32767, 32767)
    g["hdg"] = np.where(
        np.isnan(yaw), 65535, _int(np.mod(yaw * RAD_TO_DEG, 360.0), 100.0, 65535, 0, 35999)
    )
    out = [_Batch("GLOBAL_POSITION_INT", g, rec)]
    has_att = ~np.isnan(roll)
    if has_att.any():
        a = _empty("ATTITUDE", int(has_att.sum()))
        a["time_boot_ms"] = ms[has_att]
        for f, v in (("roll", roll), ("pitch", pitch), ("yaw", yaw)):
            a[f] = v[has_att]
        for f, c in (("rollspeed", "x"), ("pitchspeed", "y"), ("yawspeed", "z")):
            a[f] = _col(s, f"rate_b_{c}_radps")[has_att]
        out.append(_Batch("ATTITUDE", a, rec[has_att]))
    has_vel = ~(np.isnan(vn) & np.isnan(ve) & np.isnan(vd))
    if has_vel.any():
        lp = _empty("LOCAL_POSITION_NED", int(has_vel.sum()))
        lp["time_boot_ms"] = ms[has_vel]
        fix = ~(np.isnan(lat) | np.isnan(lon) | np.isnan(alt))
        if fix.any():
            i0 = int(np.flatnonzero(fix)[0])
            x, y, z = pymap3d.geodetic2ned(lat, lon, alt, lat[i0], lon[i0], alt[i0])
        else:
            x = y = z = np.full(n, np.nan)
        for f, v in (("x", x), ("y", y), ("z", z), ("vx", vn), ("vy", ve), ("vz", vd)):
            lp[f] = np.asarray(v)[has_vel]
        out.append(_Batch("LOCAL_POSITION_NED", lp, rec[has_vel]))
    return out


def _highres_imu(s: Stream, rec: np.ndarray) -> _Batch:
    v = _empty("HIGHRES_IMU", len(s))
    v["time_usec"] = (s.t_ns + NS_PER_US // 2) // NS_PER_US
    mask = np.zeros(len(s), np.int64)
    for bit, (dst, src) in enumerate(
        (
            ("xacc", "accel_b_x_mps2"),
            ("yacc", "accel_b_y_mps2"),
            ("zacc", "accel_b_z_mps2"),
            ("xgyro", "gyro_b_x_radps"),
            ("ygyro", "gyro_b_y_radps"),
            ("zgyro", "gyro_b_z_radps"),
        )
    ):
        x = _col(s, src)
        v[dst] = x
        mask |= np.where(np.isnan(x), 0, 1 << bit)
    v["fields_updated"] = mask
    return _Batch("HIGHRES_IMU", v, rec)


def _gps_raw_int(s: Stream, rec: np.ndarray) -> _Batch:
    v = _empty("GPS_RAW_INT", len(s))
    v["time_usec"] = (s.t_ns + NS_PER_US // 2) // NS_PER_US
    v["fix_type"] = s.data["fix_type"].to_numpy(dtype=np.int64)
    lat, lon, alt = _col(s, "lat_deg"), _col(s, "lon_deg"), _col(s, "alt_m")
    v["lat"] = _int(lat, 1e7, 0, -900_000_000, 900_000_000)
    v["lon"] = _int(lon, 1e7, 0, -1_800_000_000, 1_800_000_000)
    v["alt"] = _int(alt, 1e3, 0, -(2**31), 2**31 - 1)
    if s.alt_datum is AltitudeDatum.ELLIPSOID:
        v["alt_ellipsoid"] = v["alt"]
    v["eph"] = _int(_col(s, "hdop"), 100.0, 65535, 0, 65534)
    v["epv"] = 65535
    vn, ve = _col(s, "vel_n_mps"), _col(s, "vel_e_mps")
    speed = np.hypot(vn, ve)
    v["vel"] = _int(speed, 100.0, 65535, 0, 65534)
    cog_deg = np.mod(np.arctan2(ve, vn) * RAD_TO_DEG, 360.0)
    # round, then wrap (359.996° is 0.00°, not 359.99°: clipping first biased northbound courses)
    v["cog"] = np.where(np.isnan(speed), 65535, _int(cog_deg, 100.0, 65535, 0, 36000) % 36000)
    v["satellites_visible"] = _int(_col(s, "num_sats"), 1.0, 255, 0, 254)
    v["h_acc"] = _int(_col(s, "sigma_h_m"), 1e3, 0, 1, 2**32 - 1)
    v["v_acc"] = _int(_col(s, "sigma_v_m"), 1e3, 0, 1, 2**32 - 1)
    v["vel_acc"] = _int(_col(s, "sigma_vel_mps"), 1e3, 0, 1, 2**32 - 1)
    v["epv"] = 65535
    return _Batch("GPS_RAW_INT", v, rec)


def _serialise(batches: list[_Batch], path: Path) -> np.ndarray:
    """Order every message by recorder time; the file's bytes (MAVLink 2 frames), uint8."""
    batches = [b for b in batches if len(b.values)]
    rec = np.concatenate([b.rec_us for b in batches])
    if len(rec) and (rec.min() < TS_MIN_US or rec.max() > TS_MAX_US):
        raise IngestError(
            path, "recorder timestamps would fall outside 2000-2100; the UTC times are implausible"
        )
    kind = np.concatenate([np.full(len(b.values), k) for k, b in enumerate(batches)])
    order = np.lexsort((kind, rec))
    pos = np.empty(len(order), np.int64)
    pos[order] = np.arange(len(order))
    seq = pos % 256
    # pass 1: every record's length (payloads are zero-truncated) and its place in the file
    reclen = np.empty(len(order), np.int64)
    start = 0
    for b in batches:
        n = len(b.values)
        reclen[pos[start : start + n]] = TS_BYTES + HDR_V2 + _payload_len(b.values) + 2
        start += n
    at = np.zeros(len(order), np.int64)
    np.cumsum(reclen[:-1], out=at[1:])
    out = np.empty(int(reclen.sum()), np.uint8)
    # pass 2: build the records chunk by chunk and scatter them into place
    start = 0
    for b in batches:
        n = len(b.values)
        for lo in range(0, n, WRITE_CHUNK):
            hi = min(lo + WRITE_CHUNK, n)
            sub = _Batch(b.name, b.values[lo:hi], b.rec_us[lo:hi])
            recs, lens = _frames(sub, seq[start + lo : start + hi])
            cols = np.arange(recs.shape[1])
            mask = cols[None, :] < lens[:, None]
            out[(at[pos[start + lo : start + hi]][:, None] + cols[None, :])[mask]] = recs[mask]
        start += n
    return out


def _payload_len(values: np.ndarray) -> np.ndarray:
    """Payload length of each message after MAVLink 2 zero truncation (at least 1 byte)."""
    size = values.dtype.itemsize
    out = np.empty(len(values), np.int64)
    for lo in range(0, len(values), WRITE_CHUNK):
        part = np.ascontiguousarray(values[lo : lo + WRITE_CHUNK])
        nz = part.view(np.uint8).reshape(len(part), size) != 0
        out[lo : lo + len(part)] = np.where(
            nz.any(axis=1), size - np.argmax(nz[:, ::-1], axis=1), 1
        )
    return out


def _frames(b: _Batch, seq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Records (n, w) uint8 and their lengths for one batch (payloads zero-truncated)."""
    mid = message_id(b.name)
    cls = message_class(mid) if mid is not None else None
    assert mid is not None and cls is not None
    n, size = len(b.values), b.values.dtype.itemsize
    payload = np.ascontiguousarray(b.values).view(np.uint8).reshape(n, size)
    plen = _payload_len(b.values)
    w = TS_BYTES + HDR_V2 + size + 2
    rec = np.zeros((n, w), np.uint8)
    rec[:, :TS_BYTES] = b.rec_us.astype(">u8").view(np.uint8).reshape(n, TS_BYTES)
    rec[:, 8] = MAGIC_V2
    rec[:, 9] = plen
    rec[:, 12] = seq
    rec[:, 13] = SYSID
    rec[:, 14] = COMPID
    rec[:, 15] = mid & 0xFF
    rec[:, 16] = (mid >> 8) & 0xFF
    rec[:, 17] = (mid >> 16) & 0xFF
    rec[:, TS_BYTES + HDR_V2 :] = 0
    rec[:, TS_BYTES + HDR_V2 : TS_BYTES + HDR_V2 + size] = np.where(
        np.arange(size)[None, :] < plen[:, None], payload, 0
    )
    crc = x25_crc(rec[:, 9 : TS_BYTES + HDR_V2 + size], HDR_V2 - 1 + plen, int(cls.crc_extra))
    rows = np.arange(n)
    at = TS_BYTES + HDR_V2 + plen
    rec[rows, at] = crc & 0xFF
    rec[rows, at + 1] = crc >> 8
    return rec, at + 2


def _solution_marker(log: FlightLog, rec: np.ndarray) -> list[_Batch]:
    """A STATUSTEXT ``navcert: ins_solution=<kind>`` when the log's INS source states the
    kind of INS solution (:mod:`ingest.provenance`); none otherwise."""
    kind = provenance.stated_kind(log)
    if kind is None or not len(rec):
        return []
    v = _empty("STATUSTEXT", 1)
    v["severity"] = MAV_SEVERITY_INFO
    v["text"] = provenance.marker_text(kind).encode("ascii")
    return [_Batch("STATUSTEXT", v, rec[:1])]
