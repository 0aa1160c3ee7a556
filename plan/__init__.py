"""plan — pre-flight test planning: which verdicts can a planned flight decide?

Sits above the stages (it runs ``estimate``'s 3-D model and ``report``'s decision rule over a
trajectory from ``sim``'s profile machinery, or from ``ingest`` + ``align`` of a recorded
flight) and below the command line (``navcert plan``).

Modules: :mod:`plan.format` (the plan file), :mod:`plan.trajectory` (the error-free pair),
:mod:`plan.predict` (covariance-only run), :mod:`plan.decide` (probability a verdict is decided),
:mod:`plan.advice` (alternatives, shortest addition), :mod:`plan.output` (plan.json,
plan.html).
"""

from plan.errors import PlanError
from plan.format import FlightPlan, Reference, load_plan, parse_plan

__all__ = ["FlightPlan", "PlanError", "Reference", "load_plan", "parse_plan"]
