"""``report.json``: the machine-readable summary (schema ``navcert.report/1``).

The keys listed in :data:`REQUIRED_KEYS` are a contract that users' scripts rely on; more keys
may be added, none removed or renamed without a new schema name. Non-finite numbers are
written as ``null``. Units: ``estimates`` carry their own ``unit`` (angles in arcsec, rates
in deg/h, accelerations in ug); contributions are in m (position) and arcsec (tilt).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

from estimate import ModelFit, ObservabilityRow, SolutionJudgement, VerticalModel
from navbase.units import RAD_TO_ARCSEC
from report.build import Report, ShownEstimate
from report.ranking import Contribution

SCHEMA = "navcert.report/1"
REQUIRED_KEYS = (
    "schema",
    "inputs",
    "navcert_version",
    "config_sha256",
    "flight",
    "alignment",
    "estimates",
    "contributions",
    "consistency",
    "verdicts",
    "overall",
    "warnings",
)


def _num(x: float | None) -> float | None:
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _clean(obj: Any) -> Any:
    """Recursively replace non-finite floats by None (strict JSON) and names (StrEnums such as
    ``estimate.Source``) by their plain strings."""
    if isinstance(obj, float):
        return _num(obj)
    if isinstance(obj, str):
        return str(obj)
    if isinstance(obj, Mapping):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    return obj


def _estimate(e: ShownEstimate) -> dict[str, Any]:
    return {
        "value": e.value,
        "sigma": e.sigma,
        "unit": e.unit,
        "observability": e.observability,
        "description": e.description,
    }


def _contribution(c: Contribution) -> dict[str, Any]:
    scale = RAD_TO_ARCSEC if c.unit == "rad" else 1.0
    unit = "arcsec" if c.unit == "rad" else c.unit
    return {
        "source": c.source,
        "predicted": c.predicted * scale,
        "observed": None if c.observed is None else c.observed * scale,
        "observed_sigma": None if c.observed_sigma is None else c.observed_sigma * scale,
        "observed_from": c.observed_from,
        "unit": unit,
        "rank_predicted": c.rank_predicted,
        "rank_observed": c.rank_observed,
    }


def observability_json(o: ObservabilityRow) -> dict[str, Any]:
    """One ``observability[]`` row of report.json (and plan.json), non-finite numbers null."""
    row: dict[str, Any] = _clean(
        {
            "estimate": o.estimate,
            "observability": o.observability,
            "weak": o.weak,
            "confounds": [
                {"with": p.name, "correlation": p.correlation, "confounded": p.confounded}
                for p in o.partners
            ],
            "remedy": o.remedy,
            "patterns": list(o.patterns),
        }
    )
    return row


def _solution(s: SolutionJudgement | None) -> dict[str, Any] | None:
    if s is None:
        return None
    return {
        "kind": str(s.kind),
        "decided_by": s.decided_by,
        "reasons": list(s.reasons),
        "evidence": dict(s.evidence),
    }


def _fit(fit: ModelFit | None, source: str) -> dict[str, Any] | None:
    if fit is None:
        return None
    thresholds = fit.thresholds
    return {
        "variance_factor": fit.variance_factor,
        "tolerance": fit.tolerance,
        "sigma_scale": max(1.0, fit.sigma_scale),
        "by_component": dict(fit.by_component),
        "window_s": fit.window_s,
        "window_factors": list(fit.window_factors),
        "gated_fraction": fit.gated_fraction,
        "excursions": dict(fit.excursions),
        "fits": fit.fits,
        "reasons": list(fit.reasons),
        "thresholds": dict(thresholds),
        "source": source,
    }


def _vertical(v: VerticalModel | None) -> dict[str, Any] | None:
    if v is None:
        return None
    return {
        "kind": v.kind,
        "k1_per_s": v.k1_per_s,
        "k2_per_s2": v.k2_per_s2,
        "k3_per_s3": v.k3_per_s3,
        "sigma_k1_per_s": v.sigma_k1_per_s,
        "sigma_k2_per_s2": v.sigma_k2_per_s2,
        "sigma_k3_per_s3": v.sigma_k3_per_s3,
        "decided_by": v.decided_by,
        "identifiable": v.identifiable,
        "description": v.description,
    }


def report_dict(r: Report) -> dict[str, Any]:
    """The report.json content as a plain dict (see the module docstring and docs/report.md)."""
    ck = r.clock
    cons = r.consistency
    d: dict[str, Any] = {
        "schema": SCHEMA,
        "inputs": [
            {
                "path": i.path,
                "sha256": i.sha256,
                "format": i.format,
                "role": i.role,
                "size_bytes": i.size_bytes,
            }
            for i in r.inputs
        ],
        "navcert_version": r.navcert_version,
        "kalman_kernels": r.kalman_kernels,
        "config_sha256": r.config_sha256 or r.criteria.sha256,
        "config": {
            "path": r.criteria.path,
            "file_sha256": r.criteria.sha256,
            "name": r.criteria.name,
            "confidence": r.criteria.confidence,
            "k_sigma": r.criteria.k,
            "require_consistent": r.criteria.require_consistent,
            "ins_class": dict(r.criteria.ins_given),
            "loop": r.criteria.loop.kind,
            "ins_kind": r.criteria.solution.stated,
            "solution_thresholds": r.criteria.solution.thresholds(),
            "resolved": dict(r.run_config),
        },
        "flight": {
            "start_gps_s": r.flight_start_gps_s,
            "duration_s": r.duration_s,
            "n_epochs": r.n_epochs,
            "n_valid_epochs": r.n_valid,
            "mean_ground_speed_mps": r.mean_speed_mps,
        },
        "alignment": {
            "ins_to_reference_offset_s": ck.offset_s,
            "sigma_s": ck.sigma_offset_s,
            "drift_ppm": ck.drift_ppm,
            "sigma_drift_ppm": ck.sigma_drift_ppm,
            "method": ck.method,
            "ambiguity": ck.ambiguity,
            "t_mid_gps_s": ck.t_mid_gps_ns / 1e9,
            "gaps": [
                {
                    "start_gps_s": g.t_start_gps_ns / 1e9,
                    "end_gps_s": g.t_end_gps_ns / 1e9,
                    "reason": g.reason,
                }
                for g in r.gaps
            ],
            "rejected": dict(r.rejected),
        },
        "model": r.model,
        "headline_reason": r.headline_reason,
        "estimates": {n: _estimate(e) for n, e in r.estimates.items()},
        "derived": {n: _estimate(e) for n, e in r.derived.items()},
        "contributions": {
            "position": [_contribution(c) for c in r.ranking.position],
            "tilt": [_contribution(c) for c in r.ranking.tilt],
        },
        "ranking": {
            "statement": r.ranking.statement,
            "loop": r.ranking.loop,
            "speed_mps": r.ranking.speed_mps,
            "duration_s": r.ranking.duration_s,
            "observed_order_agrees": dict(r.ranking.agrees),
            "observed_first_two_separation_sigma": dict(r.ranking.resolved_sigma),
            "paper_conclusion_holds": {
                "predicted": r.ranking.paper_holds_predicted,
                "observed": r.ranking.paper_holds_observed,
            },
        },
        "consistency": {
            "nis_mean": cons.nis_mean,
            "dof": cons.dof,
            "n_updates": cons.n_updates,
            "lower": cons.lower,
            "upper": cons.upper,
            "verdict": cons.verdict,
            "outliers_rejected": cons.outliers_rejected,
            "gate_sigma": cons.gate_sigma,
        },
        "confounds": [
            {"a": c.a, "b": c.b, "correlation": c.correlation, "explanation": c.explanation}
            for c in r.confounds
        ],
        "residual_rms": dict(r.residual_rms),
        "observability": [observability_json(o) for o in r.observability],
        "verdicts": [
            {
                "criterion": v.criterion,
                "key": v.key,
                "value": v.value,
                "sigma": v.sigma,
                "limit": v.limit,
                "unit": v.unit,
                "result": v.result,
                "reason": v.reason,
                "sigma_stated": v.sigma_stated,
                "sigma_scale": v.sigma_scale,
            }
            for v in r.verdicts
        ],
        "overall": r.overall,
        "overall_reason": r.overall_reason,
        "solution": _solution(r.solution),
        "model_fit": _fit(r.fit, r.fit_source),
        "vertical_model": _vertical(r.vertical),
        "warnings": [{"stage": w.stage, "kind": w.kind, "message": w.message} for w in r.warnings],
        "created_utc": r.created_utc,
    }
    for name, est in r.other_models.items():
        d[f"{name}_model"] = {"estimates": {n: _estimate(e) for n, e in est.items()}}
    cleaned: dict[str, Any] = _clean(d)
    return cleaned


def report_json_bytes(r: Report) -> bytes:
    """report.json as UTF-8 bytes (strict JSON, indented)."""
    return (
        json.dumps(report_dict(r), indent=2, ensure_ascii=False, allow_nan=False) + "\n"
    ).encode()
