"""``navcert simulate``: write a simulated An-148-style flight in each log format, with truth.

Example::

    navcert simulate --profile an148 --duration 20m --formats tlog,dataflash,mcap,ros1,ros2 \\
        --seed 1 --out DIR

Deterministic for a given seed and options. Durations accept ``90s``, ``20m``, ``1.5h`` or
plain seconds. Vectors (biases, lever arm) are comma-separated ``x,y,z`` in body FRD.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import fields
from pathlib import Path
from typing import Any

import click

from navcert.cli.bars import Bar
from sim import (
    FLIGHT_FORMATS,
    MODES,
    PROFILES,
    SIM_FORMATS,
    TLOG_CLOCKS,
    VERTICAL_AIDING,
    SimConfig,
    n_imu_steps,
    write_flight,
)
from sim import simulate as run_simulation

_DURATION = re.compile(r"^\s*(\d+(?:\.\d*)?|\.\d+)\s*([smh]?)\s*$")
_UNIT_S = {"": 1.0, "s": 1.0, "m": 60.0, "h": 3600.0}
#: show a progress bar above this many IMU steps
PROGRESS_MIN_STEPS = 200_000


def parse_duration(text: str, *, allow_zero: bool = False) -> float:
    """Seconds from ``90s``, ``20m``, ``1.5h`` or ``5400``; raises ``click.BadParameter``."""
    m = _DURATION.match(text)
    if not m or float(m.group(1)) < 0 or (float(m.group(1)) == 0 and not allow_zero):
        raise click.BadParameter(f"{text!r} is not a duration like 90s, 20m, 1.5h or 5400")
    return float(m.group(1)) * _UNIT_S[m.group(2)]


def _vector(text: str | None, n: int, name: str) -> tuple[float, ...] | None:
    if text is None:
        return None
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise click.BadParameter(
            f"{text!r} is not {n} comma-separated numbers", param_hint=name
        ) from None
    if len(values) != n:
        raise click.BadParameter(f"{text!r} needs {n} comma-separated numbers", param_hint=name)
    return values


def _formats(text: str) -> tuple[str, ...]:
    names = tuple(f.strip() for f in text.split(",") if f.strip())
    bad = [f for f in names if f not in SIM_FORMATS]
    if bad or not names:
        raise click.BadParameter(
            f"unknown format(s) {', '.join(bad) or '(none)'}; choose from {', '.join(SIM_FORMATS)}",
            param_hint="--formats",
        )
    return names


def _outage(text: str) -> tuple[float, float]:
    parts = text.split(":")
    if len(parts) != 2:
        raise click.BadParameter(f"{text!r} is not START:END", param_hint="--gnss-outage")
    return parse_duration(parts[0], allow_zero=True), parse_duration(parts[1])


def _size(path: Path) -> int:
    if path.is_dir():
        return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())
    return path.stat().st_size


@click.command("simulate")
@click.option("--profile", type=click.Choice(PROFILES), default="an148", show_default=True)
@click.option("--duration", default="2.5h", show_default=True, help="90s, 20m, 1.5h, seconds.")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), required=True)
@click.option(
    "--formats",
    default=",".join(FLIGHT_FORMATS),
    show_default=True,
    help="Comma-separated format names.",
)
@click.option("--split", is_flag=True, help="INS (+IMU) and GNSS in two files per format.")
@click.option(
    "--gnss-formats",
    default=None,
    help="With --split: the GNSS file's format for each of --formats.",
)
@click.option("--no-imu", is_flag=True, help="Leave the raw IMU stream out of the files.")
@click.option("--mode", type=click.Choice(MODES), default="free", show_default=True)
@click.option("--omega0", type=float, default=None, help="Corrected mode: loop pole ω0 [rad/s].")
@click.option(
    "--vertical-aiding",
    type=click.Choice(VERTICAL_AIDING),
    default="baro",
    show_default=True,
    help="Height the INS's vertical loop is closed on (none: free inertial).",
)
@click.option(
    "--vertical-order",
    type=click.Choice(["2", "3"]),
    default="3",
    show_default=True,
    help="Vertical loop order: 3 (poles at −1/τ) or 2 (ω0, ζ).",
)
@click.option("--baro-tau", type=float, default=100.0, show_default=True, help="3rd order: τ [s]")
@click.option(
    "--vertical-omega0", type=float, default=0.02, show_default=True, help="2nd order: ω0 [rad/s]"
)
@click.option("--vertical-zeta", type=float, default=0.707, show_default=True, help="2nd order: ζ")
@click.option("--imu-rate", type=float, default=100.0, show_default=True, help="Hz")
@click.option("--ins-rate", type=float, default=50.0, show_default=True, help="Hz")
@click.option("--gnss-rate", type=float, default=5.0, show_default=True, help="Hz")
@click.option("--gnss-sigma-h", type=float, default=0.5, show_default=True, help="m, per axis")
@click.option("--gnss-sigma-v", type=float, default=1.0, show_default=True, help="m")
@click.option("--gnss-sigma-vel", type=float, default=0.05, show_default=True, help="m/s")
@click.option("--gnss-outage", multiple=True, help="START:END (durations) without reference.")
@click.option(
    "--clock-offset",
    type=float,
    default=3.25,
    show_default=True,
    help="s to add to INS stamps at mid-flight to get GPS time.",
)
@click.option("--clock-drift-ppm", type=float, default=5.0, show_default=True)
@click.option(
    "--tlog-clock",
    type=click.Choice(TLOG_CLOCKS),
    default="recorder",
    show_default=True,
    help="tlog clocks: SYSTEM_TIME from the INS recorder's clock, or 'linked': SYSTEM_TIME "
    "from the autopilot's GPS-set UTC and GPS_RAW_INT in the receiver's UTC.",
)
@click.option(
    "--system-time-error",
    type=float,
    default=0.0,
    show_default=True,
    help="--tlog-clock linked: the autopilot's UTC minus the receiver's, s.",
)
@click.option("--gyro-bias", default=None, help="°/h x,y,z (default: drawn from the σ).")
@click.option("--gyro-bias-sigma", type=float, default=0.01, show_default=True, help="°/h")
@click.option("--accel-bias", default=None, help="µg x,y,z (default: drawn from the σ).")
@click.option("--accel-bias-sigma", type=float, default=35.0, show_default=True, help="µg")
@click.option("--arw", type=float, default=0.002, show_default=True, help="°/√h")
@click.option("--vrw", type=float, default=20.0, show_default=True, help="µg/√Hz")
@click.option("--radius-error", type=float, default=0.0, show_default=True, help="ΔR, m")
@click.option("--gravity-error", type=float, default=0.0, show_default=True, help="Δg, m/s²")
@click.option("--initial-tilt", default=None, help="arcsec N,E (INS − truth).")
@click.option("--heading-error", type=float, default=0.0, show_default=True, help="° INS − truth")
@click.option("--lever-arm", default=None, help="GNSS antenna in body FRD, m x,y,z.")
@click.option("--lat", type=float, default=50.0, show_default=True, help="start latitude °")
@click.option("--lon", type=float, default=30.0, show_default=True, help="start longitude °")
@click.option("--heading", type=float, default=0.0, show_default=True, help="start heading °")
@click.option("--perfect", is_flag=True, help="No sensor, model, alignment or GNSS errors.")
@click.option(
    "--plan",
    "plan_file",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    default=None,
    help="Fly a navcert plan file: its legs, start, speed, altitude and reference (rate, σ) "
    "replace --profile, --duration, --lat/--lon/--heading and the --gnss-* rate and σ.",
)
def simulate(**opt: Any) -> None:
    """Simulate a flight and write its logs and truth files into --out."""
    cfg = config_from_options(opt)
    formats = _formats(opt["formats"])
    gnss_formats = _formats(opt["gnss_formats"]) if opt["gnss_formats"] else None
    total = n_imu_steps(cfg)
    bar = Bar(total=total, unit="step", desc="simulating", disable=total < PROGRESS_MIN_STEPS)
    with bar:

        def step(k: int) -> None:
            bar.update(k)

        flight = run_simulation(cfg, progress=step)
        bar.update(total - bar.n)
    paths = write_flight(
        flight, opt["out_dir"], formats, opt["split"], imu=not opt["no_imu"],
        gnss_formats=gnss_formats, tlog_clock=opt["tlog_clock"],
        system_time_error_s=opt["system_time_error"],
    )  # fmt: skip
    click.echo(f"simulated {cfg.profile}, {cfg.duration_s:.0f} s, seed {cfg.seed}:")
    for p in paths:
        click.echo(f"  {p}  ({_size(p) / 1e6:.2f} MB)")


def config_from_options(opt: dict[str, Any]) -> SimConfig:
    """The :class:`SimConfig` the command-line options describe."""
    outages: Sequence[tuple[float, float]] = tuple(_outage(o) for o in opt["gnss_outage"])
    values: dict[str, Any] = {
        "profile": opt["profile"],
        "duration_s": parse_duration(opt["duration"]),
        "seed": opt["seed"],
        "mode": opt["mode"],
        "omega0_radps": opt["omega0"],
        "vertical_aiding": opt["vertical_aiding"],
        "vertical_loop_order": int(opt["vertical_order"]),
        "baro_time_constant_s": opt["baro_tau"],
        "vertical_omega0_radps": opt["vertical_omega0"],
        "vertical_zeta": opt["vertical_zeta"],
        "imu_rate_hz": opt["imu_rate"],
        "ins_rate_hz": opt["ins_rate"],
        "gnss_rate_hz": opt["gnss_rate"],
        "gnss_sigma_h_m": opt["gnss_sigma_h"],
        "gnss_sigma_v_m": opt["gnss_sigma_v"],
        "gnss_sigma_vel_mps": opt["gnss_sigma_vel"],
        "gnss_outages_s": outages,
        "clock_offset_s": opt["clock_offset"],
        "clock_drift_ppm": opt["clock_drift_ppm"],
        "gyro_bias_deg_per_h": _vector(opt["gyro_bias"], 3, "--gyro-bias"),
        "gyro_bias_sigma_deg_per_h": opt["gyro_bias_sigma"],
        "accel_bias_ug": _vector(opt["accel_bias"], 3, "--accel-bias"),
        "accel_bias_sigma_ug": opt["accel_bias_sigma"],
        "angle_random_walk_deg_per_sqrt_h": opt["arw"],
        "velocity_random_walk_ug_per_sqrt_hz": opt["vrw"],
        "radius_error_m": opt["radius_error"],
        "gravity_error_mps2": opt["gravity_error"],
        "initial_tilt_arcsec": _vector(opt["initial_tilt"], 2, "--initial-tilt") or (0.0, 0.0),
        "initial_heading_error_deg": opt["heading_error"],
        "lever_arm_b_m": _vector(opt["lever_arm"], 3, "--lever-arm") or (0.0, 0.0, 0.0),
        "start_lat_deg": opt["lat"],
        "start_lon_deg": opt["lon"],
        "start_heading_deg": opt["heading"],
    }
    known = {f.name for f in fields(SimConfig)}
    assert set(values) <= known
    if opt.get("plan_file") is not None:
        from plan import load_plan, sim_config

        planned = (
            "profile",
            "duration_s",
            "start_lat_deg",
            "start_lon_deg",
            "start_heading_deg",
            "gnss_rate_hz",
            "gnss_sigma_h_m",
            "gnss_sigma_v_m",
            "gnss_sigma_vel_mps",
        )
        rest = {k: v for k, v in values.items() if k not in planned}
        cfg = sim_config(load_plan(opt["plan_file"]), **rest)
        return cfg.without_errors() if opt["perfect"] else cfg
    cfg = SimConfig(**values)
    return cfg.without_errors() if opt["perfect"] else cfg
