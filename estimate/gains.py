"""Gain design for the corrected single-channel loop, and the check of a gain set (MODEL.md §2).

The correct characteristic polynomial factors as ``(p + K3)(p² + K1 p + g(1/R − K2))``: the
position channel has the pole −K3, the velocity/tilt pair the quadratic. A triple pole at
−ω0 (Vyshnegradsky a1 = a2 = 3) therefore gives K1 = 2ω0, K2 = 1/R − ω0²/g, K3 = ω0.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass

import numpy as np

from estimate.errors import ModelError
from estimate.loop import DEFAULT_PARAMS, Gains, LoopParams, characteristic_polynomial
from navbase.units import S_PER_H

#: a velocity/tilt pair with a damping ratio below this is reported as barely damped
BARELY_DAMPED_ZETA = 0.1
#: radius errors the loop must tolerate [m]: a sphere of 6370 km is off the WGS-84 radii of
#: curvature by up to ~30 km, plus flight altitude up to ~15 km
FRAGILE_RADIUS_M = 50_000.0
#: a slowest time constant longer than this [s] means the loop hardly corrects over a flight
SLOW_TIME_CONSTANT_S = 4.0 * S_PER_H
#: |Re p| below this [1/s] counts as zero (a marginal pole)
_MARGINAL_RATE_PER_S = 1e-15


@dataclass(frozen=True, slots=True)
class GainCheck:
    """What a gain set does to the loop.

    ``poles`` (3,) complex [1/s]: the vel/tilt pair then the position pole −K3.
    ``damping``: damping ratio ζ of the vel/tilt pair (−Re p/|p|; 0 for free inertial).
    ``period_s``: period of its oscillation (inf if it does not oscillate).
    ``radius_limit_m``: radius error ΔR above which the vel/tilt pair goes unstable
    (1/K2 − R for K2 > 0, inf otherwise). ``time_constant_s``: slowest 1/|Re p| (inf if marginal).
    """

    stable: bool
    poles: np.ndarray
    damping: float
    period_s: float
    radius_limit_m: float
    time_constant_s: float
    warnings: tuple[str, ...]


def design_gains(omega0_radps: float, params: LoopParams = DEFAULT_PARAMS) -> Gains:
    """Gains putting a triple pole at −ω0 in the correct polynomial (ω0 [rad/s] > 0)."""
    if not (math.isfinite(omega0_radps) and omega0_radps > 0.0):
        raise ModelError(f"omega0 must be finite and > 0 rad/s, got {omega0_radps!r}")
    w = omega0_radps
    return Gains(2.0 * w, 1.0 / params.R_m - w * w / params.g_mps2, w)


def paper_printed_gains() -> Gains:
    """The gains as printed in the paper: K1 = 3.72e-5, K2 = −1.6e-7, K3 = −6.2e-10."""
    return Gains(3.72e-5, -1.6e-7, -6.2e-10)


def paper_design_gains(omega0_radps: float, params: LoopParams = DEFAULT_PARAMS) -> Gains:
    """Gains from the paper's misprinted (2) with a1 = a2 = 3 and constant term ω0³.

    Solves K1 + K3 = 3ω0, K1K3 − gK2 − g/R = 3ω0², gK2K3 − gK3/R = ω0³. Eliminating K1
    and K2 leaves the cubic K3³ − 3ω0 K3² + (2g/R + 3ω0²) K3 + ω0³ = 0; its real root of
    smallest magnitude is taken (for the paper's ω0 it is the only real root). At the paper's
    ω0 this gives 3.7230e-5, −1.57033e-7, −6.2040e-10.
    """
    if not (math.isfinite(omega0_radps) and omega0_radps > 0.0):
        raise ModelError(f"omega0 must be finite and > 0 rad/s, got {omega0_radps!r}")
    w, g, R = omega0_radps, params.g_mps2, params.R_m
    roots = np.roots([1.0, -3.0 * w, 2.0 * g / R + 3.0 * w * w, w**3])
    scale = max(abs(r) for r in roots)
    real = [float(r.real) for r in roots if abs(r.imag) <= 1e-9 * scale]
    if not real:  # pragma: no cover - a real cubic always has a real root
        raise ModelError("the paper's polynomial (2) has no real solution for K3")
    K3 = min(real, key=abs)
    K1 = 3.0 * w - K3
    K2 = (K1 * K3 - g / R - 3.0 * w * w) / g
    return Gains(K1, K2, K3)


def _pair_poles(gains: Gains, params: LoopParams) -> np.ndarray:
    """Roots of p² + K1 p + g(1/R − K2), shape (2,) complex."""
    wn2 = params.g_mps2 * (1.0 / params.R_m - gains.K2_per_m)
    half = -0.5 * gains.K1_per_s
    disc = half * half - wn2
    scale = max(half * half, abs(wn2))
    if abs(disc) <= 1e-12 * scale:  # a double root: rounding must not invent an oscillation
        disc = 0.0
    root = cmath.sqrt(disc)
    return np.array([half + root, half - root], dtype=complex)


def check_gains(gains: Gains, params: LoopParams = DEFAULT_PARAMS) -> GainCheck:
    """Poles, stability, damping, period and warnings for ``gains`` in the correct model."""
    K1, K2, K3 = gains.as_tuple()
    g, R = params.g_mps2, params.R_m
    pair = _pair_poles(gains, params)
    poles = np.concatenate([pair, np.array([-K3 + 0j])])
    # cross-check the factorisation against the full polynomial (guards the algebra)
    coeffs = characteristic_polynomial(gains, params)
    rebuilt = np.real(np.poly(poles))
    if not np.allclose(rebuilt, coeffs, rtol=1e-9, atol=1e-9 * np.abs(coeffs).max() * 1e-12):
        raise ModelError(f"pole factorisation mismatch: {rebuilt} vs {coeffs}")  # pragma: no cover

    warnings: list[str] = []
    stable = bool(np.all(poles.real < -_MARGINAL_RATE_PER_S))
    wn2 = g * (1.0 / R - K2)
    p_mag = float(np.abs(pair[0]))
    damping = float(-pair[0].real / p_mag) + 0.0 if p_mag > 0 else 0.0  # + 0.0: no −0
    osc = float(np.max(np.abs(pair.imag)))
    period_s = 2.0 * math.pi / osc if osc > 0 else math.inf

    if gains == Gains(0.0, 0.0, 0.0):
        warnings.append(
            "free inertial: no corrections; the Schuler oscillation is undamped and the "
            "position error integrates without bound"
        )
    else:
        if K3 < 0.0:
            warnings.append(
                f"unstable position channel: K3 = {K3:.4g} 1/s < 0 puts a pole at "
                f"+{-K3:.3g} 1/s (time constant {1.0 / -K3 / S_PER_H:.3g} h)"
            )
        elif K3 == 0.0:
            warnings.append("position channel uncorrected (K3 = 0): position error integrates")
        if wn2 <= 0.0:
            warnings.append(
                f"unstable velocity/tilt pair: K2 = {K2:.6g} 1/m ≥ 1/R = {1.0 / R:.6g} 1/m"
            )
        elif K1 < 0.0:
            warnings.append(f"unstable velocity/tilt pair: K1 = {K1:.4g} 1/s < 0 (growing)")
        elif K1 == 0.0:
            warnings.append("velocity/tilt pair undamped (K1 = 0): Schuler-type oscillation")
        elif damping < BARELY_DAMPED_ZETA:
            warnings.append(
                f"barely damped velocity/tilt pair: ζ = {damping:.4f}, period "
                f"{period_s / 60.0:.1f} min"
            )

    radius_limit_m = 1.0 / K2 - R if K2 > 0.0 else math.inf
    if radius_limit_m < FRAGILE_RADIUS_M and wn2 > 0.0:
        warnings.append(
            f"fragile: the velocity/tilt pair goes unstable for a radius error "
            f"ΔR > {radius_limit_m:.0f} m (K2 = {K2:.6g} 1/m is within "
            f"{(1.0 / R - K2) / (1.0 / R):.2e} of 1/R)"
        )

    rates = np.abs(poles.real)
    time_constant_s = (
        1.0 / float(rates.min()) if stable and rates.min() > _MARGINAL_RATE_PER_S else math.inf
    )
    if stable and time_constant_s > SLOW_TIME_CONSTANT_S:
        warnings.append(
            f"slow: the slowest time constant is {time_constant_s / S_PER_H:.1f} h; over a "
            f"flight the loop hardly corrects and behaves almost like an uncorrected one"
        )
    return GainCheck(
        stable=stable,
        poles=poles,
        damping=damping,
        period_s=period_s,
        radius_limit_m=radius_limit_m,
        time_constant_s=time_constant_s,
        warnings=tuple(warnings),
    )
