"""estimate — the paper's error model done right, and the Kalman filter + RTS smoother.

``estimate.model``: single-channel corrected INS, gain design, sensitivity functions.
``estimate.smoother``: ``channel`` and ``3d`` error-state smoothers over an AlignedPair.
Imports only ``align`` and ``ingest``.
"""

from estimate.errors import EstimationError, ModelError
from estimate.ins3d import estimate_3d
from estimate.kalman import KalmanRun, KalmanSetup, filter_smooth
from estimate.options import SmootherOptions
from estimate.result import (
    Confound,
    Consistency,
    Estimate,
    EstimateWarning,
    EstimateWarningKind,
    ModelFit,
    SolutionJudgement,
    SolutionKind,
    SourceEstimate,
    VerticalModel,
)
from estimate.smoother import EstimateSet, run

__all__ = [
    "Confound",
    "Consistency",
    "Estimate",
    "EstimateSet",
    "EstimateWarning",
    "EstimateWarningKind",
    "EstimationError",
    "KalmanRun",
    "KalmanSetup",
    "ModelError",
    "ModelFit",
    "SmootherOptions",
    "SolutionJudgement",
    "SolutionKind",
    "SourceEstimate",
    "VerticalModel",
    "estimate_3d",
    "filter_smooth",
    "run",
]
