"""JSON-Schema definitions of the JSON-encoded MCAP channels navcert writes and reads.

Embedded verbatim (``jsonschema`` encoding) in the MCAP Schema records written by
:func:`ingest.ros.write.mcapfile.write` with ``encoding="json"``, and documented in
``docs/mcap_json_schema.md``. ``foxglove.LocationFix`` follows Foxglove's schema plus one
navcert extension, ``fix_type`` (MAVLink GPS_FIX_TYPE numbering).
"""

from __future__ import annotations

import json
from typing import Any

_TIME = {
    "type": "object",
    "title": "time",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
    },
    "required": ["sec", "nsec"],
}


def _vec(n: int, desc: str) -> dict[str, Any]:
    return {
        "type": "array",
        "items": {"type": ["number", "null"]},
        "minItems": n,
        "maxItems": n,
        "description": desc,
    }


SCHEMAS: dict[str, dict[str, Any]] = {
    "navcert.InsSolution": {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "navcert.InsSolution",
        "description": "INS navigation solution; NED navigation frame, FRD body frame, SI units",
        "type": "object",
        "properties": {
            "timestamp": {**_TIME, "description": "sample time (sec, nsec); clock in metadata"},
            "lat_deg": {"type": "number", "description": "geodetic latitude, deg (WGS-84)"},
            "lon_deg": {"type": "number", "description": "longitude, deg (WGS-84)"},
            "alt_m": {"type": "number", "description": "altitude above the WGS-84 ellipsoid, m"},
            "vel_ned_mps": _vec(3, "velocity north, east, down, m/s"),
            "q_nb_wxyz": _vec(4, "attitude quaternion of C_nb (FRD body -> NED), scalar first"),
            "rpy_rad": _vec(3, "roll, pitch, yaw (aerospace 3-2-1), rad"),
            "fsp_b_mps2": _vec(3, "specific force in body FRD, m/s^2"),
            "rate_b_radps": _vec(3, "angular rate in body FRD, rad/s"),
            "gps_time": {**_TIME, "description": "GPS time of the sample (since 1980-01-06)"},
        },
        "required": ["timestamp"],
    },
    "navcert.Imu": {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "navcert.Imu",
        "description": "raw IMU sample in body FRD, SI units",
        "type": "object",
        "properties": {
            "timestamp": _TIME,
            "gyro_b_radps": _vec(3, "angular rate, body FRD, rad/s"),
            "accel_b_mps2": _vec(3, "specific force (accelerometer), body FRD, m/s^2"),
        },
        "required": ["timestamp", "gyro_b_radps", "accel_b_mps2"],
    },
    "navcert.GnssVelocity": {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "navcert.GnssVelocity",
        "description": "GNSS receiver velocity in NED with its reported 1-sigma accuracy",
        "type": "object",
        "properties": {
            "timestamp": _TIME,
            "vel_ned_mps": _vec(3, "velocity north, east, down, m/s"),
            "sigma_vel_mps": {"type": "number", "description": "1-sigma per-axis speed accuracy"},
        },
        "required": ["timestamp", "vel_ned_mps"],
    },
    "foxglove.LocationFix": {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "foxglove.LocationFix",
        "description": "A navigation satellite fix (Foxglove schema + navcert fix_type)",
        "type": "object",
        "properties": {
            "timestamp": _TIME,
            "frame_id": {"type": "string"},
            "latitude": {"type": "number", "description": "deg, WGS-84"},
            "longitude": {"type": "number", "description": "deg, WGS-84"},
            "altitude": {"type": "number", "description": "m above the WGS-84 ellipsoid"},
            "position_covariance": {
                "type": "array",
                "items": {"type": "number"},
                "minItems": 9,
                "maxItems": 9,
                "description": "ENU position covariance, m^2, row-major",
            },
            "position_covariance_type": {
                "type": "integer",
                "description": "0 unknown, 1 approximated, 2 diagonal known, 3 known",
            },
            "fix_type": {
                "type": "integer",
                "minimum": 0,
                "maximum": 6,
                "description": "navcert extension: MAVLink GPS_FIX_TYPE (3 = 3-D, 6 = RTK fixed)",
            },
            "num_sats": {"type": "integer", "description": "navcert extension: satellites used"},
            "hdop": {"type": "number", "description": "navcert extension: HDOP"},
            "gps_time": {
                **_TIME,
                "description": "navcert extension: GPS time of the fix (since 1980-01-06)",
            },
        },
        "required": ["timestamp", "latitude", "longitude", "altitude"],
    },
}


def schema_bytes(name: str) -> bytes:
    """The JSON-Schema text (UTF-8) of ``name``."""
    return json.dumps(SCHEMAS[name], indent=1, sort_keys=True).encode()
