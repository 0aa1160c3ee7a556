"""A synthetic FlightLog for the ROS/MCAP writer tests (imported by test_ros_*/test_mcap_*)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ingest.flightlog import AltitudeDatum, ClockKind, FlightLog, Role, Stream
from ingest.ros.convert import euler_to_quat_nb

T0_NS = 1_700_000_000_000_000_000


def synth_log(n: int = 120, seed: int = 1, imu_per_ins: int = 5) -> FlightLog:
    """INS at 10 Hz (all optional columns), GNSS at 5 Hz offset by 3 ms, IMU at 50 Hz."""
    rng = np.random.default_rng(seed)
    t = T0_NS + np.arange(n, dtype=np.int64) * 100_000_000
    rpy = np.stack(
        [rng.uniform(-0.5, 0.5, n), rng.uniform(-0.5, 0.5, n), rng.uniform(-3.1, 3.1, n)], 1
    )
    q = euler_to_quat_nb(rpy)
    ins = pd.DataFrame(
        {
            "t_ns": t,
            "lat_deg": 45 + rng.normal(0, 1e-3, n),
            "lon_deg": 7 + rng.normal(0, 1e-3, n),
            "alt_m": 300 + rng.normal(0, 5, n),
            "vel_n_mps": rng.normal(0, 50, n),
            "vel_e_mps": rng.normal(0, 50, n),
            "vel_d_mps": rng.normal(0, 2, n),
            "roll_rad": rpy[:, 0],
            "pitch_rad": rpy[:, 1],
            "yaw_rad": rpy[:, 2],
            **{f"q_nb_{c}": q[:, i] for i, c in enumerate("wxyz")},
            **{f"fsp_b_{a}_mps2": rng.normal(0, 1, n) for a in "xyz"},
            **{f"rate_b_{a}_radps": rng.normal(0, 0.1, n) for a in "xyz"},
            "t_gps_ns": t + 18 * 10**9 - 315_964_800 * 10**9 + 1234,
        }
    )
    tg = t[::2] + 3_000_000
    m = len(tg)
    gnss = pd.DataFrame(
        {
            "t_ns": tg,
            "lat_deg": 45 + rng.normal(0, 1e-3, m),
            "lon_deg": 7 + rng.normal(0, 1e-3, m),
            "alt_m": 300 + rng.normal(0, 5, m),
            "fix_type": rng.choice([2, 3, 4, 5, 6], m).astype(np.int64),
            "vel_n_mps": rng.normal(0, 50, m),
            "vel_e_mps": rng.normal(0, 50, m),
            "vel_d_mps": rng.normal(0, 2, m),
            "sigma_h_m": rng.uniform(0.5, 3, m),
            "sigma_v_m": rng.uniform(1, 5, m),
            "sigma_vel_mps": rng.uniform(0.05, 0.3, m),
            "num_sats": rng.integers(4, 20, m).astype(np.int64),
            "hdop": rng.uniform(0.6, 2.5, m),
            "t_gps_ns": tg + 18 * 10**9 - 315_964_800 * 10**9,
        }
    )
    k = n * imu_per_ins
    ti = T0_NS + np.arange(k, dtype=np.int64) * (100_000_000 // imu_per_ins)
    imu = pd.DataFrame(
        {
            "t_ns": ti,
            **{f"gyro_b_{a}_radps": rng.normal(0, 0.1, k) for a in "xyz"},
            **{f"accel_b_{a}_mps2": rng.normal(0, 1, k) for a in "xyz"},
        }
    )
    return FlightLog(
        Stream(Role.INS, ins, ClockKind.GPS, "sim:gps", "sim", AltitudeDatum.ELLIPSOID),
        Stream(Role.GNSS, gnss, ClockKind.UTC, "sim:utc", "sim", AltitudeDatum.ELLIPSOID),
        Stream(Role.IMU, imu, ClockKind.GPS, "sim:gps", "sim"),
        (),
    )


def test_synth_log_is_canonical() -> None:
    log = synth_log(20)
    for s in (log.ins, log.gnss, log.imu):
        assert s is not None
        assert np.all(np.diff(s.t_ns) > 0)
