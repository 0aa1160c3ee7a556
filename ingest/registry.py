"""One façade over the per-format readers and writers; formats recognised by content.

Each format has a reader module (:class:`Reader`: ``FORMAT``, ``sniff(path, head) -> bool``
and ``read(path, roles) -> FlightLog``) in its family's subpackage, and, unless it is
read-only, a writer module (:class:`Writer`: ``write(log, path) -> None``) in that
family's ``write`` subpackage. The tables :data:`READERS` and :data:`WRITERS` name them;
modules are imported on first use, so that reading a ``.bin`` never imports the ROS stack
and reading never imports a writer. Readers take :class:`~ingest.roles.RoleOverrides` from
the leaf module :mod:`ingest.roles` and never import this one.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from pathlib import Path
from typing import Protocol, cast

from ingest.errors import EmptyLogError, IngestError, UnhandledDamageError, UnsupportedFormatError
from ingest.flightlog import FlightLog
from ingest.roles import RoleOverrides

#: format name -> module reading it. Order is the sniffing order.
READERS: dict[str, str] = {
    "dataflash": "ingest.ardupilot.dataflash",
    "tlog": "ingest.mavlink.tlog",
    "ros1": "ingest.ros.bag1",
    "ros2": "ingest.ros.bag2",
    "mcap": "ingest.ros.mcapfile",
    "ulog": "ingest.px4.ulog",
    "rtklib": "ingest.text.rtklib",
    "nmea": "ingest.text.nmea",
}
#: format name -> module writing it; a format without one is read-only
WRITERS: dict[str, str] = {
    "dataflash": "ingest.ardupilot.write.dataflash",
    "tlog": "ingest.mavlink.write.tlog",
    "ros1": "ingest.ros.write.bag1",
    "ros2": "ingest.ros.write.bag2",
    "mcap": "ingest.ros.write.mcapfile",
    "rtklib": "ingest.text.write.rtklib",
    "nmea": "ingest.text.write.nmea",
}
#: why a read-only format has no writer
READ_ONLY = {"ulog": "writing PX4 ULog is not supported (read-only format)"}
FORMATS = tuple(READERS)

HEAD_BYTES = 64


class Reader(Protocol):
    """What each reader module provides (see module docstring)."""

    FORMAT: str

    def sniff(self, path: Path, head: bytes) -> bool: ...

    def read(self, path: Path, roles: RoleOverrides) -> FlightLog: ...


class Writer(Protocol):
    """What each writer module provides (see module docstring)."""

    def write(self, log: FlightLog, path: Path) -> None: ...


def _unknown(fmt: str) -> UnsupportedFormatError:
    return UnsupportedFormatError(fmt, f"unknown format name; choose one of {', '.join(FORMATS)}")


def _reader(fmt: str) -> Reader:
    try:
        name = READERS[fmt]
    except KeyError:
        raise _unknown(fmt) from None
    return cast(Reader, importlib.import_module(name))


def _writer(fmt: str) -> Writer | None:
    """The writer module of ``fmt``; None for a read-only format."""
    if fmt not in READERS:
        raise _unknown(fmt)
    name = WRITERS.get(fmt)
    return None if name is None else cast(Writer, importlib.import_module(name))


def _head(path: Path) -> bytes:
    if path.is_dir():
        return b""
    with path.open("rb") as fh:
        return fh.read(HEAD_BYTES)


def detect_format(path: Path | str) -> str:
    """Name the format of ``path`` (a file, or a ROS 2 bag directory) from its content."""
    path = Path(path)
    if not path.exists():
        raise IngestError(path, "no such file or directory")
    if path.is_file() and path.stat().st_size == 0:
        raise EmptyLogError(path, "file is empty (0 bytes)")
    head = _head(path)
    for fmt in FORMATS:
        if _reader(fmt).sniff(path, head):
            return fmt
    # (the file's bytes are not quoted: an error message may end in a catalog or a log)
    raise UnsupportedFormatError(
        path,
        f"content matches no supported format ({', '.join(FORMATS)}) "
        f"({path.stat().st_size if path.is_file() else 0} bytes)",
    )


def read_log(
    path: Path | str, roles: RoleOverrides | None = None, *, fmt: str | None = None
) -> FlightLog:
    """Read one file (or ROS 2 bag directory) into a :class:`FlightLog`.

    Every failure is an :class:`IngestError` naming the file; an exception a reader did not
    expect is wrapped as :class:`UnhandledDamageError` (its cause kept) rather than escaping.
    """
    path = Path(path)
    fmt = fmt or detect_format(path)
    try:
        return _reader(fmt).read(path, roles or RoleOverrides())
    except (IngestError, KeyboardInterrupt):
        raise
    except (MemoryError, RecursionError, Exception) as err:
        raise UnhandledDamageError(path, err) from err


def load_flight(
    ins_path: Path | str,
    gnss_path: Path | str | None = None,
    *,
    ins_roles: RoleOverrides | None = None,
    gnss_roles: RoleOverrides | None = None,
) -> FlightLog:
    """INS (and IMU) from ``ins_path``; GNSS from ``gnss_path`` when given, else the same file."""
    log = read_log(ins_path, ins_roles)
    if gnss_path is None or Path(gnss_path) == Path(ins_path):
        return log
    return log.merged_with(read_log(gnss_path, gnss_roles))


def write_log(log: FlightLog, path: Path | str, fmt: str) -> None:
    """Write ``log``'s streams to ``path`` in format ``fmt`` (its reader reads it back)."""
    writer(fmt)(log, Path(path))


def writer(fmt: str) -> Callable[[FlightLog, Path], None]:
    """The ``write(log, path)`` of format ``fmt`` (for a read-only format, one that raises
    :class:`UnsupportedFormatError` naming the path)."""
    module = _writer(fmt)
    if module is not None:
        return module.write

    def read_only(log: FlightLog, path: Path) -> None:
        raise UnsupportedFormatError(path, READ_ONLY[fmt])

    return read_only
