"""The priors a prediction uses: the estimator's settings and the INS class, in one place.

Until the run configuration (issue 11) exists, they come from the estimator's
``SmootherOptions`` (noise, bias priors, vertical channel: the command line builds them with
the same function ``navcert process`` uses, so that the prediction and the processing agree)
and the criteria file's ``[ins_class]``, overridden by the plan's own ``[ins_class]``.
:func:`run_priors` is the one place a run configuration will plug in.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from estimate import SmootherOptions
from report import Criteria


@dataclass(frozen=True)
class Priors:
    """``options``: the estimator's settings; ``ins_class_si``: ``[ins_class]`` key → 1σ (SI)
    of an INS of the class (the spread of the true values the decidability assumes)."""

    options: SmootherOptions
    ins_class_si: Mapping[str, float]


def run_priors(
    criteria: Criteria,
    options: SmootherOptions | None = None,
    plan_ins_class_si: Mapping[str, float] | None = None,
) -> Priors:
    """The priors of a prediction: ``options`` (None: the estimator's defaults) and the
    criteria's INS class with the plan's overrides."""
    cls = dict(criteria.ins_sigmas_si) | dict(plan_ins_class_si or {})
    return Priors(options if options is not None else SmootherOptions(), cls)
