"""The text and JSON faces of ``navcert sensitivity``'s report (the numbers come from
:mod:`navcert.cli.sensitivity_cmd`, which builds them with :mod:`estimate.model`): units at the
edge (°/h, µg, arcsec, hours) and the layout."""

from __future__ import annotations

import math
from typing import Any

from estimate import OUTPUT_UNITS, PAPER_OMEGA0_FRACTION, SOURCE_UNITS, SOURCES, ModelSource
from navbase.units import (
    DEG_PER_H_TO_RAD_PER_S,
    RAD_TO_ARCSEC,
    S_PER_H,
    UG_TO_MPS2,
)

#: the units a user gives and reads each source's σ in, and the factor to SI
EDGE_UNITS: dict[str, tuple[str, float]] = {
    ModelSource.GYRO_DRIFT: ("°/h", DEG_PER_H_TO_RAD_PER_S),
    ModelSource.ACCEL_BIAS: ("µg", UG_TO_MPS2),
    ModelSource.RADIUS_ERROR: ("m", 1.0),
    ModelSource.GRAVITY_ERROR: ("µg", UG_TO_MPS2),
    ModelSource.GNSS_VEL_ERROR: ("m/s", 1.0),
    ModelSource.GNSS_POS_ERROR: ("m", 1.0),
}


def _hours(t_s: float) -> str:
    return f"{t_s / S_PER_H:g} h"


def _show(val: float, out: str) -> str:
    """A position [m] or tilt [rad] value, tilt shown in arcsec."""
    return f"{val:.4g} m" if out == "pos" else f"{val * RAD_TO_ARCSEC:.4g}″"


def render_text(rep: dict[str, Any]) -> str:
    """The human-readable layout of :func:`build_report`'s dict."""
    lines: list[str] = []
    lp, gc = rep["loop"], rep["gain_check"]
    lines.append(
        f"Loop: {lp['name']}  K1 = {lp['K1_per_s']:.6g} 1/s  K2 = {lp['K2_per_m']:.6g} 1/m  "
        f"K3 = {lp['K3_per_s']:.6g} 1/s   (R = {rep['params']['R_m']:.0f} m, "
        f"g = {rep['params']['g_mps2']} m/s², V = {rep['params']['V_mps']} m/s)"
    )
    poles = ", ".join(f"{re_:+.4g}{im:+.4g}j" for re_, im in gc["poles_per_s"])
    per = "none" if gc["period_s"] is None else f"{gc['period_s'] / 60:.1f} min"
    lines.append(
        f"Gain check: {'STABLE' if gc['stable'] else 'NOT asymptotically stable'}; poles [1/s]: "
        f"{poles}; ζ = {gc['damping']:.4g}; period {per}"
    )
    lines.extend(f"  warning: {w}" for w in gc["warnings"])
    lines.append("")
    lines.append(
        "The paper's printed steady-state sensitivities (its gains 3.72e-5, -1.6e-7, -6.2e-10):"
    )
    lines.append(
        f"  {'symbol':<11}{'printed':>11}{'reproduced':>13}{'correct*':>13}  unit / what it is"
    )
    for v in rep["paper_values"]:
        lines.append(
            f"  {v['symbol']:<11}{v['printed']:>11.4g}{v['reproduced']:>13.4g}"
            f"{v['correct']:>13.4g}  {v['unit']}: {v['what_it_actually_is']}"
        )
    lines.append(
        f"  * correct = the claimed quantity's steady state with correctly designed gains at "
        f"ω0 = {PAPER_OMEGA0_FRACTION} ω_s (a 22 h loop: the time-domain values below matter)"
    )
    lines.append("")
    ss = rep["steady_state"]
    if ss is None:
        lines.append(f"Steady state of the chosen loop: none ({rep['steady_state_note']})")
    else:
        lines.append("Steady state of the chosen loop, per unit source (SI):")
        for src in SOURCES:
            lines.append(
                f"  {src:<15} pos {ss['pos'][src]:>11.4g} m   tilt {ss['tilt'][src]:>11.4g} rad   "
                f"per {SOURCE_UNITS[src]}"
            )
    lines.append("")
    times = rep["times_s"]
    lines.append("Time-domain sensitivity U_i(t) per unit source, and U_i·σ_i for the given σ:")
    for src in SOURCES:
        s = rep["sensitivity"][src]
        sig = rep["sigmas_si"].get(src)
        for out, key in (("pos", "pos_per_unit"), ("tilt", "tilt_per_unit")):
            unit = f"{OUTPUT_UNITS[out]} per {SOURCE_UNITS[src]}"
            cells = "  ".join(f"{_hours(tk)}: {u:.4g}" for tk, u in zip(times, s[key], strict=True))
            weighted = ""
            if sig:
                weighted = "  → " + "  ".join(_show(abs(u) * sig, out) for u in s[key])
            lines.append(f"  {src:<15}{out:<5}[{unit}] {cells}{weighted}")
    lines.append("")
    sig_txt = ", ".join(
        f"{s} = {v / EDGE_UNITS[s][1]:g} {EDGE_UNITS[s][0]}" for s, v in rep["sigmas_si"].items()
    )
    lines.append(f"Variance budget σ² = Σ U_i² σ_i² (σ: {sig_txt}):")
    for out in ("pos", "tilt"):
        b = rep["budget"][out]
        for tk, total, rank in zip(times, b["total"], b["ranking"], strict=True):
            order = ", ".join(f"{r['source']} {_show(r['value'], out)}" for r in rank)
            lines.append(f"  {out:<5}{_hours(tk):>8}: σ = {_show(total, out)}; {order}")
        order = ", ".join(f"{r['source']} {_show(r['value'], out)}" for r in b["ranking_rms"])
        lines.append(f"  {out:<5}{'RMS':>8}: {order}")
    lines.append("")
    for v in rep["verdict"]["at_times"]:
        lines.append(f"Verdict: {v['text']}")
    lines.append(f"Verdict: {rep['verdict']['over_flight']['text']}")
    return "\n".join(lines)


def json_safe(obj: Any) -> Any:
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    return obj
