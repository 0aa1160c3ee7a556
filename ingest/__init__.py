"""ingest — read INS and GNSS-reference recordings into one canonical :class:`FlightLog`.

Conventions (written once here; every stage follows them)
---------------------------------------------------------
Frames
    ``n``  local navigation frame NED (x north, y east, z down) at the current position.
    ``b``  body frame FRD (x forward, y right, z down).
    ``e``  ECEF (WGS-84).
    ``C_nb`` rotates body vectors into NED: ``v_n = C_nb @ v_b``. Quaternions ``q_nb`` are
    scalar first ``(w, x, y, z)`` and represent the same rotation. Euler angles are the
    aerospace 3-2-1 sequence (yaw about z, then pitch about y, then roll about x).
    ROS data (REP-103/REP-145: ENU navigation frame, FLU body frame) are converted to
    NED/FRD in one place, :mod:`ingest.ros.convert`.
Units
    SI inside: m, m/s, m/s², rad, rad/s; latitude/longitude in degrees (``lat_deg``,
    ``lon_deg``) because that is how every log stores them. The unit and frame are in every
    column name: ``vel_n_mps``, ``fsp_b_x_mps2`` (specific force, body x), ``gyro_b_z_radps``.
    Conversions are named constants in :mod:`ingest.units`.
Time
    int64 nanoseconds only, and the clock is named (:class:`ClockKind`): ``t_ns`` on the
    stream's own clock, ``t_gps_ns`` on GPS time where the record carries GPS week/ms.
    Leap seconds are applied only when converting to or from UTC (``align``).
Signs
    Errors are "INS minus reference". Accuracies (``sigma_*``) are 1-sigma.

Public face: :func:`read_log`, :func:`load_flight`, :func:`detect_format`,
:func:`write_log`, the record types and the error hierarchy.

Layout
------
One subpackage per format family, each reader apart from its writer:

* :mod:`ingest.ardupilot` — DataFlash ``.bin``; :mod:`ingest.mavlink` — MAVLink ``.tlog``;
  :mod:`ingest.ros` — ROS 1 bags, ROS 2 bags and MCAP, over one container pipeline;
  :mod:`ingest.px4` — ULog (read only); :mod:`ingest.text` — NMEA 0183 and RTKLIB ``.pos``.
* In each, the reader module of a format (``FORMAT``, ``sniff``, ``read``) and the helpers
  it shares with the writer; the writer (``write``) in the family's ``write`` subpackage,
  which no reader imports.
* Shared by every family: :mod:`ingest.flightlog` (the record types), :mod:`ingest.roles`
  (:class:`RoleOverrides`), :mod:`ingest.errors`, :mod:`ingest.cleanup` (stream
  validation), :mod:`ingest.provenance`, :mod:`ingest.decompress`, :mod:`ingest.units`.
* :mod:`ingest.registry` names every reader and writer module and imports one on first use;
  the readers never import it back.
"""

from typing import TYPE_CHECKING

from ingest.errors import (
    CorruptRecordError,
    EmptyLogError,
    IngestError,
    IngestWarning,
    MissingStreamError,
    NavcertError,
    RoleSelectionError,
    UnhandledDamageError,
    UnsupportedFormatError,
    WarningKind,
)
from navbase.lazy import lazy_face

if TYPE_CHECKING:  # (the errors are imported eagerly above)
    from ingest.flightlog import (
        FIX_2D,
        FIX_3D,
        FIX_DGPS,
        FIX_NO_FIX,
        FIX_NONE,
        FIX_RTK_FIXED,
        FIX_RTK_FLOAT,
        RES_COURSE_DEG,
        RES_GROUND_SPEED_MPS,
        T_GPS_NS,
        AltitudeDatum,
        ClockKind,
        ClockLink,
        FlightLog,
        Role,
        SourceInfo,
        Stream,
    )
    from ingest.registry import (
        FORMATS,
        detect_format,
        load_flight,
        read_log,
        write_log,
    )
    from ingest.roles import RoleOverrides

#: public name -> the module that defines it (imported on first use: navbase.lazy)
_WHERE = {
    "FIX_2D": "ingest.flightlog",
    "FIX_3D": "ingest.flightlog",
    "FIX_DGPS": "ingest.flightlog",
    "FIX_NONE": "ingest.flightlog",
    "FIX_NO_FIX": "ingest.flightlog",
    "FIX_RTK_FIXED": "ingest.flightlog",
    "FIX_RTK_FLOAT": "ingest.flightlog",
    "RES_COURSE_DEG": "ingest.flightlog",
    "RES_GROUND_SPEED_MPS": "ingest.flightlog",
    "T_GPS_NS": "ingest.flightlog",
    "AltitudeDatum": "ingest.flightlog",
    "ClockKind": "ingest.flightlog",
    "ClockLink": "ingest.flightlog",
    "FlightLog": "ingest.flightlog",
    "Role": "ingest.flightlog",
    "SourceInfo": "ingest.flightlog",
    "Stream": "ingest.flightlog",
    "FORMATS": "ingest.registry",
    "RoleOverrides": "ingest.roles",
    "detect_format": "ingest.registry",
    "load_flight": "ingest.registry",
    "read_log": "ingest.registry",
    "write_log": "ingest.registry",
}
__getattr__, __dir__ = lazy_face("ingest", _WHERE, globals())

__all__ = [
    "FIX_2D",
    "FIX_3D",
    "FIX_DGPS",
    "FIX_NONE",
    "FIX_NO_FIX",
    "FIX_RTK_FIXED",
    "FIX_RTK_FLOAT",
    "FORMATS",
    "RES_COURSE_DEG",
    "RES_GROUND_SPEED_MPS",
    "T_GPS_NS",
    "AltitudeDatum",
    "ClockKind",
    "ClockLink",
    "CorruptRecordError",
    "EmptyLogError",
    "FlightLog",
    "IngestError",
    "IngestWarning",
    "MissingStreamError",
    "NavcertError",
    "Role",
    "RoleOverrides",
    "RoleSelectionError",
    "SourceInfo",
    "Stream",
    "UnhandledDamageError",
    "UnsupportedFormatError",
    "WarningKind",
    "detect_format",
    "load_flight",
    "read_log",
    "write_log",
]
