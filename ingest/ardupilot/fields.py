"""Declarative DataFlash → canonical field tables and the decoded-message helpers.

Each table maps a vendor field (as pymavlink scales it) to a canonical column with a scale
(STYLE §6); :class:`DecodedLog` decodes a message's fields on first use.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ingest.ardupilot.layout import decode
from ingest.ardupilot.scan import ScanResult
from ingest.flightlog import AltitudeDatum, ClockKind
from ingest.provenance import MARKER_PREFIX
from navbase.units import DEG_TO_RAD, NS_PER_MS, NS_PER_US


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
#: navcert's NCF1 (written by :mod:`ingest.ardupilot.write.dataflash`): INS specific force and rate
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


def sources_of(*tables: tuple[Field, ...]) -> tuple[str, ...]:
    return tuple(f.src for t in tables for f in t)


#: fields decoded for each use (time and instance fields are always added: ALWAYS)
ALWAYS = ("TimeUS", "TimeMS", "T", "I", "C")
INS_FIELDS = sources_of(EULER, VEL_NED, POSITION, QUATERNION)
GNSS_FIELDS = (*sources_of(GPS_FIELDS), "Spd", "GCrs", "VZ", "GWk", "GMS", "Week")

#: default message choices per role, best first
INS_PRIMARY = ("XKF1", "NKF1", "EKF1", "AHR2", "ATT")
INS_POSITION = ("POS", "AHR2")
#: EKF2 (NKF era) writes core 1 as other messages; NKF4.PI names the primary core
EKF2_SECOND_CORE = {"NKF1": "NKF6", "NKQ1": "NKQ2"}
EKF2_PRIMARY = ("NKF4", "PI")
DCM_POSITION = "AHR2"  # the DCM fallback: its altitude is home-relative until home is set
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


# ---- decoding helpers -----------------------------------------------------------------------


class DecodedLog:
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
        self.marker, self.marker_problems = parse_markers(self.messages)

    def _texts(self) -> list[str]:
        if not self.has("MSG") or "Message" not in self.fields("MSG"):
            return []
        try:
            texts = self.get("MSG", ["Message"])["Message"]
        except FieldTypeError:  # a damaged FMT declares the text numeric: no messages
            return []
        return [b.split(b"\0", 1)[0].decode("utf-8", "replace") for b in texts]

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
        for f in want:  # a damaged FMT can give a field the other kind (text vs number)
            if (cache[f].dtype.kind in "SU") != (f in TEXT_FIELDS):
                raise FieldTypeError(f, name)
        return {f: cache[f] for f in dict.fromkeys(want)}


#: the text fields navcert reads (MSG.Message, VER.FWS); every other field it reads is a number
TEXT_FIELDS = frozenset({"Message", "FWS"})


class FieldTypeError(KeyError):
    """A message's FMT record gives a field the other kind (text for a number or the reverse):
    a damaged or foreign FMT; ``args`` = (field, message name). A KeyError, so that a stream
    built from it is dropped like one whose FMT lacks the field."""


def boot_time(m: Mapping[str, np.ndarray], fields: tuple[tuple[str, int], ...]) -> np.ndarray:
    for f, scale in fields:
        if f in m:
            return m[f].astype(np.int64) * scale
    raise KeyError("no boot-clock time field")


def has_boot_time(log: DecodedLog, name: str, fields: tuple[tuple[str, int], ...]) -> bool:
    cols = log.fields(name)
    return any(f in cols for f, _ in fields)


def select(m: dict[str, np.ndarray], mask: np.ndarray) -> dict[str, np.ndarray]:
    return {k: v[mask] for k, v in m.items()}


def first_instance(log: DecodedLog, name: str, fields: Iterable[str]) -> dict[str, np.ndarray]:
    """``fields`` of ``name`` from instance 0 (IMU/GPS ``I``) or the primary EKF core (``C``)."""
    m = log.get(name, fields)
    if "C" in m and len(m["C"]):
        keep = primary_core(log, m)
    elif "I" in m and len(m["I"]):
        inst = m["I"]
        keep = inst == (0 if (inst == 0).any() else inst.min())
    else:
        return m
    return m if bool(keep.all()) else select(m, keep)


def primary_core(log: DecodedLog, m: Mapping[str, np.ndarray]) -> np.ndarray:
    """Mask of the records of the primary EKF core (XKF4.PI at each record's time)."""
    core = m["C"]
    if log.has("XKF4") and {"PI", "TimeUS"} <= set(log.fields("XKF4")) and "TimeUS" in m:
        x4 = log.get("XKF4", ["PI"])
        order = np.argsort(x4["TimeUS"], kind="stable")
        t4, pi = x4["TimeUS"][order], x4["PI"][order]
        k = np.clip(np.searchsorted(t4, m["TimeUS"], side="right") - 1, 0, len(t4) - 1)
        return np.asarray(core == pi[k])
    return np.asarray(core == (0 if (core == 0).any() else core.min()))


def to_columns(m: Mapping[str, np.ndarray], table: tuple[Field, ...]) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for f in table:
        if f.src in m:
            v = m[f.src]
            out[f.dst] = v.astype(np.float64) * f.scale if f.scale != 1.0 else v
    return out


def interp_at(t: np.ndarray, ts: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Samples (ts, v) at times t, (n,): exact where a sample is at t, else linear between the
    two neighbours when they are at most MAX_INTERP_GAP_STEPS median steps apart, else NaN
    (before the first / after the last sample, across gaps, next to NaN samples)."""
    return interp_many(t, ts, [v])[0]


def interp_many(t: np.ndarray, ts: np.ndarray, vs: Sequence[np.ndarray]) -> list[np.ndarray]:
    """:func:`interp_at` of each of ``vs`` (samples at the same times ``ts``): quantities
    whose NaN samples are the same (none, or e.g. all three coordinates of a position not yet
    initialised) share one bracketing of ``t`` in ``ts`` (a sort, a search, a median)."""
    made: list[tuple[np.ndarray, _Bracketing]] = []
    out = []
    for v in vs:
        good = np.isfinite(v)
        b = next((b for mask, b in made if np.array_equal(mask, good)), None)
        if b is None:
            b = _Bracketing(t, ts[good])
            made.append((good, b))
        out.append(b.at(v[good]))
    return out


class _Bracketing:
    """Where each of ``t`` falls among the sample times ``ts`` (see :func:`interp_at`)."""

    def __init__(self, t: np.ndarray, ts: np.ndarray) -> None:
        self.order = np.argsort(ts, kind="stable")
        ts, self.first = np.unique(ts[self.order], return_index=True)  # one sample per time
        n = self.n = len(ts)
        self.size = len(t)
        if n == 0:
            return
        k = np.searchsorted(ts, t, side="right") - 1  # ts[k] <= t < ts[k + 1]
        self.kc = np.clip(k, 0, n - 1)
        self.exact = (k >= 0) & (ts[self.kc] == t)
        if n == 1:
            return
        step = float(np.median(np.diff(ts)))
        self.kk = kk = np.clip(k, 0, n - 2)
        t0, t1 = ts[kk], ts[kk + 1]
        self.bracket = (k >= 0) & (k <= n - 2) & ((t1 - t0) <= MAX_INTERP_GAP_STEPS * step)
        self.w = (t - t0).astype(np.float64) / (t1 - t0).astype(np.float64)

    def at(self, v: np.ndarray) -> np.ndarray:
        """The samples ``v`` (at ``ts``, as given) at ``t``."""
        if self.n == 0:
            return np.full(self.size, np.nan)
        v = v[self.order][self.first]
        if self.n == 1:
            return np.where(self.exact, v[0], np.nan)
        kk = self.kk
        between = np.where(self.bracket, v[kk] + self.w * (v[kk + 1] - v[kk]), np.nan)
        return np.where(self.exact, v[self.kc], between)


def match_times(t: np.ndarray, ts: np.ndarray) -> np.ndarray:
    """Index into ``ts`` of the sample at exactly each time in ``t``, -1 where there is none."""
    order = np.argsort(ts, kind="stable")
    s = ts[order]
    k = np.clip(np.searchsorted(s, t), 0, max(len(s) - 1, 0))
    if len(s) == 0:
        return np.full(len(t), -1)
    return np.where(s[k] == t, order[k], -1)


def wrap_pi(a: np.ndarray) -> np.ndarray:
    """Angle into (−π, π]."""
    return np.asarray(np.pi - np.mod(np.pi - a, 2.0 * np.pi))


def parse_markers(messages: list[str]) -> tuple[dict[str, str], list[str]]:
    """``key=value`` pairs of the navcert writer's MSG records, and the ones rejected.

    Keys: ``clock`` (a ClockKind value), ``t0_ns`` (int), ``clock_id``, ``alt_<role>`` (an
    AltitudeDatum value), ``absent_<role>`` (comma-separated columns, accumulated),
    ``ins_solution`` (:mod:`ingest.provenance`). A damaged marker is rejected (and
    reported), never half-applied.
    """
    out: dict[str, str] = {}
    bad: list[str] = []
    clocks = {c.value for c in ClockKind}
    datums = {d.value for d in AltitudeDatum}
    for text in messages:
        if not text.startswith(MARKER_PREFIX):
            continue
        for item in text[len(MARKER_PREFIX) :].split():
            key, _, value = item.partition("=")
            ok = bool(value) and value.isprintable()
            if key == "clock":
                ok = value in clocks
            elif key == "t0_ns":
                ok = value.isdigit()
            elif key.startswith("alt_"):
                ok = value in datums
            elif key == "ins_solution":  # see ingest.provenance
                ok = value in ("free", "corrected", "fused")
            elif not (key == "clock_id" or key.startswith("absent_")):
                ok = False
            if not ok:
                bad.append(item)
                continue
            if key.startswith("absent_") and key in out:
                value = f"{out[key]},{value}"
            out[key] = value
    return out, bad
