"""MAVLink telemetry logs (``.tlog``, as written by Mission Planner, QGroundControl, MAVProxy).

Format: records of ``[8-byte big-endian UNIX µs recorder time][MAVLink 1 or 2 frame]``.
Recognised by content (:func:`sniff`), so a tlog named ``.log`` is read too.

Reading (:func:`read`)
    One pass over the frame headers counts every message type; only the messages needed are
    decoded, in bulk with numpy (:mod:`ingest.mavlink.frames`), and their CRCs checked. Bad
    CRC → record skipped, one ``CRC`` warning (count, first offset). Garbage between records
    → resynchronised, one ``GARBAGE`` warning. A cut-off last record → ``TRUNCATED``.
    Recorder timestamps that step back → ``NON_MONOTONIC`` (data times are not affected).
    Only messages from the vehicle (the system ID sending most navigation messages) are used.

Roles (defaults; ``RoleOverrides`` names message types)
    INS  = GLOBAL_POSITION_INT (lat/lon/alt MSL; ``relative_alt`` ignored) + ATTITUDE (Euler
           angles → also ``q_nb``; body rates) + LOCAL_POSITION_NED (float velocity, used
           where its ``time_boot_ms`` equals GLOBAL_POSITION_INT's). Rows are at the
           GLOBAL_POSITION_INT times; see :func:`ingest.mavlink.streams.ins_columns`.
    GNSS = GPS_RAW_INT (or GPS2_RAW): fix_type, lat/lon/alt (MSL), vel/cog → vel_n/vel_e
           (no vertical velocity in the message), eph/100 → ``hdop``, MAVLink 2 extensions
           h_acc/v_acc/vel_acc (mm, mm, mm/s) → ``sigma_h_m``/``sigma_v_m``/``sigma_vel_mps``,
           satellites_visible → ``num_sats``. No fix ever → ``NO_FIX`` warning.
    IMU  = HIGHRES_IMU (SI), else SCALED_IMU, SCALED_IMU2, SCALED_IMU3 (mG, mrad/s).
           RAW_IMU is never used: it carries raw sensor counts whose scale the log does not
           give. AHRS2/AHRS3 carry no timestamp and are not used.

Clocks
    INS and IMU ``t_ns`` are on the vehicle boot clock (``time_boot_ms``; ClockKind.BOOT,
    clock_id ``"<path>:boot"``). GPS_RAW_INT ``time_usec`` is UNIX µs when ≥ 2001-09-09 in µs,
    else boot µs (ArduPilot sends the boot time of the fix); which one is said in
    ``SourceInfo.details["gnss_time"]``. UNIX time is ClockKind.UTC: the receiver's is clock_id
    ``"<path>:gnss_utc"`` (HIGHRES_IMU likewise ``"<path>:imu_utc"``), the autopilot's
    SYSTEM_TIME ``"<path>:utc"``; they are named apart because nothing in the log says that
    they agree.
    The 8-byte record timestamps are ClockKind.RECORDER, clock_id ``"<path>:recorder"``.
    ClockLinks: boot → recorder from every decoded record that carries ``time_boot_ms``
    (resolution 1 ms plus the unknown link latency), boot → UTC from SYSTEM_TIME records
    with a non-zero ``time_unix_usec``, and, when the GNSS is on the receiver's UNIX clock,
    receiver UTC → recorder from the GNSS records' own ``time_usec`` and record timestamps
    (the fix's arrival at the recorder: latency included).

The writer (:mod:`ingest.mavlink.write.tlog`) produces MAVLink 2 frames that this reader and
pymavlink read back.
"""

from __future__ import annotations

import hashlib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from ingest import provenance
from ingest.cleanup import finalize_stream
from ingest.errors import (
    EmptyLogError,
    IngestWarning,
    RoleSelectionError,
)
from ingest.flightlog import (
    AltitudeDatum,
    ClockKind,
    ClockLink,
    FlightLog,
    Role,
    SourceInfo,
    Stream,
)
from ingest.mavlink.frames import (
    RECORD_START,
    Decoded,
    Scan,
    decode,
    message_id,
    scan,
    valid_start,
)
from ingest.mavlink.inventory import (
    NOT_USED,
    counts_by_type,
    crc_warning,
    details,
    other_systems_warning,
    scan_warnings,
)
from ingest.roles import RoleOverrides
from navbase.units import NS_PER_MS, NS_PER_US

FORMAT = "tlog"

INS_MESSAGES = ("GLOBAL_POSITION_INT", "ATTITUDE", "LOCAL_POSITION_NED")
#: IMU messages usable for the IMU role, in order of preference (see ingest.mavlink.streams)
IMU_MESSAGES = ("HIGHRES_IMU", "SCALED_IMU", "SCALED_IMU2", "SCALED_IMU3")
GNSS_MESSAGES = ("GPS_RAW_INT", "GPS2_RAW")
NAV_MESSAGES = (*INS_MESSAGES, *GNSS_MESSAGES, *IMU_MESSAGES)
#: messages used for clock links rather than a role (not listed as ignored)
CLOCK_MESSAGES = {"SYSTEM_TIME"}
SNIFF_BYTES = 4096


def sniff(path: Path, head: bytes) -> bool:
    """True when ``path`` starts (within its first 4 KiB) with two consecutive tlog records
    that check out: plausible UNIX-µs timestamps, frame magic, and valid CRCs where the
    message ID is known."""
    if path.is_dir():
        return False
    with path.open("rb") as fh:
        buf = fh.read(SNIFF_BYTES)
    n = len(buf)
    for m in RECORD_START.finditer(buf):
        p = m.start()
        size = valid_start(buf, p, n)
        if size > 0 and (p + size >= n or valid_start(buf, p + size, n) > 0):
            return True
        if p > SNIFF_BYTES // 2:
            break
    return False


def read(path: Path, roles: RoleOverrides) -> FlightLog:
    """Read a tlog into a :class:`FlightLog` (see the module docstring for every choice)."""
    from ingest.mavlink.streams import (  # scipy: lazily
        GPS_RAW_INT_RESOLUTION,
        gnss_columns,
        imu_columns,
        ins_columns,
        ins_resolution,
    )

    spath = str(path)
    buf = path.read_bytes()
    if not buf:
        raise EmptyLogError(path, "file is empty (0 bytes)")
    sc = scan(buf)
    if len(sc) == 0:
        raise EmptyLogError(
            path,
            f"no complete MAVLink record found in {len(buf)} bytes",
        )
    warnings = scan_warnings(sc, spath)
    counts = counts_by_type(sc)
    sysid = _vehicle_sysid(sc)
    choice = _choose_roles(roles, counts, path)
    needed = {n for names in choice.values() for n in names} | {"SYSTEM_TIME", "HEARTBEAT"}
    dec: dict[str, Decoded] = {}
    for name in sorted(needed | {"AUTOPILOT_VERSION", "STATUSTEXT"}):
        mid = message_id(name)
        if name in counts and mid is not None:
            dec[name] = decode(buf, sc, mid, sysid if name in NAV_MESSAGES else None)
    warnings += crc_warning(dec, sc, spath)
    warnings += other_systems_warning(sc, sysid, _nav_ids(), spath)
    boot_id, rec_id = f"{spath}:boot", f"{spath}:recorder"

    ins = gnss = imu = None
    if choice[Role.INS] and len(dec["GLOBAL_POSITION_INT"].values):
        names = choice[Role.INS]
        df, w = ins_columns(
            dec["GLOBAL_POSITION_INT"].values,
            dec["ATTITUDE"].values if "ATTITUDE" in names else None,
            dec["LOCAL_POSITION_NED"].values if "LOCAL_POSITION_NED" in names else None,
            spath,
        )
        ins = _stream(Role.INS, df, ClockKind.BOOT, boot_id, "+".join(names), path, w)
        lpn = dec["LOCAL_POSITION_NED"].values if "LOCAL_POSITION_NED" in names else None
        ins = replace(ins, resolution=ins_resolution(dec["GLOBAL_POSITION_INT"].values, lpn))
        warnings += w
    gnss_clock = ""
    if choice[Role.GNSS]:
        (name,) = choice[Role.GNSS]
        df, on_unix, w = gnss_columns(dec[name].values, name, spath)
        warnings += w
        gnss_clock = (
            ("on the UNIX clock" if on_unix else "on the boot clock")
            if len(df)
            else ("absent (time_usec = 0 in every record)")
        )
        if len(df):
            clock, cid = (
                (ClockKind.UTC, f"{spath}:gnss_utc") if on_unix else (ClockKind.BOOT, boot_id)
            )
            gnss = _stream(Role.GNSS, df, clock, cid, name, path, warnings)
            gnss = replace(gnss, resolution=GPS_RAW_INT_RESOLUTION)
    if choice[Role.IMU] and len(dec[choice[Role.IMU][0]].values):
        (name,) = choice[Role.IMU]
        df, on_unix = imu_columns(dec[name].values, name)
        clock, cid = (ClockKind.UTC, f"{spath}:imu_utc") if on_unix else (ClockKind.BOOT, boot_id)
        imu = _stream(Role.IMU, df, clock, cid, name, path, warnings)

    links = _clock_links(dec, sc, boot_id, rec_id, f"{spath}:utc")
    if gnss is not None and gnss.clock is ClockKind.UTC:
        links += _gnss_recorder_link(dec[choice[Role.GNSS][0]], sc, gnss.clock_id, rec_id)
    ts = sc.ts_us
    info = SourceInfo(
        path=spath,
        format=FORMAT,
        size_bytes=len(buf),
        duration_s=float(ts.max() - ts.min()) / 1e6,
        messages=counts,
        roles={str(r): "+".join(v) for r, v in choice.items() if v},
        ignored=tuple(
            sorted(set(counts) - {n for v in choice.values() for n in v} - CLOCK_MESSAGES)
        ),
        sha256=hashlib.sha256(buf).hexdigest(),
        details=_with_provenance(details(dec, sc, sysid, gnss_clock), ins, dec),
    )
    return FlightLog(
        ins=ins,
        gnss=gnss,
        imu=imu,
        sources=(info,),
        clock_links=links,
        warnings=tuple(warnings),
    )


def _stream(
    role: Role,
    df: pd.DataFrame,
    clock: ClockKind,
    clock_id: str,
    source: str,
    path: Path,
    warnings: list[IngestWarning],
) -> Stream:
    out, w = finalize_stream(df, role, path, source)
    warnings += w
    return Stream(role, out, clock, clock_id, source, AltitudeDatum.MSL)


def _nav_ids() -> list[int]:
    return [i for i in (message_id(n) for n in NAV_MESSAGES) if i is not None]


def _vehicle_sysid(sc: Scan) -> int | None:
    nav = np.isin(sc.msgid, _nav_ids())
    if not nav.any():
        return None
    sys_ids, n = np.unique(sc.sysid[nav], return_counts=True)
    return int(sys_ids[np.argmax(n)])


def _choose_roles(
    roles: RoleOverrides, counts: dict[str, int], path: Path
) -> dict[Role, tuple[str, ...]]:
    """Message types for each role: the user's choice (checked) or the defaults present."""
    allowed = {Role.INS: INS_MESSAGES, Role.GNSS: GNSS_MESSAGES, Role.IMU: IMU_MESSAGES}
    out: dict[Role, tuple[str, ...]] = {}
    for role, options in allowed.items():
        asked = roles.for_role(role)
        if roles.unread(role):
            out[role] = ()
            continue
        if asked is None:
            present = [m for m in options if m in counts]
            if role is Role.INS:
                # GLOBAL_POSITION_INT is the only timed position: without it there is no INS
                out[role] = tuple(present) if "GLOBAL_POSITION_INT" in present else ()
            else:
                out[role] = tuple(present[:1])
            continue
        names = tuple(dict.fromkeys(a.upper() for a in asked))
        for name in names:
            if name not in options:
                why = f" ({NOT_USED[name]})" if name in NOT_USED else ""
                raise RoleSelectionError(
                    path,
                    f"{name} cannot be the {role} source{why}; choose from {', '.join(options)}",
                )
            if name not in counts:
                have = ", ".join(m for m in options if m in counts) or "none"
                raise RoleSelectionError(
                    path, f"{name} asked for the {role} role is not in the file (present: {have})"
                )
        if role is Role.INS and "GLOBAL_POSITION_INT" not in names:
            raise RoleSelectionError(
                path, "the INS role needs GLOBAL_POSITION_INT (the only timed position message)"
            )
        if role is not Role.INS and len(names) != 1:
            raise RoleSelectionError(path, f"the {role} role takes one message type, got {names}")
        out[role] = names
    return out


def _clock_links(
    dec: dict[str, Decoded], sc: Scan, boot_id: str, rec_id: str, utc_id: str
) -> tuple[ClockLink, ...]:
    links: list[ClockLink] = []
    t_boot: list[np.ndarray] = []
    t_rec: list[np.ndarray] = []
    for d in dec.values():
        if d.values.dtype.names and "time_boot_ms" in d.values.dtype.names:
            t_boot.append(d.values["time_boot_ms"].astype(np.int64) * NS_PER_MS)
            t_rec.append(sc.ts_us[d.index] * NS_PER_US)
    if t_boot:
        tb, tr = np.concatenate(t_boot), np.concatenate(t_rec)
        order = np.argsort(tb, kind="stable")
        links.append(
            ClockLink(
                boot_id,
                ClockKind.BOOT,
                rec_id,
                ClockKind.RECORDER,
                tb[order],
                tr[order],
                "time_boot_ms vs record timestamp",
            )
        )
    st = dec.get("SYSTEM_TIME")
    if st is not None and len(st.values):
        ok = st.values["time_unix_usec"] > 0
        if ok.any():
            links.append(
                ClockLink(
                    boot_id,
                    ClockKind.BOOT,
                    utc_id,
                    ClockKind.UTC,
                    st.values["time_boot_ms"][ok].astype(np.int64) * NS_PER_MS,
                    st.values["time_unix_usec"][ok].astype(np.int64) * NS_PER_US,
                    "SYSTEM_TIME",
                )
            )
    return tuple(links)


def _gnss_recorder_link(gps: Decoded, sc: Scan, gnss_id: str, rec_id: str) -> tuple[ClockLink, ...]:
    """Receiver UTC → recorder: each GNSS record's UNIX ``time_usec`` and its record stamp."""
    from ingest.mavlink.streams import UNIX_US_MIN

    tu = gps.values["time_usec"].astype(np.int64)
    ok = tu >= UNIX_US_MIN
    if ok.sum() < 2:
        return ()
    return (
        ClockLink(
            gnss_id,
            ClockKind.UTC,
            rec_id,
            ClockKind.RECORDER,
            tu[ok] * NS_PER_US,
            sc.ts_us[gps.index[ok]] * NS_PER_US,
            "GNSS time_usec vs record timestamp",
        ),
    )


def _with_provenance(
    details: dict[str, str], ins: Stream | None, dec: dict[str, Decoded]
) -> dict[str, str]:
    """``details`` plus what the recording says about the INS solution (ingest.provenance)."""
    tx = dec.get("STATUSTEXT")
    raw = tx.values["text"] if tx is not None else np.zeros(0, "S50")
    texts = [bytes(r).split(b"\0", 1)[0].decode("ascii", "replace").strip() for r in raw]
    src = ins.source if ins is not None else ""
    return details | provenance.tlog(src, details.get("autopilot", ""), texts)
