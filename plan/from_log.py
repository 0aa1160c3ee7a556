"""A recorded trajectory judged as a pattern: the plan equivalent to a log, for the comparison.

``navcert plan --from-log`` predicts over the recorded trajectory itself (``plan.trajectory.
pair_from_log``). To say what another pattern *of the same duration* would have decided, it
also needs plans to compare with: :func:`equivalent_plan` is a straight leg from the log's
start (position, initial heading), at its median ground speed (at least
:data:`MIN_SPEED_MPS`, so that the alternatives' turns can be flown) and mean height, lasting
as long as the log's usable reference, with the log's reference rate and median stated 1σ.
The comparison (``plan.advice.compare``) then lists that straight leg and the standard
alternatives built from it (``plan.advice.alternatives``), all simulated by ``sim`` from the
same start. No addition is searched: an addition would be flown after the recorded trajectory,
which the profile machinery cannot continue.
"""

from __future__ import annotations

import math

import numpy as np

from align import AlignedPair
from navbase.units import NS_PER_S, RAD_TO_DEG
from plan.errors import PlanError
from plan.format import FlightPlan, Reference
from sim import Segment, utc_iso_from_gps_ns

#: slowest speed the equivalent plan flies [m/s] (a hovering log's alternatives need turns)
MIN_SPEED_MPS = 10.0
#: the start time used when the log's is before the simulator's leap-second table [UTC]
DEFAULT_TIME_UTC = FlightPlan("", "").time_utc


def equivalent_plan(pair: AlignedPair, name: str, path: str) -> tuple[FlightPlan, tuple[str, ...]]:
    """The straight-leg plan equivalent to the recorded ``pair`` (module docstring) and notes
    on what was assumed."""
    ok = pair.valid & np.all(np.isfinite(pair.ref_llh), axis=1)
    idx = np.flatnonzero(ok)
    if idx.size < 2:
        raise PlanError(f"{path}: fewer than two valid reference epochs")
    t_s = (pair.t_gps_ns[idx] - pair.t_gps_ns[idx[0]]) / NS_PER_S
    duration = float(t_s[-1])
    dt = float(np.median(np.diff(t_s)))
    vel = pair.ref_vel_ned_mps[idx]
    vel = np.where(np.isfinite(vel), vel, pair.ins_vel_ned_mps[idx])
    gs = np.hypot(vel[:, 0], vel[:, 1])
    speed = float(np.nanmedian(gs)) if np.isfinite(gs).any() else 0.0
    moving = np.flatnonzero(np.nan_to_num(gs) > 1.0)
    j = moving[0] if moving.size else 0
    heading = math.degrees(math.atan2(vel[j, 1], vel[j, 0])) % 360.0 if moving.size else 0.0
    notes: list[str] = []
    if not speed >= MIN_SPEED_MPS:
        notes.append(
            f"The log's median ground speed is {speed:.3g} m/s; the alternatives fly at "
            f"{MIN_SPEED_MPS:g} m/s so that their turns can be flown."
        )
        speed = MIN_SPEED_MPS
    # before the simulator's leap-second table: any date will do (the covariance does not
    # depend on it)
    time_utc = utc_iso_from_gps_ns(float(pair.t_gps_ns[idx[0]])) or DEFAULT_TIME_UTC
    sp = pair.sigma_pos_ned_m[idx]
    sv = pair.sigma_vel_ned_mps[idx]
    ref = Reference(
        rate_hz=round(1.0 / dt, 6),
        sigma_h_m=float(np.nanmedian(sp[:, 0:2])),
        sigma_v_m=float(np.nanmedian(sp[:, 2])),
        sigma_vel_mps=float(np.nanmedian(sv)),
    )
    llh = pair.ref_llh[idx]
    plan = FlightPlan(
        path=path,
        name=f"straight leg equivalent to {name}",
        lat_deg=float(llh[0, 0]) * RAD_TO_DEG,
        lon_deg=float(llh[0, 1]) * RAD_TO_DEG,
        time_utc=time_utc,
        heading_deg=heading,
        alt_m=float(np.mean(llh[:, 2])),
        speed_mps=speed,
        reference=ref,
        segments=(Segment("straight", duration_s=duration),),
    )
    return plan, tuple(notes)
