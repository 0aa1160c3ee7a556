"""Check that a log file decodes to the simulated streams, within each format's quantisation.

:func:`compare_logs` matches the streams of the expected (simulated, format-adapted) log and
the decoded one column by column and returns the largest absolute difference of each; the
:data:`TOLERANCES` table states what each format is allowed (its documented quantisation,
with a margin) and :func:`mismatches` lists what exceeds it. Columns a format cannot hold
(:data:`NOT_STORED`) are skipped.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd

from ingest import FlightLog, Role

QUAT = ("q_nb_w", "q_nb_x", "q_nb_y", "q_nb_z")

#: default per-column tolerances (absolute, in the column's unit)
BASE: dict[str, float] = {
    "t_ns": 1_000.0,  # 1 µs
    "lat_deg": 1.1e-7,  # 1e-7° integer storage (≈ 1 cm)
    "lon_deg": 1.1e-7,
    "alt_m": 0.011,
    "vel_n_mps": 1e-4,
    "vel_e_mps": 1e-4,
    "vel_d_mps": 1e-4,
    "roll_rad": 1e-6,
    "pitch_rad": 1e-6,
    "yaw_rad": 1e-6,
    "q_nb_w": 1e-6,
    "q_nb_x": 1e-6,
    "q_nb_y": 1e-6,
    "q_nb_z": 1e-6,
    "fsp_b_x_mps2": 1e-5,
    "fsp_b_y_mps2": 1e-5,
    "fsp_b_z_mps2": 1e-5,
    "rate_b_x_radps": 1e-7,
    "rate_b_y_radps": 1e-7,
    "rate_b_z_radps": 1e-7,
    "gyro_b_x_radps": 1e-7,
    "gyro_b_y_radps": 1e-7,
    "gyro_b_z_radps": 1e-7,
    "accel_b_x_mps2": 1e-5,
    "accel_b_y_mps2": 1e-5,
    "accel_b_z_mps2": 1e-5,
    "fix_type": 0.0,
    "sigma_h_m": 1e-3,
    "sigma_v_m": 1e-3,
    "sigma_vel_mps": 1e-3,
    "num_sats": 0.0,
    "hdop": 0.01,
    "t_gps_ns": 1_000.0,
}

#: per format and role, tolerances that differ from :data:`BASE`
TOLERANCES: dict[str, dict[Role, dict[str, float]]] = {
    # Euler angles in centidegrees (the quaternion keeps full precision)
    "dataflash": {
        Role.INS: {"roll_rad": 1e-4, "pitch_rad": 1e-4, "yaw_rad": 1e-4},
    },
    # INS time in ms; GNSS speed in cm/s and course in 0.01°: velocity to a few cm/s
    "tlog": {
        Role.INS: {"t_ns": 1_000_000.0},
        Role.GNSS: {"vel_n_mps": 0.05, "vel_e_mps": 0.05},
    },
}

#: columns a format does not store (its reader gives them back absent)
NOT_STORED: dict[str, dict[Role, tuple[str, ...]]] = {
    "tlog": {
        Role.INS: ("fsp_b_x_mps2", "fsp_b_y_mps2", "fsp_b_z_mps2", "t_gps_ns"),
        Role.GNSS: ("vel_d_mps", "t_gps_ns"),
    },
    "mcap": {Role.GNSS: ("num_sats", "hdop", "t_gps_ns")},
    "ros1": {Role.GNSS: ("num_sats", "hdop", "t_gps_ns")},
    "ros2": {Role.GNSS: ("num_sats", "hdop", "t_gps_ns")},
}


def _diff(column: str, x: np.ndarray, y: np.ndarray) -> float:
    if column in ("t_ns", "t_gps_ns"):
        return float(np.max(np.abs(x.astype(np.int64) - y.astype(np.int64)))) if len(x) else 0.0
    d = np.abs(x.astype(np.float64) - y.astype(np.float64))
    if column == "yaw_rad":
        d = np.abs((d + np.pi) % (2.0 * np.pi) - np.pi)
    return float(np.nanmax(d)) if len(d) else 0.0


def compare_logs(expected: FlightLog, decoded: FlightLog, fmt: str) -> dict[str, float]:
    """Largest |expected − decoded| per ``"<role>.<column>"``; ``inf`` for a lost row/column."""
    out: dict[str, float] = {}
    skip = NOT_STORED.get(fmt, {})
    for role in Role:
        a, b = expected.stream(role), decoded.stream(role)
        if a is None:
            continue
        if b is None or len(b) != len(a):
            out[f"{role}.rows"] = float("inf")
            continue
        b_data = _same_quaternion_sign(a.data, b.data)
        for col in a.data.columns:
            if col in skip.get(role, ()):
                continue
            if col not in b_data.columns:
                out[f"{role}.{col}"] = float("inf")
                continue
            out[f"{role}.{col}"] = _diff(col, a.data[col].to_numpy(), b_data[col].to_numpy())
    return out


def _same_quaternion_sign(a: pd.DataFrame, b: pd.DataFrame) -> pd.DataFrame:
    """``b`` with q_nb flipped row by row to the sign of ``a``'s (q and −q are one rotation)."""
    if not all(c in a.columns and c in b.columns for c in QUAT):
        return b
    qa = a[list(QUAT)].to_numpy(np.float64)
    qb = b[list(QUAT)].to_numpy(np.float64)
    sign = np.where(np.sum(qa * qb, axis=1) < 0.0, -1.0, 1.0)
    b = b.copy()
    b[list(QUAT)] = qb * sign[:, None]
    return b


def tolerance(fmt: str, role: Role, column: str) -> float:
    return TOLERANCES.get(fmt, {}).get(role, {}).get(column, BASE.get(column, 0.0))


def mismatches(diffs: Mapping[str, float], fmt: str) -> dict[str, tuple[float, float]]:
    """Entries of :func:`compare_logs` above tolerance: name → (difference, tolerance)."""
    bad = {}
    for key, value in diffs.items():
        role_name, col = key.split(".", 1)
        tol = 0.0 if col == "rows" else tolerance(fmt, Role(role_name), col)
        if not value <= tol:
            bad[key] = (value, tol)
    return bad
