"""FlightLog → JSON-encoded MCAP messages (navcert and Foxglove schemas), per topic.

Topics: ``/ins/solution`` ``navcert.InsSolution``, ``/gnss/fix`` ``foxglove.LocationFix``
(+ navcert extensions ``fix_type``, ``num_sats``, ``hdop``, ``gps_time``), ``/gnss/velocity``
``navcert.GnssVelocity``, ``/imu/data`` ``navcert.Imu``; see ``docs/mcap_json_schema.md``.
Missing values are omitted or ``null`` (JSON has no NaN).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
from rosbags.typesys.store import Typestore

from ingest.flightlog import FlightLog
from ingest.ros.fields import J_GNSS_VEL, J_IMU, J_INS, J_LOCATION_FIX
from ingest.ros.write.encode import (
    ACCEL,
    FRAME_GNSS,
    FSP,
    GYRO,
    RATE,
    VEL,
    OutTopic,
    column,
    columns,
    has_columns,
    has_gps_times,
    optional_columns,
)


def _ts(t_ns: int) -> dict[str, int]:
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _arr(v: np.ndarray) -> list[float | None] | None:
    return [_num(x) for x in v] if np.isfinite(v).any() else None


def _json_topic(
    topic: str, schema: str, t: np.ndarray, row_of: Callable[[int], dict[str, Any]]
) -> OutTopic:
    def make(_: Typestore | None, rows: range | None = None) -> Iterator[Any]:
        for i in range(len(t)) if rows is None else rows:
            obj = {"timestamp": _ts(t[i]), **{k: v for k, v in row_of(i).items() if v is not None}}
            yield json.dumps(obj, separators=(",", ":"), allow_nan=False).encode()

    return OutTopic(topic, schema, t, make)


def json_topics(log: FlightLog) -> list[OutTopic]:
    """The JSON-encoded topics (see module doc and docs/mcap_json_schema.md) for ``log``."""
    out: list[OutTopic] = []
    if (s := log.ins) is not None:
        ipos = columns(s, ["lat_deg", "lon_deg", "alt_m"])
        vel = columns(s, VEL)
        qcols = [f"q_nb_{c}" for c in "wxyz"]
        q = columns(s, qcols) if has_columns(s, qcols) else None
        rpy = optional_columns(s, ["roll_rad", "pitch_rad", "yaw_rad"])
        fsp, rate = columns(s, FSP), columns(s, RATE)
        ins_gps = s.data["t_gps_ns"].to_numpy(np.int64) if has_gps_times(s) else None

        def ins_row(i: int) -> dict[str, Any]:
            return {
                "gps_time": _ts(ins_gps[i]) if ins_gps is not None else None,
                "lat_deg": _num(ipos[i, 0]),
                "lon_deg": _num(ipos[i, 1]),
                "alt_m": _num(ipos[i, 2]),
                "vel_ned_mps": _arr(vel[i]),
                "q_nb_wxyz": _arr(q[i]) if q is not None else None,
                "rpy_rad": _arr(rpy[i]) if rpy is not None else None,
                "fsp_b_mps2": _arr(fsp[i]),
                "rate_b_radps": _arr(rate[i]),
            }

        out.append(_json_topic("/ins/solution", J_INS, s.t_ns, ins_row))
    if (s := log.gnss) is not None:
        g = s
        pos = columns(g, ["lat_deg", "lon_deg", "alt_m"])
        fix = g.data["fix_type"].to_numpy()
        sh, sv = column(g, "sigma_h_m"), column(g, "sigma_v_m")
        sats, hdop = column(g, "num_sats"), column(g, "hdop")
        g_gps = g.data["t_gps_ns"].to_numpy(np.int64) if has_gps_times(g) else None

        def fix_row(i: int) -> dict[str, Any]:
            known = math.isfinite(sh[i]) and math.isfinite(sv[i])
            cov = [0.0] * 9
            if known:
                cov[0] = cov[4] = float(sh[i]) ** 2
                cov[8] = float(sv[i]) ** 2
            return {
                "frame_id": FRAME_GNSS,
                "latitude": _num(pos[i, 0]),
                "longitude": _num(pos[i, 1]),
                "altitude": _num(pos[i, 2]),
                "position_covariance": cov,
                "position_covariance_type": 2 if known else 0,
                "fix_type": int(fix[i]),
                "num_sats": int(sats[i]) if math.isfinite(sats[i]) else None,
                "hdop": _num(hdop[i]),
                "gps_time": _ts(g_gps[i]) if g_gps is not None else None,
            }

        out.append(_json_topic("/gnss/fix", J_LOCATION_FIX, g.t_ns, fix_row))
        if has_columns(g, VEL):
            gv, gs = columns(g, VEL), column(g, "sigma_vel_mps")

            def vel_row(i: int) -> dict[str, Any]:
                return {"vel_ned_mps": _arr(gv[i]), "sigma_vel_mps": _num(gs[i])}

            out.append(_json_topic("/gnss/velocity", J_GNSS_VEL, g.t_ns, vel_row))
    if (s := log.imu) is not None:
        gyro, acc = columns(s, GYRO), columns(s, ACCEL)

        def imu_row(i: int) -> dict[str, Any]:
            return {"gyro_b_radps": _arr(gyro[i]), "accel_b_mps2": _arr(acc[i])}

        out.append(_json_topic("/imu/data", J_IMU, s.t_ns, imu_row))
    return out
