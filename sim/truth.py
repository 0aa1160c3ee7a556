"""Truth records of a simulated flight: :class:`SimTruth` and the tables it holds.

``errors`` (one row per INS output epoch) has ``t_gps_ns``; the INS − truth position error in
NED ``dpos_n_m, dpos_e_m, dpos_d_m`` (at the truth position); ``dvel_n_mps …``; the attitude
error ``tilt_n_rad, tilt_e_rad, tilt_d_rad`` defined by C_nb(INS) = (I − [φ×]) C_nb(true)
(so tilt_d = −(yaw_INS − yaw_true) for small errors); the true instantaneous biases in body
axes ``gyro_bias_x_radps …``, ``accel_bias_x_mps2 …`` and in NED (C_nb(true) times body)
``gyro_drift_n_radps, gyro_drift_e_radps, gyro_drift_d_radps, accel_bias_n_mps2 …``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from navbase import earth, rotation
from sim.clock import ClockTruth

AXES_B = ("x", "y", "z")
AXES_N = ("n", "e", "d")


@dataclass(frozen=True, slots=True)
class SimTruth:
    """What was simulated: injected values (JSON-able, units in key names) and truth tables."""

    injected: dict[str, Any]
    errors: pd.DataFrame
    clock: ClockTruth
    trajectory: pd.DataFrame

    def write(
        self, out_dir: Path | str, stem: str = "truth", extra: dict[str, Any] | None = None
    ) -> list[Path]:
        """Write ``<stem>.json``, ``<stem>_errors.parquet`` and ``<stem>_trajectory.parquet``.

        ``extra`` entries are added to the JSON document (e.g. the files written).
        """
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        paths = [out / f"{stem}.json", out / f"{stem}_errors.parquet"]
        paths.append(out / f"{stem}_trajectory.parquet")
        doc = dict(self.injected)
        doc["clock"] = self.clock.to_dict()
        doc.update(extra or {})
        paths[0].write_text(json.dumps(doc, indent=2, sort_keys=True) + "\n", encoding="utf-8")
        self.errors.to_parquet(paths[1], index=False)
        self.trajectory.to_parquet(paths[2], index=False)
        return paths


def error_table(
    t_gps_ns: np.ndarray,
    ins_llh: tuple[np.ndarray, np.ndarray, np.ndarray],
    ins_vel: np.ndarray,
    ins_q: np.ndarray,
    true_llh: tuple[np.ndarray, np.ndarray, np.ndarray],
    true_vel: np.ndarray,
    true_q: np.ndarray,
    gyro_bias_b: np.ndarray,
    accel_bias_b: np.ndarray,
) -> pd.DataFrame:
    """The ``errors`` table (m rows) from INS and truth states at the same epochs."""
    dpos = earth.curvilinear_offset_ned_m(*ins_llh, *true_llh)
    dvel = ins_vel - true_vel
    tilt = -rotation.to_rotvec(rotation.multiply(ins_q, rotation.conjugate(true_q)))
    drift_n = rotation.rotate(true_q, gyro_bias_b)
    acc_n = rotation.rotate(true_q, accel_bias_b)
    cols: dict[str, np.ndarray] = {"t_gps_ns": np.asarray(t_gps_ns, dtype=np.int64)}
    for i, a in enumerate(AXES_N):
        cols[f"dpos_{a}_m"] = dpos[:, i]
    for i, a in enumerate(AXES_N):
        cols[f"dvel_{a}_mps"] = dvel[:, i]
    for i, a in enumerate(AXES_N):
        cols[f"tilt_{a}_rad"] = tilt[:, i]
    for i, a in enumerate(AXES_B):
        cols[f"gyro_bias_{a}_radps"] = gyro_bias_b[:, i]
    for i, a in enumerate(AXES_B):
        cols[f"accel_bias_{a}_mps2"] = accel_bias_b[:, i]
    for i, a in enumerate(AXES_N):
        cols[f"gyro_drift_{a}_radps"] = drift_n[:, i]
    for i, a in enumerate(AXES_N):
        cols[f"accel_bias_{a}_mps2"] = acc_n[:, i]
    return pd.DataFrame(cols)


def state_columns(
    lat_rad: np.ndarray,
    lon_rad: np.ndarray,
    alt_m: np.ndarray,
    vel_ned_mps: np.ndarray,
    q_nb: np.ndarray,
) -> dict[str, np.ndarray]:
    """Canonical INS columns (degrees for lat/lon, the rest SI) of a navigation state."""
    yaw, pitch, roll = rotation.to_euler(q_nb)
    return {
        "lat_deg": np.degrees(lat_rad),
        "lon_deg": np.degrees(lon_rad),
        "alt_m": np.asarray(alt_m, dtype=np.float64),
        "vel_n_mps": vel_ned_mps[:, 0],
        "vel_e_mps": vel_ned_mps[:, 1],
        "vel_d_mps": vel_ned_mps[:, 2],
        "roll_rad": roll,
        "pitch_rad": pitch,
        "yaw_rad": yaw,
        "q_nb_w": q_nb[:, 0],
        "q_nb_x": q_nb[:, 1],
        "q_nb_y": q_nb[:, 2],
        "q_nb_z": q_nb[:, 3],
    }


def interval_means(increments: np.ndarray, every: int, dt_s: float, n_out: int) -> np.ndarray:
    """Mean rate over the ``every`` IMU steps ending at each output epoch, (n_out, 3).

    Output epoch j is at IMU step j·every; epoch 0 takes the first step's rate.
    """
    n = increments.shape[0]
    csum = np.concatenate([np.zeros((1, 3)), np.cumsum(increments, axis=0)])
    idx = np.arange(n_out) * every
    lo = np.maximum(idx - every, 0)
    hi = np.maximum(idx, 1)
    hi = np.minimum(hi, n)
    span = (hi - lo).astype(np.float64)[:, None]
    result: np.ndarray = (csum[hi] - csum[lo]) / (span * dt_s)
    return result
