"""The :class:`Estimate` a smoother returns: states over time, per-source estimates with σ,
consistency and observability evidence.

The sources' names (the keys of ``Estimate.sources`` and ``Estimate.derived``) are
:class:`estimate.names.Source` and :class:`estimate.names.Derived`, with their SI units; the
model names :class:`~estimate.names.Model`, the vertical channels
:class:`~estimate.names.VerticalKind` and the solution kinds :class:`SolutionKind`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING

import numpy as np

from estimate.names import Model, SolutionKind, VerticalKind

if TYPE_CHECKING:  # pandas only in annotations: not imported at start-up
    import pandas as pd


class EstimateWarningKind(StrEnum):
    OUTLIERS = "outliers"
    INCONSISTENT = "inconsistent"
    WEAK_OBSERVABILITY = "weak_observability"
    CONFOUNDED = "confounded"
    MODEL_MISMATCH = "model_mismatch"
    DERIVED_INPUT = "derived_input"
    ASSUMED = "assumed"
    #: the stated or recorded INS solution kind contradicts strong evidence (estimate.solution)
    SOLUTION_KIND = "solution_kind"
    OTHER = "other"


@dataclass(frozen=True, slots=True)
class EstimateWarning:
    kind: EstimateWarningKind
    message: str

    def __str__(self) -> str:
        return f"[{self.kind}] {self.message}"


@dataclass(frozen=True, slots=True)
class SourceEstimate:
    """One error source's estimate. ``value``/``sigma`` in SI ``unit`` ("rad/s", "m/s2", "rad").

    ``observability`` is posterior σ / prior σ (1 = the data told nothing, → 0 = well determined).
    """

    name: str
    value: float
    sigma: float
    unit: str
    observability: float = float("nan")
    description: str = ""


@dataclass(frozen=True, slots=True)
class Confound:
    """Two quantities the flight cannot separate, with their estimated correlation."""

    a: str
    b: str
    correlation: float
    explanation: str


@dataclass(frozen=True, slots=True)
class Consistency:
    """Normalised innovation squared (NIS) statistics with a chi-square verdict."""

    nis_mean: float
    dof: int  # measurement components per update
    n_updates: int
    lower: float  # 95 % band of the mean NIS
    upper: float
    verdict: str  # "consistent" | "optimistic" (σ too small) | "pessimistic" (σ too large)
    outliers_rejected: int
    gate_sigma: float


@dataclass(frozen=True, slots=True)
class SolutionJudgement:
    """The solution kind and how it was decided.

    ``decided_by``: ``"user"`` (``--ins-kind`` / the configuration), ``"provenance"`` (message
    types that are GNSS-fused by definition), ``"data"`` (residuals bounded at the reference's
    noise level, no Schuler growth) or ``"default"``. ``reasons``: sentences for the report.
    ``evidence``: the numbers the data test used (name -> value, units in the names).
    """

    kind: SolutionKind
    decided_by: str
    reasons: tuple[str, ...] = ()
    evidence: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class ModelFit:
    """Does the error model fit this flight? The evidence behind trusting its σ.

    ``variance_factor``: a-posteriori variance factor, mean NIS / dof over the accepted
    updates (1 = the stated noise is right). ``by_component``: the same per measured component
    (``dpos_n_m`` …). ``window_factors``: per consecutive time window of ``window_s``.
    ``tolerance``: the factor above which inconsistency is warned about (an engineering
    tolerance, not the χ² band); ``sigma_scale`` = max(1, √variance_factor): the verdicts
    multiply every σ by it, whatever the tolerance (never shrink). ``gated_fraction``: share
    of the measurement components the innovation gate threw away. ``excursions``: random-walk
    state -> its largest smoothed excursion in σ of its own random walk over the flight.
    ``fits``: False when the model demonstrably does not fit (then no verdict may PASS or FAIL
    on it); ``reasons`` says why.
    """

    variance_factor: float
    tolerance: float
    sigma_scale: float = 1.0
    by_component: Mapping[str, float] = field(default_factory=dict)
    window_s: float = math.nan
    window_factors: tuple[float, ...] = ()
    gated_fraction: float = 0.0
    excursions: Mapping[str, float] = field(default_factory=dict)
    fits: bool = True
    reasons: tuple[str, ...] = ()
    #: the thresholds of the judgement (``max_variance_factor``, ``window_s`` [s],
    #: ``max_window_ratio``, ``max_gated_fraction``, ``max_excursion_sigma`` …), for the report
    thresholds: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class VerticalModel:
    """The vertical-channel model the 3-D smoother used, and how it was chosen.

    General linear baro-inertial loop on the height error δr_D (NED, down):
    δṙ_D −= k1 δr_D; δv̇_D += −k2 δr_D + a; ȧ = −k3 δr_D. ``kind``: ``"free"`` (k = 0),
    ``"loop"`` (gains as given or identified), ``"gnss_height"`` (the vertical is aided by the
    reference height), ``"baro"`` (pure baro height) …; ``decided_by``: ``"config"``,
    ``"identified"`` (maximum likelihood from the flight) or ``"default"``. ``sigma_*``: 1σ of
    identified gains (NaN when given). ``description``: one sentence for the report.
    """

    kind: VerticalKind
    k1_per_s: float = 0.0
    k2_per_s2: float = 0.0
    k3_per_s3: float = 0.0
    decided_by: str = "default"
    sigma_k1_per_s: float = math.nan
    sigma_k2_per_s2: float = math.nan
    sigma_k3_per_s3: float = math.nan
    identifiable: bool = True
    description: str = ""
    #: loop order: 0 free, 2 (no integrator), 3 (with the integrator a); -1 not a loop
    order: int = -1
    #: a second-order loop's natural frequency [rad/s] and damping with 1σ (NaN otherwise)
    omega0_radps: float = math.nan
    zeta: float = math.nan
    sigma_omega0_radps: float = math.nan
    sigma_zeta: float = math.nan
    #: the part of accel_bias_z's σ [m/s²] that comes from the identified loop's uncertainty
    #: (its gains', and a competing loop order's by model averaging)
    accel_bias_z_gain_sigma_mps2: float = 0.0
    #: identification: candidate -> BIC-penalised ln L ("free", "order 2", "order 3")
    candidates: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class Estimate:
    """What a smoother found.

    ``states``: one row per epoch, columns ``t_gps_s`` and, per state, ``<name>`` and
    ``sigma_<name>`` with units in names (``tilt_n_rad``, ``sigma_tilt_n_rad``,
    ``gyro_bias_x_radps``, ``dpos_n_m`` …). ``innovations``: ``t_gps_s`` and per measured
    component ``innov_<c>`` and ``nu_<c>`` (normalised). ``separation``: state -> max over
    the flight of |forward − smoothed| / smoothed σ. ``correlations``: "a~b" -> ρ at the end.
    """

    model: Model
    t_gps_ns: np.ndarray
    states: pd.DataFrame
    sources: Mapping[str, SourceEstimate]
    innovations: pd.DataFrame
    consistency: Consistency
    separation: Mapping[str, float] = field(default_factory=dict)
    observability: Mapping[str, float] = field(default_factory=dict)
    correlations: Mapping[str, float] = field(default_factory=dict)
    confounds: tuple[Confound, ...] = ()
    derived: Mapping[str, SourceEstimate] = field(default_factory=dict)
    residual_rms: Mapping[str, float] = field(default_factory=dict)  # e.g. "pos_m": 7.6
    warnings: tuple[EstimateWarning, ...] = ()
    #: does the model fit the flight (variance factor, gating, state excursions); None: not judged
    fit: ModelFit | None = None
    #: the vertical-channel model used (3-D model); None: not applicable (channel model)
    vertical: VerticalModel | None = None
    #: the kind of INS solution judged before the verdicts; None: not judged
    solution: SolutionJudgement | None = None
