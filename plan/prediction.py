"""The prediction: the estimator's own 3-D error model run in covariance-only mode over a
trajectory, and what it means for each criterion.

Covariance-only (``estimate.covariance_run``, :mod:`estimate.ins3d_covariance`): the filter's
and the RTS smoother's covariances do not depend on the data, so the estimator itself runs over
the planned trajectory and returns the σ that processing the flight will report. The vertical
channel is the options' fixed one; ``vertical = "identify"`` identifies the loop from the
flight, whose gains' uncertainty widens accel_bias_z (and little else) beyond this prediction.

σ(t): the forward filter's σ at t, the σ of each quantity had the flight ended at t (exact for
the final tilt and heading; for the flight-mean biases, the σ of the bias state itself).
Decidability: ``plan.decide``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from align import AlignedPair
from estimate import (
    Estimate,
    ObservabilityRow,
    SmootherOptions,
    covariance_run,
    observability_table,
)
from plan.decide import CriterionPrediction, predict_criteria
from report import Criteria, shown


@dataclass(frozen=True, slots=True)
class EstimatePrediction:
    """Predicted 1σ of one report.json estimate, in its report ``unit``; ``observability``
    posterior/prior σ (1: the flight tells nothing)."""

    name: str
    sigma: float
    unit: str
    observability: float


@dataclass(frozen=True, slots=True)
class ConfoundPrediction:
    """Two quantities the flight will not separate: their correlation at the end."""

    a: str
    b: str
    correlation: float
    explanation: str


@dataclass(frozen=True)
class Prediction:
    """Everything predicted for one trajectory.

    ``t_s`` (n,) s since the start; ``sigma_t`` estimate name → (n,) forward σ in SI
    (``tilt_n_final``, ``tilt_e_final``, ``heading_error_final`` [rad] had the flight ended at
    t, ``gyro_drift_n|e`` [rad/s], ``accel_bias_n|e`` [m/s²], the body biases:
    ``estimate.CovarianceRun``); ``track_ne_m`` (n, 2) north/east from the start [m];
    ``estimate`` the packed covariance-only Estimate (values are zero)."""

    duration_s: float
    n_epochs: int
    estimates: Mapping[str, EstimatePrediction]
    criteria: tuple[CriterionPrediction, ...]
    confounds: tuple[ConfoundPrediction, ...]
    correlations: Mapping[str, float]
    t_s: np.ndarray
    sigma_t: Mapping[str, np.ndarray]
    track_ne_m: np.ndarray
    estimate: Estimate
    #: per estimate: observability, main confounds, what would separate it (as the report's)
    observability: tuple[ObservabilityRow, ...] = ()

    @property
    def all_decidable(self) -> bool:
        return all(c.decidable for c in self.criteria)


def predict(
    pair: AlignedPair,
    options: SmootherOptions,
    criteria: Criteria,
    ins_class_si: Mapping[str, float],
    probability: float,
    sigma_scale: float = 1.0,
) -> Prediction:
    """Predict every estimate's and criterion's σ for ``pair`` (see the module docstring).

    ``ins_class_si``: criteria ``[ins_class]`` key → 1σ of an INS of the class (SI), the
    spread of the true values the decidability assumes; ``probability``: the probability a
    criterion's verdict must be decided with to count as decidable; ``sigma_scale``: the
    reference σ of one recorded epoch over the pair's (√ thinning factor)."""
    cr = covariance_run(pair, options)
    est, sigma_t, t_s = cr.estimate, cr.sigma_t, cr.t_s
    estimates: dict[str, EstimatePrediction] = {}
    for name, src in est.sources.items():
        s = shown(src)
        estimates[name] = EstimatePrediction(name, s.sigma, s.unit, src.observability)
    confounds = tuple(
        ConfoundPrediction(c.a, c.b, c.correlation, c.explanation) for c in est.confounds
    )
    llh = pair.ref_llh
    north = (llh[:, 0] - llh[0, 0]) * 6_371_000.0
    east = (llh[:, 1] - llh[0, 1]) * 6_371_000.0 * np.cos(llh[:, 0])
    n0 = pair.t_gps_ns.size - t_s.size  # prepare_inputs starts at the first valid epoch
    sig_ne = pair.sigma_pos_ned_m[n0:, 0:2] * sigma_scale
    crit = predict_criteria(
        criteria, est, t_s, cr.setup, sig_ne, ins_class_si, probability, options
    )
    return Prediction(
        duration_s=float(t_s[-1]),
        n_epochs=int(t_s.size),
        estimates=estimates,
        criteria=crit,
        confounds=confounds,
        correlations=dict(est.correlations),
        t_s=t_s,
        sigma_t=sigma_t,
        track_ne_m=np.stack([north, east], -1),
        estimate=est,
        observability=observability_table(est),
    )


def criterion_series(p: Prediction, name: str) -> np.ndarray | None:
    """σ(t) (SI) of a criterion's estimate name (``tilt_n_final`` …), or None."""
    return p.sigma_t.get(name)


def finite(x: float) -> float | None:
    """``x`` when finite, else None (for JSON)."""
    return x if math.isfinite(x) else None


def names_of(preds: Sequence[CriterionPrediction]) -> list[str]:
    return [c.criterion for c in preds]
