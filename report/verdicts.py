"""Verdicts: each criterion judged against an estimate and its uncertainty.

For a limit ``L`` on ``|x|`` and an estimate ``x̂ ± σ`` with ``k = Φ⁻¹(confidence)``:

- **pass** when ``|x̂| + kσ ≤ L`` (the INS meets the limit at that confidence),
- **fail** when ``|x̂| − kσ > L`` (it violates the limit at that confidence),
- **inconclusive** otherwise (the uncertainty straddles the limit), and whenever the value or
  σ is missing or not finite, or the configuration demands a consistent filter and it is not.

The overall result is ``fail`` if any verdict fails, else ``inconclusive`` if any is (or there
are none), else ``pass``; exit codes 0 / 1 / 2 follow (:data:`EXIT_CODES`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from report.criteria import Criteria, Criterion
from report.quantity import to_unit

PASS = "pass"
FAIL = "fail"
INCONCLUSIVE = "inconclusive"
#: the method does not apply to this INS (e.g. a GNSS-fused solution judged against its own GNSS)
NOT_APPLICABLE = "not_applicable"
EXIT_CODES: dict[str, int] = {PASS: 0, FAIL: 1, INCONCLUSIVE: 2, NOT_APPLICABLE: 2}


@dataclass(frozen=True, slots=True)
class Verdict:
    """One judged quantity; ``value``, ``sigma``, ``limit`` in ``unit`` (the report's unit)."""

    criterion: str  # the judged estimate, e.g. "gyro_drift_n"
    key: str  # the criteria-file key, e.g. "gyro_drift"
    value: float
    sigma: float
    limit: float
    unit: str
    result: str
    reason: str


@dataclass(frozen=True, slots=True)
class Measured:
    """A value and its 1σ in SI, as the verdicts need them; ``note`` says where it came from."""

    value: float
    sigma: float
    note: str = ""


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


def _verdict(c: Criterion, name: str, m: Measured | None, k: float, model: str) -> Verdict:
    unit = c.spec.unit
    limit = to_unit(c.limit_si, unit)
    if m is None:
        why = f"not estimated by the {model} model" if model else "not available"
        return Verdict(name, c.key, math.nan, math.nan, limit, unit, INCONCLUSIVE, why)
    value, sigma = to_unit(m.value, unit), to_unit(m.sigma, unit)
    result, reason = judge(value, sigma, limit, k)
    if m.note:
        reason = f"{reason}; {m.note}"
    return Verdict(name, c.key, value, sigma, limit, unit, result, reason)


def evaluate(
    criteria: Criteria,
    measured: Mapping[str, Measured],
    *,
    model: str = "",
    consistent: bool = True,
) -> list[Verdict]:
    """One verdict per (criterion, estimate) pair, in the configuration's order.

    ``measured`` maps estimate names (``gyro_drift_n``, ``radial_error_rate`` …) to SI values.
    When ``criteria.require_consistent`` and not ``consistent``, every result is inconclusive.
    """
    out: list[Verdict] = []
    for c in criteria.criteria:
        for name in c.spec.estimates:
            v = _verdict(c, name, measured.get(name), criteria.k, model)
            if criteria.require_consistent and not consistent and v.result != INCONCLUSIVE:
                v = Verdict(
                    v.criterion,
                    v.key,
                    v.value,
                    v.sigma,
                    v.limit,
                    v.unit,
                    INCONCLUSIVE,
                    f"filter innovations inconsistent (required consistent); would be {v.result}",
                )
            out.append(v)
    return out


def overall(verdicts: Sequence[Verdict]) -> str:
    """``fail`` if any fails, else ``inconclusive`` if any is or there are none, else ``pass``."""
    results = {v.result for v in verdicts}
    if FAIL in results:
        return FAIL
    if INCONCLUSIVE in results or not verdicts:
        return INCONCLUSIVE
    return PASS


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
    return Measured(value, sigma, note)
