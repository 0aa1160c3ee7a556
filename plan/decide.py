"""Will a criterion's verdict be decided? The probability, by the rule ``report.verdicts`` applies.

The verdict on ``|x| ≤ L`` with the estimate x̂ ± σ and k = Φ⁻¹(confidence) is decided (PASS or
FAIL, not inconclusive) when |x̂| ≤ L − kσ or |x̂| > L + kσ (``report.verdicts.judge``). For an
INS of its class the true value is x ~ N(0, σ_c²), σ_c the class's 1σ of the source
(``[ins_class]``: ``gyro_drift`` for the drifts and gyro biases, ``accel_bias`` for the
accelerometer biases; the model's prior for tilt and heading). The estimator's prior σ_0 and
its posterior σ (observability o = σ/σ_0) make x̂ = w (x + e) with w = 1 − o² and e the data's
error, so x̂ ~ N(0, s²), s² = w (w σ_c² + σ²) (s² = σ_c² − σ² when σ_c = σ_0; 0 for an
unobservable source, whose verdict is then decided only when kσ_0 ≤ L). Then

    P(decided) = P(|x̂| ≤ L − kσ) + P(|x̂| > L + kσ).

The verdict's σ is taken as predicted, the model fitting the flight (σ scale 1).

``radial_error_rate`` is measured, not estimated: its σ is the reference's share (‖σ_NE‖/t);
its value is the INS's horizontal error over time, drawn from the model's propagation without
data from the class priors (the position error at the epoch after ``min_time`` where its
spread per unit time is largest); a flight shorter than ``min_time`` cannot decide it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr  # the normal CDF (not scipy.stats: ~0.7 s of imports)

from estimate import Estimate, KalmanSetup, ModelSource, SmootherOptions, free_position_cov
from report import Criteria, Criterion, to_unit

#: criteria key → the [ins_class] key whose 1σ is the spread of the true values
CLASS_OF: dict[str, ModelSource] = {
    "gyro_drift": ModelSource.GYRO_DRIFT,
    "gyro_bias_body": ModelSource.GYRO_DRIFT,
    "accel_bias": ModelSource.ACCEL_BIAS,
    "accel_bias_body": ModelSource.ACCEL_BIAS,
}
#: draws of the INS's position error for radial_error_rate
RADIAL_DRAWS = 4000


@dataclass(frozen=True, slots=True)
class CriterionPrediction:
    """One verdict as predicted: ``sigma``, ``limit``, ``sigma_class`` in ``unit``."""

    criterion: str  # report.json's verdict name, e.g. "gyro_drift_n"
    key: str  # the criteria-file key
    sigma: float
    limit: float
    unit: str
    decidable_probability: float
    decidable: bool
    observability: float
    sigma_class: float
    reason: str


def p_decided(sigma: float, sigma0: float, sigma_c: float, limit: float, k: float) -> float:
    """P(|x̂| ≤ L − kσ or |x̂| > L + kσ) for x ~ N(0, σ_c²) (SI, any one unit); see the module."""
    if not (math.isfinite(sigma) and sigma >= 0.0):
        return 0.0
    o = min(1.0, sigma / sigma0) if sigma0 > 0.0 else 1.0
    w = 1.0 - o * o
    s = math.sqrt(max(w * (w * sigma_c**2 + sigma**2), 0.0))
    lo, hi = limit - k * sigma, limit + k * sigma
    if s <= 0.0:
        return 1.0 if lo >= 0.0 else 0.0
    p_pass = 2.0 * float(ndtr(lo / s)) - 1.0 if lo > 0.0 else 0.0
    p_fail = 2.0 * float(ndtr(-hi / s))
    return min(1.0, p_pass + p_fail)


def prior_position_cov(
    setup: KalmanSetup, options: SmootherOptions, ins_class_si: Mapping[str, float]
) -> np.ndarray:
    """(n, 2, 2) north/east position-error covariance of an INS of the class without data:
    the model's Φ, Q_d from the prior with the class's bias σ [m²]
    (``estimate.free_position_cov``)."""
    return free_position_cov(
        setup,
        ins_class_si.get(ModelSource.GYRO_DRIFT, options.gyro_bias_sigma0_radps),
        ins_class_si.get(ModelSource.ACCEL_BIAS, options.accel_bias_sigma0_mps2),
    )


def _radial(
    c: Criterion,
    t: np.ndarray,
    sigma_pos_ne_m: np.ndarray,
    P_ne_all: np.ndarray,
    k: float,
) -> tuple[float, float, str]:
    """(σ [m/s], P(decided), reason) of radial_error_rate; ``sigma_pos_ne_m`` (n, 2) the
    reference's 1σ per recorded epoch, ``P_ne_all`` from :func:`prior_position_cov`."""
    late = t >= max(c.min_time_s, 1e-9)
    if not late.any():
        return math.nan, 0.0, f"the flight is shorter than min_time ({c.min_time_s:g} s)"
    P_ne = P_ne_all[late]
    i = int(np.argmax((P_ne[:, 0, 0] + P_ne[:, 1, 1]) / t[late] ** 2))
    sigma = float(
        np.percentile(np.linalg.norm(sigma_pos_ne_m[late], axis=1) / t[late], c.percentile)
    )
    rng = np.random.default_rng(12)
    L = np.linalg.cholesky(P_ne[i] + 1e-12 * np.eye(2))
    rate = np.linalg.norm(rng.standard_normal((RADIAL_DRAWS, 2)) @ L.T, axis=1) / t[late][i]
    p = float(np.mean(np.abs(rate - c.limit_si) > k * sigma))
    why = (
        f"value: the class's position error at t = {t[late][i]:.0f} s without data "
        f"(median {to_unit(float(np.median(rate)), c.spec.unit):.3g} {c.spec.unit})"
    )
    return sigma, p, why


def predict_criteria(
    criteria: Criteria,
    est: Estimate,
    t_s: np.ndarray,
    setup: KalmanSetup,
    sigma_pos_ne_m: np.ndarray,
    ins_class_si: Mapping[str, float],
    probability: float,
    options: SmootherOptions,
) -> tuple[CriterionPrediction, ...]:
    """One prediction per (criterion, estimate) pair, in the criteria's order (as the verdicts).

    ``sigma_pos_ne_m`` (n, 2): the reference's 1σ of one recorded epoch (before thinning)."""
    out: list[CriterionPrediction] = []
    k = criteria.k
    P_ne: np.ndarray | None = None
    for c in criteria.criteria:
        unit = c.spec.unit
        limit = to_unit(c.limit_si, unit)
        for name in c.spec.estimates:
            if c.key == "radial_error_rate":
                if P_ne is None:
                    P_ne = prior_position_cov(setup, options, ins_class_si)
                sig_si, p, why = _radial(c, t_s, sigma_pos_ne_m, P_ne, k)
                obs, sc = math.nan, math.nan
            else:
                src = est.sources.get(name)
                if src is None:
                    out.append(
                        CriterionPrediction(
                            name,
                            c.key,
                            math.nan,
                            limit,
                            unit,
                            0.0,
                            False,
                            math.nan,
                            math.nan,
                            "not estimated by the 3-D model",
                        )
                    )
                    continue
                sig_si, obs = src.sigma, src.observability
                sigma0 = sig_si / obs if obs > 0.0 else sig_si
                sc_si = ins_class_si.get(CLASS_OF.get(c.key, ""), sigma0)
                p = p_decided(sig_si, sigma0, sc_si, c.limit_si, k)
                sc = to_unit(sc_si, unit)
                why = f"k = {k:.3g}: decided when |x̂| ≤ {limit:.3g} − kσ or > {limit:.3g} + kσ"
            sigma = to_unit(sig_si, unit) if math.isfinite(sig_si) else math.nan
            decidable = p >= probability
            out.append(
                CriterionPrediction(name, c.key, sigma, limit, unit, p, decidable, obs, sc, why)
            )
    return tuple(out)
