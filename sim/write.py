"""Write a simulated flight through ``ingest.write_log`` in each format, with its truth files.

File names in ``out_dir`` (``stem`` defaults to ``flight``):

=========  ===========================  ===========================================
format     one recorder (split=False)   split=True (INS+IMU file, GNSS file)
=========  ===========================  ===========================================
tlog       ``flight.tlog``              ``flight_ins.tlog``, ``flight_gnss.tlog``
dataflash  ``flight.bin``               ``flight_ins.bin``, ``flight_gnss.bin``
mcap       ``flight.mcap``              ``flight_ins.mcap``, ``flight_gnss.mcap``
ros1       ``flight.bag``               ``flight_ins.bag``, ``flight_gnss.bag``
ros2       ``flight_ros2/`` (bag dir)   ``flight_ins_ros2/``, ``flight_gnss_ros2/``
=========  ===========================  ===========================================

plus ``truth.json``, ``truth_errors.parquet`` and ``truth_trajectory.parquet``. ``truth.json``
lists every file written with the clock its streams are on.

Format adaptations (the streams are otherwise written as simulated):

- tlog keeps INS and IMU on a vehicle *boot* clock: ``t_boot = t_ins_utc − boot_epoch_utc_ns``
  (the boot instant on the INS recorder's UTC clock, stated in truth.json). Two layouts
  (``tlog_clock``):

  - ``"recorder"`` (default): the recorder's UTC clock (offset and drift of
    :class:`~sim.clock.ClockTruth`) is the boot → UTC link (MAVLink SYSTEM_TIME). In one
    recorder the GNSS is stamped on that boot clock.
  - ``"linked"``: an autopilot whose UTC comes from GPS. SYSTEM_TIME (1 Hz) pairs boot time
    with *true* UTC (plus ``system_time_error_s``), so the boot clock's drift is in the link;
    GPS_RAW_INT ``time_usec`` is the receiver's UTC of the fix (its own clock,
    ``GNSS_UTC_CLOCK_ID``), and each GNSS record is stamped by the recorder when the fix
    arrived (a link GNSS UTC → boot tells the writer when). After each stream's own
    conversion to GPS time the INS → reference relation is offset ``−system_time_error_s``,
    drift 0 (``relation_after_conversion`` in truth.json).

  A separate tlog GNSS file holds UTC from the receiver (t_gps − leap seconds), since a tlog
  cannot hold GPS time.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from ingest import ClockKind, ClockLink, FlightLog, Stream, write_log
from navbase.units import NS_PER_S
from sim.clock import UTC_TO_GPS_NS, ClockTruth
from sim.errors import SimError
from sim.flight import SimFlight

SUFFIX = {"tlog": ".tlog", "dataflash": ".bin", "mcap": ".mcap", "ros1": ".bag", "ros2": "_ros2"}
SUFFIX |= {"rtklib": ".pos", "nmea": ".nmea"}
#: formats that hold a whole flight (INS, IMU and GNSS): the default set
FLIGHT_FORMATS = ("tlog", "dataflash", "mcap", "ros1", "ros2")
#: formats that hold only a GNSS reference (RTKLIB .pos, NMEA 0183): a GNSS file of its own
REFERENCE_FORMATS = ("rtklib", "nmea")
SIM_FORMATS = FLIGHT_FORMATS + REFERENCE_FORMATS
BOOT_CLOCK_ID = "sim:ins_boot"
GNSS_UTC_CLOCK_ID = "sim:gnss_receiver_utc"
AUTOPILOT_UTC_CLOCK_ID = "sim:autopilot_utc"
#: tlog clock layouts (see the module docstring)
TLOG_CLOCKS = ("recorder", "linked")
#: the INS recorder booted this long before its first sample (tlog boot clock)
BOOT_LEAD_S = 600
SYSTEM_TIME_EVERY_S = 1


def file_name(fmt: str, stem: str) -> str:
    if fmt not in SUFFIX:
        raise SimError(f"unknown format {fmt!r}; choose from {', '.join(SIM_FORMATS)}")
    return stem + SUFFIX[fmt]


def boot_epoch_utc_ns(log: FlightLog) -> int:
    """The tlog boot instant on the INS recorder's UTC clock [ns], whole seconds."""
    first = min(int(s.t_ns[0]) for s in (log.ins, log.imu, log.gnss) if s is not None)
    return (first // NS_PER_S - BOOT_LEAD_S) * NS_PER_S


def _on_boot(s: Stream | None, epoch_ns: int) -> Stream | None:
    if s is None:
        return None
    data = s.data.copy()
    data["t_ns"] = data["t_ns"].to_numpy(np.int64) - epoch_ns
    return replace(s, data=data, clock=ClockKind.BOOT, clock_id=BOOT_CLOCK_ID)


def _gps_to_utc(s: Stream) -> Stream:
    data = s.data.copy()
    data["t_ns"] = data["t_gps_ns"].to_numpy(np.int64) - UTC_TO_GPS_NS
    return replace(s, data=data, clock=ClockKind.UTC, clock_id=GNSS_UTC_CLOCK_ID)


def adapt(
    log: FlightLog,
    fmt: str,
    *,
    tlog_clock: str = "recorder",
    clock: ClockTruth | None = None,
    system_time_error_s: float = 0.0,
) -> tuple[FlightLog, dict[str, Any]]:
    """The log as format ``fmt`` can hold it, and a note of the clocks used (for truth.json).

    ``tlog_clock``, ``clock`` (the flight's recorder clock, needed by ``"linked"``) and
    ``system_time_error_s`` (autopilot UTC − true UTC [s]) choose the tlog layout (module
    docstring); other formats ignore them.
    """
    if fmt == "nmea":  # NMEA carries the receiver's UTC
        assert log.gnss is not None
        out = replace(log, ins=None, imu=None, gnss=_gps_to_utc(log.gnss), clock_links=())
        return out, {"clocks": _clocks(out)}
    if fmt == "rtklib":  # a PPK solution file: GPST
        return replace(log, ins=None, imu=None, clock_links=()), {"clocks": _clocks(log)}
    if fmt != "tlog":
        return log, {"clocks": _clocks(log)}
    if tlog_clock not in TLOG_CLOCKS:
        raise SimError(f"unknown tlog clock layout {tlog_clock!r}; choose from {TLOG_CLOCKS}")
    boot_streams = [s for s in (log.ins, log.imu) if s is not None]
    if not boot_streams:  # a GNSS-only tlog: receiver UTC
        assert log.gnss is not None
        out = replace(log, gnss=_gps_to_utc(log.gnss), clock_links=())
        return out, {"clocks": _clocks(out)}
    if tlog_clock == "linked":
        if clock is None:
            raise SimError("the linked tlog layout needs the flight's clock truth")
        return _adapt_linked(log, clock, system_time_error_s)
    epoch = boot_epoch_utc_ns(log)
    t0 = min(int(s.t_ns[0]) for s in boot_streams)
    t1 = max(int(s.t_ns[-1]) for s in boot_streams)
    pts = np.arange(t0 // NS_PER_S, t1 // NS_PER_S + 2, SYSTEM_TIME_EVERY_S) * NS_PER_S
    link = ClockLink(
        BOOT_CLOCK_ID, ClockKind.BOOT, boot_streams[0].clock_id, ClockKind.UTC,
        pts - epoch, pts, "recorder clock (SYSTEM_TIME)", 1000,
    )  # fmt: skip
    gnss = log.gnss
    if gnss is not None:
        same = gnss.clock_id == boot_streams[0].clock_id
        gnss = _on_boot(gnss, epoch) if same else _gps_to_utc(gnss)
    out = replace(
        log,
        ins=_on_boot(log.ins, epoch),
        imu=_on_boot(log.imu, epoch),
        gnss=gnss,
        clock_links=(link,),
    )
    return out, {"clocks": _clocks(out), "boot_epoch_utc_ns": epoch}


def _adapt_linked(
    log: FlightLog, clock: ClockTruth, error_s: float
) -> tuple[FlightLog, dict[str, Any]]:
    """The ``"linked"`` tlog layout (module docstring) of a log with an INS or IMU stream."""
    boot_streams = [s for s in (log.ins, log.imu) if s is not None]
    epoch = boot_epoch_utc_ns(log)
    t0 = min(int(s.t_ns[0]) for s in boot_streams) - epoch
    t1 = max(int(s.t_ns[-1]) for s in boot_streams) - epoch
    boot_pts = np.arange(t0 // NS_PER_S, t1 // NS_PER_S + 2, SYSTEM_TIME_EVERY_S) * NS_PER_S
    utc_pts = clock.true_gps_ns(boot_pts + epoch) - UTC_TO_GPS_NS + round(error_s * NS_PER_S)
    links = [
        ClockLink(
            BOOT_CLOCK_ID, ClockKind.BOOT, AUTOPILOT_UTC_CLOCK_ID, ClockKind.UTC,
            boot_pts, utc_pts, "autopilot UTC (SYSTEM_TIME)", 1000,
        )
    ]  # fmt: skip
    gnss = log.gnss
    if gnss is not None:
        if "t_gps_ns" not in gnss.data.columns:
            raise SimError("the linked tlog layout needs the fixes' GPS time (t_gps_ns)")
        recv_utc = gnss.data["t_gps_ns"].to_numpy(np.int64) - UTC_TO_GPS_NS
        if gnss.clock_id == boot_streams[0].clock_id:  # fixes stamped by the INS recorder
            arrival_boot = gnss.t_ns.astype(np.int64) - epoch
            links.append(
                ClockLink(
                    GNSS_UTC_CLOCK_ID, ClockKind.UTC, BOOT_CLOCK_ID, ClockKind.BOOT,
                    recv_utc, arrival_boot, "GNSS fix arrival", 1000,
                )
            )  # fmt: skip
        data = gnss.data.copy()
        data["t_ns"] = recv_utc
        gnss = replace(gnss, data=data, clock=ClockKind.UTC, clock_id=GNSS_UTC_CLOCK_ID)
    out = replace(
        log,
        ins=_on_boot(log.ins, epoch),
        imu=_on_boot(log.imu, epoch),
        gnss=gnss,
        clock_links=tuple(links),
    )
    note: dict[str, Any] = {
        "clocks": _clocks(out),
        "boot_epoch_utc_ns": epoch,
        "tlog_clock": "linked",
        "system_time_error_s": error_s,
        "relation_after_conversion": {"offset_s": -error_s, "drift_ppm": 0.0},
    }
    return out, note


def _clocks(log: FlightLog) -> dict[str, str]:
    return {
        str(s.role): f"{s.clock.value}:{s.clock_id}"
        for s in (log.ins, log.imu, log.gnss)
        if s is not None
    }


def _without_imu(log: FlightLog) -> FlightLog:
    return replace(log, imu=None)


def write_flight(
    flight: SimFlight,
    out_dir: Path | str,
    formats: Sequence[str] = FLIGHT_FORMATS,
    split: bool = False,
    *,
    stem: str = "flight",
    imu: bool = True,
    gnss_formats: Sequence[str] | None = None,
    truth: bool = True,
    on_file: Callable[[Path], None] | None = None,
    tlog_clock: str = "recorder",
    system_time_error_s: float = 0.0,
) -> list[Path]:
    """Write ``flight`` in each of ``formats`` into ``out_dir``; return the paths written.

    ``split``: INS (+ IMU) and GNSS in two files per format; ``gnss_formats`` (same length as
    ``formats``) then chooses the GNSS file's format for each, e.g. an INS .bin with a GNSS
    .mcap. ``imu=False`` leaves the raw IMU stream out (small sample files). ``tlog_clock``
    (``"recorder"`` or ``"linked"``) and ``system_time_error_s`` choose the tlog clock layout
    (module docstring).
    """
    out = Path(out_dir)
    jobs = plan_files(flight, formats, split, stem=stem, imu=imu, gnss_formats=gnss_formats)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    files: dict[str, Any] = {}
    for fmt, name, log in jobs:
        path = out / name
        adapted, note = adapt(
            log,
            fmt,
            tlog_clock=tlog_clock,
            clock=flight.truth.clock,
            system_time_error_s=system_time_error_s,
        )
        write_log(adapted, path, fmt)
        files[path.name] = {"format": fmt, **note}
        written.append(path)
        if on_file is not None:
            on_file(path)
    if truth:
        paths = flight.truth.write(out, extra={"files": files})
        written += paths
        if on_file is not None:
            for p in paths:
                on_file(p)
    return written


def plan_files(
    flight: SimFlight,
    formats: Sequence[str] = FLIGHT_FORMATS,
    split: bool = False,
    *,
    stem: str = "flight",
    imu: bool = True,
    gnss_formats: Sequence[str] | None = None,
) -> list[tuple[str, str, FlightLog]]:
    """(format, file name, log before adaptation) of each file :func:`write_flight` writes."""
    bad = [f for f in [*formats, *(gnss_formats or ())] if f not in SIM_FORMATS]
    if bad:
        raise SimError(f"unknown format(s) {', '.join(bad)}; choose from {', '.join(SIM_FORMATS)}")
    if split and any(f in REFERENCE_FORMATS for f in formats):
        raise SimError(
            f"{', '.join(REFERENCE_FORMATS)} hold only a GNSS reference: with split, name them "
            "as GNSS formats (--gnss-formats)"
        )
    if gnss_formats is not None and len(gnss_formats) != len(formats):
        raise SimError("gnss_formats must name one GNSS format per INS format")
    jobs: list[tuple[str, str, FlightLog]] = []
    for i, fmt in enumerate(formats):
        if split:
            ins_log = flight.ins_log if imu else _without_imu(flight.ins_log)
            jobs.append((fmt, file_name(fmt, f"{stem}_ins"), ins_log))
            g_fmt = gnss_formats[i] if gnss_formats is not None else fmt
            jobs.append((g_fmt, file_name(g_fmt, f"{stem}_gnss"), flight.gnss_log))
        elif fmt in REFERENCE_FORMATS:  # a reference-only file beside the others
            jobs.append((fmt, file_name(fmt, stem), flight.gnss_log))
        else:
            log = flight.combined_log if imu else _without_imu(flight.combined_log)
            jobs.append((fmt, file_name(fmt, stem), log))
    seen: set[str] = set()
    unique = []
    for job in jobs:
        if job[1] not in seen:
            seen.add(job[1])
            unique.append(job)
    return unique
