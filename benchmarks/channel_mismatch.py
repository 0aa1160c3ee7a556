"""How biased is the paper's channel model? Drift errors and mismatch residual, per error set.

Simulates noise-free straight northbound flights at 50° N (exact reference), fits the channel
model with constant parameters to the simulator's exact INS error table (least squares) and runs
``estimate_channel`` on the aligned logs. Baseline in the same run: the same fit on errors
propagated by the channel model itself (must leave ~0 m). Prints one row per error set.

    .venv/bin/python -m benchmarks.channel_mismatch [--minutes 60]

(run as a module from the repository root: as a script, ``benchmarks/estimate.py`` would
shadow the ``estimate`` package.)
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import _path  # noqa: F401  (first: the packages, not the benchmarks of the same names)
import numpy as np
import scipy.linalg

from align import align
from estimate import FREE_INERTIAL, SmootherOptions, estimate_channel
from estimate.channel_model import (
    COMPONENT_STATE,
    IDX,
    N_STATES,
    continuous_F,
    discretise,
    fit_constants,
)
from navbase.earth import gravity_linear_free_air_mps2, radii_plus_height_m
from navbase.units import DEG_PER_H_TO_RAD_PER_S, DEG_TO_RAD
from sim import SimConfig, simulate

SCALE = np.array([1.0, 0.1, 1e-4, 1e-7, 1e-3] * 2)
LAT = 50.0 * DEG_TO_RAD
ERROR_SETS = {
    "gyro (0.01, -0.01, 0.005) deg/h": {"gyro_bias_deg_per_h": (0.01, -0.01, 0.005)},
    "gyro (0.01, 0.01, 0.005) deg/h": {"gyro_bias_deg_per_h": (0.01, 0.01, 0.005)},
    "+ accel (30, -30, 0) ug": {
        "gyro_bias_deg_per_h": (0.01, -0.01, 0.005), "accel_bias_ug": (30.0, -30.0, 0.0),
    },
    "+ tilt (20, -20) arcsec, heading 0.05 deg": {
        "gyro_bias_deg_per_h": (0.01, -0.01, 0.005), "accel_bias_ug": (30.0, -30.0, 0.0),
        "initial_tilt_arcsec": (20.0, -20.0), "initial_heading_error_deg": 0.05,
    },
}  # fmt: skip


def fit_table(t_s: np.ndarray, z: np.ndarray, h: float) -> tuple[np.ndarray, float]:
    R_n, R_e = radii_plus_height_m(LAT, h)
    F = continuous_F(R_n, R_e, gravity_linear_free_air_mps2(LAT, h), FREE_INERTIAL)
    Phi, _ = discretise(F, np.zeros((N_STATES, N_STATES)), t_s)
    H = np.zeros((t_s.size, 4, N_STATES))
    for j, state in enumerate(COMPONENT_STATE):
        H[:, j, state] = 1.0
    w = np.ones_like(z)
    w[:, 2:] = 0.01
    fit = fit_constants(Phi, z, w, H, SCALE)
    r = fit.residual
    return fit.params, float(np.sqrt(np.mean(r[:, 0] ** 2 + r[:, 1] ** 2)))


def baseline(minutes: float, h: float) -> float:
    R_n, R_e = radii_plus_height_m(LAT, h)
    F = continuous_F(R_n, R_e, gravity_linear_free_air_mps2(LAT, h), FREE_INERTIAL)
    t_s = np.arange(0.0, 60.0 * minutes, 10.0)
    x0 = np.zeros(N_STATES)
    x0[IDX["gyro_drift_n_radps"]] = 0.01 * DEG_PER_H_TO_RAD_PER_S
    x0[IDX["gyro_drift_e_radps"]] = -0.01 * DEG_PER_H_TO_RAD_PER_S
    x0[IDX["tilt_n_rad"]] = 1e-4
    z = np.array([scipy.linalg.expm(F * t) @ x0 for t in t_s])[:, list(COMPONENT_STATE)]
    return fit_table(t_s, z, h)[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--minutes", type=float, default=60.0)
    args = ap.parse_args()
    base = SimConfig(profile="straight", duration_s=60.0 * args.minutes, gnss_rate_hz=5.0,
                     ins_rate_hz=10.0, seed=11).without_errors()  # fmt: skip
    h = base.cruise_alt_m
    rms0 = baseline(args.minutes, h)
    print(f"baseline (channel model's own errors): constant-fit residual {rms0:.2e} m")
    print(f"{'error set':<44}{'LSQ dN':>8}{'LSQ dE':>8}{'LSQ rms':>9}{'KF dN':>8}{'KF dE':>8}"
          f"{'est rms':>9}{'time':>7}")  # fmt: skip
    for label, changes in ERROR_SETS.items():
        t0 = time.perf_counter()
        flight = simulate(dataclasses.replace(base, **changes))
        err = flight.truth.errors
        t_s = (err["t_gps_ns"].to_numpy() - err["t_gps_ns"].iloc[0]) / 1e9
        z = err[["dpos_n_m", "dpos_e_m", "dvel_n_mps", "dvel_e_mps"]].to_numpy()
        params, rms = fit_table(t_s, z, float(flight.truth.trajectory["alt_m"].mean()))
        truth = {a: float(err[f"gyro_drift_{a}_radps"].mean()) for a in "ne"}
        lsq = {a: params[IDX[f"gyro_drift_{a}_radps"]] / truth[a] - 1 for a in "ne"}
        est = estimate_channel(align(flight.combined_log), SmootherOptions())
        kf = {a: est.sources[f"gyro_drift_{a}"].value / truth[a] - 1 for a in "ne"}
        dt = time.perf_counter() - t0
        print(f"{label:<44}{lsq['n']:>+8.1%}{lsq['e']:>+8.1%}{rms:>8.2f}m{kf['n']:>+8.1%}"
              f"{kf['e']:>+8.1%}{est.residual_rms['pos_m']:>8.2f}m{dt:>6.1f}s")  # fmt: skip
    print("MODEL.md §5 reports 7 % and 25 % drift errors and 7.6 m RMS (error set not listed).")


if __name__ == "__main__":
    main()
