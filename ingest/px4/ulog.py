"""PX4 ULog (``.ulg``) logs: INS, IMU and GNSS reference (format module ``"ulog"``).

Recognised by content: the ULog magic ``ULog\\x01\\x12\\x35``. Decoded by pyulog (the PX4
project's own reader; numpy arrays per field, in bulk), asking only for the topics used.

Roles (defaults; ``RoleOverrides`` names topics; field tables in :mod:`ingest.px4.streams`)
    INS  = ``vehicle_global_position`` (rows; lat/lon, AMSL ``alt``) + ``vehicle_local_position``
           (velocity NED) + ``vehicle_attitude`` (quaternion) + ``vehicle_angular_velocity``
           (body rates), the latter interpolated onto the global-position times. PX4's EKF2
           output: marked *fused* (:func:`ingest.provenance.ulog`).
    GNSS = ``vehicle_gps_position`` (the selected/blended receiver), else ``sensor_gps``
           (instance 0): fix type, lat/lon/alt MSL, velocity NED, ``eph``/``epv``/
           ``s_variance_m_s`` as σ, ``satellites_used``, ``hdop``.
    IMU  = ``sensor_combined``, else ``vehicle_imu`` (instance 0).

Clocks
    Every ``t_ns`` is the autopilot's boot clock (``timestamp_sample`` where logged, else
    ``timestamp``; µs → ns; ClockKind.BOOT, clock id ``"<path>:boot"``). The receiver's
    ``time_utc_usec`` gives a :class:`ClockLink` boot → receiver UTC (``"<path>:gnss_utc"``)
    at ``timestamp + timestamp_time_relative``.

Damage
    Dropouts logged by PX4 (``ULog.dropouts``) → one ``DROPPED`` warning (count, total
    duration, first boot time); a corrupted file that pyulog read up to the damage →
    ``TRUNCATED`` warning; appended data (after a crash) are read and said in ``details``.
    A file pyulog cannot read at all → :class:`IngestError`.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
from pathlib import Path
from typing import Any

from ingest import provenance
from ingest.cleanup import finalize_stream
from ingest.errors import (
    CorruptRecordError,
    IngestWarning,
    RoleSelectionError,
    WarningKind,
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
from ingest.roles import RoleOverrides

FORMAT = "ulog"
MAGIC = b"ULog\x01\x12\x35"
INS_TOPICS = (
    "vehicle_global_position",
    "vehicle_local_position",
    "vehicle_attitude",
    "vehicle_angular_velocity",
)
GNSS_TOPICS = ("vehicle_gps_position", "sensor_gps")
IMU_TOPICS = ("sensor_combined", "vehicle_imu")
ALLOWED = {Role.INS: INS_TOPICS, Role.GNSS: GNSS_TOPICS, Role.IMU: IMU_TOPICS}


def sniff(path: Path, head: bytes) -> bool:
    """True when the file starts with the ULog magic bytes."""
    return not path.is_dir() and head.startswith(MAGIC)


def _choose(roles: RoleOverrides, present: set[str], path: Path) -> dict[Role, tuple[str, ...]]:
    out: dict[Role, tuple[str, ...]] = {}
    for role, options in ALLOWED.items():
        asked = roles.for_role(role)
        if roles.unread(role):
            out[role] = ()
            continue
        if asked is None:
            have = tuple(t for t in options if t in present)
            if role is Role.INS:
                out[role] = have if "vehicle_global_position" in have else ()
            else:
                out[role] = have[:1]
            continue
        for name in asked:
            if name not in options:
                raise RoleSelectionError(
                    path, f"{name} cannot be the {role} source; choose from {', '.join(options)}"
                )
            if name not in present:
                raise RoleSelectionError(
                    path,
                    f"{name} asked for the {role} role is not in the file (present: "
                    f"{', '.join(t for t in options if t in present) or 'none'})",
                )
        if role is Role.INS and "vehicle_global_position" not in asked:
            raise RoleSelectionError(path, "the INS role needs vehicle_global_position")
        if role is not Role.INS and len(asked) != 1:
            raise RoleSelectionError(path, f"the {role} role takes one topic, got {asked}")
        out[role] = tuple(asked)
    return out


def _open(path: Path, topics: list[str] | None) -> Any:
    from pyulog import ULog

    said = io.StringIO()
    try:
        with contextlib.redirect_stdout(said):  # pyulog prints its damage notes
            ul = ULog(str(path), topics, True)
    except Exception as err:  # pyulog raises bare exceptions on damaged headers
        raise CorruptRecordError(path, f"pyulog cannot read this ULog ({err})") from err
    ul.navcert_notes = [ln.strip() for ln in said.getvalue().splitlines() if ln.strip()]
    return ul


def read(path: Path, roles: RoleOverrides) -> FlightLog:
    """Read a ULog into a :class:`FlightLog` (see the module docstring)."""
    from ingest.px4.streams import gnss_columns, imu_columns, ins_columns, utc_link

    spath = str(path)
    raw = path.read_bytes()
    wanted = [*INS_TOPICS, *GNSS_TOPICS, *(IMU_TOPICS if roles.read_imu else ())]
    for names in (roles.ins, roles.gnss, roles.imu if roles.read_imu else None):
        wanted += list(names or ())
    ul = _open(path, wanted)
    data: dict[str, Any] = {}
    counts: dict[str, int] = {}
    for d in sorted(ul.data_list, key=lambda d: (d.name, d.multi_id)):
        counts[f"{d.name}" if d.multi_id == 0 else f"{d.name}:{d.multi_id}"] = len(
            d.data["timestamp"]
        )
        if d.multi_id == 0:
            data[d.name] = d.data
    choice = _choose(roles, set(data), path)
    warns: list[IngestWarning] = []
    boot = f"{spath}:boot"

    def stream(role: Role, df: Any, source: str, res: dict[str, float] | None = None) -> Stream:
        out, w = finalize_stream(df, role, path, source)
        warns.extend(w)
        return Stream(role, out, ClockKind.BOOT, boot, source, AltitudeDatum.MSL, res or {})

    ins = gnss = imu = None
    links: list[ClockLink] = []
    if choice[Role.INS]:
        names = choice[Role.INS]
        sel = {t: data[t] if t in names else None for t in INS_TOPICS}
        df = ins_columns(
            data["vehicle_global_position"],
            sel["vehicle_local_position"],
            sel["vehicle_attitude"],
            sel["vehicle_angular_velocity"],
        )
        ins = stream(Role.INS, df, "+".join(names))
    if choice[Role.GNSS]:
        (name,) = choice[Role.GNSS]
        df, res = gnss_columns(data[name])
        nofix = int((df["fix_type"] < 2).sum())
        if nofix:
            warns.append(
                IngestWarning(
                    WarningKind.NO_FIX,
                    f"{name}: {nofix} of {len(df)} records have no position fix (fix_type < 2)",
                    spath,
                    count=nofix,
                )
            )
        gnss = stream(Role.GNSS, df, name, res)
        t_boot, t_utc = utc_link(data[name])
        if len(t_boot) >= 2:
            links.append(
                ClockLink(
                    boot,
                    ClockKind.BOOT,
                    f"{spath}:gnss_utc",
                    ClockKind.UTC,
                    t_boot,
                    t_utc,
                    f"{name} timestamp ↔ time_utc_usec",
                )
            )
    if choice[Role.IMU]:
        (name,) = choice[Role.IMU]
        imu = stream(Role.IMU, imu_columns(data[name], name), name)
    warns += _damage(ul, spath)
    info = SourceInfo(
        path=spath,
        format=FORMAT,
        size_bytes=len(raw),
        duration_s=(ul.last_timestamp - ul.start_timestamp) / 1e6,
        messages=counts,
        roles={str(r): "+".join(v) for r, v in choice.items() if v},
        ignored=tuple(sorted(set(counts) - {n for v in choice.values() for n in v})),
        sha256=hashlib.sha256(raw).hexdigest(),
        details=_details(ul, ins),
    )
    return FlightLog(ins, gnss, imu, (info,), tuple(links), tuple(warns))


def _damage(ul: Any, path: str) -> list[IngestWarning]:
    out: list[IngestWarning] = []
    drops = list(ul.dropouts)
    if drops:
        total_ms = sum(int(d.duration) for d in drops)
        out.append(
            IngestWarning(
                WarningKind.DROPPED,
                f"{len(drops)} logging dropouts (PX4 lost {total_ms} ms of messages in all; "
                f"first at boot time {drops[0].timestamp / 1e6:.3f} s)",
                path,
                count=len(drops),
            )
        )
    notes = getattr(ul, "navcert_notes", [])
    if getattr(ul, "file_corruption", False) or notes:
        said = f" (pyulog: {'; '.join(notes[:3])})" if notes else ""
        out.append(
            IngestWarning(
                WarningKind.TRUNCATED,
                "the file is damaged: pyulog skipped corrupt data and kept every message it "
                f"could decode{said}",
                path,
            )
        )
    return out


def _details(ul: Any, ins: Stream | None) -> dict[str, str]:
    info = ul.msg_info_dict
    d = {"autopilot": "PX4"}
    for key, name in (("ver_hw", "board"), ("sys_name", "system")):
        if key in info:
            d[name] = str(info[key])
    rel = info.get("ver_sw_release")
    if isinstance(rel, int) and rel > 0:  # 0xMMmmppTT: major, minor, patch, type (255 release)
        kind = {255: ""}.get(rel & 0xFF, f" (type {rel & 0xFF})")
        d["firmware"] = f"PX4 v{rel >> 24}.{(rel >> 16) & 0xFF}.{(rel >> 8) & 0xFF}{kind}"
    if "ver_sw" in info:
        d["firmware_git"] = str(info["ver_sw"])
    d["appended_data"] = "yes" if getattr(ul, "has_data_appended", False) else "no"
    return d | provenance.ulog(ins.source if ins is not None else "")
