"""``estimate.model``: the seed paper's single-channel error model, done right (MODEL.md).

The public face of :mod:`estimate.loop` (model and matrices), :mod:`estimate.gains` (design and
check of K1, K2, K3), :mod:`estimate.sensitivity` (U_i(t), steady state, variance budget) and
:mod:`estimate.paper` (the paper's printed numbers, reproduced and labelled).

Units: SI inside (rad, rad/s, m, m/s, m/s², s); sources are per unit step of their SI unit
(:data:`SOURCE_UNITS`). Outputs: "vel" δV [m/s], "tilt" α [rad], "pos" δS [m].
"""

from estimate.gains import (
    BARELY_DAMPED_ZETA,
    FRAGILE_RADIUS_M,
    SLOW_TIME_CONSTANT_S,
    GainCheck,
    check_gains,
    design_gains,
    paper_design_gains,
    paper_printed_gains,
)
from estimate.loop import (
    FREE_INERTIAL,
    OUTPUT_UNITS,
    OUTPUTS,
    PAPER_OMEGA0_FRACTION,
    SOURCE_UNITS,
    SOURCES,
    Gains,
    LoopParams,
    characteristic_polynomial,
    schuler_rate,
    system_matrices,
)
from estimate.paper import (
    PAPER_IMPLIED_ALPHA0_RAD,
    PaperValue,
    paper_dimensionless,
    paper_polynomial,
    paper_printed_sensitivities,
)
from estimate.sensitivity import (
    Budget,
    ConclusionVerdict,
    Contribution,
    StepResponse,
    paper_conclusion,
    steady_state,
    step_response,
    unit_responses,
    variance_budget,
)

__all__ = [
    "BARELY_DAMPED_ZETA",
    "FRAGILE_RADIUS_M",
    "FREE_INERTIAL",
    "OUTPUTS",
    "OUTPUT_UNITS",
    "PAPER_IMPLIED_ALPHA0_RAD",
    "PAPER_OMEGA0_FRACTION",
    "SLOW_TIME_CONSTANT_S",
    "SOURCES",
    "SOURCE_UNITS",
    "Budget",
    "ConclusionVerdict",
    "Contribution",
    "GainCheck",
    "Gains",
    "LoopParams",
    "PaperValue",
    "StepResponse",
    "characteristic_polynomial",
    "check_gains",
    "design_gains",
    "paper_conclusion",
    "paper_design_gains",
    "paper_dimensionless",
    "paper_polynomial",
    "paper_printed_gains",
    "paper_printed_sensitivities",
    "schuler_rate",
    "steady_state",
    "step_response",
    "system_matrices",
    "unit_responses",
    "variance_budget",
]
