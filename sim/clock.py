"""Recorder clocks: true time is GPS time; the INS recorder keeps a UTC wall clock that is off.

The relation, exactly as the simulator applies it (all times in seconds)::

    t_ref_gps = gps(t_ins) + offset_s + drift_ppm·1e-6·(gps(t_ins) − t_mid)

``t_ins`` is the INS recorder's UNIX (UTC) stamp, ``gps(t_ins) = t_ins − 315 964 800 + 18`` its
conversion to GPS time with the leap-second count valid since 2017-01-01, ``t_mid`` the true
GPS time of the middle of the flight and ``t_ref_gps`` the true (reference) GPS time. The
reference recorder stamps on GPS time exactly.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any

import numpy as np

from navbase.units import NS_PER_S
from sim.errors import SimConfigError

#: UNIX time of the GPS epoch 1980-01-06T00:00:00 [s]
GPS_EPOCH_UNIX_S = 315_964_800
#: GPS − UTC [s], valid from 2017-01-01 (the simulator only makes flights after that date)
LEAP_SECONDS = 18
LEAP_SECONDS_VALID_FROM_UNIX_S = 1_483_228_800
UTC_TO_GPS_NS = (LEAP_SECONDS - GPS_EPOCH_UNIX_S) * NS_PER_S


def utc_iso_to_gps_ns(iso: str) -> int:
    """GPS time [ns] of a UTC instant given as ISO 8601 (naive means UTC)."""
    try:
        dt = datetime.fromisoformat(iso)
    except ValueError as err:
        raise SimConfigError("start_time_utc", f"{iso!r} is not ISO 8601 ({err})") from None
    if dt.tzinfo is None:
        dt = dt.replace(tzinfo=UTC)
    unix_s = dt.timestamp()
    if unix_s < LEAP_SECONDS_VALID_FROM_UNIX_S:
        raise SimConfigError("start_time_utc", "must be on or after 2017-01-01 (leap seconds)")
    return round(unix_s * NS_PER_S) + UTC_TO_GPS_NS


def utc_iso_from_gps_ns(t_gps_ns: float) -> str | None:
    """The naive ISO 8601 UTC instant of a GPS time [ns] (microseconds kept), the inverse of
    :func:`utc_iso_to_gps_ns`; None before 2017-01-01, where the simulator's leap-second count
    does not hold (it makes no flight there)."""
    unix_s = t_gps_ns / NS_PER_S - UTC_TO_GPS_NS / NS_PER_S
    if unix_s < LEAP_SECONDS_VALID_FROM_UNIX_S:
        return None
    return datetime.fromtimestamp(unix_s, UTC).replace(tzinfo=None).isoformat()


@dataclass(frozen=True, slots=True)
class ClockTruth:
    """The INS recorder clock relative to true GPS time (see the module docstring)."""

    offset_s: float
    drift_ppm: float
    t_mid_gps_ns: int
    leap_seconds: int = LEAP_SECONDS

    def ins_stamp_ns(self, t_gps_ns: np.ndarray) -> np.ndarray:
        """The INS recorder's UNIX (UTC) stamp [ns] of events at true GPS times [ns]."""
        rel = (np.asarray(t_gps_ns, dtype=np.int64) - self.t_mid_gps_ns).astype(np.float64)
        gps_of_ins = rel / NS_PER_S - self.offset_s
        gps_of_ins /= 1.0 + self.drift_ppm * 1e-6
        u_ns = self.t_mid_gps_ns + np.round(gps_of_ins * NS_PER_S).astype(np.int64)
        return u_ns - UTC_TO_GPS_NS

    def true_gps_ns(self, t_ins_utc_ns: np.ndarray) -> np.ndarray:
        """True GPS time [ns] of INS recorder stamps [ns UNIX] (the relation, forward)."""
        u = np.asarray(t_ins_utc_ns, dtype=np.int64) + UTC_TO_GPS_NS
        rel = (u - self.t_mid_gps_ns).astype(np.float64) / NS_PER_S
        ref = rel + self.offset_s + self.drift_ppm * 1e-6 * rel
        return self.t_mid_gps_ns + np.round(ref * NS_PER_S).astype(np.int64)

    def to_dict(self) -> dict[str, Any]:
        return {
            "relation": "t_ref_gps = gps(t_ins) + offset_s + drift_ppm*1e-6*(gps(t_ins) - t_mid)",
            "gps_of_utc": "gps(t) = t_unix - 315964800 s + leap_seconds",
            "offset_s": self.offset_s,
            "drift_ppm": self.drift_ppm,
            "t_mid_gps_ns": self.t_mid_gps_ns,
            "leap_seconds": self.leap_seconds,
            "ins_clock": "utc",
            "reference_clock": "gps",
        }
