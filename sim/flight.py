"""The top level: :func:`simulate` turns a :class:`SimConfig` into a :class:`SimFlight`.

Steps: profile kinematics on the IMU grid → truth position by the mechanization's own position
rule → exact truth IMU increments (inverse mechanization) → injected IMU errors → the INS run
forward (free or GNSS-corrected) → INS, IMU and GNSS streams on their recorders' clocks, and
the truth tables.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ingest import (
    AltitudeDatum,
    ClockKind,
    ClockLink,
    FlightLog,
    Role,
    SourceInfo,
    Stream,
    provenance,
)
from navbase import earth, rotation
from navbase.units import ARCSEC_TO_RAD, DEG_TO_RAD, MPS2_TO_UG, NS_PER_S, RAD_PER_S_TO_DEG_PER_H
from sim import strapdown
from sim.clock import ClockTruth, utc_iso_to_gps_ns
from sim.config import SimConfig
from sim.fused import fuse
from sim.gnss import GnssFixes, make_fixes
from sim.imu import STREAM_BARO, ImuErrors, apply_errors, draw_errors, rng_for
from sim.ins import GnssAiding, InsState, design_gains, run
from sim.profile import PHASES, build_profile
from sim.truth import SimTruth, error_table, interval_means, state_columns

INS_CLOCK_ID = "sim:ins_recorder"
GNSS_CLOCK_ID = "sim:gnss_reference"
GPS_CLOCK_ID = "gps"
FIX_3D = 3
HDOP = 0.8


@dataclass(frozen=True, slots=True)
class SimFlight:
    """One simulated flight: the logs as the recorders logged them, and the truth."""

    config: SimConfig
    ins_log: FlightLog
    gnss_log: FlightLog
    combined_log: FlightLog
    truth: SimTruth


def n_imu_steps(cfg: SimConfig) -> int:
    """Number of IMU steps of the flight (the progress total)."""
    return round(cfg.duration_s * cfg.imu_rate_hz)


def simulate(cfg: SimConfig, progress: Callable[[int], None] | None = None) -> SimFlight:
    """Simulate one flight (deterministic for ``cfg.seed``); ``progress(k)`` per k IMU steps."""
    n = n_imu_steps(cfg)
    dt = 1.0 / cfg.imu_rate_hz
    t_s = np.arange(n + 1) * dt
    kin = build_profile(cfg, t_s)
    lat0, lon0 = cfg.start_lat_deg * DEG_TO_RAD, cfg.start_lon_deg * DEG_TO_RAD
    lat, lon, alt = strapdown.truth_positions(kin.vel_ned_mps, dt, lat0, lon0, kin.alt0_m)
    q_true = rotation.from_euler(kin.yaw_rad, kin.pitch_rad, kin.roll_rad)
    dtheta, dv = strapdown.invert(lat, alt, kin.vel_ned_mps, q_true, dt)

    errors = draw_errors(cfg, n, dt)
    m_th, m_v = apply_errors(errors, dtheta, dv, dt, cfg.seed)
    fixes = make_fixes(cfg, t_s, lat, lon, alt, kin.vel_ned_mps, q_true, dtheta / dt)

    tilt0 = np.array(
        [
            cfg.initial_tilt_arcsec[0] * ARCSEC_TO_RAD,
            cfg.initial_tilt_arcsec[1] * ARCSEC_TO_RAD,
            -cfg.initial_heading_error_deg * DEG_TO_RAD,
        ]
    )
    q0 = rotation.multiply(rotation.from_rotvec(-tilt0), q_true[0])
    baro = alt + rng_for(cfg.seed, STREAM_BARO).normal(0.0, cfg.baro_noise_m, alt.shape)
    aid = vertical_aid(cfg, baro, fixes, q_true)
    gains = _gains(cfg, lat0, alt)
    aiding = None
    if cfg.mode == "corrected":
        aiding = GnssAiding(
            fixes.k,
            fixes.lat_rad,
            fixes.lon_rad,
            fixes.alt_m,
            fixes.vel_ned_mps,
            gains,
            np.asarray(cfg.lever_arm_b_m, dtype=np.float64),
        )
    every = cfg.imu_per_ins
    state = run(
        m_th, m_v, dt, lat0, lon0, kin.alt0_m, kin.vel_ned_mps[0], q0, every,
        baro_alt_m=aid, vertical_gains=cfg.vertical_gains,
        radius_error_m=cfg.radius_error_m, gravity_error_mps2=cfg.gravity_error_mps2,
        aiding=aiding, progress=progress,
    )  # fmt: skip

    if cfg.mode == "fused":  # an EKF-style output that fuses the reference (sim.fused)
        sig_pos = (cfg.gnss_sigma_h_m, cfg.gnss_sigma_h_m, cfg.gnss_sigma_v_m)
        lever = np.asarray(cfg.lever_arm_b_m, dtype=np.float64)
        state = fuse(state, fixes, every, dt, sig_pos, cfg.gnss_sigma_vel_mps, m_th / dt, lever)

    t0_gps = utc_iso_to_gps_ns(cfg.start_time_utc)
    step_ns = np.round(np.arange(n + 1) * (NS_PER_S / cfg.imu_rate_hz)).astype(np.int64)
    t_gps = t0_gps + step_ns
    clock = ClockTruth(
        cfg.clock_offset_s, cfg.clock_drift_ppm, t0_gps + round(cfg.duration_s / 2 * NS_PER_S)
    )
    k_out = np.arange(state.lat_rad.shape[0]) * every
    ins_df = _ins_frame(cfg, state, m_th, m_v, dt, clock.ins_stamp_ns(t_gps[k_out]))
    imu_df = _imu_frame(m_th, m_v, dt, clock.ins_stamp_ns(t_gps[1:]))
    gnss_gps = t_gps[fixes.k]
    gnss_df = _gnss_frame(cfg, fixes, gnss_gps, gnss_gps)
    comb_gnss_df = _gnss_frame(cfg, fixes, clock.ins_stamp_ns(gnss_gps), gnss_gps)

    details = {"simulator": "navcert sim", "profile": cfg.profile, "seed": str(cfg.seed)}
    # honest provenance: the kind of INS simulated, which the writers mark (ingest.provenance)
    ins_details = details | provenance.statement(cfg.mode, f"navcert simulator, mode {cfg.mode!r}")
    ins_src = SourceInfo(
        "<simulated INS recorder>", "simulated", 0, cfg.duration_s, {}, details=ins_details
    )
    gnss_src = SourceInfo(
        "<simulated GNSS reference>", "simulated", 0, cfg.duration_s, {}, details=details
    )
    ell = AltitudeDatum.ELLIPSOID
    ins = Stream(Role.INS, ins_df, ClockKind.UTC, INS_CLOCK_ID, "sim INS", ell)
    imu = Stream(Role.IMU, imu_df, ClockKind.UTC, INS_CLOCK_ID, "sim IMU", ell)
    gnss = Stream(Role.GNSS, gnss_df, ClockKind.GPS, GNSS_CLOCK_ID, "sim GNSS", ell)
    gnss_c = Stream(Role.GNSS, comb_gnss_df, ClockKind.UTC, INS_CLOCK_ID, "sim GNSS", ell)
    link = ClockLink(
        INS_CLOCK_ID, ClockKind.UTC, GPS_CLOCK_ID, ClockKind.GPS,
        comb_gnss_df["t_ns"].to_numpy(np.int64), gnss_gps.copy(), "GNSS t_gps_ns", 1,
    )  # fmt: skip
    ins_log = FlightLog(ins, None, imu, (ins_src,))
    gnss_log = FlightLog(None, gnss, None, (gnss_src,))
    combined = FlightLog(ins, gnss_c, imu, (ins_src,), clock_links=(link,))

    true_llh = (lat[k_out], lon[k_out], alt[k_out])
    bias_k = np.minimum(k_out, n - 1)
    err = error_table(
        t_gps[k_out], (state.lat_rad, state.lon_rad, state.alt_m), state.vel_ned_mps, state.q_nb,
        true_llh, kin.vel_ned_mps[k_out], q_true[k_out],
        errors.gyro_bias_radps[bias_k], errors.accel_bias_mps2[bias_k],
    )  # fmt: skip
    traj = pd.DataFrame({"t_gps_ns": t_gps[k_out]})
    for name, col in state_columns(*true_llh, kin.vel_ned_mps[k_out], q_true[k_out]).items():
        traj[name] = col
    for prefix, arr in (("fsp_b", dv), ("rate_b", dtheta)):
        means = interval_means(arr, every, dt, len(k_out))
        unit = "mps2" if prefix == "fsp_b" else "radps"
        for i, a in enumerate("xyz"):
            traj[f"{prefix}_{a}_{unit}"] = means[:, i]
    traj["phase"] = [PHASES[int(p)] for p in kin.phase[k_out]]
    injected = _injected(cfg, errors, gains, tilt0, t0_gps, n, fixes)
    truth = SimTruth(injected, err, clock, traj)
    return SimFlight(cfg, ins_log, gnss_log, combined, truth)


#: a GNSS-height loop opens after this many fix intervals without a fix
GNSS_LOOP_HOLD_FIXES = 2


def vertical_aid(
    cfg: SimConfig, baro_alt_m: np.ndarray, fixes: GnssFixes, q_true: np.ndarray
) -> np.ndarray | None:
    """The height the INS's vertical loop is closed on at each IMU step, (N + 1,) [m].

    ``"baro"``: the barometric height; ``"gnss"``: the last fix's height at the INS (antenna
    height plus the lever arm's down component, noise included), held for
    :data:`GNSS_LOOP_HOLD_FIXES` fix intervals, NaN (loop open) beyond and before the first fix;
    ``"none"``: None (free inertial).
    """
    if cfg.vertical_aiding == "none":
        return None
    if cfg.vertical_aiding == "baro":
        return baro_alt_m
    n1 = baro_alt_m.shape[0]
    lever = np.broadcast_to(np.asarray(cfg.lever_arm_b_m, dtype=np.float64), (fixes.k.size, 3))
    at_ins = fixes.alt_m + rotation.rotate(q_true[fixes.k], lever)[:, 2]
    steps = np.arange(n1)
    j = np.searchsorted(fixes.k, steps, side="right") - 1
    jj = np.maximum(j, 0)
    held = at_ins[jj] if fixes.k.size else np.full(n1, np.nan)
    stale = (j < 0) | (steps - fixes.k[jj] > GNSS_LOOP_HOLD_FIXES * cfg.imu_per_gnss)
    out: np.ndarray = np.where(stale, np.nan, held)
    return out


def _gains(cfg: SimConfig, lat0: float, alt: np.ndarray) -> tuple[float, float, float]:
    if cfg.gains is not None:
        return cfg.gains
    r_m, r_n = earth.radii_m(np.array(lat0))
    h = float(np.max(alt))
    radius = float(np.sqrt(r_m * r_n)) + h
    g = float(earth.gravity_second_order_mps2(np.array(lat0), np.array(h)))
    omega0 = cfg.omega0_radps if cfg.omega0_radps is not None else 0.01 * np.sqrt(g / radius)
    k1, k2, k3 = design_gains(omega0, radius, g)
    return (k1, k2, k3)


def _ins_frame(
    cfg: SimConfig,
    state: InsState,
    m_th: np.ndarray,
    m_v: np.ndarray,
    dt: float,
    t_ns: np.ndarray,
) -> pd.DataFrame:
    df = pd.DataFrame({"t_ns": t_ns})
    for name, col in state_columns(
        state.lat_rad, state.lon_rad, state.alt_m, state.vel_ned_mps, state.q_nb
    ).items():
        df[name] = col
    n_out = len(t_ns)
    fsp = interval_means(m_v, cfg.imu_per_ins, dt, n_out)
    rate = interval_means(m_th, cfg.imu_per_ins, dt, n_out)
    for i, a in enumerate("xyz"):
        df[f"fsp_b_{a}_mps2"] = fsp[:, i]
    for i, a in enumerate("xyz"):
        df[f"rate_b_{a}_radps"] = rate[:, i]
    return df


def _imu_frame(m_th: np.ndarray, m_v: np.ndarray, dt: float, t_ns: np.ndarray) -> pd.DataFrame:
    df = pd.DataFrame({"t_ns": t_ns})
    for i, a in enumerate("xyz"):
        df[f"gyro_b_{a}_radps"] = m_th[:, i] / dt
    for i, a in enumerate("xyz"):
        df[f"accel_b_{a}_mps2"] = m_v[:, i] / dt
    return df


def _gnss_frame(
    cfg: SimConfig, fixes: GnssFixes, t_ns: np.ndarray, t_gps_ns: np.ndarray
) -> pd.DataFrame:
    m = len(t_ns)
    return pd.DataFrame(
        {
            "t_ns": np.asarray(t_ns, dtype=np.int64),
            "lat_deg": np.degrees(fixes.lat_rad),
            "lon_deg": np.degrees(fixes.lon_rad),
            "alt_m": fixes.alt_m,
            "fix_type": np.full(m, FIX_3D, dtype=np.int64),
            "vel_n_mps": fixes.vel_ned_mps[:, 0],
            "vel_e_mps": fixes.vel_ned_mps[:, 1],
            "vel_d_mps": fixes.vel_ned_mps[:, 2],
            "sigma_h_m": np.full(m, cfg.gnss_sigma_h_m),
            "sigma_v_m": np.full(m, cfg.gnss_sigma_v_m),
            "sigma_vel_mps": np.full(m, cfg.gnss_sigma_vel_mps),
            "num_sats": fixes.num_sats.astype(np.int64),
            "hdop": np.full(m, HDOP),
            "t_gps_ns": np.asarray(t_gps_ns, dtype=np.int64),
        }
    )


def _injected(
    cfg: SimConfig,
    e: ImuErrors,
    gains: tuple[float, float, float],
    tilt0: np.ndarray,
    t0_gps_ns: int,
    n_steps: int,
    fixes: GnssFixes,
) -> dict[str, object]:
    g_mean = e.gyro_bias_radps.mean(axis=0)
    a_mean = e.accel_bias_mps2.mean(axis=0)
    return {
        "config": cfg.to_dict(),
        "gyro_bias_b_radps": e.gyro_bias0_radps.tolist(),
        "gyro_bias_b_deg_per_h": (e.gyro_bias0_radps * RAD_PER_S_TO_DEG_PER_H).tolist(),
        "accel_bias_b_mps2": e.accel_bias0_mps2.tolist(),
        "accel_bias_b_ug": (e.accel_bias0_mps2 * MPS2_TO_UG).tolist(),
        "gyro_bias_mean_b_radps": g_mean.tolist(),
        "gyro_bias_mean_b_deg_per_h": (g_mean * RAD_PER_S_TO_DEG_PER_H).tolist(),
        "accel_bias_mean_b_mps2": a_mean.tolist(),
        "accel_bias_mean_b_ug": (a_mean * MPS2_TO_UG).tolist(),
        "gyro_scale": e.gyro_scale.tolist(),
        "accel_scale": e.accel_scale.tolist(),
        "angle_random_walk_rad_per_sqrt_s": e.arw_rad_per_sqrt_s,
        "velocity_random_walk_mps_per_sqrt_s": e.vrw_mps_per_sqrt_s,
        "gyro_bias_rw_radps_per_sqrt_s": e.gyro_rw_radps_per_sqrt_s,
        "accel_bias_rw_mps2_per_sqrt_s": e.accel_rw_mps2_per_sqrt_s,
        "radius_error_m": cfg.radius_error_m,
        "gravity_error_mps2": cfg.gravity_error_mps2,
        "initial_tilt_ned_rad": tilt0.tolist(),
        "mode": cfg.mode,
        "vertical": _vertical_truth(cfg),
        "gains_k1_per_s_k2_per_m_k3_per_s": list(gains),
        "gnss_sigma_pos_ned_m": [cfg.gnss_sigma_h_m, cfg.gnss_sigma_h_m, cfg.gnss_sigma_v_m],
        "gnss_sigma_vel_ned_mps": [cfg.gnss_sigma_vel_mps] * 3,
        "gnss_epochs": len(fixes.k),
        "lever_arm_b_m": list(cfg.lever_arm_b_m),
        "t_start_gps_ns": t0_gps_ns,
        "imu_steps": n_steps,
        "altitude_datum": AltitudeDatum.ELLIPSOID.value,
        "tilt_definition": "C_nb(INS) = (I - [tilt x]) C_nb(true); tilt_d = -(yaw_INS - yaw_true)",
    }


def _vertical_truth(cfg: SimConfig) -> dict[str, object]:
    """The INS's vertical loop as simulated (truth.json ``vertical``), units in the keys."""
    k1, k2, k3 = cfg.vertical_gains
    doc: dict[str, object] = {
        "aiding": cfg.vertical_aiding,
        "k1_per_s": k1,
        "k2_per_s2": k2,
        "k3_per_s3": k3,
        "convention": "e = h - h_aid; h' -= k1 e; v_D' += k2 e + a; a' = k3 e",
    }
    if cfg.vertical_aiding == "none":
        doc["loop_order"] = 0
    elif cfg.vertical_loop_order == 2:
        doc |= {"loop_order": 2, "omega0_radps": cfg.vertical_omega0_radps}
        doc["zeta"] = cfg.vertical_zeta
    else:
        doc |= {"loop_order": 3, "time_constant_s": cfg.baro_time_constant_s}
    return doc
