"""The :class:`Report`: everything a report shows, judged and traceable, built from the stages.

:func:`build_report` takes the aligned pair, the smoother's estimates (headline and every
model run), the parsed criteria and the input inventory, and computes the verdicts, the
ranking and the list of every warning raised on the way. Renderers (JSON, HTML, PDF) only
format a Report; they compute nothing of their own.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

import numpy as np

from align import AlignedPair, ClockRelation, Gap
from estimate import (
    Confound,
    Consistency,
    Estimate,
    Model,
    ModelFit,
    ObservabilityRow,
    SolutionJudgement,
    SolutionKind,
    Source,
    SourceEstimate,
    VerticalModel,
    kalman_kernels,
    observability_table,
)
from ingest import IngestWarning, SourceInfo
from report.criteria import RADIAL_ERROR_RATE, Criteria
from report.errors import ReportError
from report.quantity import UNITS, to_unit
from report.ranking import Ranking, rank_contributions
from report.sections import fit_of, fit_warning
from report.verdicts import (
    Measured,
    Verdict,
    evaluate,
    overall,
    overall_reason,
    radial_error_rate,
)

#: SI unit of an estimate -> the unit reports show it in
DISPLAY_UNIT: dict[str, str] = {"rad/s": "deg/h", "m/s2": "ug", "rad": "arcsec"}


@dataclass(frozen=True, slots=True)
class InputFile:
    path: str
    sha256: str
    format: str
    role: str  # "ins", "gnss", "ins+gnss" …
    size_bytes: int = 0


@dataclass(frozen=True, slots=True)
class ShownEstimate:
    """An estimate in its report unit (``value``, ``sigma`` in ``unit``) and its SI origin."""

    name: str
    value: float
    sigma: float
    unit: str
    value_si: float
    sigma_si: float
    unit_si: str
    observability: float = math.nan
    description: str = ""


@dataclass(frozen=True, slots=True)
class ReportWarning:
    stage: str  # "ingest" | "align" | "estimate" | "report"
    kind: str
    message: str

    def __str__(self) -> str:
        return f"{self.stage}: [{self.kind}] {self.message}"


@dataclass(frozen=True)
class Report:
    """A judged flight. Numbers for people are in ``ShownEstimate``/``Verdict`` units."""

    inputs: tuple[InputFile, ...]
    navcert_version: str
    criteria: Criteria
    flight_start_gps_s: float
    duration_s: float
    n_epochs: int
    n_valid: int
    mean_speed_mps: float
    clock: ClockRelation
    gaps: tuple[Gap, ...]
    rejected: Mapping[str, int]
    model: Model
    headline_reason: str
    estimates: Mapping[str, ShownEstimate]
    other_models: Mapping[Model, Mapping[str, ShownEstimate]]
    derived: Mapping[str, ShownEstimate]
    ranking: Ranking
    consistency: Consistency
    confounds: tuple[Confound, ...]
    residual_rms: Mapping[str, float]
    verdicts: tuple[Verdict, ...]
    overall: str
    warnings: tuple[ReportWarning, ...]
    pair: AlignedPair
    estimate: Estimate
    by_model: Mapping[Model, Estimate] = field(default_factory=dict)
    created_utc: str = ""
    #: the kind of INS solution judged before the verdicts (None: not judged)
    solution: SolutionJudgement | None = None
    #: the model fit the verdicts used, and where it came from (report.sections.fit_of)
    fit: ModelFit | None = None
    fit_source: str = ""
    #: the headline model's vertical-channel model (3-D model), None when not reported
    vertical: VerticalModel | None = None
    #: why the overall result is what it is (one sentence)
    overall_reason: str = ""
    #: the resolved run configuration in its file's form (navcert.config.RunConfig.document;
    #: empty: only the criteria are known) and the sha256 of its canonical JSON ("": the
    #: criteria file's bytes stand for it)
    run_config: Mapping[str, Any] = field(default_factory=dict)
    config_sha256: str = ""
    #: per estimate: observability, main confounds, what would have separated it
    #: (``estimate.observability``, the table ``navcert plan`` predicts)
    observability: tuple[ObservabilityRow, ...] = ()
    #: the set of compiled kernels the estimates were computed with (``estimate.kernels``:
    #: ``"c"`` or ``"numba"``; they agree to rounding), that of the process writing the report
    kalman_kernels: str = ""


def shown(e: SourceEstimate) -> ShownEstimate:
    """An SI SourceEstimate in its report unit (rad/s → deg/h, m/s² → µg, rad → arcsec,
    s/s → ppm)."""
    unit = DISPLAY_UNIT.get(e.unit, e.unit)
    if unit in UNITS and e.unit in DISPLAY_UNIT:
        value, sigma = to_unit(e.value, unit), to_unit(e.sigma, unit)
    elif e.unit == "s/s":  # clock drift: parts per million
        unit, value, sigma = "ppm", e.value * 1e6, e.sigma * 1e6
    else:
        value, sigma = e.value, e.sigma
    return ShownEstimate(
        e.name, value, sigma, unit, e.value, e.sigma, e.unit, e.observability, e.description
    )


def mean_ground_speed_mps(pair: AlignedPair) -> float:
    """Mean horizontal speed over valid epochs: reference velocity, else the INS's [m/s]."""
    for vel in (pair.ref_vel_ned_mps, pair.ins_vel_ned_mps):
        v = np.asarray(vel, dtype=np.float64)
        if v.ndim != 2 or v.shape[0] != len(pair):
            continue
        sp = np.hypot(v[:, 0], v[:, 1])
        ok = np.asarray(pair.valid, dtype=bool) & np.isfinite(sp)
        if ok.any():
            return float(np.mean(sp[ok]))
    return 0.0


def _ingest_warnings(ws: Sequence[IngestWarning]) -> list[ReportWarning]:
    return [ReportWarning("ingest", str(w.kind), str(w)) for w in ws]


def collect_warnings(
    pair: AlignedPair,
    by_model: Mapping[Model, Estimate],
    ingest_warnings: Sequence[IngestWarning] = (),
) -> list[ReportWarning]:
    """Every warning of ingest, align and each estimate run, in stage order, without repeats."""
    out = _ingest_warnings(ingest_warnings) + _ingest_warnings(pair.ingest_warnings)
    out += [ReportWarning("align", str(w.kind), str(w.message)) for w in pair.warnings]
    for name, est in by_model.items():
        out += [
            ReportWarning("estimate", str(w.kind), f"{name} model: {w.message}")
            for w in est.warnings
        ]
    seen: set[tuple[str, str, str]] = set()
    unique = []
    for w in out:
        key = (w.stage, w.kind, w.message)
        if key not in seen:
            seen.add(key)
            unique.append(w)
    return unique


def clock_warning(pair: AlignedPair) -> ReportWarning | None:
    """A warning when the clock relation's own uncertainty (``pair.sigma_time_s``, else from
    the offset and drift σ), times the speed, exceeds the
    reference's stated horizontal accuracy somewhere in the flight: the smoother takes the
    time base as exact, so its σ would then be too small (the estimates may be biased)."""
    ck = pair.clock
    if not ck.uncertain or len(pair) < 2:  # estimated, or the nominal relation of two clocks
        return None
    sd = ck.sigma_drift_ppm if math.isfinite(ck.sigma_drift_ppm) else 0.0
    if pair.sigma_time_s is not None and len(pair.sigma_time_s) == len(pair):
        sigma_t = np.nan_to_num(np.asarray(pair.sigma_time_s, dtype=np.float64), nan=0.0)
    else:
        t_s = np.asarray(pair.t_gps_ns - ck.t_mid_gps_ns, dtype=np.float64) / 1e9
        sigma_t = np.hypot(ck.sigma_offset_s, sd * 1e-6 * t_s)  # (n,) s
    v = np.asarray(pair.ref_vel_ned_mps, dtype=np.float64)
    speed = np.hypot(v[:, 0], v[:, 1]) if v.ndim == 2 else np.zeros(len(pair))
    if not np.isfinite(speed).any():
        speed = np.full(len(pair), mean_ground_speed_mps(pair))
    along_m = np.nan_to_num(speed, nan=0.0) * sigma_t
    ref_m = np.nanmedian(pair.sigma_pos_ned_m[:, 0]) if len(pair) else math.nan
    worst = float(np.max(along_m))
    if not math.isfinite(ref_m) or worst <= ref_m:
        return None
    return ReportWarning(
        "report",
        "clock_uncertainty",
        f"the estimated clock relation (offset σ {ck.sigma_offset_s * 1e3:.2g} ms, drift σ "
        f"{sd:.2g} ppm) leaves up to {worst:.2g} m of along-track timing uncertainty, more "
        f"than the reference's {ref_m:.2g} m: the estimates' σ do not include it and may be "
        "too small (a given --offset or a longer flight helps)",
    )


def inputs_from_sources(
    sources: Sequence[SourceInfo], roles: Mapping[str, str] | None = None
) -> tuple[InputFile, ...]:
    """Input files; ``roles`` (path → role) wins over the roles the reader recorded."""
    out = []
    for s in sources:
        role = (roles or {}).get(s.path) or "+".join(sorted(s.roles)) or "unknown"
        out.append(InputFile(s.path, s.sha256, s.format, role, s.size_bytes))
    return tuple(out)


def build_report(
    pair: AlignedPair,
    headline: Estimate,
    by_model: Mapping[Model, Estimate],
    criteria: Criteria,
    *,
    headline_reason: str = "",
    inputs: Sequence[InputFile] = (),
    ingest_warnings: Sequence[IngestWarning] = (),
    navcert_version: str = "",
    run_config: Mapping[str, Any] | None = None,
    config_sha256: str = "",
) -> Report:
    """Judge a flight: verdicts, ranking and traceability from the stages' results.

    ``run_config``/``config_sha256``: the resolved run configuration and its hash, recorded
    in report.json's ``config.resolved`` and ``config_sha256``."""
    if len(pair) < 2:
        raise ReportError(f"aligned pair has {len(pair)} epoch(s); a report needs at least 2")
    runs = dict(by_model) or {headline.model: headline}
    warnings = collect_warnings(pair, runs, ingest_warnings)
    measured = {n: Measured(e.value, e.sigma) for n, e in headline.sources.items()}
    t = pair.t_s
    for c in criteria.criteria:
        if c.key != RADIAL_ERROR_RATE:
            continue
        m = radial_error_rate(
            t,
            pair.dpos_ned_m[:, :2],
            pair.sigma_pos_ned_m[:, :2],
            pair.valid,
            percentile=c.percentile,
            min_time_s=c.min_time_s,
        )
        if m is None:
            warnings.append(
                ReportWarning(
                    "report",
                    "short_flight",
                    f"radial error rate not judged: no valid epoch after {c.min_time_s:g} s "
                    f"(flight {pair.duration_s:.0f} s)",
                )
            )
        else:
            measured[RADIAL_ERROR_RATE] = m
    # the 3-D model estimates the residual clock error itself when align estimated the clock
    modelled = Source.CLOCK_OFFSET_RESIDUAL in headline.sources
    w_clock = None if modelled else clock_warning(pair)
    if w_clock is not None:
        warnings.append(w_clock)
    sol = headline.solution
    if sol is not None and sol.kind == SolutionKind.CORRECTED and criteria.loop.kind == "free":
        warnings.append(
            ReportWarning(
                "report",
                "solution_kind",
                "the INS solution is corrected (the paper's loop), but the criteria's [loop] "
                "is free inertial: the predicted contributions assume an unaided INS, and the "
                f"{headline.model} model's horizontal channels are free inertial; give the "
                "loop's gains in [loop] (kind = 'gains' or 'designed')",
            )
        )
    fit, fit_source = fit_of(headline)
    w_fit = fit_warning(fit, headline.model)
    # consistent: the variance factor within its tolerance (require_consistent uses it)
    consistent = w_fit is None and fit.fits
    if w_fit is not None:
        warnings.append(ReportWarning("report", "inconsistent", w_fit))
    verdicts = evaluate(
        criteria,
        measured,
        model=headline.model,
        consistent=consistent,
        solution=headline.solution,
        fit=fit,
    )
    speed = mean_ground_speed_mps(pair)
    ranking = rank_contributions(
        headline.sources,
        criteria.ins_sigmas_si,
        criteria.loop,
        speed_mps=speed,
        duration_s=pair.duration_s,
    )
    other = {
        name: {n: shown(e) for n, e in est.sources.items()}
        for name, est in runs.items()
        if est is not headline
    }
    return Report(
        inputs=tuple(inputs),
        navcert_version=navcert_version,
        kalman_kernels=kalman_kernels(),
        criteria=criteria,
        flight_start_gps_s=float(pair.t_gps_ns[0]) / 1e9,
        duration_s=pair.duration_s,
        n_epochs=len(pair),
        n_valid=int(np.count_nonzero(pair.valid)),
        mean_speed_mps=speed,
        clock=pair.clock,
        gaps=tuple(pair.gaps),
        rejected=dict(pair.rejected),
        model=headline.model,
        headline_reason=headline_reason,
        estimates={n: shown(e) for n, e in headline.sources.items()},
        other_models=other,
        derived={n: shown(e) for n, e in headline.derived.items()},
        ranking=ranking,
        consistency=headline.consistency,
        confounds=tuple(headline.confounds),
        residual_rms=dict(headline.residual_rms),
        verdicts=tuple(verdicts),
        overall=overall(verdicts),
        warnings=tuple(warnings),
        pair=pair,
        estimate=headline,
        by_model=runs,
        created_utc=datetime.now(UTC).replace(microsecond=0).isoformat(),
        solution=headline.solution,
        fit=fit,
        fit_source=fit_source,
        vertical=headline.vertical,
        overall_reason=_overall_reason(verdicts, headline.solution, warnings),
        run_config=dict(run_config or {}),
        config_sha256=config_sha256,
        observability=observability_table(headline),
    )


def _overall_reason(
    verdicts: Sequence[Verdict], solution: SolutionJudgement | None, warnings: list[ReportWarning]
) -> str:
    """The overall reason; it says so when the user's statement of the INS kind overrode
    strong evidence (a ``solution_kind`` warning)."""
    text = overall_reason(verdicts, solution)
    against = [w for w in warnings if w.kind == "solution_kind"]
    if solution is not None and solution.decided_by == "user" and against:
        text += (
            f"; the INS was judged as {solution.kind} because the user stated it, against "
            f"{len(against)} piece(s) of evidence (see the solution_kind warnings)"
        )
    return text
