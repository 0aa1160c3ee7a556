"""The DataFlash messages navcert writes (FMT/FMTU/UNIT/MULT/MSG, GPS, GPA, XKF1, XKQ, POS,
NCF1, IMU), record encoding, and the 3-2-1 Euler ↔ quaternion conversions the writer uses.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ingest.ardupilot.layout import FMT_TYPE, HEAD1, HEAD2, record_dtype
from navbase import rotation

FIRMWARE_LINE = "navcert DataFlash writer"
MSG_TEXT_BYTES = 64


@dataclass(frozen=True, slots=True)
class MessageDef:
    """One message type the writer emits: id, name, format, columns, FMTU unit/mult ids."""

    type_id: int
    name: str
    format: str
    columns: str
    units: str
    mults: str

    @property
    def dtype(self) -> np.dtype:
        return record_dtype(self.format, self.columns.split(","))


FMT_DEF = MessageDef(FMT_TYPE, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns", "-b---", "-----")
FMTU_DEF = MessageDef(118, "FMTU", "QBNN", "TimeUS,FmtType,UnitIds,MultIds", "s---", "F---")
UNIT_DEF = MessageDef(119, "UNIT", "QbZ", "TimeUS,Id,Label", "s--", "F--")
MULT_DEF = MessageDef(120, "MULT", "Qbd", "TimeUS,Id,Mult", "s--", "F--")
MSG_DEF = MessageDef(59, "MSG", "QZ", "TimeUS,Message", "s-", "F-")
GPS_DEF = MessageDef(
    94,
    "GPS",
    "QBBIHBCLLeffffB",
    "TimeUS,I,Status,GMS,GWk,NSats,HDop,Lat,Lng,Alt,Spd,GCrs,VZ,Yaw,U",
    "s#-s-S-DUmnhnh-",
    "F--C--BGGB-----",
)
GPA_DEF = MessageDef(
    95,
    "GPA",
    "QBCCCCfBIH",
    "TimeUS,I,VDop,HAcc,VAcc,SAcc,YAcc,VV,SMS,Delta",
    "s#-mmnd-ss",
    "F-BBBB--CC",
)
XKF1_DEF = MessageDef(
    44,
    "XKF1",
    "QBccCfffffffccce",
    "TimeUS,C,Roll,Pitch,Yaw,VN,VE,VD,dPD,PN,PE,PD,GX,GY,GZ,OH",
    "s#ddhnnnnmmmkkkm",
    "F-BBB0000000BBBB",
)
XKQ_DEF = MessageDef(52, "XKQ", "QBffff", "TimeUS,C,Q1,Q2,Q3,Q4", "s#----", "F-----")
POS_DEF = MessageDef(
    74, "POS", "QLLfff", "TimeUS,Lat,Lng,Alt,RelHomeAlt,RelOriginAlt", "sDUmmm", "FGG000"
)
#: navcert's own, self-described message for the INS specific force and angular rate (ArduPilot
#: has no INS message for them; pymavlink and log viewers read it from its FMT like any other)
NCF1_DEF = MessageDef(
    45, "NCF1", "QBffffff", "TimeUS,C,FX,FY,FZ,RX,RY,RZ", "s#oooEEE", "F-000000"
)  # fmt: skip
IMU_DEF = MessageDef(
    163,
    "IMU",
    "QBffffffIIfBBHH",
    "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ,EG,EA,T,GH,AH,GHz,AHz",
    "s#EEEooo--O--zz",
    "F-000000-----00",
)
ALL_DEFS = (
    FMT_DEF,
    FMTU_DEF,
    UNIT_DEF,
    MULT_DEF,
    MSG_DEF,
    GPS_DEF,
    GPA_DEF,
    XKF1_DEF,
    XKQ_DEF,
    POS_DEF,
    NCF1_DEF,
    IMU_DEF,
)
UNITS = (
    ("-", ""), ("#", "instance"), ("s", "s"), ("S", "satellites"), ("D", "deglatitude"),
    ("U", "deglongitude"), ("m", "m"), ("n", "m/s"), ("h", "degheading"), ("d", "deg"),
    ("k", "deg/s"), ("E", "rad/s"), ("o", "m/s/s"), ("O", "degC"), ("z", "Hz"), ("b", "B"),
)  # fmt: skip
MULTS = (("-", 0.0), ("?", 1.0), ("0", 1.0), ("B", 1e-2), ("C", 1e-3), ("F", 1e-6), ("G", 1e-7))

# ---- attitude conversions (aerospace 3-2-1, q_nb scalar first) -----------------------------


def quat_from_euler(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """q_nb (n, 4) from roll, pitch, yaw (rad, each (n,)): :func:`navbase.rotation.from_euler`."""
    return rotation.from_euler(yaw, pitch, roll)


def euler_from_quat(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Roll, pitch, yaw (rad, (n,)) from q_nb (n, 4): :func:`navbase.rotation.to_euler`."""
    yaw, pitch, roll = rotation.to_euler(q)
    return roll, pitch, yaw


def records(d: MessageDef, n: int, values: dict[str, object]) -> np.ndarray:
    """Structured array of ``n`` records of ``d`` with ``values`` (raw, unscaled) filled in."""
    arr = np.zeros(n, d.dtype)
    arr["_head"] = bytes((HEAD1, HEAD2, d.type_id))
    for k, v in values.items():
        arr[k] = v
    return arr


def encode(d: MessageDef, values: dict[str, object], n: int = 1) -> bytes:
    """``n`` records of ``d`` as bytes, fields set from raw (unscaled) ``values``."""
    return records(d, n, values).tobytes()


def encode_fmt(defs: Sequence[MessageDef]) -> bytes:
    """The FMT records declaring ``defs``, as bytes."""
    return records(
        FMT_DEF,
        len(defs),
        {
            "Type": [d.type_id for d in defs],
            "Length": [d.dtype.itemsize for d in defs],
            "Name": [d.name.encode() for d in defs],
            "Format": [d.format.encode() for d in defs],
            "Columns": [d.columns.encode() for d in defs],
        },
    ).tobytes()
