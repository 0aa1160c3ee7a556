"""GPS/UTC conversions and the leap-second table, table-driven; a flight across a leap second."""

from __future__ import annotations

import calendar

import numpy as np
import pytest
from test_align_synth import Scenario, make_flight

from align import AlignWarningKind, align
from align.timesys import (
    GPS_EPOCH_UNIX_S,
    LEAP_SECOND_TABLE,
    gps_ns_from_utc_fields,
    gps_ns_from_utc_ns,
    gps_ns_from_week_tow,
    iso_utc_from_gps_ns,
    leap_seconds_at_utc,
    utc_ns_from_gps_ns,
)
from ingest import ClockKind

S = 1_000_000_000


def unix(y: int, mo: int, d: int, h: int = 0, mi: int = 0, s: int = 0) -> int:
    return calendar.timegm((y, mo, d, h, mi, s, 0, 0, 0))


# (UTC date-time, GPS − UTC in s): independent values (IERS Bulletin C / IS-GPS-200)
LEAPS = [
    ((1980, 1, 6), 0),
    ((1981, 6, 30, 23, 59, 59), 0),
    ((1981, 7, 1), 1),
    ((1990, 12, 31, 12), 6),
    ((1999, 1, 1), 13),
    ((2005, 12, 31, 23, 59, 59), 13),
    ((2006, 1, 1), 14),
    ((2012, 7, 1), 16),
    ((2015, 6, 30, 23, 59, 59), 16),
    ((2015, 7, 1), 17),
    ((2016, 12, 31, 23, 59, 59), 17),
    ((2017, 1, 1), 18),
    ((2026, 12, 13), 18),
]


@pytest.mark.parametrize(("when", "leap"), LEAPS)
def test_leap_seconds_by_date(when: tuple[int, ...], leap: int) -> None:
    t = np.array([unix(*when) * S])
    assert int(leap_seconds_at_utc(t)[0]) == leap


# (UTC, GPS week, time of week s): independent values from published GPS calendars
WEEKS = [
    ((1980, 1, 6), 0, 0.0),
    ((1999, 8, 22), 1024, 13.0),  # first week rollover; GPS − UTC = 13 s then
    ((2017, 1, 1), 1930, 18.0),
    ((2019, 4, 7), 2048, 18.0),  # second rollover
    ((2024, 5, 17, 9, 30), 2314, 5 * 86400 + 9 * 3600 + 30 * 60 + 18.0),
]


@pytest.mark.parametrize(("when", "week", "tow"), WEEKS)
def test_utc_to_gps_week_tow(when: tuple[int, ...], week: int, tow: float) -> None:
    g = int(gps_ns_from_utc_ns(np.array([unix(*when) * S]))[0])
    assert g == gps_ns_from_week_tow(week, tow)
    assert int(utc_ns_from_gps_ns(np.array([g]))[0]) == unix(*when) * S


def test_leap_second_23_59_60_and_posix_repeat() -> None:
    before = gps_ns_from_utc_fields(2016, 12, 31, 23, 59, 59)
    leap = gps_ns_from_utc_fields(2016, 12, 31, 23, 59, 60)
    after = gps_ns_from_utc_fields(2017, 1, 1, 0, 0, 0)
    assert (leap - before, after - leap) == (S, S)
    assert after == 1_167_264_018 * S  # = 1483228800 − 315964800 + 18
    assert iso_utc_from_gps_ns(leap + S // 2) == "2016-12-31T23:59:60.500000000Z"
    assert iso_utc_from_gps_ns(after) == "2017-01-01T00:00:00.000000000Z"
    assert iso_utc_from_gps_ns(before) == "2016-12-31T23:59:59.000000000Z"
    # POSIX has no 23:59:60: GPS instants inside the leap second repeat the POSIX second
    u = utc_ns_from_gps_ns(np.array([leap + S // 2, after + S // 2]))
    assert u[0] == u[1] == (unix(2017, 1, 1) * S + S // 2)


def test_round_trip_over_the_whole_table() -> None:
    rng = np.random.default_rng(4)
    t = rng.integers(GPS_EPOCH_UNIX_S * S, unix(2030, 1, 1) * S, 10_000)
    assert np.array_equal(utc_ns_from_gps_ns(gps_ns_from_utc_ns(t)), t)
    assert len(LEAP_SECOND_TABLE) == 19 and LEAP_SECOND_TABLE[-1] == ("2017-01-01", 18)


def test_flight_spanning_the_leap_second_is_converted_by_date() -> None:
    """An INS on a UTC clock across 2016-12-31T23:59:60: one GPS time base on both sides."""
    sc = Scenario(duration_s=400.0, offset_s=-2.5, drift_ppm=0.0, outage=None, noise=False)
    flight = make_flight(sc, start_gps_ns=gps_ns_from_utc_fields(2016, 12, 31, 23, 56, 40))
    ins = flight.log.ins
    assert ins is not None and ins.clock == ClockKind.UTC
    pair = align(flight.log)
    nominal = gps_ns_from_utc_ns(ins.t_ns)
    truth = flight.true_t_ref_ns(nominal)
    err_ms = (pair.ins_full["t_gps_ns"].to_numpy() - truth) / 1e6
    assert np.max(np.abs(err_ms)) < 0.1
    assert any(w.kind == AlignWarningKind.LEAP_SECOND for w in pair.warnings)
    dpos, _ = flight.truth_at(pair.t_gps_ns)
    assert np.max(np.abs(pair.dpos_ned_m[pair.valid] - dpos[pair.valid])) < 0.01
