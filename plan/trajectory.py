"""The trajectory a prediction runs over, as the :class:`~align.pair.AlignedPair` of a flight with
no errors: from a plan (``sim``'s profile machinery, no noise drawn) or from recorded logs.

The differences are zero (a covariance-only run needs none: the filter's and smoother's
covariances do not depend on the data, and zero innovations never meet the gate); what matters
is the trajectory (position, velocity, attitude, specific force), the reference epochs and
their stated accuracies.

Thinning: a reference at ``rate_hz`` may be evaluated at a lower ``eval_rate_hz``: every
block of c = rate/eval epochs becomes one epoch whose σ is σ/√c (the block mean's), which
keeps the information about the slow error sources (tilt, biases; Schuler period 84 min) to
(ωT)²/24 of a signal at ω (the same argument as the vertical identification's block averages,
docs/model.md).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from align import AlignedPair
from estimate import zero_difference_pair
from navbase import rotation
from navbase.units import DEG_TO_RAD, NS_PER_S
from plan.errors import PlanError
from plan.format import FlightPlan
from sim import (
    SimConfig,
    SimConfigError,
    build_profile,
    segment_durations,
    truth_positions,
    utc_iso_to_gps_ns,
)


def sim_config(plan: FlightPlan, **fields: object) -> SimConfig:
    """The simulator's configuration that flies ``plan`` (``fields`` override, e.g. ``seed``,
    ``imu_rate_hz``); ``duration_s`` is the sum of the pieces' durations."""
    ref = plan.reference
    base = SimConfig(
        profile="plan",
        start_lat_deg=plan.lat_deg,
        start_lon_deg=plan.lon_deg,
        start_heading_deg=plan.heading_deg,
        cruise_alt_m=plan.alt_m,
        speed_mps=plan.speed_mps,
        turn_rate_deg_s=plan.turn_rate_deg_s,
        start_time_utc=plan.time_utc,
        gnss_rate_hz=ref.rate_hz,
        ins_rate_hz=max(ref.rate_hz, 10.0),
        imu_rate_hz=100.0,
        gnss_sigma_h_m=ref.sigma_h_m,
        gnss_sigma_v_m=ref.sigma_v_m,
        gnss_sigma_vel_mps=ref.sigma_vel_mps,
        segments=plan.segments,
        label=plan.name,
    )
    try:
        cfg = replace(base, duration_s=duration_s(plan, base), **fields)  # type: ignore[arg-type]
    except SimConfigError as err:
        raise PlanError(f"{plan.path}: the plan cannot be flown ({err})") from err
    return cfg


def duration_s(plan: FlightPlan, cfg: SimConfig | None = None) -> float:
    """Total duration of the plan [s] (turns at the cruise speed and the roll-rate limit)."""
    c = cfg if cfg is not None else sim_config(plan)
    try:
        return float(sum(segment_durations(c, plan.segments)))
    except SimConfigError as err:
        raise PlanError(f"{plan.path}: the plan cannot be flown ({err})") from err


def nominal_pair(plan: FlightPlan, eval_rate_hz: float | None = None) -> AlignedPair:
    """The error-free pair of ``plan`` at its reference epochs, thinned to ``eval_rate_hz``."""
    cfg = sim_config(plan)
    ref = plan.reference
    rate = min(ref.rate_hz, eval_rate_hz) if eval_rate_hz else ref.rate_hz
    scale = math.sqrt(ref.rate_hz / rate)
    n = max(2, math.floor(cfg.duration_s * rate) + 1)
    t_s = np.arange(n) / rate
    kin = build_profile(cfg, t_s)
    lat0, lon0 = plan.lat_deg * DEG_TO_RAD, plan.lon_deg * DEG_TO_RAD
    lat, lon, alt = truth_positions(kin.vel_ned_mps, 1.0 / rate, lat0, lon0, kin.alt0_m)
    q = rotation.from_euler(kin.yaw_rad, kin.pitch_rad, kin.roll_rad)
    C = rotation.to_dcm(q)
    t0 = utc_iso_to_gps_ns(plan.time_utc)
    t_ns = t0 + np.round(t_s * NS_PER_S).astype(np.int64)
    llh = np.stack([lat, lon, alt], -1)
    sig_p = np.tile([ref.sigma_h_m, ref.sigma_h_m, ref.sigma_v_m], (n, 1)) * scale
    sig_v = np.full((n, 3), ref.sigma_vel_mps * scale)
    valid = np.ones(n, dtype=bool)
    return zero_difference_pair(t_ns, llh, kin.vel_ned_mps, C, None, sig_p, sig_v, valid)


def pair_from_log(
    ins_path: Path | str, gnss_path: Path | str | None = None, eval_rate_hz: float | None = 1.0
) -> AlignedPair:
    """The trajectory and reference epochs of a recorded flight (ingest + align), its
    differences set to zero (the reference's positions and velocities, the INS attitude and
    specific force), thinned to ``eval_rate_hz`` (None: every epoch)."""
    from align import AlignOptions, align
    from ingest import load_flight

    log = load_flight(ins_path, gnss_path) if gnss_path is not None else load_flight(ins_path)
    pair = align(log, AlignOptions())
    if pair.C_nb is None:
        raise PlanError(f"{ins_path}: the INS stream has no attitude; the 3-D model needs it")
    t_s = (pair.t_gps_ns - pair.t_gps_ns[0]) / NS_PER_S
    dt = float(np.median(np.diff(t_s))) if t_s.size > 1 else 1.0
    c = max(1, round(1.0 / (eval_rate_hz * dt))) if eval_rate_hz else 1
    idx = np.arange(0, t_s.size, c)
    ok = pair.valid & np.all(np.isfinite(pair.ref_llh), axis=1)
    # a block's σ: the mean of its valid epochs' (σ/√valid count)
    counts = np.add.reduceat(ok.astype(np.float64), idx)
    valid = counts > 0
    scale = 1.0 / np.sqrt(np.maximum(counts, 1.0))[:, None]
    ref_v = np.all(np.isfinite(pair.ref_vel_ned_mps), axis=1)
    vel = np.where(ref_v[:, None], pair.ref_vel_ned_mps, pair.ins_vel_ned_mps)[idx]
    vel = np.nan_to_num(vel)
    fsp = pair.fsp_b_mps2[idx] if pair.fsp_b_mps2 is not None else None
    return zero_difference_pair(
        pair.t_gps_ns[idx],
        _filled(pair.ref_llh, ok)[idx],
        vel,
        pair.C_nb[idx],
        fsp,
        pair.sigma_pos_ned_m[idx] * scale,
        pair.sigma_vel_ned_mps[idx] * scale,
        valid & ok[idx],
        np.asarray(pair.lever_arm_b_m, dtype=np.float64),
    )


def _filled(a: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """Rows of ``a`` where not ``ok`` replaced by the previous good row (the first good one
    before it)."""
    good = np.flatnonzero(ok)
    if good.size == 0:
        raise PlanError("the log has no valid reference epoch")
    j = np.clip(np.searchsorted(good, np.arange(a.shape[0]), side="right") - 1, 0, None)
    out: np.ndarray = a[good[j]]
    return out
