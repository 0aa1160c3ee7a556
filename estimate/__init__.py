"""estimate — the paper's error model done right, and the Kalman filter + RTS smoother.

Public face (everything other packages use; ``from estimate import run, Source``):

- the smoothers: :func:`run` (an AlignedPair → :class:`EstimateSet`: the ``3d`` and/or
  ``channel`` models, :class:`SmootherOptions`), :func:`estimate_3d`, :func:`estimate_channel`,
  and the :class:`Estimate` they return with its parts; the Kalman engine
  (:class:`KalmanSetup`, :func:`filter_smooth`, :func:`kalman_kernels`: the compiled kernel
  set, C or numba); :func:`preload` (imports and loads the
  compiled kernels ahead of a run);
- the names the stages share (:mod:`estimate.names`): :class:`Source`, :class:`Derived`,
  :class:`ModelSource`, :class:`Model`, :class:`ModelChoice`, :class:`VerticalMode`,
  :class:`VerticalKind`, :class:`SolutionKind` (StrEnums whose values are report.json's
  strings) and :func:`choices`;
- the solution kind's judgement settings (:class:`SolutionOptions`), the observability table
  (:func:`observability_table`), the covariance-only run ``navcert plan`` predicts with
  (:func:`covariance_run`, :func:`free_position_cov`) and synthetic error-free or linear
  flights (:func:`zero_difference_pair`, :func:`linear_pair`);
- the seed paper's single-channel sensitivity model (:mod:`estimate.model`: loop, gains,
  unit responses, variance budget, the paper's printed numbers).

Imports only ``align``, ``ingest`` and ``navbase``. Units: SI inside (rad, rad/s, m, m/s,
m/s², s); every name carries its unit.
"""

from typing import TYPE_CHECKING

from navbase.lazy import lazy_face

if TYPE_CHECKING:
    from estimate.channel import estimate_channel
    from estimate.errors import EstimationError, ModelError
    from estimate.ins3d import estimate_3d
    from estimate.ins3d_covariance import CovarianceRun, covariance_run, free_position_cov
    from estimate.ins3d_synth import LinearFlight, linear_pair, zero_difference_pair
    from estimate.kalman import KalmanRun, KalmanSetup, filter_smooth
    from estimate.kernels import kalman_kernels
    from estimate.model import (
        FREE_INERTIAL,
        OUTPUT_UNITS,
        PAPER_OMEGA0_FRACTION,
        SOURCE_UNITS,
        SOURCES,
        Budget,
        Gains,
        LoopParams,
        check_gains,
        design_gains,
        paper_conclusion,
        paper_design_gains,
        paper_printed_gains,
        paper_printed_sensitivities,
        schuler_rate,
        steady_state,
        unit_responses,
        variance_budget,
    )
    from estimate.names import (
        Derived,
        Model,
        ModelChoice,
        ModelSource,
        SolutionKind,
        Source,
        VerticalKind,
        VerticalMode,
        choices,
    )
    from estimate.observability import ObservabilityRow, confounds_text, observability_table
    from estimate.options import SmootherOptions
    from estimate.result import (
        Confound,
        Consistency,
        Estimate,
        EstimateWarning,
        EstimateWarningKind,
        ModelFit,
        SolutionJudgement,
        SourceEstimate,
        VerticalModel,
    )
    from estimate.smoother import EstimateSet, preload, run
    from estimate.solution import SolutionOptions

#: public name -> the module that defines it (imported on first use: navbase.lazy)
_WHERE = {
    # the smoothers and their results
    "EstimationError": "estimate.errors",
    "ModelError": "estimate.errors",
    "EstimateSet": "estimate.smoother",
    "run": "estimate.smoother",
    "preload": "estimate.smoother",
    "estimate_3d": "estimate.ins3d",
    "estimate_channel": "estimate.channel",
    "SmootherOptions": "estimate.options",
    "Confound": "estimate.result",
    "Consistency": "estimate.result",
    "Estimate": "estimate.result",
    "EstimateWarning": "estimate.result",
    "EstimateWarningKind": "estimate.result",
    "ModelFit": "estimate.result",
    "SolutionJudgement": "estimate.result",
    "SourceEstimate": "estimate.result",
    "VerticalModel": "estimate.result",
    "KalmanRun": "estimate.kalman",
    "KalmanSetup": "estimate.kalman",
    "filter_smooth": "estimate.kalman",
    "kalman_kernels": "estimate.kernels",
    # the names the stages share
    "Derived": "estimate.names",
    "Model": "estimate.names",
    "ModelChoice": "estimate.names",
    "ModelSource": "estimate.names",
    "SolutionKind": "estimate.names",
    "Source": "estimate.names",
    "VerticalKind": "estimate.names",
    "VerticalMode": "estimate.names",
    "choices": "estimate.names",
    # the INS solution kind, observability, covariance-only runs, synthetic flights
    "SolutionOptions": "estimate.solution",
    "ObservabilityRow": "estimate.observability",
    "confounds_text": "estimate.observability",
    "observability_table": "estimate.observability",
    "CovarianceRun": "estimate.ins3d_covariance",
    "covariance_run": "estimate.ins3d_covariance",
    "free_position_cov": "estimate.ins3d_covariance",
    "LinearFlight": "estimate.ins3d_synth",
    "linear_pair": "estimate.ins3d_synth",
    "zero_difference_pair": "estimate.ins3d_synth",
    # the seed paper's single-channel sensitivity model
    "FREE_INERTIAL": "estimate.model",
    "OUTPUT_UNITS": "estimate.model",
    "PAPER_OMEGA0_FRACTION": "estimate.model",
    "SOURCES": "estimate.model",
    "SOURCE_UNITS": "estimate.model",
    "Budget": "estimate.model",
    "Gains": "estimate.model",
    "LoopParams": "estimate.model",
    "check_gains": "estimate.model",
    "design_gains": "estimate.model",
    "paper_conclusion": "estimate.model",
    "paper_design_gains": "estimate.model",
    "paper_printed_gains": "estimate.model",
    "paper_printed_sensitivities": "estimate.model",
    "schuler_rate": "estimate.model",
    "steady_state": "estimate.model",
    "unit_responses": "estimate.model",
    "variance_budget": "estimate.model",
}
__getattr__, __dir__ = lazy_face("estimate", _WHERE, globals())

__all__ = [
    "FREE_INERTIAL",
    "OUTPUT_UNITS",
    "PAPER_OMEGA0_FRACTION",
    "SOURCES",
    "SOURCE_UNITS",
    "Budget",
    "Confound",
    "Consistency",
    "CovarianceRun",
    "Derived",
    "Estimate",
    "EstimateSet",
    "EstimateWarning",
    "EstimateWarningKind",
    "EstimationError",
    "Gains",
    "KalmanRun",
    "KalmanSetup",
    "LinearFlight",
    "LoopParams",
    "Model",
    "ModelChoice",
    "ModelError",
    "ModelFit",
    "ModelSource",
    "ObservabilityRow",
    "SmootherOptions",
    "SolutionJudgement",
    "SolutionKind",
    "SolutionOptions",
    "Source",
    "SourceEstimate",
    "VerticalKind",
    "VerticalMode",
    "VerticalModel",
    "check_gains",
    "choices",
    "confounds_text",
    "covariance_run",
    "design_gains",
    "estimate_3d",
    "estimate_channel",
    "filter_smooth",
    "free_position_cov",
    "kalman_kernels",
    "linear_pair",
    "observability_table",
    "paper_conclusion",
    "paper_design_gains",
    "paper_printed_gains",
    "paper_printed_sensitivities",
    "preload",
    "run",
    "schuler_rate",
    "steady_state",
    "unit_responses",
    "variance_budget",
    "zero_difference_pair",
]
