"""Observability of each estimate and what would have decided it: one table for the acceptance
report (after the flight) and for ``navcert plan`` (before it).

Per source of an :class:`~estimate.result.Estimate`: its observability (posterior σ / prior σ,
1 = the flight told nothing), the quantities it remains correlated with at the end of the flight
(|ρ| ≥ :data:`MAIN_RHO` among the pairs the model watches, ``Estimate.correlations``; confounded
at |ρ| ≥ ``CONFOUND_RHO`` = 0.8, as the warnings) and the pattern that separates it from them:

- tilt ~ accelerometer bias (φ_N ~ b_E, φ_E ~ b_N): heading reversals (180° turns, a racetrack)
  rotate the body-fixed bias against the navigation frame while the tilt stays;
- gyro drift ~ heading (ε_E ~ ψ through Ω cos L + v_E/R, ε_N ~ ψ through v_N/R): a heading change
  of 90° or more moves the Earth and transport rates between the axes;
- weakly observed (observability > ``WEAK_OBSERVABILITY``) with no such partner: the body
  x/y accelerometer biases as the tilt ~ bias pair (in level flight they are the horizontal
  biases), any other: more time or manoeuvres, without a single pattern to name.

``patterns`` names ``navcert plan``'s standard alternatives (``plan.advice``) that separate the
pair, so that a report can point at them and the plan can check them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from estimate.ins3d_report import CONFOUND_RHO, WEAK_OBSERVABILITY
from estimate.names import Source
from estimate.result import Estimate

#: |ρ| at or above which a partner is listed as a main confound of an estimate
MAIN_RHO = 0.5
#: the body-axis accelerometer biases that are the horizontal ones in level flight
BODY_HORIZONTAL_ACCEL = (Source.ACCEL_BIAS_X, Source.ACCEL_BIAS_Y)
#: correlation-quantity name → the source (report.json estimate) name
SOURCE_OF = {
    "tilt_n": Source.TILT_N_FINAL,
    "tilt_e": Source.TILT_E_FINAL,
    "heading": Source.HEADING_ERROR_FINAL,
}
_TILT_BIAS = (
    "180° turns or a racetrack: heading reversals rotate the body-fixed accelerometer bias "
    "against the navigation frame while the tilt stays",
    ("add_180_turns", "racetrack"),
)
_DRIFT_HEADING = (
    "a heading change of 90° or more (or a racetrack): it moves the Earth and transport rates "
    "between the axes, so that a heading error and a drift no longer make the same rate",
    ("heading_change_90", "racetrack"),
)
#: the unordered pair of sources → (what separates them, plan's alternatives that do)
REMEDY: dict[frozenset[str], tuple[str, tuple[str, ...]]] = {
    frozenset({Source.TILT_N_FINAL, Source.ACCEL_BIAS_E}): _TILT_BIAS,
    frozenset({Source.TILT_E_FINAL, Source.ACCEL_BIAS_N}): _TILT_BIAS,
    frozenset({Source.GYRO_DRIFT_E, Source.HEADING_ERROR_FINAL}): _DRIFT_HEADING,
    frozenset({Source.GYRO_DRIFT_N, Source.HEADING_ERROR_FINAL}): _DRIFT_HEADING,
}


@dataclass(frozen=True, slots=True)
class Partner:
    """A quantity an estimate stays correlated with at the end of the flight."""

    name: str  # source name, e.g. "accel_bias_e"
    correlation: float
    confounded: bool  # |ρ| ≥ CONFOUND_RHO


@dataclass(frozen=True, slots=True)
class ObservabilityRow:
    """One estimate: ``observability`` (σ post/prior), ``weak`` (> WEAK_OBSERVABILITY), its
    main ``partners`` (strongest first), ``remedy`` (what would separate it; "" when it is
    well observed and separated) and ``patterns`` (plan.advice alternatives that do)."""

    estimate: str
    observability: float
    weak: bool
    partners: tuple[Partner, ...]
    remedy: str
    patterns: tuple[str, ...]


def observability_table(est: Estimate) -> tuple[ObservabilityRow, ...]:
    """The rows of every source of ``est``, in its order (see the module docstring)."""
    pairs: dict[str, list[Partner]] = {}
    for key, rho in est.correlations.items():
        a, _, b = key.partition("~")
        a, b = SOURCE_OF.get(a, a), SOURCE_OF.get(b, b)
        if not (math.isfinite(rho) and abs(rho) >= MAIN_RHO):
            continue
        for x, y in ((a, b), (b, a)):
            pairs.setdefault(x, []).append(Partner(y, rho, abs(rho) >= CONFOUND_RHO))
    rows: list[ObservabilityRow] = []
    for name, src in est.sources.items():
        obs = src.observability
        weak = math.isfinite(obs) and obs > WEAK_OBSERVABILITY
        partners = tuple(sorted(pairs.get(name, ()), key=lambda p: -abs(p.correlation)))
        remedy: str = ""
        patterns: tuple[str, ...] = ()
        if partners and (weak or partners[0].confounded):
            remedy, patterns = REMEDY.get(frozenset({name, partners[0].name}), ("", ()))
        if weak and not remedy and name in BODY_HORIZONTAL_ACCEL:
            remedy, patterns = _TILT_BIAS  # body x/y: the nav-frame biases, confounded with tilt
        if weak and not remedy:
            remedy = (
                f"weakly observed (posterior σ {obs:.0%} of the prior) without one dominant "
                "confound: a longer flight or more manoeuvres; navcert plan --from-log compares "
                "patterns of the same duration"
            )
        rows.append(ObservabilityRow(name, obs, weak, partners, remedy, patterns))
    return tuple(rows)


def confounds_text(row: ObservabilityRow) -> str:
    """``"accel_bias_e (ρ = +0.97, confounded); …"`` or "—"."""
    parts = [
        f"{p.name} (ρ = {p.correlation:+.2f}{', confounded' if p.confounded else ''})"
        for p in row.partners
    ]
    return "; ".join(parts) if parts else "—"
