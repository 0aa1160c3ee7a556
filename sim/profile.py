"""Flight profiles: smooth control channels (speed, altitude, bank, angle of attack) in time.

A profile is built from *transitions*: a channel moves from one value to another with a
raised-cosine ramp, so its rate is continuous (zero at both ends). Turns are coordinated: the
bank ramps in at no more than the roll-rate limit, holds at the bank that gives the wanted
turn rate (tan φ = V ψ̇ / g), and ramps out; the heading follows from ψ̇ = g tan φ / V.

Profiles:

- ``straight``: cruise only, straight and level at the start heading.
- ``racetrack``: cruise only, legs of ``leg_s`` joined by 180° right turns.
- ``plan``: the pieces of ``SimConfig.segments`` (straight, turns, climbs) in order
  (``sim.legs``; ``navcert plan`` files).
- ``an148``: ground alignment, take-off roll, a two-step climb to the cruise altitude, a test
  pattern (racetrack legs, a box of 90° turns, a ±45° dog-leg, repeated as time allows),
  descent, approach, touchdown and roll-out to a stop.

:func:`build_profile` returns :class:`Kinematics` on the simulator's time grid.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from navbase.units import DEG_TO_RAD
from sim.config import SimConfig
from sim.errors import SimConfigError

G_NOMINAL_MPS2 = 9.80665  # used only to choose bank angles for the turns
TAKEOFF_SPEED_MPS = 75.0
TAKEOFF_ROLL_S = 35.0
ROTATION_S = 5.0
CLIMB_AOA_DEG = 3.0
CRUISE_AOA_DEG = 2.0
FIRST_STEP_M = 900.0
FIRST_STEP_S = 150.0
CLIMB_MEAN_VZ_MPS = 8.0
DESCENT_MEAN_VZ_MPS = 10.0
APPROACH_FROM_M = 600.0
APPROACH_S = 240.0
ROLLOUT_S = 40.0
STOP_S = 60.0
SPEED_CHANGE_S = 300.0
MIN_AN148_S = 900.0
MIN_LEG_S = 30.0


@dataclass(slots=True)
class Channel:
    """A scalar channel: ``initial`` plus raised-cosine transitions ``(t0, t1, delta)``."""

    initial: float
    transitions: list[tuple[float, float, float]] = field(default_factory=list)

    def add(self, t0_s: float, duration_s: float, delta: float) -> None:
        if duration_s <= 0:
            raise ValueError("transition duration must be positive")
        self.transitions.append((t0_s, t0_s + duration_s, delta))

    def value_at(self, t_s: float) -> float:
        return float(self.evaluate(np.array([t_s]))[0][0])

    def evaluate(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Value and time derivative (per second) at times ``t_s`` (n,), sorted ascending."""
        x = np.full(t_s.shape, self.initial, dtype=np.float64)
        dx = np.zeros_like(x)
        for t0, t1, delta in self.transitions:
            i0, i1 = np.searchsorted(t_s, [t0, t1])
            s = (t_s[i0:i1] - t0) / (t1 - t0)
            x[i0:i1] += delta * 0.5 * (1.0 - np.cos(np.pi * s))
            dx[i0:i1] += delta * 0.5 * np.pi / (t1 - t0) * np.sin(np.pi * s)
            x[i1:] += delta
        return x, dx


@dataclass(frozen=True, slots=True)
class Kinematics:
    """Truth kinematics on the time grid ``t_s`` (n,) [s since start].

    ``vel_ned_mps`` (n, 3); Euler angles ``yaw_rad, pitch_rad, roll_rad`` (n,); ``alt0_m``
    the starting ellipsoidal height (the height itself follows from integrating vel_d).
    ``phase`` (n,) int codes (see :data:`PHASES`).
    """

    t_s: np.ndarray
    vel_ned_mps: np.ndarray
    yaw_rad: np.ndarray
    pitch_rad: np.ndarray
    roll_rad: np.ndarray
    alt0_m: float
    phase: np.ndarray


PHASES = {0: "ground", 1: "climb", 2: "cruise", 3: "turn", 4: "descent"}


@dataclass(slots=True)
class _Plan:
    speed: Channel
    alt: Channel
    bank: Channel
    aoa: Channel
    phases: list[tuple[float, float, int]] = field(default_factory=list)


def _ramp_heading_change_rad(bank_rad: float, ramp_s: float, speed_mps: float) -> float:
    s = np.linspace(0.0, 1.0, 4001)
    tan_phi = np.tan(bank_rad * 0.5 * (1.0 - np.cos(np.pi * s)))
    return float(G_NOMINAL_MPS2 / speed_mps * ramp_s * np.trapezoid(tan_phi, s))


def _turn(cfg: SimConfig, speed_mps: float, turn_rad: float) -> tuple[float, float, float]:
    """Bank [rad], ramp time and hold time [s] of a coordinated turn by ``turn_rad``."""
    rate = cfg.turn_rate_deg_s * DEG_TO_RAD
    bank = float(np.arctan(speed_mps * rate / G_NOMINAL_MPS2))
    roll_rate = cfg.roll_rate_max_deg_s * DEG_TO_RAD
    for _ in range(60):
        ramp = 0.5 * np.pi * bank / roll_rate
        ramps = 2.0 * _ramp_heading_change_rad(bank, ramp, speed_mps)
        rate_now = G_NOMINAL_MPS2 * np.tan(bank) / speed_mps
        hold = (abs(turn_rad) - ramps) / rate_now
        if hold >= 0.0:
            return float(np.sign(turn_rad)) * bank, float(ramp), float(hold)
        bank *= 0.9
    raise SimConfigError("turn_rate_deg_s", "cannot fit the turn with the roll-rate limit")


def _turn_duration(cfg: SimConfig, speed_mps: float, turn_deg: float) -> float:
    _, ramp, hold = _turn(cfg, speed_mps, turn_deg * DEG_TO_RAD)
    return 2.0 * ramp + hold


def _add_turn(plan: _Plan, cfg: SimConfig, t0: float, speed_mps: float, turn_deg: float) -> float:
    bank, ramp, hold = _turn(cfg, speed_mps, turn_deg * DEG_TO_RAD)
    plan.bank.add(t0, ramp, bank)
    plan.bank.add(t0 + ramp + hold, ramp, -bank)
    end = t0 + 2.0 * ramp + hold
    plan.phases.append((t0, end, 3))
    return end


def _pattern(profile: str, leg_s: float) -> list[tuple[float, float]]:
    """One cycle of the test pattern: (straight leg before the turn [s], turn [deg])."""
    racetrack = [(leg_s, 180.0)] * 4
    if profile == "racetrack":
        return racetrack
    box = [(leg_s / 2.0, 90.0)] * 4
    dogleg = [(leg_s / 4.0, 45.0), (60.0, -45.0)]
    return racetrack + box + dogleg


def _fill_pattern(plan: _Plan, cfg: SimConfig, t_start: float, t_end: float) -> None:
    """Fly the pattern from ``t_start``; legs shrink when not even its first turn would fit."""
    first_turn = _turn_duration(cfg, cfg.speed_mps, 180.0)
    window = t_end - t_start
    leg = cfg.leg_s
    if leg + first_turn > window:
        leg = max(MIN_LEG_S, window - first_turn - MIN_LEG_S)
    cycle = _pattern(cfg.profile, leg)
    t = t_start
    i = 0
    while True:
        leg, turn = cycle[i % len(cycle)]
        dur = _turn_duration(cfg, cfg.speed_mps, turn)
        if t + leg + dur > t_end:
            break
        t = _add_turn(plan, cfg, t + leg, cfg.speed_mps, turn)
        i += 1


def _cruise_plan(cfg: SimConfig) -> tuple[_Plan, float]:
    plan = _Plan(
        speed=Channel(cfg.speed_mps),
        alt=Channel(cfg.cruise_alt_m),
        bank=Channel(0.0),
        aoa=Channel(CRUISE_AOA_DEG * DEG_TO_RAD),
    )
    plan.phases.append((0.0, cfg.duration_s, 2))
    if cfg.profile == "racetrack":
        _fill_pattern(plan, cfg, 0.0, cfg.duration_s)
    return plan, cfg.cruise_alt_m


def _an148_plan(cfg: SimConfig) -> tuple[_Plan, float]:
    d = cfg.duration_s
    if d < MIN_AN148_S:
        raise SimConfigError("duration_s", f"the an148 profile needs ≥ {MIN_AN148_S:.0f} s")
    h0 = cfg.ground_alt_m
    t_align = min(cfg.ground_align_s, 0.1 * d)
    fixed = t_align + TAKEOFF_ROLL_S + FIRST_STEP_S + APPROACH_S + ROLLOUT_S + STOP_S
    speed_change = min(SPEED_CHANGE_S, 0.2 * (d - fixed))
    step1 = min(FIRST_STEP_M, cfg.cruise_alt_m - h0)
    upper = cfg.cruise_alt_m - h0 - step1  # climbed in step 2
    upper_down = cfg.cruise_alt_m - h0 - APPROACH_FROM_M
    budget = 0.4 * (d - fixed)
    t_up_down = upper / CLIMB_MEAN_VZ_MPS + upper_down / DESCENT_MEAN_VZ_MPS
    if t_up_down > budget:  # short flight: a lower cruise
        scale = budget / t_up_down
        upper *= scale
        upper_down = upper + step1 - APPROACH_FROM_M
    t_climb2 = max(upper / CLIMB_MEAN_VZ_MPS, 60.0)
    t_desc = max(upper_down / DESCENT_MEAN_VZ_MPS, 60.0)

    plan = _Plan(speed=Channel(0.0), alt=Channel(h0), bank=Channel(0.0), aoa=Channel(0.0))
    t_roll = t_align
    t_lift = t_roll + TAKEOFF_ROLL_S
    plan.phases.append((0.0, t_lift, 0))
    plan.speed.add(t_roll, TAKEOFF_ROLL_S, TAKEOFF_SPEED_MPS)
    plan.aoa.add(t_lift - ROTATION_S, ROTATION_S, CLIMB_AOA_DEG * DEG_TO_RAD)
    plan.alt.add(t_lift, FIRST_STEP_S, step1)
    t_c2 = t_lift + FIRST_STEP_S
    plan.speed.add(t_c2, speed_change, cfg.speed_mps - TAKEOFF_SPEED_MPS)
    plan.aoa.add(t_c2, speed_change, (CRUISE_AOA_DEG - CLIMB_AOA_DEG) * DEG_TO_RAD)
    if upper > 0:
        plan.alt.add(t_c2, t_climb2, upper)
    t_cruise = t_c2 + max(t_climb2, speed_change) + 60.0
    plan.phases.append((t_lift, t_cruise, 1))

    t_touch = d - STOP_S - ROLLOUT_S
    t_app = t_touch - APPROACH_S
    t_d = t_app - t_desc
    t_slow = max(t_d, t_app - speed_change)  # slow down late in the descent
    if t_d < t_cruise + 60.0:
        raise SimConfigError("duration_s", f"{d:.0f} s is too short for the an148 profile")
    plan.phases.append((t_cruise, t_d, 2))
    _fill_pattern(plan, cfg, t_cruise, t_d - 60.0)
    plan.alt.add(t_d, t_desc, -upper_down)
    plan.speed.add(t_slow, speed_change, TAKEOFF_SPEED_MPS - cfg.speed_mps)
    plan.aoa.add(t_slow, speed_change, (CLIMB_AOA_DEG - CRUISE_AOA_DEG) * DEG_TO_RAD)
    plan.alt.add(t_app, APPROACH_S, -APPROACH_FROM_M)
    plan.phases.append((t_d, t_touch, 4))
    plan.aoa.add(t_touch - ROTATION_S, ROTATION_S + 10.0, -CLIMB_AOA_DEG * DEG_TO_RAD)
    plan.speed.add(t_touch, ROLLOUT_S, -TAKEOFF_SPEED_MPS)
    plan.phases.append((t_touch, d + 1.0, 0))
    return plan, h0


def build_profile(cfg: SimConfig, t_s: np.ndarray) -> Kinematics:
    """Truth kinematics of ``cfg.profile`` at the times ``t_s`` (n,) [s], ascending from 0."""
    if cfg.profile == "plan":
        from sim.legs import plan_channels  # builds on this module's channels

        plan, alt0 = plan_channels(cfg)
    else:
        plan, alt0 = _an148_plan(cfg) if cfg.profile == "an148" else _cruise_plan(cfg)
    speed, _ = plan.speed.evaluate(t_s)
    speed = np.maximum(speed, 0.0)
    _, alt_rate = plan.alt.evaluate(t_s)
    bank, _ = plan.bank.evaluate(t_s)
    aoa, _ = plan.aoa.evaluate(t_s)
    # heading: ψ̇ = g tan φ / V (bank is zero whenever the speed is low)
    yaw_rate = np.where(speed > 1.0, G_NOMINAL_MPS2 * np.tan(bank) / np.maximum(speed, 1.0), 0.0)
    dt = np.diff(t_s)
    yaw = cfg.start_heading_deg * DEG_TO_RAD + np.concatenate(
        [[0.0], np.cumsum(0.5 * (yaw_rate[1:] + yaw_rate[:-1]) * dt)]
    )
    vel = np.stack([speed * np.cos(yaw), speed * np.sin(yaw), -alt_rate], axis=-1)
    gamma = np.arctan2(alt_rate, np.maximum(speed, 1e-3))
    pitch = gamma + aoa
    phase = np.zeros(t_s.shape, dtype=np.int8)
    for t0, t1, code in plan.phases:
        i0, i1 = np.searchsorted(t_s, [t0, t1])
        phase[i0:i1] = code
    yaw_wrapped = (yaw + np.pi) % (2.0 * np.pi) - np.pi
    return Kinematics(t_s, vel, yaw_wrapped, pitch, bank, alt0, phase)
