"""The seed paper's printed numbers, reproduced from its own formulas, next to what is right.

The paper (Rogozhin, Lukinova, Druk) prints nine steady-state "sensitivity functions". Each is
reproduced here from the formula it prints, evaluated with its rounded gains
(K1 = 3.72e-5, K2 = −1.6e-7, K3 = −6.2e-10) and R = 6 370 000 m, V = 200 m/s; then labelled with
what the number actually is and given the correct value of the quantity it claims to be
(MODEL.md §3). Nothing here is used for prediction: that is :mod:`estimate.sensitivity`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from estimate.gains import design_gains, paper_design_gains, paper_printed_gains
from estimate.loop import (
    DEFAULT_PARAMS,
    I_TILT,
    I_VEL,
    PAPER_OMEGA0_FRACTION,
    Gains,
    LoopParams,
    schuler_rate,
    source_index,
    system_matrices,
)
from estimate.names import ModelSource
from estimate.sensitivity import steady_state

#: the nominal tilt [rad] that the printed ∂α/∂Δg = 1.4e-5 implies (the paper does not state it)
PAPER_IMPLIED_ALPHA0_RAD = 1.47e-3


@dataclass(frozen=True, slots=True)
class PaperValue:
    """One printed sensitivity.

    ``printed``: as printed (magnitude; the paper drops signs). ``reproduced``: the paper's own
    formula with its rounded gains (signed). ``correct``: the steady-state value of the claimed
    quantity in the correct model with correctly designed gains at the paper's ω0 = 0.01 ω_s.
    ``correct_paper_gains``: the same quantity with the paper's printed gains (NaN where that
    loop has no steady state: its position channel is unstable). ``unit``: SI, per unit source.
    """

    output: str  # "pos" | "tilt": what the paper claims the value is a sensitivity of
    source: str
    symbol: str
    printed: float
    reproduced: float
    formula: str
    what_it_actually_is: str
    correct: float
    correct_paper_gains: float
    unit: str


def paper_polynomial(gains: Gains, params: LoopParams = DEFAULT_PARAMS) -> np.ndarray:
    """The paper's misprinted (2), highest power first, shape (4,):
    p³ + (K3+K1)p² + (K1K3 − gK2 − g/R)p + gK2K3 − gK3/R."""
    K1, K2, K3 = gains.as_tuple()
    g, R = params.g_mps2, params.R_m
    return np.array([1.0, K1 + K3, K1 * K3 - g * K2 - g / R, g * K2 * K3 - g * K3 / R])


def paper_dimensionless(
    gains: Gains, omega0_radps: float, params: LoopParams = DEFAULT_PARAMS
) -> tuple[float, float, float]:
    """(a1, a2, a3) of the paper's (2) in dimensionless time p = ω0 p_τ (design: 3, 3, 1).

    With the printed (rounded) gains a2 becomes ≈ 192: rounding K2 destroys the design.
    """
    c = paper_polynomial(gains, params)
    w = omega0_radps
    return (float(c[1] / w), float(c[2] / w**2), float(c[3] / w**3))


def _pair_steady_state(gains: Gains, params: LoopParams, alpha0_rad: float) -> np.ndarray:
    """Steady state of the (δV, α) pair alone, shape (2, 6); NaN if that pair is unstable.

    The pair does not depend on δS, so its final values exist whenever K1 > 0, K2 < 1/R,
    even when the position channel (K3 < 0) is unstable.
    """
    if not (gains.K1_per_s > 0.0 and gains.K2_per_m < 1.0 / params.R_m):
        return np.full((2, 6), math.nan)
    F, G = system_matrices(gains, params, alpha0_rad)
    out: np.ndarray = -np.linalg.solve(F[:2, :2], G[:2, :])
    return out


def paper_printed_sensitivities(params: LoopParams = DEFAULT_PARAMS) -> list[PaperValue]:
    """The nine printed values in the paper's order (position first, then attitude)."""
    pg = paper_printed_gains()
    K1, K2, K3 = pg.as_tuple()
    R, V, g = params.R_m, params.V_mps, params.g_mps2
    D = K2 - 1.0 / R
    a0 = PAPER_IMPLIED_ALPHA0_RAD
    good = design_gains(PAPER_OMEGA0_FRACTION * schuler_rate(params), params)
    ss = steady_state(good, params, alpha0_rad=a0)
    pair_pg = _pair_steady_state(pg, params, a0)

    def ok(out: str, src: str) -> float:
        return ss[out][src]

    def pg_tilt(src: str) -> float:
        return float(pair_pg[I_TILT, source_index(src)])

    def pg_vel(src: str) -> float:
        return float(pair_pg[I_VEL, source_index(src)])

    nan = math.nan
    # the paper's (2) solved without rounding (−1.57033e-7 1/m)
    k2_unrounded = paper_design_gains(PAPER_OMEGA0_FRACTION * schuler_rate(params), params).K2_per_m
    artefact = -(k2_unrounded + 1.0 / R) / (k2_unrounded - 1.0 / R)
    M = ModelSource  # the sources, short: the table below is wide
    velocity_note = (
        "the steady-state VELOCITY sensitivity ∂δV/∂{s} = {v:.4g} (K3 cancelled), sign dropped"
    )
    return [
        PaperValue(
            "pos", M.RADIUS_ERROR, "∂ΔS/∂ΔR", 1.5e-5, V / R**2 / D,
            "V R⁻² K3 / (K3 (K2 − R⁻¹))",
            velocity_note.format(s="ΔR", v=pg_vel(M.RADIUS_ERROR)) + " [(m/s)/m]",
            ok("pos", M.RADIUS_ERROR), nan, "m/m",
        ),
        PaperValue(
            "pos", M.GNSS_POS_ERROR, "∂ΔS/∂ΔSc", 3.07e-10, (K2 * K3 + 1.0 / R) * K3 / D,
            "(K2K3 + R⁻¹) K3 / (K3 (K2 − R⁻¹)), evaluated without the K3 of the denominator",
            "an algebra slip: δS_ss = ΔSc + …, so the sensitivity is exactly 1",
            ok("pos", M.GNSS_POS_ERROR), nan, "m/m",
        ),
        PaperValue(
            "pos", M.GYRO_DRIFT, "∂ΔS/∂ω_dr", 3.16e6, -1.0 / D,
            "−K3 / (K3 (K2 − R⁻¹))",
            velocity_note.format(s="ω_dr", v=pg_vel(M.GYRO_DRIFT)) + " [(m/s)/(rad/s)]",
            ok("pos", M.GYRO_DRIFT), nan, "m/(rad/s)",
        ),
        PaperValue(
            "pos", M.GNSS_VEL_ERROR, "∂ΔS/∂ΔVc", 0.5, -K2 / D,
            "−K2K3 / (K3 (K2 − R⁻¹))",
            velocity_note.format(s="ΔVc", v=pg_vel(M.GNSS_VEL_ERROR)) + " [(m/s)/(m/s)]",
            ok("pos", M.GNSS_VEL_ERROR), nan, "m/(m/s)",
        ),
        PaperValue(
            "tilt", M.GNSS_VEL_ERROR, "∂Δα/∂ΔVc", 1.84e-5, K1 / R / D,
            "K1 R⁻¹ / (K2 − R⁻¹)",
            f"g times the tilt sensitivity (factor 1/g missing; with it "
            f"{pg_tilt(M.GNSS_VEL_ERROR):.4g}), sign dropped",
            ok("tilt", M.GNSS_VEL_ERROR), pg_tilt(M.GNSS_VEL_ERROR), "rad/(m/s)",
        ),
        PaperValue(
            "tilt", M.GYRO_DRIFT, "∂Δα/∂ω_dr", 117.4, K1 / D,
            "K1 / (K2 − R⁻¹)",
            f"g times the tilt sensitivity (factor 1/g missing; with it "
            f"{pg_tilt(M.GYRO_DRIFT):.4g} s), sign dropped",
            ok("tilt", M.GYRO_DRIFT), pg_tilt(M.GYRO_DRIFT), "rad/(rad/s)",
        ),
        PaperValue(
            "tilt", M.ACCEL_BIAS, "∂Δα/∂Δa", 9.5e-3, -(K2 + 1.0 / R) / D,
            "−(K2 + R⁻¹) / (K2 − R⁻¹)",
            f"a rounding artefact: K2 ≈ −1/R makes K2 + R⁻¹ a difference of rounded numbers "
            f"(with the unrounded K2 = {k2_unrounded:.6g} it is {artefact:.2g}); the true "
            f"sensitivity is 1/g = {1.0 / g:.4g} rad per m/s² for any stable gains",
            ok("tilt", M.ACCEL_BIAS), pg_tilt(M.ACCEL_BIAS), "rad/(m/s2)",
        ),
        PaperValue(
            "tilt", M.GRAVITY_ERROR, "∂Δα/∂Δg", 1.4e-5, (K2 + 1.0 / R) * a0 / D,
            "(K2 + R⁻¹) α / (K2 − R⁻¹)",
            f"needs an unstated nominal tilt α ≈ {a0 * 1e3:.2f} mrad, carries the same "
            f"rounding artefact; the true value is −α0/g",
            ok("tilt", M.GRAVITY_ERROR), pg_tilt(M.GRAVITY_ERROR), "rad/(m/s2)",
        ),
        PaperValue(
            "tilt", M.RADIUS_ERROR, "∂Δα/∂ΔR", 5.78e-10, -K1 * V / R**2 / D,
            "−K1 V R⁻² / (K2 − R⁻¹)",
            f"g times the tilt sensitivity with the wrong sign (with 1/g: "
            f"{pg_tilt(M.RADIUS_ERROR):.4g} rad/m)",
            ok("tilt", M.RADIUS_ERROR), pg_tilt(M.RADIUS_ERROR), "rad/m",
        ),
    ]  # fmt: skip
