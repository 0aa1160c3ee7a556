"""estimate — the paper's error model done right, and the Kalman filter + RTS smoother.

``estimate.model``: single-channel corrected INS, gain design, sensitivity functions.
``estimate.smoother``: ``channel`` and ``3d`` error-state smoothers over an AlignedPair.
Imports only ``align`` and ``ingest``.
"""

from estimate.errors import EstimationError, ModelError
from estimate.result import (
    Confound,
    Consistency,
    Estimate,
    EstimateWarning,
    EstimateWarningKind,
    SourceEstimate,
)

__all__ = [
    "Confound",
    "Consistency",
    "Estimate",
    "EstimateWarning",
    "EstimateWarningKind",
    "EstimationError",
    "ModelError",
    "SourceEstimate",
]
