"""ArduPilot DataFlash (.bin) logs: the reader (format ``"dataflash"``).

Modules: :mod:`~ingest.ardupilot.layout` (FMT table, bulk decoding),
:mod:`~ingest.ardupilot.start` and :mod:`~ingest.ardupilot.scan` (record index, garbage and
truncation), :mod:`~ingest.ardupilot.fields` (declarative vendor → canonical tables),
:mod:`~ingest.ardupilot.streams` and :mod:`~ingest.ardupilot.gnss` (the streams). The
writer is :mod:`ingest.ardupilot.write.dataflash` (its message set:
:mod:`ingest.ardupilot.write.records`).

Reading (:func:`read`)
    * INS: the EKF solution, the first of ``XKF1 > NKF1 > EKF1 > AHR2 > ATT`` with records
      (roll/pitch/yaw, velocity NED), position from ``POS`` (else ``AHR2``) interpolated
      linearly onto the EKF record times (NaN outside ``POS``'s span, across gaps of more
      than 3 median steps, and where Lat = Lng = 0, i.e. not initialised), quaternion
      ``q_nb`` from ``XKQ``/``NKQ1`` (same TimeUS as the EKF record; ``AHR2`` carries its
      own). Where ``XKF1``/``XKQ`` carry a core index ``C``, the primary core is taken, from
      ``XKF4.PI`` at each record's time (core 0 when there is no ``XKF4``); in EKF2 logs,
      where core 1 is ``NKF6``/``NKQ2``, those replace ``NKF1``/``NKQ1`` while ``NKF4.PI``
      is 1 (source then reads ``"NKF1/NKF6+…"``). ``AHR2``
      altitude before home is set (first ``CMD`` with ``CNum`` 0) is home-relative and
      becomes NaN, with a warning. navcert's own ``NCF1`` adds ``fsp_b_*``/``rate_b_*``.
    * GNSS: ``GPS`` (instance 0) with ``GPA`` accuracies at the same TimeUS. Position and
      horizontal velocity are NaN in records without a fix (Status < 2), altitude and
      vertical speed also in 2-D fixes; ``HAcc``/``VAcc``/``SAcc`` of 0 (not reported) and
      HDop 655.35 (unknown) become NaN. No GPS, or no record with a fix: a NO_FIX warning.
    * IMU: ``IMU`` (instance 0).
    * Role overrides name messages: the first INS name is the primary, the others add
      position (Lat/Lng/Alt) and quaternion (Q1..Q4); the first GNSS name is the receiver,
      a second its accuracies. Unknown names: :class:`RoleSelectionError` listing the
      messages available.

    Time: ``t_ns = TimeUS·1000`` (or old ``TimeMS·10⁶``) on the boot clock
    (``ClockKind.BOOT``, clock id ``"<path>:boot"``). GPS records with week and ms of week
    give ``t_gps_ns = week·604800 s + ms`` (pure GPS time, no leap seconds) and a
    :class:`ClockLink` boot → GPS (TimeUS is the record's write time: the link holds the
    logging lag, which ``align`` estimates). Old (3.3-era) GPS records have GPS
    ``TimeMS``/``Week`` and no ``TimeUS``; their boot time comes from their ``T`` field
    (boot ms). A GPS layout with neither puts the GNSS stream on ``ClockKind.GPS``
    (``t_ns = t_gps_ns``, clock id ``"gps"``), dropping (with a warning) records that have
    no GPS time. ``t_gps_ns`` is int64 when every record has GPS time, else the pandas
    nullable ``Int64`` with ``<NA>`` where the week is 0. Files written by navcert carry
    ``navcert:`` MSG markers that restore the original clock kind, clock id, time origin,
    altitude datum and absent columns (:mod:`ingest.ardupilot.write.dataflash`).

    Inventory: message counts of every type on the record chain; ``duration_s`` is the span
    of the leading time field of the messages used for the streams (boot-time PARM/FMT and
    one-off EV/ORGN records do not count); details from VER/MSG (firmware, vehicle, frame).

Writing (:mod:`ingest.ardupilot.write.dataflash`)
    A modern-layout log (FMT, FMTU/UNIT/MULT, MSG, GPS+GPA, XKF1+XKQ+POS(+NCF1), IMU). See
    that module for the clock mapping and the quantisation of each field.
"""

from __future__ import annotations

import contextlib
import hashlib
import re
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any, TypeVar

from ingest import provenance
from ingest.ardupilot.fields import (
    EKF2_PRIMARY,
    EKF2_SECOND_CORE,
    GNSS_ACCURACY,
    GNSS_DEFAULT,
    IMU_DEFAULT,
    INS_INERTIAL_MSG,
    INS_POSITION,
    INS_PRIMARY,
    INS_QUATERNION,
    METADATA,
    DecodedLog,
    FieldTypeError,
)
from ingest.ardupilot.gnss import gnss_stream
from ingest.ardupilot.layout import FMT_TYPE, HEADER
from ingest.ardupilot.scan import ScanResult, open_buffer, scan
from ingest.ardupilot.streams import imu_stream, ins_stream, resolve_names
from ingest.errors import IngestWarning, WarningKind
from ingest.flightlog import (
    FlightLog,
    Role,
    SourceInfo,
)
from ingest.roles import RoleOverrides
from navbase.cores import allowed

__all__ = ["FORMAT", "read", "sniff"]

FORMAT = "dataflash"
_FIRMWARE_RE = re.compile(r"^((?:Ardu|APM:)\w+)\s+V\S+")


def sniff(path: Path, head: bytes) -> bool:
    """True when the content starts with a DataFlash FMT record (suffix is not trusted)."""
    if len(head) < 9 or head[:2] != HEADER or head[2] != FMT_TYPE:
        return _fmt_after_junk(path)
    name = head[5:9].split(b"\0", 1)[0]
    return head[4] >= 3 and bool(name) and name.isalnum()


def _fmt_after_junk(path: Path) -> bool:
    """A valid FMT record within the first 4 KiB, after bytes that are not records."""
    from ingest.ardupilot.start import START_WINDOW, first_fmt_offset

    if path.is_dir():
        return False
    with path.open("rb") as fh:
        return first_fmt_offset(fh.read(START_WINDOW + 128)) is not None


def _details(log: DecodedLog) -> dict[str, str]:
    """Vehicle, firmware, board and frame from VER and MSG records, where present."""
    d: dict[str, str] = {}
    if log.has("VER") and "FWS" in log.fields("VER"):
        try:
            fws = log.get("VER", ["FWS"])["FWS"]
            if len(fws):
                d["firmware"] = fws[0].decode("utf-8", "replace")
        except FieldTypeError:  # a damaged FMT: no firmware string
            pass
    for text in log.messages:
        fw = _FIRMWARE_RE.match(text)
        if fw and "firmware" not in d:
            d["firmware"] = text
        if text.startswith("Frame:"):
            d["frame"] = text.split(":", 1)[1].strip()
        if text.startswith(provenance.MARKER_PREFIX):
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
    names |= {*GNSS_ACCURACY.values(), "XKF4", "MSG", "VER", "CMD", INS_INERTIAL_MSG}
    names |= {*EKF2_SECOND_CORE.values(), EKF2_PRIMARY[0]}
    if roles.read_imu:
        names |= {*IMU_DEFAULT, *(roles.imu or ())}
    for r in (roles.ins, roles.gnss):
        names |= set(r or ())
    return names


_T = TypeVar("_T")
#: the messages each role may be built from (to name the faulty FMT record)
ROLE_DEFAULTS = {
    Role.INS: (*INS_PRIMARY, *INS_POSITION, *INS_QUATERNION.values(), *EKF2_SECOND_CORE.values()),
    Role.GNSS: (*GNSS_DEFAULT, *GNSS_ACCURACY.values()),
    Role.IMU: IMU_DEFAULT,
}


def _guarded(
    log: DecodedLog,
    role: Role,
    names: Sequence[str] | None,
    warns: list[IngestWarning],
    build: Callable[[], _T],
) -> _T | None:
    """``build()``, or None with a warning when the FMT of a message it uses lacks a field
    that the message type always has (a damaged or foreign FMT record)."""
    try:
        return build()
    except FieldTypeError as err:
        field_name, msg = err.args[0], err.args[1]
        tid = log.result.type_id(msg)
        warns.append(
            IngestWarning(
                WarningKind.UNDECODABLE,
                f"no {role} stream: the FMT record of {msg} gives the field {field_name!r} the "
                "wrong type (text for a number or the reverse: a damaged FMT)",
                str(log.path),
                offset=log.result.formats[tid].offset if tid is not None else None,
            )
        )
        return None
    except KeyError as err:
        what = err.args[0] if err.args else "?"
        wanted = set(names or ROLE_DEFAULTS[role])
        fmts = [
            f for f in log.result.formats.values() if f.name in wanted and what not in f.columns
        ]
        where = ", ".join(f"{f.name} at byte offset {f.offset}" for f in fmts)
        warns.append(
            IngestWarning(
                WarningKind.UNDECODABLE,
                f"no {role} stream: the FMT record of {where or 'its message'} lacks the field "
                f"{what!r} that the message type has",
                str(log.path),
                offset=fmts[0].offset if fmts else None,
            )
        )
        return None


def _sha256(data: Any) -> str:
    return hashlib.sha256(data).hexdigest()


def read(path: Path, roles: RoleOverrides) -> FlightLog:
    """Read a DataFlash log into a :class:`FlightLog` (see the module docstring)."""
    path = Path(path)
    buf, mm = open_buffer(path)
    # the file's sha256 (hashlib releases the GIL) meanwhile, when a second core is allowed
    hasher = ThreadPoolExecutor(max_workers=1, thread_name_prefix="navcert-sha256")
    digest = hasher.submit(_sha256, mm if mm is not None else buf) if allowed() > 1 else None
    try:
        result = scan(path, buf, _wanted(roles))
        log = DecodedLog(path, buf, result)
        ins_names = resolve_names(log, Role.INS, roles.ins)
        gnss_names = resolve_names(log, Role.GNSS, roles.gnss)
        imu_names = resolve_names(log, Role.IMU, roles.imu) if roles.read_imu else None
        warns = list(result.warnings)
        if log.marker_problems:
            warns.append(
                IngestWarning(
                    WarningKind.UNDECODABLE,
                    f"damaged navcert MSG markers ignored: {log.marker_problems[:5]}",
                    str(path),
                    count=len(log.marker_problems),
                )
            )
        ins = _guarded(log, Role.INS, ins_names, warns, lambda: ins_stream(log, ins_names, warns))
        gnss, link = _guarded(
            log, Role.GNSS, gnss_names, warns, lambda: gnss_stream(log, gnss_names, warns)
        ) or (None, None)
        imu = (
            _guarded(log, Role.IMU, imu_names, warns, lambda: imu_stream(log, imu_names, warns))
            if roles.read_imu
            else None
        )
        sha = digest.result() if digest is not None else _sha256(mm if mm is not None else buf)
        details = _details(log)
        details.update(
            provenance.dataflash(ins.source if ins else "", log.messages, "writer" in details)
        )
    finally:
        hasher.shutdown(wait=True)  # before the map closes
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
