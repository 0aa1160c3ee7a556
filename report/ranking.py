"""Predicted vs observed contributions of each error source to position and tilt error.

For this flight (its mean ground speed ``V``, duration ``T`` and the INS loop of the
configuration) the sensitivity model (``estimate.model``, MODEL.md §3–4) gives U_i(t), the
response of the single-channel position error δS and tilt α to a unit step of source i.

- **predicted** contribution of source i: ``max_{0≤t≤T} |U_i(t)| · σ_i`` with σ_i the INS class's
  1σ from the configuration (the largest it gets over the flight, so that an oscillating
  tilt response is not judged at a zero crossing);
- **observed** contribution: the same sensitivity times the smoother's estimate of that
  source, ``max_t |U_i(t)| · |x̂_i|``, with σ ``max_t |U_i(t)| · σ̂_i``. The horizontal channel
  with the larger |x̂| is used (north or east). Sources the smoother does not estimate
  (radius, gravity and reference errors) have no observed value.

Both lists are ranked (1 = largest). The statement says whether the observed order of the
estimated sources agrees with the predicted order, and whether the paper's conclusion —
gyro drift dominates both position and tilt ("vertical") error — holds for this flight.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from estimate import (
    FREE_INERTIAL,
    SOURCES,
    Gains,
    LoopParams,
    ModelSource,
    Source,
    SourceEstimate,
    design_gains,
    schuler_rate,
    unit_responses,
)
from navbase.units import RAD_TO_ARCSEC
from report.criteria import LoopSpec

#: model source -> the smoother's estimates of it (one per horizontal channel)
OBSERVED_FROM: dict[str, tuple[Source, ...]] = {
    ModelSource.GYRO_DRIFT: (Source.GYRO_DRIFT_N, Source.GYRO_DRIFT_E),
    ModelSource.ACCEL_BIAS: (Source.ACCEL_BIAS_N, Source.ACCEL_BIAS_E),
}
OUTPUTS = ("position", "tilt")
#: state order of the model's unit responses: x = [δV, α, δS] (MODEL.md §1)
I_TILT, I_POS = 1, 2
N_GRID = 241


@dataclass(frozen=True, slots=True)
class Contribution:
    """One source's contribution to one output; values in SI (m for position, rad for tilt)."""

    source: str
    output: str  # "position" | "tilt"
    predicted: float
    observed: float | None
    observed_sigma: float | None
    observed_from: str | None  # the estimate used, e.g. "gyro_drift_e"
    rank_predicted: int
    rank_observed: int | None
    unit: str  # "m" | "rad"


@dataclass(frozen=True, slots=True)
class Ranking:
    """Both outputs' contributions, the loop they assume and the plain-language statement."""

    speed_mps: float
    duration_s: float
    loop: str
    gains: Gains
    position: tuple[Contribution, ...]
    tilt: tuple[Contribution, ...]
    agrees: Mapping[str, bool | None]  # output -> observed order agrees with predicted
    #: output -> (first − second observed contribution) / σ of that difference; None if < 2
    resolved_sigma: Mapping[str, float | None]
    paper_holds_predicted: bool
    paper_holds_observed: bool | None
    statement: str
    #: plot data: t_s (m,) and per output, per source, predicted |U_i(t)|·σ_i (m,)
    t_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    curves: Mapping[str, Mapping[str, np.ndarray]] = field(default_factory=dict)


def loop_gains(loop: LoopSpec, params: LoopParams) -> tuple[str, Gains]:
    """The configuration's loop as a name and gains (MODEL.md §2)."""
    if loop.kind == "designed":
        omega0 = loop.omega0_fraction * schuler_rate(params)
        return f"designed (ω0 = {loop.omega0_fraction:g} ω_s)", design_gains(omega0, params)
    if loop.kind == "gains":
        return "given gains", Gains(loop.K1_per_s, loop.K2_per_m, loop.K3_per_s)
    return "free inertial", FREE_INERTIAL


def _observed(
    source: str, estimates: Mapping[str, SourceEstimate]
) -> tuple[float, float, str] | None:
    best: tuple[float, float, str] | None = None
    for name in OBSERVED_FROM.get(source, ()):
        e = estimates.get(name)
        if e is None or not (math.isfinite(e.value) and math.isfinite(e.sigma)):
            continue
        if best is None or abs(e.value) > best[0]:
            best = (abs(e.value), e.sigma, name)
    return best


def _ranks(values: Sequence[float | None]) -> list[int | None]:
    order = sorted((i for i, v in enumerate(values) if v is not None), key=lambda i: -values[i])  # type: ignore[operator]
    ranks: list[int | None] = [None] * len(values)
    for r, i in enumerate(order, start=1):
        ranks[i] = r
    return ranks


def rank_contributions(
    estimates: Mapping[str, SourceEstimate],
    sigmas_si: Mapping[str, float],
    loop: LoopSpec,
    *,
    speed_mps: float,
    duration_s: float,
) -> Ranking:
    """Rank predicted and observed contributions for a flight (see the module docstring)."""
    params = LoopParams(V_mps=float(speed_mps) if math.isfinite(speed_mps) else 0.0)
    loop_name, gains = loop_gains(loop, params)
    T = max(float(duration_s), 1.0)
    t = np.linspace(0.0, T, N_GRID)
    sources = [s for s in SOURCES if s in sigmas_si]
    curves: dict[str, dict[str, np.ndarray]] = {o: {} for o in OUTPUTS}
    lists: dict[str, tuple[Contribution, ...]] = {}
    peaks: dict[str, dict[str, float]] = {o: {} for o in OUTPUTS}
    U = unit_responses(t, gains, params)  # (m, 3 states δV α δS, 6 sources)
    for s in sources:
        j = SOURCES.index(s)
        pos, tilt = np.abs(U[:, I_POS, j]), np.abs(U[:, I_TILT, j])
        peaks["position"][s] = float(np.max(pos))
        peaks["tilt"][s] = float(np.max(tilt))
        curves["position"][s] = pos * sigmas_si[s]
        curves["tilt"][s] = tilt * sigmas_si[s]
    for output, unit in (("position", "m"), ("tilt", "rad")):
        pred = [peaks[output][s] * sigmas_si[s] for s in sources]
        obs_raw = [_observed(s, estimates) for s in sources]
        obs = [
            None if o is None else peaks[output][s] * o[0]
            for s, o in zip(sources, obs_raw, strict=True)
        ]
        rp, ro = _ranks(pred), _ranks(obs)
        items = []
        for i, s in enumerate(sources):
            o = obs_raw[i]
            items.append(
                Contribution(
                    source=s,
                    output=output,
                    predicted=pred[i],
                    observed=obs[i],
                    observed_sigma=None if o is None else peaks[output][s] * o[1],
                    observed_from=None if o is None else o[2],
                    rank_predicted=rp[i] or 0,
                    rank_observed=ro[i],
                    unit=unit,
                )
            )
        lists[output] = tuple(sorted(items, key=lambda c: c.rank_predicted))
    agrees = {o: _agrees(lists[o]) for o in OUTPUTS}
    resolved = {o: _resolved(lists[o]) for o in OUTPUTS}
    gyro = ModelSource.GYRO_DRIFT
    holds_pred = all(_top(lists[o], observed=False) == gyro for o in OUTPUTS)
    tops_obs = [_top(lists[o], observed=True) for o in OUTPUTS]
    holds_obs = None if None in tops_obs else all(x == gyro for x in tops_obs)
    statement = _statement(
        lists, agrees, resolved, holds_pred, holds_obs, loop_name, params.V_mps, T
    )
    return Ranking(
        speed_mps=params.V_mps,
        duration_s=T,
        loop=loop_name,
        gains=gains,
        position=lists["position"],
        tilt=lists["tilt"],
        agrees=agrees,
        resolved_sigma=resolved,
        paper_holds_predicted=holds_pred,
        paper_holds_observed=holds_obs,
        statement=statement,
        t_s=t,
        curves=curves,
    )


def _top(items: Sequence[Contribution], *, observed: bool) -> str | None:
    """The dominant source: predicted among all sources, observed among estimated ones."""
    if observed:
        cand = [c for c in items if c.rank_observed == 1]
    else:
        cand = [c for c in items if c.rank_predicted == 1]
    return cand[0].source if cand else None


def _resolved(items: Sequence[Contribution]) -> float | None:
    """How many σ separate the two largest observed contributions (None: fewer than two)."""
    est = sorted(
        (c for c in items if c.observed is not None and c.observed_sigma is not None),
        key=lambda c: c.rank_observed or 0,
    )
    if len(est) < 2:
        return None
    a, b = est[0], est[1]
    s = math.hypot(a.observed_sigma or 0.0, b.observed_sigma or 0.0)
    diff = (a.observed or 0.0) - (b.observed or 0.0)
    return diff / s if s > 0 else math.inf


def _agrees(items: Sequence[Contribution]) -> bool | None:
    est = [c for c in items if c.observed is not None]
    if len(est) < 2:
        return None
    by_pred = [c.source for c in sorted(est, key=lambda c: c.rank_predicted)]
    by_obs = [c.source for c in sorted(est, key=lambda c: c.rank_observed or 0)]
    return by_pred == by_obs


def _fmt(c: Contribution, value: float | None, sigma: float | None = None) -> str:
    if value is None:
        return "—"
    if c.unit == "rad":
        text = f"{value * RAD_TO_ARCSEC:.3g}″"
        return text if sigma is None else f"{text} ± {sigma * RAD_TO_ARCSEC:.2g}″"
    text = f"{value:.3g} m"
    return text if sigma is None else f"{text} ± {sigma:.2g} m"


def _statement(
    lists: Mapping[str, Sequence[Contribution]],
    agrees: Mapping[str, bool | None],
    resolved: Mapping[str, float | None],
    holds_pred: bool,
    holds_obs: bool | None,
    loop_name: str,
    speed: float,
    T: float,
) -> str:
    parts = [
        f"Sensitivity model: {loop_name} loop, mean ground speed {speed:.0f} m/s, "
        f"flight {T / 60:.0f} min; contributions are the largest |U_i(t)|·σ_i over the flight."
    ]
    for output in OUTPUTS:
        items = lists[output]
        pred = " > ".join(f"{c.source} ({_fmt(c, c.predicted)})" for c in items[:3])
        est = sorted(
            (c for c in items if c.observed is not None), key=lambda c: c.rank_observed or 0
        )
        obs = " > ".join(f"{c.source} ({_fmt(c, c.observed, c.observed_sigma)})" for c in est)
        a = agrees[output]
        verdict = (
            "agrees with the prediction"
            if a
            else "does not agree with the prediction"
            if a is False
            else "cannot be compared (fewer than two estimated sources)"
        )
        sep = resolved[output]
        if sep is not None:
            verdict += (
                f" (the first two observed are {sep:.1f}σ apart)"
                if sep >= 2.0
                else f" (but the data do not separate the first two: only {sep:.1f}σ apart)"
            )
        parts.append(
            f"{output.capitalize()}: predicted {pred}; observed {obs or '—'}; "
            f"the observed order {verdict}."
        )
    pred_txt = "holds" if holds_pred else "does not hold"
    top = {o: _top(lists[o], observed=False) for o in OUTPUTS}
    parts.append(
        f"The paper's conclusion (gyro drift dominates both position and vertical/tilt error) "
        f"{pred_txt} in prediction for this flight "
        f"(position: {top['position']}, tilt: {top['tilt']})"
    )
    if holds_obs is None:
        parts[-1] += "; it cannot be checked in observation (sources not estimated)."
    else:
        tops = {o: _top(lists[o], observed=True) for o in OUTPUTS}
        parts[-1] += (
            f" and {'holds' if holds_obs else 'does not hold'} in observation "
            f"(position: {tops['position']}, tilt: {tops['tilt']})."
        )
    return " ".join(parts)
