"""Verdicts: each criterion judged against an estimate and its uncertainty.

For a limit ``L`` on ``|x|`` and an estimate ``x̂ ± σ`` with ``k = Φ⁻¹(confidence)``:

- **pass** when ``|x̂| + kσ ≤ L`` (the INS meets the limit at that confidence),
- **fail** when ``|x̂| − kσ > L`` (it violates the limit at that confidence),
- **inconclusive** otherwise (the uncertainty straddles the limit), and whenever the value or
  σ is missing or not finite, the configuration demands a consistent filter and it is not, or
  the error model demonstrably does not fit the flight (``ModelFit.fits`` False) for a value
  that rests on the model;
- **not_applicable** when the INS solution is GNSS-fused (``SolutionKind.FUSED``) and the
  criterion assumes an unaided INS (``CriterionSpec.assumes_unaided``).

σ is the stated σ times ``ModelFit.sigma_scale`` = max(1, √variance factor), never shrunk;
each verdict keeps both (``sigma`` is the one judged, ``sigma_stated`` the estimator's).

The overall result is ``fail`` if any verdict fails, else ``not_applicable`` if any verdict
is, else ``inconclusive`` if any is (or there are none), else ``pass``; exit codes 0 / 1 / 2
follow (:data:`EXIT_CODES`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np

from estimate import ModelFit, SolutionJudgement, SolutionKind
from report.criteria import Criteria, Criterion
from report.quantity import to_unit

PASS = "pass"
FAIL = "fail"
INCONCLUSIVE = "inconclusive"
#: the method does not apply to this INS (e.g. a GNSS-fused solution judged against its own GNSS)
NOT_APPLICABLE = "not_applicable"
RESULTS = (PASS, FAIL, INCONCLUSIVE, NOT_APPLICABLE)
EXIT_CODES: dict[str, int] = {PASS: 0, FAIL: 1, INCONCLUSIVE: 2, NOT_APPLICABLE: 2}


@dataclass(frozen=True, slots=True)
class Verdict:
    """One judged quantity; ``value``, ``sigma``, ``limit`` in ``unit`` (the report's unit).

    ``sigma`` is the σ judged: ``sigma_stated`` (the estimator's) × ``sigma_scale`` (the
    model fit's inflation, ≥ 1).
    """

    criterion: str  # the judged estimate, e.g. "gyro_drift_n"
    key: str  # the criteria-file key, e.g. "gyro_drift"
    value: float
    sigma: float
    limit: float
    unit: str
    result: str
    reason: str
    sigma_stated: float = math.nan
    sigma_scale: float = 1.0


@dataclass(frozen=True, slots=True)
class Measured:
    """A value and its 1σ in SI, as the verdicts need them; ``note`` says where it came from.

    ``from_model``: the value rests on the error model (a smoother estimate); False for a
    quantity measured directly from the differences (``radial_error_rate``).
    """

    value: float
    sigma: float
    note: str = ""
    from_model: bool = True


def judge(value: float, sigma: float, limit: float, k: float) -> tuple[str, str]:
    """Result and reason for ``|value| ≤ limit`` given ``sigma`` (any one unit) and ``k``."""
    if not (math.isfinite(value) and math.isfinite(sigma) and sigma >= 0.0):
        return INCONCLUSIVE, "no finite estimate with an uncertainty"
    lo, hi = abs(value) - k * sigma, abs(value) + k * sigma
    if hi <= limit:
        return PASS, f"|value| + {k:.3g}σ = {hi:.4g} ≤ limit {limit:.4g}"
    if lo > limit:
        return FAIL, f"|value| − {k:.3g}σ = {lo:.4g} > limit {limit:.4g}"
    return INCONCLUSIVE, f"[{max(lo, 0.0):.4g}, {hi:.4g}] (±{k:.3g}σ) straddles limit {limit:.4g}"


def sigma_scale_of(fit: ModelFit | None) -> float:
    """The factor every verdict's σ is multiplied by: max(1, fit.sigma_scale), 1 without a fit."""
    if fit is None or not math.isfinite(fit.sigma_scale):
        return 1.0
    return max(1.0, float(fit.sigma_scale))


def _verdict(
    c: Criterion, name: str, m: Measured | None, k: float, model: str, scale: float
) -> Verdict:
    unit = c.spec.unit
    limit = to_unit(c.limit_si, unit)
    if m is None:
        why = f"not estimated by the {model} model" if model else "not available"
        return Verdict(name, c.key, math.nan, math.nan, limit, unit, INCONCLUSIVE, why)
    value, stated = to_unit(m.value, unit), to_unit(m.sigma, unit)
    sigma = stated * scale
    result, reason = judge(value, sigma, limit, k)
    if scale > 1.0 and math.isfinite(stated):
        reason = f"{reason}; σ {sigma:.3g} = stated {stated:.3g} × {scale:.3g} (model fit)"
    if m.note:
        reason = f"{reason}; {m.note}"
    return Verdict(name, c.key, value, sigma, limit, unit, result, reason, stated, scale)


def _fused_reason(solution: SolutionJudgement, *, full: bool = True) -> str:
    """Why the solution is fused: its deciding reason (``full``), else where it came from."""
    if full and solution.reasons:
        return f"the INS solution is GNSS-fused (by {solution.reasons[0]})"
    return (
        f"the INS solution is GNSS-fused (decided by {solution.decided_by}: see the INS solution)"
    )


def evaluate(
    criteria: Criteria,
    measured: Mapping[str, Measured],
    *,
    model: str = "",
    consistent: bool = True,
    solution: SolutionJudgement | None = None,
    fit: ModelFit | None = None,
) -> list[Verdict]:
    """One verdict per (criterion, estimate) pair, in the configuration's order.

    ``measured`` maps estimate names (``gyro_drift_n``, ``radial_error_rate`` …) to SI values.
    ``solution``: the judged kind of INS solution (fused: criteria that assume an unaided INS
    are not_applicable); ``fit``: the model fit (σ inflated by its ``sigma_scale``; when it
    does not fit, no verdict on a model estimate passes or fails). When
    ``criteria.require_consistent`` and not ``consistent``, every result is inconclusive.
    """
    scale = sigma_scale_of(fit)
    fused = solution is not None and solution.kind == SolutionKind.FUSED
    contradicted = solution is not None and stated_against_bounded_data(solution)
    out: list[Verdict] = []
    for c in criteria.criteria:
        for name in c.spec.estimates:
            m = measured.get(name)
            v = _verdict(c, name, m, criteria.k, model, scale)
            if fused and c.spec.assumes_unaided and solution is not None:
                v = replace(
                    v,
                    result=NOT_APPLICABLE,
                    reason=f"not applicable: {_fused_reason(solution, full=False)}; the {c.key} "
                    "criterion "
                    f"assumes an unaided INS (by the numbers alone: {v.result})",
                )
            elif contradicted and c.spec.assumes_unaided and v.result == PASS:
                v = replace(
                    v,
                    result=INCONCLUSIVE,
                    reason="the INS is stated to be unaided, but its differences from the "
                    "reference stay bounded at the reference's noise for the whole flight, as a "
                    "GNSS-fused solution's do: a PASS cannot be certified against that evidence; "
                    f"would be {v.result}: {v.reason}",
                )
            elif (
                fit is not None
                and not fit.fits
                and v.result in (PASS, FAIL)
                and (m is None or m.from_model)
            ):
                why = "; ".join(fit.reasons) or "see the model-fit evidence"
                v = replace(
                    v,
                    result=INCONCLUSIVE,
                    reason=f"the error model does not fit this flight ({why}); would be "
                    f"{v.result}: {v.reason}",
                )
            elif criteria.require_consistent and not consistent and v.result != INCONCLUSIVE:
                v = replace(
                    v,
                    result=INCONCLUSIVE,
                    reason=f"filter innovations inconsistent (required consistent); would be "
                    f"{v.result}",
                )
            out.append(v)
    return out


def stated_against_bounded_data(solution: SolutionJudgement) -> bool:
    """True when the user stated an unaided INS (free or corrected) and the data test found the
    differences bounded at the reference's noise (fused-like): the statement is used, but no
    criterion that assumes an unaided INS may PASS on it (a FAIL still stands)."""
    return (
        solution.decided_by == "user"
        and solution.kind != SolutionKind.FUSED
        and solution.evidence.get("data_bounded", 0.0) == 1.0
    )


def overall(verdicts: Sequence[Verdict]) -> str:
    """``fail`` if any fails, else ``not_applicable`` if any is, else ``inconclusive`` if any
    is or there are none, else ``pass``."""
    results = {v.result for v in verdicts}
    if FAIL in results:
        return FAIL
    if NOT_APPLICABLE in results:
        return NOT_APPLICABLE
    if INCONCLUSIVE in results or not verdicts:
        return INCONCLUSIVE
    return PASS


def overall_reason(verdicts: Sequence[Verdict], solution: SolutionJudgement | None) -> str:
    """One sentence: why the overall result is what it is."""
    result = overall(verdicts)
    count = {r: sum(v.result == r for v in verdicts) for r in RESULTS}
    tally = ", ".join(f"{n} {r}" for r, n in count.items() if n)
    if not verdicts:
        return "no criteria were judged"
    if result == NOT_APPLICABLE and solution is not None:
        return (
            f"not applicable ({tally}): {_fused_reason(solution)}, so criteria that assume an "
            "unaided INS cannot judge it"
        )
    return {
        FAIL: f"the INS fails at least one criterion ({tally})",
        INCONCLUSIVE: f"no criterion fails, but not every one could be decided ({tally})",
        PASS: f"the INS passes every criterion ({tally})",
    }.get(result, tally)


def radial_error_rate(
    t_s: np.ndarray,
    dpos_ne_m: np.ndarray,
    sigma_ne_m: np.ndarray,
    valid: np.ndarray,
    *,
    percentile: float,
    min_time_s: float,
) -> Measured | None:
    """Observed horizontal radial error growth rate [m/s] at ``percentile`` over the flight.

    ``t_s`` (n,) seconds since the first epoch, ``dpos_ne_m`` (n, 2) INS − reference north/east
    [m], ``sigma_ne_m`` (n, 2) the reference's 1σ, ``valid`` (n,) bool. The rate at epoch i is
    r_i / t_i with r_i = ‖dpos_ne_m[i]‖, over valid epochs with t_i ≥ ``min_time_s``; σ is
    the reference-noise part (‖σ_ne‖ / t) at the same percentile. ``None`` when no epoch
    qualifies (flight shorter than ``min_time_s``, or no valid epoch).
    """
    t = np.asarray(t_s, dtype=np.float64)
    d = np.asarray(dpos_ne_m, dtype=np.float64)
    s = np.asarray(sigma_ne_m, dtype=np.float64)
    ok = np.asarray(valid, dtype=bool) & (t >= max(min_time_s, 1e-9)) & np.isfinite(d).all(axis=1)
    if not ok.any():
        return None
    rate = np.linalg.norm(d[ok], axis=1) / t[ok]
    sig = np.linalg.norm(np.nan_to_num(s[ok], nan=0.0), axis=1) / t[ok]
    value = float(np.percentile(rate, percentile))
    sigma = float(np.percentile(sig, percentile))
    note = f"{percentile:g}th percentile of r/t over {int(ok.sum())} epochs after {min_time_s:g} s"
    return Measured(value, sigma, note, from_model=False)
