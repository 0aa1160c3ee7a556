"""The :class:`Estimate` a smoother returns: states over time, per-source estimates with σ,
consistency and observability evidence.

Canonical source names (SI values inside; ``unit`` says which):

- 3-D and channel models: ``gyro_drift_n``, ``gyro_drift_e`` [rad/s] (nav-frame components,
  C_nb times the body-frame ones, flight mean), ``accel_bias_n``, ``accel_bias_e`` [m/s²],
  ``tilt_n_final``, ``tilt_e_final`` [rad] (φ at the last epoch, C_nb(INS) = (I − [φ×]) C_nb(true)).
- 3-D model also: ``gyro_bias_x|y|z`` [rad/s], ``accel_bias_x|y|z`` [m/s²] (body FRD),
  ``heading_error_final`` [rad]; when the INS → reference clock was estimated (two
  recorders), ``clock_offset_residual`` ["s"] and ``clock_drift_residual`` ["s/s"], the
  correction to align's clock relation, with ``derived["clock_offset_refined"]`` and
  ``derived["clock_drift_refined"]`` (align's value plus the residual).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
import pandas as pd


class EstimateWarningKind(StrEnum):
    OUTLIERS = "outliers"
    INCONSISTENT = "inconsistent"
    WEAK_OBSERVABILITY = "weak_observability"
    CONFOUNDED = "confounded"
    MODEL_MISMATCH = "model_mismatch"
    DERIVED_INPUT = "derived_input"
    ASSUMED = "assumed"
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
class Estimate:
    """What a smoother found.

    ``states``: one row per epoch, columns ``t_gps_s`` and, per state, ``<name>`` and
    ``sigma_<name>`` with units in names (``tilt_n_rad``, ``sigma_tilt_n_rad``,
    ``gyro_bias_x_radps``, ``dpos_n_m`` …). ``innovations``: ``t_gps_s`` and per measured
    component ``innov_<c>`` and ``nu_<c>`` (normalised). ``separation``: state -> max over
    the flight of |forward − smoothed| / smoothed σ. ``correlations``: "a~b" -> ρ at the end.
    """

    model: str  # "channel" or "3d"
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
