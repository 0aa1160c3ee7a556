"""The σ an identified vertical loop's uncertainty adds to an estimate (:func:`inflate`): every
source's σ (and observability ratio) and the bias states' σ over time widened by the loop's
σ_loop (:class:`estimate.vertical.VerticalChoice` ``gain_sigma``): √(σ² + σ_loop²).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np
import pandas as pd

from estimate.result import Estimate, SourceEstimate
from estimate.vertical import VerticalChoice


def _widen(
    sources: Mapping[str, SourceEstimate], extra: Mapping[str, float]
) -> dict[str, SourceEstimate]:
    out = dict(sources)
    for name, s in sources.items():
        e = extra.get(name, 0.0)
        if e > 0.0 and s.sigma > 0.0:
            sig = math.hypot(s.sigma, e)
            out[name] = dataclasses.replace(
                s, sigma=sig, observability=s.observability * sig / s.sigma
            )
    return out


def _widen_states(states: pd.DataFrame, extra: Mapping[str, float]) -> pd.DataFrame:
    """The bias states' σ columns over time widened as their flight means (the final-attitude
    terms only widen the final sources)."""
    cols: dict[str, np.ndarray] = {}
    for name, e in extra.items():
        for unit in ("radps", "mps2"):
            col = f"sigma_{name}_{unit}"
            if e > 0.0 and col in states.columns:
                cols[col] = np.hypot(states[col].to_numpy(), e)
    return states.assign(**cols) if cols else states


def inflate(est: Estimate, choice: VerticalChoice) -> Estimate:
    """``est`` with ``choice.record`` and its warnings, and every source's σ (its observability
    ratio, and the bias states' σ over time) widened by the loop's uncertainty:
    √(σ² + σ_loop²)."""
    sources = _widen(est.sources, choice.gain_sigma)
    derived = _widen(est.derived, choice.gain_sigma)
    observability = dict(est.observability)
    for name, src in (sources | derived).items():
        if name in observability:
            observability[name] = src.observability
    return dataclasses.replace(
        est,
        states=_widen_states(est.states, choice.gain_sigma),
        sources=sources,
        derived=derived,
        observability=observability,
        warnings=est.warnings + choice.warnings,
        vertical=choice.record,
    )
