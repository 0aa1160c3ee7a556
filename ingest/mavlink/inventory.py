"""Inventory and warnings of a tlog scan (helpers of :mod:`ingest.mavlink.tlog`)."""

from __future__ import annotations

import re

import numpy as np

from ingest.errors import IngestWarning, WarningKind
from ingest.mavlink.frames import Decoded, Scan, dialect, message_name

#: messages present in tlogs that are deliberately not used, with the reason
NOT_USED = {
    "RAW_IMU": "raw sensor counts; the log gives no scale",
    "AHRS2": "no timestamp in the message",
    "AHRS3": "no timestamp in the message",
}
MAV_AUTOPILOT_INVALID = 8
_FIRMWARE = re.compile(r"^(Ardu\w+|APM:\w+|PX4\w*)\s+V?\d+\.\d+\S*( \([0-9a-f]+\))?")


def counts_by_type(sc: Scan) -> dict[str, int]:
    ids, n = np.unique(sc.msgid, return_counts=True)
    return {message_name(int(i)): int(c) for i, c in zip(ids, n, strict=True)}


def scan_warnings(sc: Scan, path: str) -> list[IngestWarning]:
    out: list[IngestWarning] = []
    if sc.garbage:
        total = sum(n for _, n in sc.garbage)
        out.append(
            IngestWarning(
                WarningKind.GARBAGE,
                f"{len(sc.garbage)} region(s) of bytes that are not tlog records "
                f"({total} bytes) skipped; reading resynchronised after each",
                path,
                offset=sc.garbage[0][0],
                count=len(sc.garbage),
            )
        )
    if sc.truncated_at is not None:
        out.append(
            IngestWarning(
                WarningKind.TRUNCATED,
                "the last record is cut off (file truncated); it was skipped",
                path,
                offset=sc.truncated_at,
            )
        )
    back = np.flatnonzero(np.diff(sc.ts_us) < 0)
    if len(back):
        out.append(
            IngestWarning(
                WarningKind.NON_MONOTONIC,
                f"recorder timestamps step back {len(back)} time(s) (largest "
                f"{-np.diff(sc.ts_us).max() / 1e6:.3f} s); the message data keep their own "
                "boot-clock times",
                path,
                offset=int(sc.offset[back[0] + 1]),
                index=int(back[0] + 1),
                count=len(back),
            )
        )
    return out


def crc_warning(dec: dict[str, Decoded], sc: Scan, path: str) -> list[IngestWarning]:
    bad = [d.bad_crc for d in dec.values() if len(d.bad_crc)]
    if not bad:
        return []
    allbad = np.sort(np.concatenate(bad))
    names = sorted(k for k, d in dec.items() if len(d.bad_crc))
    return [
        IngestWarning(
            WarningKind.CRC,
            f"{len(allbad)} record(s) failed the MAVLink CRC check ({', '.join(names)}); skipped",
            path,
            offset=int(sc.offset[allbad[0]]),
            index=int(allbad[0]),
            count=len(allbad),
        )
    ]


def other_systems_warning(
    sc: Scan, sysid: int | None, nav_ids: list[int], path: str
) -> list[IngestWarning]:
    """A warning when navigation messages also come from systems other than the vehicle's."""
    ids = nav_ids
    other = np.flatnonzero(np.isin(sc.msgid, ids) & (sc.sysid != sysid))
    if sysid is None or not len(other):
        return []
    systems = ", ".join(str(int(x)) for x in np.unique(sc.sysid[other]))
    return [
        IngestWarning(
            WarningKind.OTHER,
            f"{len(other)} navigation record(s) from system(s) {systems} ignored; "
            f"the vehicle is system {sysid} (most navigation messages)",
            path,
            offset=int(sc.offset[other[0]]),
            index=int(other[0]),
            count=len(other),
        )
    ]


def details(dec: dict[str, Decoded], sc: Scan, sysid: int | None, gnss_time: str) -> dict[str, str]:
    enums = dialect().enums
    out: dict[str, str] = {}
    if sysid is not None:
        out["vehicle_sysid"] = str(sysid)
    versions = {2 if v else 1 for v in np.unique(sc.v2)}
    out["mavlink"] = "+".join(str(v) for v in sorted(versions))
    hb = dec.get("HEARTBEAT")
    if hb is not None and len(hb.values):
        mine = sc.sysid[hb.index] == sysid if sysid is not None else np.ones(len(hb.index), bool)
        vals = hb.values[mine & (hb.values["autopilot"] != MAV_AUTOPILOT_INVALID)]
        if len(vals):
            ap, vt = int(vals["autopilot"][0]), int(vals["type"][0])
            out["autopilot"] = (
                enums["MAV_AUTOPILOT"][ap].name if ap in enums["MAV_AUTOPILOT"] else str(ap)
            )
            out["vehicle_type"] = enums["MAV_TYPE"][vt].name if vt in enums["MAV_TYPE"] else str(vt)
    av = dec.get("AUTOPILOT_VERSION")
    if av is not None and len(av.values):
        v = int(av.values["flight_sw_version"][0])
        out["flight_sw_version"] = f"{v >> 24 & 0xFF}.{v >> 16 & 0xFF}.{v >> 8 & 0xFF}"
    tx = dec.get("STATUSTEXT")
    if tx is not None:
        for raw in tx.values["text"]:
            text = bytes(raw).split(b"\0", 1)[0].decode("ascii", "replace").strip()
            if _FIRMWARE.match(text):
                out["firmware"] = text
                break
    if gnss_time:
        out["gnss_time"] = f"GPS time_usec {gnss_time}"
    for name, why in NOT_USED.items():
        if name in {message_name(int(i)) for i in np.unique(sc.msgid)}:
            out[f"not_used.{name}"] = why
    return out
