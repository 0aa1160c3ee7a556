"""The ``plan`` profile: a flight flown as a sequence of :class:`~sim.config.Segment` pieces.

Each piece is built from the same raised-cosine transitions as the other profiles
(``sim.profile``): a turn ramps the bank in at no more than the roll-rate limit, holds the bank
that gives its rate (tan φ = V ψ̇ / g, or the stated bank), and ramps out; a climb ramps the
height by ``climb_m`` over its duration (the flight-path angle follows from the vertical speed).
Flown at the cruise speed and angle of attack, starting at ``cruise_alt_m`` and
``start_heading_deg``. :func:`segment_durations` gives each piece's duration, so that a caller
(``navcert plan``) can set ``SimConfig.duration_s`` to their sum.
"""

from __future__ import annotations

import numpy as np

from navbase.units import DEG_TO_RAD
from sim.config import Segment, SimConfig
from sim.errors import SimConfigError
from sim.profile import (
    CRUISE_AOA_DEG,
    G_NOMINAL_MPS2,
    Channel,
    _Plan,
    _ramp_heading_change_rad,
)


def turn_shape(cfg: SimConfig, seg: Segment, speed_mps: float) -> tuple[float, float, float]:
    """Bank [rad] (signed), ramp and hold time [s] of the turn ``seg`` at ``speed_mps``."""
    turn_rad = seg.turn_deg * DEG_TO_RAD
    if seg.bank_deg is not None:
        bank = abs(seg.bank_deg) * DEG_TO_RAD
    else:
        rate = (seg.turn_rate_deg_s or cfg.turn_rate_deg_s) * DEG_TO_RAD
        bank = float(np.arctan(speed_mps * rate / G_NOMINAL_MPS2))
    if not 0.0 < bank < 60.0 * DEG_TO_RAD:
        raise SimConfigError("segments", f"a turn's bank must be in (0°, 60°), got {bank:.3g} rad")
    roll_rate = cfg.roll_rate_max_deg_s * DEG_TO_RAD
    for _ in range(80):
        ramp = 0.5 * np.pi * bank / roll_rate
        ramps = 2.0 * _ramp_heading_change_rad(bank, ramp, speed_mps)
        hold = (abs(turn_rad) - ramps) / (G_NOMINAL_MPS2 * np.tan(bank) / speed_mps)
        if hold >= 0.0:
            return float(np.sign(turn_rad)) * bank, float(ramp), float(hold)
        bank *= 0.9  # a small turn: a shallower bank, so that the ramps fit
    raise SimConfigError("segments", f"cannot fit a {seg.turn_deg:g}° turn")


def segment_durations(cfg: SimConfig, segments: tuple[Segment, ...]) -> list[float]:
    """Duration [s] of each piece at the cruise speed (a zero turn takes no time)."""
    out: list[float] = []
    for seg in segments:
        if seg.kind == "turn":
            if seg.turn_deg == 0.0:
                out.append(0.0)
                continue
            _, ramp, hold = turn_shape(cfg, seg, cfg.speed_mps)
            out.append(2.0 * ramp + hold)
        else:
            out.append(float(seg.duration_s))
    return out


def plan_channels(cfg: SimConfig) -> tuple[_Plan, float]:
    """The control channels of ``cfg.segments`` (phases: cruise 2, turn 3, climb/descent 1/4)
    and the starting height [m]."""
    plan = _Plan(
        speed=Channel(cfg.speed_mps),
        alt=Channel(cfg.cruise_alt_m),
        bank=Channel(0.0),
        aoa=Channel(CRUISE_AOA_DEG * DEG_TO_RAD),
    )
    t = 0.0
    for seg, dur in zip(cfg.segments, segment_durations(cfg, cfg.segments), strict=True):
        if dur <= 0.0:
            continue
        if seg.kind == "turn":
            bank, ramp, hold = turn_shape(cfg, seg, cfg.speed_mps)
            plan.bank.add(t, ramp, bank)
            plan.bank.add(t + ramp + hold, ramp, -bank)
            plan.phases.append((t, t + dur, 3))
        elif seg.kind == "climb":
            if seg.climb_m != 0.0:
                plan.alt.add(t, dur, seg.climb_m)
            plan.phases.append((t, t + dur, 1 if seg.climb_m > 0 else 4))
        else:
            plan.phases.append((t, t + dur, 2))
        t += dur
    plan.phases.append((t, t + 1.0, 2))
    return plan, cfg.cruise_alt_m
