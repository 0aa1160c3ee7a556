"""``plan.json`` (schema ``navcert.plan/1``), ``plan.html`` (self-contained: inline CSS, PNG
figures as base64 data URIs, no script, every string escaped) and the terminal summary.

plan.json keys: ``schema``, ``navcert_version``, ``plan`` (name, path, source ``plan`` |
``log``, ``duration_s``, ``n_epochs``, ``reference_rate_hz``), ``config`` (criteria path,
sha256, confidence, k, ``probability``: the probability a verdict must be decided with),
``criteria[]`` (``criterion`` — report.json's verdict names —, ``key``, ``sigma``, ``limit``,
``unit``, ``decidable_probability``, ``decidable``, ``observability``, ``sigma_class``,
``reason``), ``estimates{name: {sigma, unit, observability}}`` (report.json's names and units),
``confounds[]`` (``a``, ``b``, ``correlation``, ``explanation``), ``correlations`` ("a~b" → ρ),
``observability[]`` (report.json's table, ``estimate.observability``: ``estimate``,
``observability``, ``weak``, ``confounds[]`` {``with``, ``correlation``, ``confounded``},
``remedy``, ``patterns[]``),
``alternatives[]`` (from a log: ``straight_equivalent``, the straight leg equivalent to it,
first; ``plan.from_log``) (``name``, ``description``, ``duration_s``, ``decidable[]``,
``not_decidable[]``, ``all_decidable``, ``criteria{name: {sigma, decidable_probability}}``),
``shortest_addition`` (the same plus ``added_duration_s``; null when none was found or the
source is a log),
``all_decidable``, ``notes[]``. Numbers that are not finite are ``null``.
"""

from __future__ import annotations

import base64
import io
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jinja2
from matplotlib.figure import Figure

from plan.advice import Outcome
from plan.prediction import Prediction, criterion_series
from report import OBSERVABILITY_HEADER, observability_json, observability_rows, to_unit

SCHEMA = "navcert.plan/1"
MAX_POINTS = 1000


@dataclass(frozen=True)
class PlanResult:
    """What ``navcert plan`` computed, for the writers."""

    name: str
    path: str
    source: str  # "plan" | "log"
    reference_rate_hz: float
    prediction: Prediction
    alternatives: tuple[Outcome, ...]
    addition: Outcome | None
    config: dict[str, Any]
    notes: tuple[str, ...]
    version: str


def _num(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def _outcome(o: Outcome) -> dict[str, Any]:
    crit = o.prediction.criteria
    return {
        "name": o.name,
        "description": o.description,
        "duration_s": _num(o.duration_s),
        "decidable": [c.criterion for c in crit if c.decidable],
        "not_decidable": [c.criterion for c in crit if not c.decidable],
        "all_decidable": o.prediction.all_decidable,
        "criteria": {
            c.criterion: {
                "sigma": _num(c.sigma),
                "decidable_probability": _num(c.decidable_probability),
            }
            for c in crit
        },
    }


def plan_dict(r: PlanResult) -> dict[str, Any]:
    """The plan.json content (see the module docstring)."""
    p = r.prediction
    addition = None
    if r.addition is not None:
        addition = _outcome(r.addition) | {"added_duration_s": _num(r.addition.added_s)}
    return {
        "schema": SCHEMA,
        "navcert_version": r.version,
        "plan": {
            "name": r.name,
            "path": r.path,
            "source": r.source,
            "duration_s": _num(p.duration_s),
            "n_epochs": p.n_epochs,
            "reference_rate_hz": r.reference_rate_hz,
        },
        "config": r.config,
        "criteria": [
            {
                "criterion": c.criterion,
                "key": c.key,
                "sigma": _num(c.sigma),
                "limit": _num(c.limit),
                "unit": c.unit,
                "decidable_probability": _num(c.decidable_probability),
                "decidable": c.decidable,
                "observability": _num(c.observability),
                "sigma_class": _num(c.sigma_class),
                "reason": c.reason,
            }
            for c in p.criteria
        ],
        "estimates": {
            n: {"sigma": _num(e.sigma), "unit": e.unit, "observability": _num(e.observability)}
            for n, e in p.estimates.items()
        },
        "confounds": [
            {"a": c.a, "b": c.b, "correlation": _num(c.correlation), "explanation": c.explanation}
            for c in p.confounds
        ],
        "correlations": {k: _num(v) for k, v in p.correlations.items()},
        "observability": [observability_json(o) for o in p.observability],
        "alternatives": [_outcome(o) for o in r.alternatives],
        "shortest_addition": addition,
        "all_decidable": p.all_decidable,
        "notes": list(r.notes),
    }


def plan_json_bytes(r: PlanResult) -> bytes:
    return (json.dumps(plan_dict(r), indent=2, ensure_ascii=False, allow_nan=False) + "\n").encode()


def _png(fig: Figure) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _sigma_figure(p: Prediction) -> str:
    names = [c for c in p.criteria if criterion_series(p, c.criterion) is not None]
    rows = max(1, math.ceil(len(names) / 2))
    fig = Figure(figsize=(8.0, 2.3 * rows))
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.08, top=0.92, hspace=0.6, wspace=0.35)
    step = max(1, p.t_s.size // MAX_POINTS)
    t_min = p.t_s[::step] / 60.0
    for i, c in enumerate(names):
        ax = fig.add_subplot(rows, 2, i + 1)
        series = criterion_series(p, c.criterion)
        assert series is not None
        ax.semilogy(t_min, [to_unit(float(s), c.unit) for s in series[::step]], label="σ(t)")
        ax.axhline(c.limit, color="#c62828", ls="--", lw=1, label="limit")
        ax.set_title(f"{c.criterion} [{c.unit}]", fontsize=9)
        ax.tick_params(labelsize=7)
        ax.set_xlabel("min", fontsize=7)
    fig.suptitle("σ had the flight ended at t (forward filter), against each limit", fontsize=10)
    return _png(fig)


def _track_figure(p: Prediction) -> str:
    fig = Figure(figsize=(5.0, 5.0))
    ax = fig.add_subplot(1, 1, 1)
    step = max(1, p.t_s.size // MAX_POINTS)
    ne = p.track_ne_m[::step] / 1000.0
    ax.plot(ne[:, 1], ne[:, 0])
    ax.plot(ne[:1, 1], ne[:1, 0], "go", label="start")
    ax.set_xlabel("east [km]")
    ax.set_ylabel("north [km]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=8)
    fig.suptitle("Ground track", fontsize=10)
    return _png(fig)


TEMPLATE = "plan.html.j2"


def _num_text(x: float | None, digits: int = 4) -> str:
    return "—" if x is None or not math.isfinite(float(x)) else f"{float(x):.{digits}g}"


def addition_text(r: PlanResult) -> str:
    if r.addition is None:
        return "No addition of up to 3 h makes every criterion decidable."
    a = r.addition
    return (
        f"Shortest addition making every criterion decidable: {a.description} "
        f"({a.name}), {a.added_s / 60:.0f} min more."
    )


def plan_html(r: PlanResult) -> str:
    env = jinja2.Environment(autoescape=True, undefined=jinja2.StrictUndefined)
    own = (
        Outcome("this plan", "as planned", r.prediction.duration_s, r.prediction)
        if r.source == "plan"
        else Outcome("this flight", "as recorded", r.prediction.duration_s, r.prediction)
    )
    rows: Sequence[Outcome] = [own, *r.alternatives, *([r.addition] if r.addition else [])]
    text = (Path(__file__).parent / TEMPLATE).read_text(encoding="utf-8")
    return env.from_string(text).render(
        r=r,
        p=r.prediction,
        num=_num_text,
        summary=summary_line(r),
        sigma_png=_sigma_figure(r.prediction),
        track_png=_track_figure(r.prediction),
        rows=rows,
        addition_text=addition_text(r),
        observability_header=OBSERVABILITY_HEADER,
        observability_rows=observability_rows(r.prediction.observability, _predicted(r)),
    )


def _predicted(r: PlanResult) -> dict[str, str]:
    """Estimate name → its verdicts as predicted ("decidable (P = 0.97)" …)."""
    out: dict[str, list[str]] = {}
    for c in r.prediction.criteria:
        word = "decidable" if c.decidable else "not decidable"
        out.setdefault(c.criterion, []).append(
            f"{word} (P = {_num_text(c.decidable_probability, 2)})"
        )
    return {k: ", ".join(v) for k, v in out.items()}


def summary_line(r: PlanResult) -> str:
    p = r.prediction
    bad = [c.criterion for c in p.criteria if not c.decidable]
    if not bad:
        return f"Every criterion is predicted decidable ({len(p.criteria)} verdicts)."
    return f"Not decidable: {', '.join(bad)} ({len(bad)} of {len(p.criteria)} verdicts)."


def summary_text(r: PlanResult) -> str:
    """The terminal summary: one line per criterion, the confounds, the advice."""
    p = r.prediction
    lines = [f"plan: {r.name} ({p.duration_s / 60:.1f} min, {p.n_epochs} epochs)", ""]
    lines.append(
        f"{'criterion':<22}{'σ':>11}{'limit':>9}  {'unit':<7}{'P(decided)':>11}  decidable"
    )
    for c in p.criteria:
        lines.append(
            f"{c.criterion:<22}{_num_text(c.sigma, 3):>11}{_num_text(c.limit, 3):>9}  {c.unit:<7}"
            f"{_num_text(c.decidable_probability, 3):>11}  {'yes' if c.decidable else 'NO'}"
        )
    for cf in p.confounds:
        lines.append(f"confounded: {cf.a} ~ {cf.b} (ρ = {cf.correlation:+.3f})")
    if r.alternatives:
        lines += ["", "alternatives of the same duration:"]
        for o in r.alternatives:
            nd = [c.criterion for c in o.prediction.criteria if not c.decidable]
            lines.append(
                f"  {o.name:<20} {'all decidable' if not nd else 'not decidable: ' + ', '.join(nd)}"
            )
    if r.source == "plan":
        lines += ["", addition_text(r)]
    lines += ["", summary_line(r)]
    return "\n".join(lines)
