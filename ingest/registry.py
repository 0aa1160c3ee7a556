"""One façade over the per-format readers and writers; formats recognised by content.

Each format lives in one module that exposes the :class:`FormatModule` interface:
``FORMAT`` (its name), ``sniff(path, head) -> bool``, ``read(path, roles) -> FlightLog``
and ``write(log, path) -> None``. The table :data:`FORMAT_MODULES` names them; modules are
imported on first use so that reading a ``.bin`` never imports the ROS stack.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, cast

from ingest.errors import EmptyLogError, IngestError, UnhandledDamageError, UnsupportedFormatError
from ingest.flightlog import FlightLog, Role

#: format name -> module implementing it. Order is the sniffing order.
FORMAT_MODULES: dict[str, str] = {
    "dataflash": "ingest.dataflash",
    "tlog": "ingest.tlog",
    "ros1": "ingest.ros1",
    "ros2": "ingest.ros2",
    "mcap": "ingest.mcapfile",
    "ulog": "ingest.ulog",
    "rtklib": "ingest.rtklib",
    "nmea": "ingest.nmea",
}
FORMATS = tuple(FORMAT_MODULES)

HEAD_BYTES = 64


@dataclass(frozen=True, slots=True)
class RoleOverrides:
    """User choices of which messages/topics feed each role; ``None`` keeps the format default.

    For DataFlash/tlog the names are message types (``"XKF1"``, ``"GPS2_RAW"``); for ROS and
    MCAP they are topics (``"/fix"``). Several names may form one role (a ROS INS assembled
    from a NavSatFix, an Odometry and an Imu topic).
    """

    ins: tuple[str, ...] | None = None
    gnss: tuple[str, ...] | None = None
    imu: tuple[str, ...] | None = None

    def for_role(self, role: Role) -> tuple[str, ...] | None:
        return {Role.INS: self.ins, Role.GNSS: self.gnss, Role.IMU: self.imu}[role]


class FormatModule(Protocol):
    """What each format module provides (see module docstring)."""

    FORMAT: str

    def sniff(self, path: Path, head: bytes) -> bool: ...

    def read(self, path: Path, roles: RoleOverrides) -> FlightLog: ...

    def write(self, log: FlightLog, path: Path) -> None: ...


def _module(fmt: str) -> FormatModule:
    try:
        name = FORMAT_MODULES[fmt]
    except KeyError:
        raise UnsupportedFormatError(
            fmt, f"unknown format name; choose one of {', '.join(FORMATS)}"
        ) from None
    return cast(FormatModule, importlib.import_module(name))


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
        if _module(fmt).sniff(path, head):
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
        return _module(fmt).read(path, roles or RoleOverrides())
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
    _module(fmt).write(log, Path(path))


def writer(fmt: str) -> Callable[[FlightLog, Path], None]:
    return _module(fmt).write
