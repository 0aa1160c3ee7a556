"""The trust evidence a report shows before its verdicts: INS solution kind, model fit, vertical
channel model; and the observability table (``estimate.observability``: why a verdict is
inconclusive and what would have decided it). One place computes the rows, so the HTML and the
PDF show the same numbers.

:func:`fit_of` is the :class:`~estimate.result.ModelFit` the verdicts use: the estimator's
when it computed one, else one derived from the mean NIS (variance factor = mean NIS / dof,
σ scale max(1, √factor), tolerance :data:`FALLBACK_TOLERANCE`; whether the model fits is then
not judged). :func:`fit_warning` is the report's ``inconsistent`` warning: the factor above
its tolerance (not the χ² band of the mean NIS, which is ±1 % on a long flight and so is left
by any small unmodelled effect).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from estimate import (
    Estimate,
    ModelFit,
    ObservabilityRow,
    SolutionJudgement,
    VerticalModel,
    confounds_text,
)

#: variance-factor tolerance of the fallback fit (as estimate.options' fit default, 1.5)
FALLBACK_TOLERANCE = 1.5
FIT_FROM_MODEL = "model"
FIT_FROM_NIS = "mean NIS"

Rows = list[tuple[str, str]]


def fit_of(est: Estimate) -> tuple[ModelFit, str]:
    """The model fit of ``est`` and where it came from (:data:`FIT_FROM_MODEL` or
    :data:`FIT_FROM_NIS`)."""
    if est.fit is not None:
        return est.fit, FIT_FROM_MODEL
    c = est.consistency
    vf = c.nis_mean / c.dof if c.dof > 0 and math.isfinite(c.nis_mean) else math.nan
    scale = max(1.0, math.sqrt(vf)) if math.isfinite(vf) else 1.0
    fit = ModelFit(
        variance_factor=vf,
        tolerance=FALLBACK_TOLERANCE,
        sigma_scale=scale,
        gated_fraction=math.nan,
        reasons=(
            f"the {est.model} model computed no model-fit statistics: variance factor from "
            f"its mean NIS {c.nis_mean:.4g} / {c.dof} dof; whether the model fits is not judged",
        ),
    )
    return fit, FIT_FROM_NIS


def fit_warning(fit: ModelFit, model: str) -> str | None:
    """The ``inconsistent`` warning text when the variance factor exceeds its tolerance."""
    vf = fit.variance_factor
    if not (math.isfinite(vf) and vf > fit.tolerance):
        return None
    return (
        f"{model} model: variance factor {vf:.3g} (mean NIS / dof) exceeds the tolerance "
        f"{fit.tolerance:.3g}: the stated noise is optimistic; every verdict's σ is "
        f"multiplied by {max(1.0, fit.sigma_scale):.3g}"
    )


def _num(x: float, digits: int = 4) -> str:
    return f"{x:.{digits}g}" if math.isfinite(x) else "—"


def _pairs(m: Mapping[str, float], digits: int = 3) -> str:
    return ", ".join(f"{k} {_num(v, digits)}" for k, v in m.items()) or "—"


def solution_rows(s: SolutionJudgement | None) -> Rows:
    """(label, text) rows of the solution judgement (empty when not judged)."""
    if s is None:
        return []
    rows = [("kind", str(s.kind)), ("decided by", s.decided_by)]
    rows += [("reason", r) for r in s.reasons]
    ev = {k: v for k, v in s.evidence.items() if not k.startswith("limit_")}
    limits = {k.removeprefix("limit_"): v for k, v in s.evidence.items() if k.startswith("limit_")}
    if ev:
        rows.append(("data evidence", _pairs(ev, 4)))
    if limits:
        rows.append(("data-test thresholds", _pairs(limits, 4)))
    return rows


def fit_rows(fit: ModelFit, source: str) -> Rows:
    """(label, text) rows of the model-fit evidence."""
    thresholds = fit.thresholds
    rows = [
        (
            "fits the flight",
            ("yes" if fit.fits else "NO") + ("" if source == FIT_FROM_MODEL else " (not judged)"),
        ),
        (
            "variance factor (mean NIS / dof)",
            f"{_num(fit.variance_factor)} (tolerance {_num(fit.tolerance, 3)})",
        ),
        (
            "σ scale of the verdicts",
            f"{_num(max(1.0, fit.sigma_scale), 4)} = max(1, √factor), never below 1",
        ),
        ("share of components gated out", _num(fit.gated_fraction * 100.0, 3) + " %"),
        ("per component", _pairs(fit.by_component)),
    ]
    if fit.window_factors:
        wins = ", ".join(_num(w, 3) for w in fit.window_factors)
        rows.append((f"per {_num(fit.window_s, 4)} s window", wins))
    if fit.excursions:
        rows.append(("state excursions [σ of own random walk]", _pairs(fit.excursions)))
    if thresholds:
        rows.append(("thresholds", _pairs(thresholds)))
    rows += [("reason", r) for r in fit.reasons]
    rows.append(("from", "the estimator" if source == FIT_FROM_MODEL else source))
    return rows


def vertical_rows(v: VerticalModel | None) -> Rows:
    """(label, text) rows of the vertical-channel model (empty when not reported)."""
    if v is None:
        return []

    def gain(x: float, s: float, unit: str) -> str:
        return f"{_num(x)}" + (f" ± {_num(s, 2)}" if math.isfinite(s) else "") + f" {unit}"

    rows = [
        ("model", v.kind),
        (
            "gains",
            ", ".join(
                (
                    "k1 " + gain(v.k1_per_s, v.sigma_k1_per_s, "1/s"),
                    "k2 " + gain(v.k2_per_s2, v.sigma_k2_per_s2, "1/s²"),
                    "k3 " + gain(v.k3_per_s3, v.sigma_k3_per_s3, "1/s³"),
                )
            ),
        ),
        ("decided by", v.decided_by),
        ("identifiable from this flight", "yes" if v.identifiable else "no"),
    ]
    if v.description:
        rows.append(("description", v.description))
    return rows


OBSERVABILITY_HEADER = (
    "estimate",
    "verdict",
    "observability (σ post/prior)",
    "main confounds (ρ at the end)",
    "what would have separated it",
)


def observability_rows(
    rows: Sequence[ObservabilityRow], results: Mapping[str, str]
) -> list[tuple[str, str, str, str, str]]:
    """The observability table's rows for the HTML and the PDF; ``results``: estimate name →
    its verdicts' results ("inconclusive", "pass" …; "" when not judged)."""
    out = []
    for r in rows:
        obs = "—" if not math.isfinite(r.observability) else f"{r.observability:.3g}"
        if r.weak:
            obs += " (weak)"
        remedy = r.remedy
        if r.patterns:
            remedy += f" [navcert plan: {', '.join(r.patterns)}]"
        out.append((r.estimate, results.get(r.estimate, ""), obs, confounds_text(r), remedy))
    return out
