"""Advice: standard alternatives of the same duration, and the shortest addition that makes every
criterion decidable.

Alternatives (each as long as the plan, ``fit_duration``): ``add_180_turns`` (the longest
straight leg cut in three by two 180° turns), ``racetrack`` (the whole time as a racetrack of
7-min legs from the same start), ``heading_change_90`` (a 90° turn halfway along the longest
straight leg), ``s_turns`` (the longest straight leg flown as ±45° S-turns, 3-min legs).

Additions (flown after the plan): ``racetrack`` laps of 5-min legs, a 180° turn and a straight
leg back, a 90° turn and a straight leg; for each the smallest size that makes every criterion
decidable at the stated probability (decidability grows with the size: bisection over a ladder
of sizes up to :data:`MAX_ADDITION_S`), and the shortest of them overall.

Advice runs at ``eval_rate_hz`` (1 Hz by default, σ of the thinned epochs √c smaller,
``plan.trajectory``): that keeps the information of the slow states and loses some of what
fast manoeuvres add, so the advice's σ are slightly conservative against the full-rate ones.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace

from estimate import SmootherOptions
from plan.format import FlightPlan
from plan.prediction import Prediction, predict
from plan.trajectory import duration_s, nominal_pair, sim_config
from report import Criteria
from sim import Segment, segment_durations

#: longest addition searched [s]
MAX_ADDITION_S = 3 * 3600.0
MIN = 60.0


@dataclass(frozen=True, slots=True)
class Outcome:
    """One evaluated pattern: name, description, duration [s], its prediction."""

    name: str
    description: str
    duration_s: float
    prediction: Prediction
    added_s: float = 0.0


def _longest_straight(segs: Sequence[Segment]) -> int:
    best, idx = -1.0, -1
    for i, s in enumerate(segs):
        if s.kind == "straight" and s.duration_s > best:
            best, idx = s.duration_s, i
    return idx


def fit_duration(plan: FlightPlan, segs: list[Segment], total_s: float) -> FlightPlan | None:
    """``plan`` flying ``segs``, its last straight leg lengthened or cut so that it lasts
    ``total_s`` (None when that is impossible)."""
    cfg = sim_config(plan)
    d = sum(segment_durations(cfg, tuple(segs)))
    i = max((j for j, s in enumerate(segs) if s.kind == "straight"), default=-1)
    if i < 0:
        return None
    new = segs[i].duration_s + total_s - d
    if new < 1.0:
        return None
    segs = [*segs[:i], replace(segs[i], duration_s=new), *segs[i + 1 :]]
    return replace(plan, segments=tuple(segs))


def alternatives(plan: FlightPlan) -> list[tuple[str, str, FlightPlan]]:
    """The standard alternatives of the plan's duration (see the module docstring)."""
    T = duration_s(plan)
    segs = list(plan.segments)
    out: list[tuple[str, str, FlightPlan]] = []
    i = _longest_straight(segs)
    cfg = sim_config(plan)
    t180 = segment_durations(cfg, (Segment("turn", turn_deg=180.0),))[0]
    if i >= 0:
        d = segs[i].duration_s
        third = max(MIN, (d - 2 * t180) / 3)
        cut3 = [Segment("straight", duration_s=third), Segment("turn", turn_deg=180.0)] * 2
        cut3.append(Segment("straight", duration_s=third))
        half = [
            Segment("straight", duration_s=d / 2),
            Segment("turn", turn_deg=90.0),
            Segment("straight", duration_s=d / 2),
        ]
        n_s = max(1, int(d / (3 * MIN + 90.0)) - 1)
        s_turns = [Segment("turn", turn_deg=45.0)]
        for k in range(n_s):
            s_turns += [
                Segment("straight", duration_s=3 * MIN),
                Segment("turn", turn_deg=-90.0 if k % 2 == 0 else 90.0),
            ]
        s_turns += [
            Segment("straight", duration_s=3 * MIN),
            Segment("turn", turn_deg=45.0 if n_s % 2 == 1 else -45.0),
            Segment("straight", duration_s=MIN),
        ]
        for name, desc, body in (
            ("add_180_turns", "the longest straight leg cut in three by two 180° turns", cut3),
            ("heading_change_90", "a 90° heading change halfway along the longest leg", half),
            ("s_turns", "the longest straight leg flown as ±45° S-turns (3-min legs)", s_turns),
        ):
            p = fit_duration(plan, [*segs[:i], *body, *segs[i + 1 :]], T)
            if p is not None:
                out.append((name, desc, p))
    leg = min(7 * MIN, max(MIN, (T - 2 * t180) / 2 - MIN))
    laps = max(1, round(T / (2 * (leg + t180))))
    track = [Segment("straight", duration_s=leg), Segment("turn", turn_deg=180.0)] * (2 * laps)
    p = fit_duration(plan, [*track, Segment("straight", duration_s=MIN)], T)
    if p is not None:
        out.insert(
            1, ("racetrack", "a racetrack of legs up to 7 min and 180° turns, same duration", p)
        )
    return out


#: addition family → (description of size x [s], the pieces for size x)
ADDITIONS: dict[str, tuple[str, Callable[[float], list[Segment]]]] = {
    "racetrack": (
        "racetrack laps of 5-min legs after the plan",
        lambda x: (
            [Segment("straight", duration_s=5 * MIN), Segment("turn", turn_deg=180.0)]
            * (2 * max(1, round(x / (2 * (5 * MIN + 120.0)))))
        ),
    ),
    "reversal": (
        "a 180° turn and a straight leg back",
        lambda x: [Segment("turn", turn_deg=180.0), Segment("straight", duration_s=x)],
    ),
    "heading_change_90": (
        "a 90° turn and a straight leg",
        lambda x: [Segment("turn", turn_deg=90.0), Segment("straight", duration_s=x)],
    ),
}
#: sizes tried [s] (for racetracks: about this long)
LADDER_S = tuple(m * MIN for m in (5, 10, 15, 20, 30, 45, 60, 90, 120, 180))


def _evaluate(
    plan: FlightPlan,
    options: SmootherOptions,
    criteria: Criteria,
    ins_class_si: Mapping[str, float],
    probability: float,
    eval_rate_hz: float,
) -> Prediction:
    ref = plan.reference.rate_hz
    rate = min(ref, eval_rate_hz)
    pair = nominal_pair(plan, rate)
    return predict(pair, options, criteria, ins_class_si, probability, (ref / rate) ** 0.5)


def compare(
    plan: FlightPlan,
    options: SmootherOptions,
    criteria: Criteria,
    ins_class_si: Mapping[str, float],
    probability: float,
    eval_rate_hz: float = 1.0,
    *,
    with_plan: str | None = None,
) -> list[Outcome]:
    """The plan's standard alternatives, evaluated; ``with_plan``: also the plan itself first,
    under that name (``navcert plan --from-log``: the straight leg equivalent to the log)."""
    patterns = alternatives(plan)
    if with_plan is not None:
        patterns.insert(0, (with_plan, plan.name, plan))
    return [
        Outcome(
            n,
            d,
            duration_s(p),
            _evaluate(p, options, criteria, ins_class_si, probability, eval_rate_hz),
        )
        for n, d, p in patterns
    ]


def shortest_addition(
    plan: FlightPlan,
    options: SmootherOptions,
    criteria: Criteria,
    ins_class_si: Mapping[str, float],
    probability: float,
    eval_rate_hz: float = 1.0,
) -> Outcome | None:
    """The shortest addition after the plan making every criterion decidable (None: none up to
    :data:`MAX_ADDITION_S`)."""
    T = duration_s(plan)
    best: Outcome | None = None
    for family, (desc, pieces) in ADDITIONS.items():
        lo, hi = -1, len(LADDER_S)  # invariant: LADDER_S[hi] works (hi = len: none known)
        found: Outcome | None = None
        while hi - lo > 1:
            mid = (lo + hi) // 2
            p = replace(plan, segments=(*plan.segments, *pieces(LADDER_S[mid])))
            pred = _evaluate(p, options, criteria, ins_class_si, probability, eval_rate_hz)
            if pred.all_decidable:
                d = duration_s(p)
                found = Outcome(family, desc, d, pred, added_s=d - T)
                hi = mid
            else:
                lo = mid
        if found is not None and (best is None or found.added_s < best.added_s):
            best = found
    return best
