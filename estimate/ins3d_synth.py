"""Synthetic aligned pairs from the LINEAR 3-D error model, for self-checks and benchmarks.

:func:`linear_pair` flies a simple trajectory (straight, or a racetrack of 180° turns), propagates
the 16-state error model of ``estimate.ins3d_model`` with known initial errors and process noise,
and returns the :class:`~align.pair.AlignedPair` a perfect aligner would produce plus the truth.
The same linear model generates and estimates, so this checks the estimator's statistics and
plumbing, not the model's physics (the simulator flights do that).

Two recorders: with ``clock_sigma_offset_s``/``clock_sigma_drift_ppm`` > 0 the pair says align
ESTIMATED the clock (offset 0, drift 0, those σ) while the truth differs by a residual
τ = δt0 + δd·(t − t_mid) drawn from those σ (or given as ``clock_residual``), which adds v·τ to
the position and a·τ (a: the trajectory's exact NED acceleration) to the velocity differences.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from align import AlignedPair, ClockRelation
from estimate.ins3d import build_setup, prepare_inputs
from estimate.ins3d_clock import CLOCK_STATE_NAMES, PPM
from estimate.ins3d_model import (
    ATT,
    BA,
    BARO,
    BG,
    N_STATES,
    POS,
    STATE_NAMES,
    VEL,
    earth_rates,
)
from estimate.options import SmootherOptions
from navbase.earth import gravity_first_order_mps2, radii_m
from navbase.rotation import skew
from navbase.units import DEG_TO_RAD


@dataclass(frozen=True, slots=True)
class LinearFlight:
    """Synthetic flight: ``pair`` and ``truth`` (t_gps_ns, the 16 state columns,
    ``gyro_drift_n/e_radps``, ``accel_bias_n/e_mps2`` = C_nb · body and, with a clock error,
    the residual clock columns ``clock_offset_residual_s``, ``clock_drift_residual_s_per_s``)."""

    pair: AlignedPair
    truth: pd.DataFrame


def _trajectory(
    profile: str, t_s: np.ndarray, speed_mps: float, turn_rate_radps: float, leg_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """Heading ψ(t) [rad] and its rate [rad/s], (n,) each."""
    if profile == "straight":
        return np.zeros_like(t_s), np.zeros_like(t_s)
    if profile != "racetrack":
        raise ValueError(f"unknown profile {profile!r} (straight | racetrack)")
    turn_s = math.pi / turn_rate_radps
    period = 2.0 * (leg_s + turn_s)
    ph = np.mod(t_s, period)
    in_turn = ((ph >= leg_s) & (ph < leg_s + turn_s)) | (ph >= 2 * leg_s + turn_s)
    rate = np.where(in_turn, turn_rate_radps, 0.0)
    dt = np.diff(t_s, prepend=t_s[0])
    return np.cumsum(rate * dt), rate


def zero_difference_pair(
    t_ns: np.ndarray,
    llh: np.ndarray,
    vel: np.ndarray,
    C: np.ndarray,
    fsp_b: np.ndarray | None,
    sig_p: np.ndarray,
    sig_v: np.ndarray,
    valid: np.ndarray,
    lever_arm_b_m: np.ndarray | None = None,
) -> AlignedPair:
    """An AlignedPair on one trajectory with zero INS − reference differences (one shared
    clock): ``t_ns`` (n,) GPS ns, ``llh`` (n, 3) [rad, rad, m], ``vel`` (n, 3) NED m/s, ``C``
    (n, 3, 3) C_nb, ``fsp_b`` (n, 3) m/s² or None, ``sig_p``/``sig_v`` (n, 3) reference 1σ
    [m, m/s], ``valid`` (n,) bool, lever arm (3,) m body FRD (None: zero). The estimator's
    covariances do not depend on the differences, so this is what a covariance-only run needs
    (``navcert plan``) and the frame a synthetic flight fills in (:func:`linear_pair`)."""
    n = t_ns.size
    return AlignedPair(
        t_gps_ns=t_ns,
        valid=valid,
        ins_llh=llh,
        ref_llh=llh,
        ins_vel_ned_mps=vel,
        ref_vel_ned_mps=vel,
        dpos_ned_m=np.zeros((n, 3)),
        dvel_ned_mps=np.zeros((n, 3)),
        sigma_pos_ned_m=sig_p,
        sigma_vel_ned_mps=sig_v,
        C_nb=C,
        fsp_b_mps2=fsp_b,
        rate_b_radps=None,
        clock=ClockRelation(0.0, 0.0, 0.0, 0.0, int(t_ns[n // 2]), "shared_clock"),
        lever_arm_b_m=lever_arm_b_m if lever_arm_b_m is not None else np.zeros(3),
        ins_full=pd.DataFrame({"t_gps_ns": t_ns}),
    )


def linear_pair(
    profile: str = "straight",
    duration_s: float = 600.0,
    rate_hz: float = 5.0,
    seed: int = 0,
    *,
    options: SmootherOptions | None = None,
    lat_deg: float = 50.0,
    h_m: float = 10_000.0,
    speed_mps: float = 200.0,
    turn_rate_dps: float = 1.5,
    leg_s: float = 600.0,
    sigma_pos_m: float = 0.5,
    sigma_vel_mps: float = 0.05,
    lever_arm_b_m: tuple[float, float, float] = (2.0, 0.0, -1.0),
    clock_sigma_offset_s: float = 0.0,
    clock_sigma_drift_ppm: float = 0.0,
    clock_residual: tuple[float, float] | None = None,
) -> LinearFlight:
    """Fly ``profile`` and propagate the linear error model; initial errors drawn from the
    ``options`` priors (position/velocity from the measurement σ), noise from its densities.

    ``clock_sigma_*`` > 0: a two-recorder pair (see the module docstring); ``clock_residual``
    (δt0 [s], δd [s/s]) the injected residual, else drawn from those σ."""
    opts = options if options is not None else SmootherOptions()
    rng = np.random.default_rng(seed)
    n = round(duration_s * rate_hz) + 1
    t_s = np.arange(n) / rate_hz
    psi, psi_rate = _trajectory(profile, t_s, speed_mps, turn_rate_dps * DEG_TO_RAD, leg_s)
    vel = speed_mps * np.stack([np.cos(psi), np.sin(psi), np.zeros(n)], -1)
    lat0 = lat_deg * DEG_TO_RAD
    R_M, R_N = radii_m(np.array([lat0]))
    dt = np.diff(t_s, prepend=t_s[0])
    lat = lat0 + np.cumsum(vel[:, 0] * dt) / (R_M[0] + h_m)
    lon = np.cumsum(vel[:, 1] * dt) / ((R_N[0] + h_m) * np.cos(lat))
    h = np.full(n, h_m)
    w_ie, w_en = earth_rates(lat, h, vel)
    acc = speed_mps * psi_rate[:, None] * np.stack([-np.sin(psi), np.cos(psi), np.zeros(n)], -1)
    f_n = acc + np.cross(2.0 * w_ie + w_en, vel)
    f_n[:, 2] -= gravity_first_order_mps2(lat, h)
    roll = np.arctan2(speed_mps * psi_rate, gravity_first_order_mps2(lat, h))
    cy, sy, cr, sr = np.cos(psi), np.sin(psi), np.cos(roll), np.sin(roll)
    C = np.zeros((n, 3, 3))  # C_nb = R_z(ψ) R_x(roll), pitch 0
    C[:, 0, 0], C[:, 0, 1], C[:, 0, 2] = cy, -sy * cr, sy * sr
    C[:, 1, 0], C[:, 1, 1], C[:, 1, 2] = sy, cy * cr, -cy * sr
    C[:, 2, 1], C[:, 2, 2] = sr, cr
    f_b = np.einsum("nji,nj->ni", C, f_n)

    lever = np.asarray(lever_arm_b_m, dtype=np.float64)
    sig_p = np.full((n, 3), sigma_pos_m)
    sig_v = np.full((n, 3), sigma_vel_mps)
    t0_ns = 1_400_000_000 * 1_000_000_000
    t_ns = t0_ns + np.round(t_s * 1e9).astype(np.int64)
    llh = np.stack([lat, lon, h], -1)
    pair = zero_difference_pair(t_ns, llh, vel, C, f_b, sig_p, sig_v, np.ones(n, dtype=bool), lever)
    # the estimator's own discretisation of the same model: Φ[i], Q_d[i] for (i−1, i]
    setup = build_setup(prepare_inputs(pair, opts), opts)
    sd0 = np.zeros(N_STATES)
    sd0[POS], sd0[VEL] = sigma_pos_m, sigma_vel_mps
    sd0[ATT] = (opts.tilt_sigma0_rad, opts.tilt_sigma0_rad, opts.heading_sigma0_rad)
    sd0[BG], sd0[BA] = opts.gyro_bias_sigma0_radps, opts.accel_bias_sigma0_mps2
    sd0[BARO] = opts.accel_bias_sigma0_mps2
    x = np.empty((n, N_STATES))
    x[0] = sd0 * rng.standard_normal(N_STATES)
    evals, evecs = np.linalg.eigh(setup.Qd[1:])
    Lq = evecs * np.sqrt(np.clip(evals, 0.0, None))[:, None, :]
    w = np.einsum("nij,nj->ni", Lq, rng.standard_normal((n - 1, N_STATES)))
    for i in range(1, n):
        x[i] = setup.Phi[i] @ x[i - 1] + w[i - 1]

    dpos = x[:, POS] + np.einsum("nij,nj->ni", skew(C @ lever), x[:, ATT])
    dpos += sig_p * rng.standard_normal((n, 3))
    dvel = x[:, VEL] + sig_v * rng.standard_normal((n, 3))
    two_boxes = clock_sigma_offset_s > 0.0 or clock_sigma_drift_ppm > 0.0
    if two_boxes:
        if clock_residual is None:
            clock_residual = (
                clock_sigma_offset_s * float(rng.standard_normal()),
                clock_sigma_drift_ppm * PPM * float(rng.standard_normal()),
            )
        tau = clock_residual[0] + clock_residual[1] * (t_s - t_s[n // 2])
        dpos += vel * tau[:, None]
        dvel += acc * tau[:, None]
    # the INS-predicted antenna position and the INS velocity, as the aligner reports them
    R_Mi, R_Ni = radii_m(lat)
    ins_llh = llh + np.stack(
        [dpos[:, 0] / (R_Mi + h), dpos[:, 1] / ((R_Ni + h) * np.cos(lat)), -dpos[:, 2]], -1
    )
    pair = replace(
        pair, ins_llh=ins_llh, ins_vel_ned_mps=vel + dvel, dpos_ned_m=dpos, dvel_ned_mps=dvel
    )
    truth = pd.DataFrame({"t_gps_ns": t_ns, **{nm: x[:, j] for j, nm in enumerate(STATE_NAMES)}})
    if two_boxes and clock_residual is not None:
        clock = ClockRelation(
            0.0, clock_sigma_offset_s, 0.0, clock_sigma_drift_ppm, int(t_ns[n // 2]), "estimated"
        )
        pair = replace(pair, clock=clock)
        for nm, val in zip(CLOCK_STATE_NAMES, clock_residual, strict=True):
            truth[nm] = val
    nav_g = np.einsum("nij,nj->ni", C, x[:, BG])
    nav_a = np.einsum("nij,nj->ni", C, x[:, BA])
    truth["gyro_drift_n_radps"], truth["gyro_drift_e_radps"] = nav_g[:, 0], nav_g[:, 1]
    truth["accel_bias_n_mps2"], truth["accel_bias_e_mps2"] = nav_a[:, 0], nav_a[:, 1]
    return LinearFlight(pair, truth)
