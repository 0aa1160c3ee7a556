"""``navcert sensitivity``: the paper's printed numbers, what they are, and the correct ones.

Everything is computed by :mod:`estimate.model`; this module only converts units at the edge
(°/h, µg, arcsec, hours) and lays the numbers out, as text or as JSON (keys in ``--help``).
"""

from __future__ import annotations

import json
import math
import re
from typing import Any

import click
import numpy as np

from estimate import (
    FREE_INERTIAL,
    OUTPUT_UNITS,
    PAPER_OMEGA0_FRACTION,
    SOURCE_UNITS,
    SOURCES,
    Budget,
    Gains,
    LoopParams,
    ModelError,
    ModelSource,
    check_gains,
    design_gains,
    paper_conclusion,
    paper_design_gains,
    paper_printed_gains,
    paper_printed_sensitivities,
    schuler_rate,
    steady_state,
    unit_responses,
    variance_budget,
)
from navbase.units import (
    ARCSEC_TO_RAD,
    DEG_PER_H_TO_RAD_PER_S,
    PAPER_G_MPS2,
    PAPER_R_M,
    S_PER_H,
    UG_TO_MPS2,
)
from navcert.cli.sensitivity_text import EDGE_UNITS, json_safe, render_text

LOOPS = ("free", "designed", "paper-printed", "paper-design", "gains")
#: unit at the edge and factor to SI, for ``--sigma SOURCE=VALUE``
_TIME_RE = re.compile(r"^\s*([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*(h|min|s)\s*$")
_TIME_UNIT_S = {"h": S_PER_H, "min": 60.0, "s": 1.0}
#: points of the time grid the RMS ranking is taken over (0 … the last --times value)
RMS_GRID_POINTS = 721


def parse_times(text: str) -> list[float]:
    """ "1h,90min,300s" -> seconds; every item needs a unit (h, min, s)."""
    out: list[float] = []
    for item in text.split(","):
        m = _TIME_RE.match(item)
        if m is None:
            raise click.BadParameter(
                f"{item.strip()!r} is not a time; write e.g. 1h, 90min or 300s",
                param_hint="--times",
            )
        out.append(float(m.group(1)) * _TIME_UNIT_S[m.group(2)])
    return out


def _parse_gains(text: str) -> Gains:
    parts = text.split(",")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != 3:
        raise click.BadParameter(
            f"{text!r}: expected K1,K2,K3 (1/s, 1/m, 1/s)", param_hint="--gains"
        )
    return Gains(*values)


def _parse_sigmas(items: tuple[str, ...]) -> dict[str, float]:
    out: dict[str, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or name not in EDGE_UNITS:
            raise click.BadParameter(
                f"{item!r}: expected SOURCE=VALUE with SOURCE one of {', '.join(SOURCES)}",
                param_hint="--sigma",
            )
        try:
            out[name] = float(value) * EDGE_UNITS[name][1]
        except ValueError:
            raise click.BadParameter(
                f"{item!r}: {value!r} is not a number", param_hint="--sigma"
            ) from None
    return out


def _loop_gains(loop: str, fraction: float, gains: str | None, params: LoopParams) -> Gains:
    w0 = fraction * schuler_rate(params)
    if gains is not None:
        return _parse_gains(gains)
    if loop == "free":
        return FREE_INERTIAL
    if loop == "designed":
        return design_gains(w0, params)
    if loop == "paper-printed":
        return paper_printed_gains()
    if loop == "paper-design":
        return paper_design_gains(w0, params)
    raise click.BadParameter("--loop gains needs --gains K1,K2,K3", param_hint="--loop")


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _ranking_json(rank: list[tuple[str, float]]) -> list[dict[str, Any]]:
    return [{"source": s, "value": v} for s, v in rank]


def build_report(
    gains: Gains,
    loop: str,
    params: LoopParams,
    times_s: list[float],
    sigmas: dict[str, float],
    alpha0_rad: float,
) -> dict[str, Any]:
    """Everything the command prints, as one JSON-ready dict (SI units; keys in --help)."""
    check = check_gains(gains, params)
    t = np.asarray(times_s, dtype=np.float64)
    U = unit_responses(t, gains, params, alpha0_rad)
    try:
        ss: dict[str, dict[str, float]] | None = steady_state(gains, params, alpha0_rad)
        ss_note = "final values of the stable loop (final-value theorem)"
    except ModelError as err:
        ss, ss_note = None, str(err)
    grid = np.linspace(0.0, float(t.max()), RMS_GRID_POINTS)
    budget: Budget = variance_budget(grid, gains, params, sigmas, alpha0_rad)
    verdicts = [paper_conclusion(budget, float(tk)) for tk in t]
    overall = paper_conclusion(budget)

    def verdict_json(v: Any) -> dict[str, Any]:
        return {
            "t_s": v.at_t_s, "holds": v.holds, "holds_pos": v.holds_pos,
            "holds_tilt": v.holds_tilt, "dominant_pos": v.dominant_pos,
            "dominant_tilt": v.dominant_tilt, "share_pos": v.share_pos,
            "share_tilt": v.share_tilt, "text": v.text(),
        }  # fmt: skip

    return {
        "loop": {
            "name": loop,
            **{k: getattr(gains, k) for k in ("K1_per_s", "K2_per_m", "K3_per_s")},
        },
        "params": {"R_m": params.R_m, "g_mps2": params.g_mps2, "V_mps": params.V_mps},
        "alpha0_rad": alpha0_rad,
        "gain_check": {
            "stable": check.stable,
            "poles_per_s": [[float(p.real), float(p.imag)] for p in check.poles],
            "damping": _num(check.damping),
            "period_s": _num(check.period_s),
            "radius_limit_m": _num(check.radius_limit_m),
            "time_constant_s": _num(check.time_constant_s),
            "warnings": list(check.warnings),
        },
        "sigmas_si": dict(sigmas),
        "source_units": dict(SOURCE_UNITS),
        "paper_values": [
            {
                "symbol": v.symbol,
                "output": v.output,
                "source": v.source,
                "printed": v.printed,
                "reproduced": v.reproduced,
                "formula": v.formula,
                "what_it_actually_is": v.what_it_actually_is,
                "correct": v.correct,
                "correct_paper_gains": _num(v.correct_paper_gains),
                "unit": v.unit,
            }
            for v in paper_printed_sensitivities(params)
        ],
        "steady_state": ss,
        "steady_state_note": ss_note,
        "times_s": [float(x) for x in t],
        "sensitivity": {
            src: {
                "unit": SOURCE_UNITS[src],
                "vel_per_unit": U[:, 0, j].tolist(),
                "tilt_per_unit": U[:, 1, j].tolist(),
                "pos_per_unit": U[:, 2, j].tolist(),
            }
            for j, src in enumerate(SOURCES)
        },
        "budget": {
            out: {
                "unit": OUTPUT_UNITS[out],
                "total": [float(np.interp(tk, grid, budget.total[out])) for tk in t],
                "ranking": [_ranking_json(budget.ranking(out, float(tk))) for tk in t],
                "ranking_rms": _ranking_json(budget.ranking_rms(out)),
            }
            for out in ("pos", "tilt")
        },
        "verdict": {
            "at_times": [verdict_json(v) for v in verdicts],
            "over_flight": verdict_json(overall),
        },
    }


JSON_KEYS_HELP = """\b
JSON keys (--json; SI units, non-finite numbers as null):
  loop {name, K1_per_s, K2_per_m, K3_per_s}; params {R_m, g_mps2, V_mps}; alpha0_rad
  gain_check {stable, poles_per_s [[re, im]], damping, period_s, radius_limit_m,
    time_constant_s, warnings}
  sigmas_si {source: σ}; source_units {source: unit}
  paper_values [{symbol, output, source, printed, reproduced, formula,
    what_it_actually_is, correct, correct_paper_gains, unit}]
  steady_state {vel|tilt|pos: {source: per unit}} or null; steady_state_note
  times_s [t]; sensitivity {source: {unit, vel_per_unit, tilt_per_unit, pos_per_unit}}
  budget {pos|tilt: {unit, total [per t], ranking [per t: [{source, value}]],
    ranking_rms [{source, value}]}}
  verdict {at_times [{t_s, holds, holds_pos, holds_tilt, dominant_pos, dominant_tilt,
    share_pos, share_tilt, text}], over_flight {… t_s null}}
"""


@click.command(epilog=JSON_KEYS_HELP)
@click.option(
    "--loop",
    "loop",
    type=click.Choice(LOOPS),
    default="free",
    show_default=True,
    help="free inertial; designed (triple pole at −ω0, correct polynomial); the "
    "paper's printed gains; the paper's design from its misprinted (2); or --gains.",
)
@click.option(
    "--gains",
    "gains_text",
    metavar="K1,K2,K3",
    default=None,
    help="explicit gains [1/s, 1/m, 1/s] (implies --loop gains).",
)
@click.option(
    "--omega0-fraction",
    type=float,
    default=PAPER_OMEGA0_FRACTION,
    show_default=True,
    help="ω0 / ω_s for the designed loops.",
)
@click.option(
    "--speed",
    "speed_mps",
    type=float,
    default=200.0,
    show_default=True,
    help="ground speed V [m/s] (radius error acts as −V ΔR/R²).",
)
@click.option(
    "--times",
    "times_text",
    default="1h,2h,4h",
    show_default=True,
    help="times after the start at which to evaluate U_i(t) (units h, min, s).",
)
@click.option(
    "--gyro-drift",
    "gyro_deg_h",
    type=float,
    default=0.01,
    show_default=True,
    help="gyro drift 1σ [°/h].",
)
@click.option(
    "--accel-bias",
    "accel_ug",
    type=float,
    default=25.0,
    show_default=True,
    help="accelerometer bias 1σ [µg].",
)
@click.option(
    "--sigma",
    "sigma_items",
    multiple=True,
    metavar="SOURCE=VALUE",
    help="1σ of another source, repeatable: radius_error [m], gravity_error [µg], "
    "gnss_vel_error [m/s], gnss_pos_error [m] (also gyro_drift [°/h], accel_bias [µg]).",
)
@click.option(
    "--alpha0-arcsec",
    type=float,
    default=0.0,
    show_default=True,
    help="nominal tilt through which a gravity error acts (−α0 Δg).",
)
@click.option("--json", "as_json", is_flag=True, help="print JSON (keys below) instead of text.")
def sensitivity(
    loop: str, gains_text: str | None, omega0_fraction: float, speed_mps: float,
    times_text: str, gyro_deg_h: float, accel_ug: float, sigma_items: tuple[str, ...],
    alpha0_arcsec: float, as_json: bool,
) -> None:  # fmt: skip
    """Sensitivity of position and tilt to each INS error source (the seed paper, checked).

    Prints the paper's nine printed values, their reproduction from its own formulas (and
    what they actually are), the correct values for the chosen loop (steady state and the
    time-domain U_i(t)), the gain check, and the variance-budget ranking σ² = Σ U_i² σ_i²
    for position and tilt with the verdict on the paper's conclusion "gyro drift dominates".
    """
    params = LoopParams(R_m=PAPER_R_M, g_mps2=PAPER_G_MPS2, V_mps=speed_mps)
    gains = _loop_gains(loop, omega0_fraction, gains_text, params)
    if gains_text is not None:
        loop = "gains"
    times_s = parse_times(times_text)
    sigmas: dict[str, float] = {
        ModelSource.GYRO_DRIFT: gyro_deg_h * DEG_PER_H_TO_RAD_PER_S,
        ModelSource.ACCEL_BIAS: accel_ug * UG_TO_MPS2,
    }
    sigmas.update(_parse_sigmas(sigma_items))
    rep = build_report(gains, loop, params, times_s, sigmas, alpha0_arcsec * ARCSEC_TO_RAD)
    if as_json:
        click.echo(json.dumps(json_safe(rep), indent=2, ensure_ascii=False))
    else:
        click.echo(render_text(rep))
