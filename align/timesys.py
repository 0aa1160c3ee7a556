"""Time systems: GPS time ↔ UTC (POSIX) with a dated leap-second table.

All times are int64 nanoseconds with the clock named:

- ``t_gps_ns``: ns since the GPS epoch 1980-01-06T00:00:00 (GPS time has no leap seconds).
- ``t_utc_ns``: POSIX/UNIX ns since 1970-01-01T00:00:00 UTC. POSIX time does not count leap
  seconds: the inserted second 23:59:60 has no POSIX value of its own (a POSIX clock repeats
  or stalls), so its GPS time is obtainable only from the broken-down date
  (:func:`gps_ns_from_utc_fields`).

GPS − UTC = (TAI − UTC) − 19 s. The table below gives every change since 1980 with the UTC
instant from which it applies; conversions apply it by date, sample by sample, so a flight that
spans a leap second is converted correctly on both sides of it.
"""

from __future__ import annotations

import calendar

import numpy as np

from navbase.units import NS_PER_S

#: POSIX seconds of the GPS epoch 1980-01-06T00:00:00 UTC (GPS − UTC was 0 then)
GPS_EPOCH_UNIX_S = 315_964_800

#: (UTC date from which it applies, GPS − UTC in seconds from that date on)
LEAP_SECOND_TABLE: tuple[tuple[str, int], ...] = (
    ("1980-01-06", 0),
    ("1981-07-01", 1),
    ("1982-07-01", 2),
    ("1983-07-01", 3),
    ("1985-07-01", 4),
    ("1988-01-01", 5),
    ("1990-01-01", 6),
    ("1991-01-01", 7),
    ("1992-07-01", 8),
    ("1993-07-01", 9),
    ("1994-07-01", 10),
    ("1996-01-01", 11),
    ("1997-07-01", 12),
    ("1999-01-01", 13),
    ("2006-01-01", 14),
    ("2009-01-01", 15),
    ("2012-07-01", 16),
    ("2015-07-01", 17),
    ("2017-01-01", 18),
)


def _date_unix_s(date: str) -> int:
    y, m, d = (int(x) for x in date.split("-"))
    return calendar.timegm((y, m, d, 0, 0, 0, 0, 0, 0))


#: POSIX ns at which each table entry starts, and its GPS − UTC (s)
_LEAP_UNIX_NS = np.array([_date_unix_s(d) * NS_PER_S for d, _ in LEAP_SECOND_TABLE], np.int64)
_LEAP_S = np.array([s for _, s in LEAP_SECOND_TABLE], np.int64)
#: GPS ns at which each entry starts (the instant right after the inserted second)
_LEAP_GPS_NS = _LEAP_UNIX_NS - GPS_EPOCH_UNIX_S * NS_PER_S + _LEAP_S * NS_PER_S


def leap_seconds_at_utc(t_utc_ns: np.ndarray) -> np.ndarray:
    """GPS − UTC in whole seconds (int64, same shape) at POSIX times ``t_utc_ns``.

    Times before 1980-01-06 get 0 (GPS time did not exist; nothing earlier is supported).
    """
    idx = np.searchsorted(_LEAP_UNIX_NS, np.asarray(t_utc_ns, np.int64), side="right") - 1
    out: np.ndarray = _LEAP_S[np.clip(idx, 0, None)]
    return out


def leap_seconds_at_gps(t_gps_ns: np.ndarray) -> np.ndarray:
    """GPS − UTC in whole seconds (int64, same shape) at GPS times ``t_gps_ns``.

    During an inserted second (GPS instants labelled 23:59:60 UTC) the previous count is
    returned, so :func:`utc_ns_from_gps_ns` repeats the POSIX second as POSIX clocks do.
    """
    idx = np.searchsorted(_LEAP_GPS_NS, np.asarray(t_gps_ns, np.int64), side="right") - 1
    out: np.ndarray = _LEAP_S[np.clip(idx, 0, None)]
    return out


def gps_ns_from_utc_ns(t_utc_ns: np.ndarray) -> np.ndarray:
    """POSIX ns (UTC) → GPS ns, int64 arrays of the same shape, leap seconds applied by date."""
    t = np.asarray(t_utc_ns, np.int64)
    out: np.ndarray = t - GPS_EPOCH_UNIX_S * NS_PER_S + leap_seconds_at_utc(t) * NS_PER_S
    return out


def utc_ns_from_gps_ns(t_gps_ns: np.ndarray) -> np.ndarray:
    """GPS ns → POSIX ns (UTC), int64 arrays of the same shape, leap seconds applied by date."""
    t = np.asarray(t_gps_ns, np.int64)
    out: np.ndarray = t + GPS_EPOCH_UNIX_S * NS_PER_S - leap_seconds_at_gps(t) * NS_PER_S
    return out


def gps_ns_from_utc_fields(
    year: int, month: int, day: int, hour: int, minute: int, second: int, ns: int = 0
) -> int:
    """GPS ns of a broken-down UTC time; ``second`` may be 60 on a leap-second day."""
    if not 0 <= second <= 60:
        raise ValueError(f"UTC second {second} outside 0..60")
    day_start_unix = calendar.timegm((year, month, day, 0, 0, 0, 0, 0, 0))
    # GPS − UTC is constant within a UTC day (leaps are inserted at its very end)
    leap = int(leap_seconds_at_utc(np.array([day_start_unix * NS_PER_S]))[0])
    sod = hour * 3600 + minute * 60 + second
    return (day_start_unix - GPS_EPOCH_UNIX_S + leap + sod) * NS_PER_S + ns


def gps_ns_from_week_tow(week: int, tow_s: float) -> int:
    """GPS ns from GPS week number and time of week (s)."""
    return week * 604_800 * NS_PER_S + round(tow_s * NS_PER_S)


def leaps_between_gps(t0_gps_ns: int, t1_gps_ns: int) -> list[int]:
    """GPS ns of the leap-second instants strictly inside (t0, t1] (for warnings)."""
    inside = (t0_gps_ns < _LEAP_GPS_NS) & (t1_gps_ns >= _LEAP_GPS_NS) & (_LEAP_S > 0)
    return [int(x) for x in _LEAP_GPS_NS[inside]]


def iso_utc_from_gps_ns(t_gps_ns: int) -> str:
    """ISO-8601 UTC text of a GPS time (``…T23:59:60…`` inside an inserted second)."""
    import datetime as dt

    nxt = leaps_between_gps(t_gps_ns, t_gps_ns + NS_PER_S)
    if nxt and t_gps_ns >= nxt[0] - NS_PER_S:  # inside the inserted second: 23:59:60
        frac = t_gps_ns - (nxt[0] - NS_PER_S)
        day_end = int(utc_ns_from_gps_ns(np.array([nxt[0]]))[0]) // NS_PER_S - 1
        stamp = dt.datetime.fromtimestamp(day_end, dt.UTC)
        return stamp.strftime("%Y-%m-%dT%H:%M:") + f"60.{frac:09d}Z"
    t = int(utc_ns_from_gps_ns(np.array([t_gps_ns]))[0])
    stamp = dt.datetime.fromtimestamp(t // NS_PER_S, dt.UTC)
    return stamp.strftime("%Y-%m-%dT%H:%M:%S") + f".{t % NS_PER_S:09d}Z"


def gps_range_text(t0_gps_ns: int, t1_gps_ns: int) -> str:
    """``'<ISO UTC> – <ISO UTC> (GPS a–b s)'`` for error messages."""
    iso = f"{iso_utc_from_gps_ns(t0_gps_ns)} – {iso_utc_from_gps_ns(t1_gps_ns)}"
    return f"{iso} (GPS {t0_gps_ns / NS_PER_S:.3f}–{t1_gps_ns / NS_PER_S:.3f} s)"
