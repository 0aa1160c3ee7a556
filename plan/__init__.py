"""plan — pre-flight test planning: which verdicts can a planned flight decide?

Sits above the stages (it runs ``estimate``'s 3-D model and ``report``'s decision rule over a
trajectory from ``sim``'s profile machinery, or from ``ingest`` + ``align`` of a recorded
flight) and below the command line (``navcert plan``).

Public face (``navcert plan`` uses only this): the plan file (:func:`load_plan`,
:func:`parse_plan`, :class:`FlightPlan`), the trajectory (:func:`nominal_pair`,
:func:`pair_from_log`, :func:`equivalent_plan`, :func:`sim_config`), the prediction
(:func:`predict`, :func:`run_priors`), the advice (:func:`compare`,
:func:`shortest_addition`, :class:`Outcome`) and the outputs (:class:`PlanResult`,
:func:`plan_json_bytes`, :func:`plan_html`, :func:`summary_text`).

Modules: :mod:`plan.format` (the plan file), :mod:`plan.trajectory` (the error-free pair),
:mod:`plan.prediction` (covariance-only run), :mod:`plan.decide` (probability a verdict is decided),
:mod:`plan.advice` (alternatives, shortest addition), :mod:`plan.output` (plan.json,
plan.html).
"""

from typing import TYPE_CHECKING

from navbase.lazy import lazy_face

if TYPE_CHECKING:
    from plan.advice import Outcome, compare, shortest_addition
    from plan.errors import PlanError
    from plan.format import FlightPlan, Reference, load_plan, parse_plan
    from plan.from_log import equivalent_plan
    from plan.output import PlanResult, plan_html, plan_json_bytes, summary_text
    from plan.prediction import Prediction, predict
    from plan.priors import run_priors
    from plan.trajectory import nominal_pair, pair_from_log, sim_config

#: public name -> the module that defines it (imported on first use: navbase.lazy)
_WHERE = {
    # the plan file
    "PlanError": "plan.errors",
    "FlightPlan": "plan.format",
    "Reference": "plan.format",
    "load_plan": "plan.format",
    "parse_plan": "plan.format",
    # the trajectory
    "nominal_pair": "plan.trajectory",
    "pair_from_log": "plan.trajectory",
    "sim_config": "plan.trajectory",
    "equivalent_plan": "plan.from_log",
    # the prediction and the advice
    "Prediction": "plan.prediction",
    "predict": "plan.prediction",
    "run_priors": "plan.priors",
    "Outcome": "plan.advice",
    "compare": "plan.advice",
    "shortest_addition": "plan.advice",
    # the outputs
    "PlanResult": "plan.output",
    "plan_html": "plan.output",
    "plan_json_bytes": "plan.output",
    "summary_text": "plan.output",
}
__getattr__, __dir__ = lazy_face("plan", _WHERE, globals())

__all__ = [
    "FlightPlan",
    "Outcome",
    "PlanError",
    "PlanResult",
    "Prediction",
    "Reference",
    "compare",
    "equivalent_plan",
    "load_plan",
    "nominal_pair",
    "pair_from_log",
    "parse_plan",
    "plan_html",
    "plan_json_bytes",
    "predict",
    "run_priors",
    "shortest_addition",
    "sim_config",
    "summary_text",
]
