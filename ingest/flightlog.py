"""The canonical, unit-named form every reader produces: :class:`FlightLog`.

A FlightLog holds up to three streams (``ins``, ``gnss``, ``imu``), each a
:class:`Stream`: a pandas DataFrame whose columns carry their unit and frame in their
name (see :mod:`ingest` for the conventions and the column tables below), plus the clock
the ``t_ns`` column is on. Relations between clocks found in the log (e.g. ArduPilot boot
time ↔ GPS week/ms, MAVLink boot time ↔ UNIX time) travel as :class:`ClockLink` so that
``align`` can put every stream on GPS time without assuming anything.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from enum import StrEnum
from typing import TYPE_CHECKING

import numpy as np

from ingest.errors import IngestWarning

if TYPE_CHECKING:  # pandas only in annotations: not imported at start-up
    import pandas as pd


class ClockKind(StrEnum):
    """Which clock a ``t_ns`` column is on."""

    BOOT = "boot"  # vehicle/recorder boot clock, ns since power-up
    GPS = "gps"  # GPS time, ns since 1980-01-06T00:00:00 GPS (no leap seconds)
    UTC = "utc"  # UNIX time, ns since 1970-01-01T00:00:00 UTC (POSIX, leap seconds not counted)
    ROS = "ros"  # ROS header stamps; UNIX-like (UTC) unless the user declares otherwise
    RECORDER = "recorder"  # a logging computer's wall clock (e.g. tlog timestamps), UNIX-like


class Role(StrEnum):
    """What a stream is used for."""

    INS = "ins"
    GNSS = "gnss"
    IMU = "imu"


# ---- canonical columns ---------------------------------------------------------------------
# Every stream has T_NS (int64, strictly increasing after ingest's clean-up). Optional columns
# are present only when the log has the quantity; absent values inside a present column are NaN.

T_NS = "t_ns"
#: GPS time of the sample (ns since the GPS epoch) where the record itself carries GPS week/ms:
#: int64 when every record has it, else pandas' nullable ``Int64`` with ``<NA>`` where a record
#: has none (e.g. GPS week 0 before the first fix).
T_GPS_NS = "t_gps_ns"

INS_REQUIRED = ("t_ns", "lat_deg", "lon_deg", "alt_m")
INS_OPTIONAL = (
    "vel_n_mps",
    "vel_e_mps",
    "vel_d_mps",
    "roll_rad",
    "pitch_rad",
    "yaw_rad",
    # attitude quaternion of C_nb (body FRD -> NED), scalar first; preferred over Euler angles
    "q_nb_w",
    "q_nb_x",
    "q_nb_y",
    "q_nb_z",
    # specific force and angular rate in body FRD, where the INS logs them
    "fsp_b_x_mps2",
    "fsp_b_y_mps2",
    "fsp_b_z_mps2",
    "rate_b_x_radps",
    "rate_b_y_radps",
    "rate_b_z_radps",
    "t_gps_ns",
)

GNSS_REQUIRED = ("t_ns", "lat_deg", "lon_deg", "alt_m", "fix_type")
GNSS_OPTIONAL = (
    "vel_n_mps",
    "vel_e_mps",
    "vel_d_mps",
    "sigma_h_m",  # reported 1-sigma horizontal position accuracy
    "sigma_v_m",  # reported 1-sigma vertical position accuracy
    "sigma_vel_mps",  # reported 1-sigma speed accuracy
    "num_sats",
    "hdop",
    "t_gps_ns",
)

IMU_REQUIRED = (
    "t_ns",
    "gyro_b_x_radps",
    "gyro_b_y_radps",
    "gyro_b_z_radps",
    "accel_b_x_mps2",
    "accel_b_y_mps2",
    "accel_b_z_mps2",
)
IMU_OPTIONAL: tuple[str, ...] = ()

REQUIRED: Mapping[Role, tuple[str, ...]] = {
    Role.INS: INS_REQUIRED,
    Role.GNSS: GNSS_REQUIRED,
    Role.IMU: IMU_REQUIRED,
}
OPTIONAL: Mapping[Role, tuple[str, ...]] = {
    Role.INS: INS_OPTIONAL,
    Role.GNSS: GNSS_OPTIONAL,
    Role.IMU: IMU_OPTIONAL,
}

#: MAVLink GPS_FIX_TYPE numbering, used for ``fix_type`` in every format.
FIX_NONE = 0
FIX_NO_FIX = 1
FIX_2D = 2
FIX_3D = 3
FIX_DGPS = 4
FIX_RTK_FLOAT = 5
FIX_RTK_FIXED = 6


#: :attr:`Stream.resolution` keys of a horizontal velocity logged in polar form: the LSB of the
#: ground speed [m/s] and of the course over ground [deg] (MAVLink GPS_RAW_INT ``vel`` cm/s and
#: ``cog`` cdeg: 0.04 m/s across track at 230 m/s)
RES_GROUND_SPEED_MPS = "ground_speed_mps"
RES_COURSE_DEG = "course_deg"


class AltitudeDatum(StrEnum):
    """What ``alt_m`` is measured from."""

    ELLIPSOID = "wgs84_ellipsoid"
    MSL = "msl"
    UNKNOWN = "unknown"


@dataclass(frozen=True, slots=True)
class Stream:
    """One canonical stream: columns in ``data`` and the clock its ``t_ns`` is on.

    ``clock_id`` names the physical clock (e.g. ``"<file>:boot"``), so that two streams on
    the same clock are known to need no clock estimation between them. ``source`` is the
    vendor message(s) or topic(s) it came from, e.g. ``"XKF1+XKQ"`` or ``"/fix"``.

    ``resolution``: the least significant bit of each column the log stores as a scaled
    integer, in the column's own unit (``lat_deg``: 1e-7 deg, ``alt_m``: 1e-3 m,
    ``vel_n_mps``: 0.01 m/s), or, for a horizontal velocity logged as ground speed and course,
    under :data:`RES_GROUND_SPEED_MPS` and :data:`RES_COURSE_DEG` (``vel_n_mps``/``vel_e_mps``
    were formed from them). Columns not named are floats (no quantisation known). ``align``
    adds the uniform quantisation variance LSB²/12 of both streams to the measurement σ.
    """

    role: Role
    data: pd.DataFrame
    clock: ClockKind
    clock_id: str
    source: str
    alt_datum: AltitudeDatum = AltitudeDatum.UNKNOWN
    resolution: Mapping[str, float] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.data)

    @property
    def t_ns(self) -> np.ndarray:
        """Sample times, int64 ns on :attr:`clock`, shape (n,)."""
        return self.data[T_NS].to_numpy(dtype=np.int64)

    @property
    def duration_s(self) -> float:
        if len(self.data) < 2:
            return 0.0
        t = self.t_ns
        return float(t[-1] - t[0]) / 1e9

    @property
    def rate_hz(self) -> float:
        """Mean sample rate over the stream, 0 for fewer than two samples."""
        d = self.duration_s
        return (len(self.data) - 1) / d if d > 0 else 0.0

    def has(self, *columns: str) -> bool:
        """True when every named column is present and not all-NaN."""
        for c in columns:
            if c not in self.data.columns:
                return False
            col = self.data[c]
            if col.dtype.kind == "f" and bool(col.isna().all()):
                return False
        return True


@dataclass(frozen=True, slots=True)
class ClockLink:
    """Matched instants of two clocks found in a log (e.g. GPS messages with TimeUS and GWk/GMS).

    ``t_from_ns[i]`` on clock ``from_id`` is the same instant as ``t_to_ns[i]`` on ``to_id``,
    to within the stated ``resolution_ns`` of the record. Arrays are int64, shape (n,).
    """

    from_id: str
    from_clock: ClockKind
    to_id: str
    to_clock: ClockKind
    t_from_ns: np.ndarray
    t_to_ns: np.ndarray
    source: str
    resolution_ns: int = 1_000_000


@dataclass(frozen=True, slots=True)
class SourceInfo:
    """Inventory of one input file."""

    path: str
    format: str  # one of "tlog", "dataflash", "mcap", "ros1", "ros2"
    size_bytes: int
    duration_s: float
    messages: Mapping[str, int]  # message type or topic -> count
    roles: Mapping[str, str] = field(default_factory=dict)  # role -> messages/topics used
    ignored: tuple[str, ...] = ()  # message types / topics present but not used
    sha256: str = ""
    details: Mapping[str, str] = field(default_factory=dict)  # e.g. vehicle, firmware, profile


@dataclass(frozen=True, slots=True)
class FlightLog:
    """Everything navcert needs from one flight's recordings, in canonical form."""

    ins: Stream | None
    gnss: Stream | None
    imu: Stream | None
    sources: tuple[SourceInfo, ...]
    clock_links: tuple[ClockLink, ...] = ()
    warnings: tuple[IngestWarning, ...] = ()

    def stream(self, role: Role) -> Stream | None:
        return {Role.INS: self.ins, Role.GNSS: self.gnss, Role.IMU: self.imu}[role]

    def merged_with(self, other: FlightLog) -> FlightLog:
        """This log's INS/IMU with ``other``'s GNSS (two files); inventories, warnings joined."""
        return replace(
            self,
            gnss=other.gnss,
            sources=self.sources + other.sources,
            clock_links=self.clock_links + other.clock_links,
            warnings=self.warnings + other.warnings,
        )
