"""estimate — the paper's error model done right, and the Kalman filter + RTS smoother.

``estimate.model``: single-channel corrected INS, gain design, sensitivity functions.
``estimate.smoother``: ``channel`` and ``3d`` error-state smoothers over an AlignedPair.
Imports only ``align`` and ``ingest``.
"""

from typing import TYPE_CHECKING

from ingest.lazy import lazy_face

if TYPE_CHECKING:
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

#: public name -> the module that defines it (imported on first use: ingest.lazy)
_WHERE = {
    "EstimationError": "estimate.errors",
    "ModelError": "estimate.errors",
    "estimate_3d": "estimate.ins3d",
    "KalmanRun": "estimate.kalman",
    "KalmanSetup": "estimate.kalman",
    "filter_smooth": "estimate.kalman",
    "SmootherOptions": "estimate.options",
    "Confound": "estimate.result",
    "Consistency": "estimate.result",
    "Estimate": "estimate.result",
    "EstimateWarning": "estimate.result",
    "EstimateWarningKind": "estimate.result",
    "ModelFit": "estimate.result",
    "SolutionJudgement": "estimate.result",
    "SolutionKind": "estimate.result",
    "SourceEstimate": "estimate.result",
    "VerticalModel": "estimate.result",
    "EstimateSet": "estimate.smoother",
    "run": "estimate.smoother",
}
__getattr__, __dir__ = lazy_face("estimate", _WHERE, globals())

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
