"""One flight end to end: ingest → align → estimate → report, as one function.

:func:`process_flight` is what ``navcert process`` and the batch runner call. It loads the
acceptance criteria first (a bad configuration fails before any log is read), runs each
stage (:mod:`navcert.stages`: ingest and align in a forked child where a second core is
allowed), and writes the output directory atomically (complete or absent). Every failure is a
:class:`~ingest.errors.NavcertError` (an unexpected exception inside a stage becomes a
:class:`PipelineError` naming the stage, unless ``NAVCERT_DEBUG`` is set in the environment).

Exit codes (:attr:`FlightOutcome.exit_code`): 0 the INS passes every criterion, 1 it fails at
least one, 2 no criterion fails but at least one is inconclusive or not applicable (a
GNSS-fused INS solution, judged against the GNSS it fuses); errors are exit 2 too (the command
line turns the raised NavcertError into one line on stderr).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from estimate import ModelChoice, SolutionKind, VerticalMode, choices
from navbase.cores import allowed, limit_malloc_arenas
from navbase.errors import NavcertError
from navcert import stages as front
from navcert.stages import PipelineError, Progress, stage

if TYPE_CHECKING:  # the report stage is imported when a flight is processed
    from report import Report

STAGES = ("ingest", "align", "estimate", "report")
#: the error models (estimate.ModelChoice)
MODELS: tuple[str, ...] = choices(ModelChoice)
#: what the user may state the INS solution to be (estimate.SolutionKind)
INS_KINDS: tuple[str, ...] = choices(SolutionKind)
#: the 3-D model's vertical channel (estimate.SmootherOptions.vertical, estimate.VerticalMode)
VERTICAL_MODELS: tuple[str, ...] = choices(VerticalMode)


@dataclass(frozen=True, slots=True)
class ProcessOptions:
    """How to process a flight: the run configuration and the command line's overrides.

    ``config``: a resolved run configuration (:class:`navcert.config.RunConfig`; None: the
    file ``process_flight`` is given, else the built-in one). Every other field but ``pdf``
    overrides the configuration when not None, as the flag of the same name does: ``model``
    (``--model``, ``[estimator] model``), ``offset_s`` [s] (``--offset``, ``[alignment]
    given_offset_s``), ``lever_arm_b_m`` [m] body FRD (``--lever-arm``), ``ins_topics`` /
    ``gnss_topics`` (``--ins-topic`` / ``--gnss-topic``, ``[roles]``; empty keeps the
    configuration's), ``ins_kind`` (``--ins-kind``, ``[solution] kind``), ``vertical`` and
    ``vertical_gains`` (k1 [1/s], k2 [1/s²], k3 [1/s³]) (``--vertical``, ``--vertical-gains``,
    ``[vertical]``).
    """

    model: str | None = None
    offset_s: float | None = None  # user-given INS → reference clock offset [s]
    lever_arm_b_m: tuple[float, float, float] | None = None  # INS → antenna, body FRD [m]
    ins_topics: tuple[str, ...] | None = None
    gnss_topics: tuple[str, ...] | None = None
    pdf: bool = True
    ins_kind: str | None = None
    vertical: str | None = None
    vertical_gains: tuple[float, float, float] | None = None
    config: Any = None  # navcert.config.RunConfig | None (imported lazily)

    def patch(self) -> dict[str, Any]:
        """The overrides as a partial run configuration (:func:`navcert.config.flag_patch`)."""
        from navcert.config import flag_patch

        return flag_patch(
            model=self.model,
            offset_s=self.offset_s,
            lever_arm_b_m=self.lever_arm_b_m,
            ins_topics=self.ins_topics,
            gnss_topics=self.gnss_topics,
            ins_kind=self.ins_kind,
            vertical=self.vertical,
            vertical_gains=self.vertical_gains,
        )


@dataclass(frozen=True)
class FlightOutcome:
    """The result of one flight: verdict, exit code, report.json content (``report``, what
    the batch records), the typed :class:`~report.Report` it was written from (``judged``,
    what the shell prints: :func:`summary_text`), files, timings [s] per stage."""

    overall: str  # "pass" | "fail" | "inconclusive" | "not_applicable"
    exit_code: int
    report: dict[str, Any]
    judged: Report
    outputs: tuple[Path, ...]
    timings_s: Mapping[str, float] = field(default_factory=dict)


def _same(a: str | Path, b: str | Path) -> bool:
    try:
        return Path(a).resolve() == Path(b).resolve()
    except OSError:
        return str(a) == str(b)


def _version() -> str:
    """navcert's version, looked up when a report is made (not when this module is imported)."""
    import navcert

    return str(navcert.__version__)


def _input_roles(paths: Mapping[str, Path], sources: Any) -> dict[str, str]:
    roles: dict[str, str] = {}
    for s in sources:
        for role, p in paths.items():
            if _same(s.path, p):
                roles[s.path] = role
    return roles


def process_flight(
    ins_path: Path | str,
    gnss_path: Path | str | None,
    out_dir: Path | str,
    config_path: Path | str | None = None,
    options: ProcessOptions = ProcessOptions(),
    progress: Progress | None = None,
) -> FlightOutcome:
    """Process one flight into ``out_dir`` (report.html/.pdf/.json, estimate.parquet).

    ``gnss_path`` None (or the INS file itself): the reference is read from the INS file.
    With more than one core allowed (:mod:`navbase.cores`) the estimate and report stages use
    threads and a forked child, and the process's threads are set to share one glibc malloc
    arena (:func:`navbase.cores.limit_malloc_arenas`, process-wide).
    Raises NavcertError (ConfigError, IngestError, AlignmentError, EstimationError,
    ReportError, PipelineError) and then writes nothing.
    """
    timings: dict[str, float] = {}
    cfg = run_config(config_path, options)
    if allowed() > 1:  # the estimate stage's threads share one arena: freed memory is reused
        limit_malloc_arenas(1)
    criteria = cfg.criteria
    ins_path = Path(ins_path)
    two_files = gnss_path is not None and not _same(ins_path, gnss_path)
    label = f"{ins_path} + {gnss_path}" if two_files else str(ins_path)

    done = front.run_front(
        lambda report_to: front.ingest_align(cfg, ins_path, gnss_path, two_files, label, report_to),
        progress,
        lambda: front.preload(options.pdf),
    )
    pair, sources, ingest_warnings, paths = done.pair, done.sources, done.warnings, done.paths
    timings.update(done.timings_s)

    with stage("estimate", timings, progress, label):
        from estimate import run

        est = run(pair, model=cfg.model, options=cfg.estimator, solution=criteria.solution)

    with stage("report", timings, progress, label):
        from report import EXIT_CODES, build_report, inputs_from_sources, report_dict, write_outputs

        report = build_report(
            pair,
            est.headline,
            est.by_model,
            criteria,
            headline_reason=est.reason,
            inputs=inputs_from_sources(sources, _input_roles(paths, sources)),
            ingest_warnings=ingest_warnings,
            navcert_version=_version(),
            run_config=cfg.document,
            config_sha256=cfg.sha256,
        )
        outputs = write_outputs(report, out_dir, pdf=options.pdf)
        content = report_dict(report)
    return FlightOutcome(
        overall=report.overall,
        exit_code=EXIT_CODES[report.overall],
        report=content,
        judged=report,
        outputs=tuple(outputs),
        timings_s=timings,
    )


def run_config(config_path: Path | str | None, options: ProcessOptions) -> Any:
    """The resolved run configuration of a flight (a :class:`navcert.config.RunConfig`).

    ``options.config`` (else the file ``config_path``, else the built-in configuration) with
    the overrides of ``options`` on top. Raises ConfigError naming the file and the key.
    """
    from navcert.config import apply_patches, load_run_config

    patches = [("command line", options.patch())]
    if options.config is None:
        return load_run_config(config_path, patches=patches)
    if config_path is not None:
        raise NavcertError("give either a configuration file or a resolved configuration")
    return apply_patches(options.config, patches)


def smoother_options(criteria: Any, options: ProcessOptions) -> Any:
    """The estimator's settings: the defaults, then the criteria file's ``[vertical]``, then the
    command line (``--vertical``, ``--vertical-gains``). Returns a SmootherOptions.

    Stated gains mean a stated loop (``"loop"``) unless the model says ``"gnss_height"``.
    """
    from estimate import SmootherOptions

    spec = criteria.vertical
    model = options.vertical or spec.model
    gains = options.vertical_gains if options.vertical_gains is not None else spec.gains
    if model is not None and model not in VERTICAL_MODELS:
        raise NavcertError(
            f"unknown vertical model {model!r}; choose one of {', '.join(VERTICAL_MODELS)}"
        )
    if gains is not None:
        if len(gains) != 3 or min(gains) < 0.0:
            raise NavcertError(
                f"vertical gains must be three non-negative numbers k1,k2,k3; got {gains}"
            )
        if model in (None, VerticalMode.IDENTIFY):
            model = VerticalMode.LOOP
        elif model in (VerticalMode.FREE, VerticalMode.BARO):
            raise NavcertError(f"vertical model {model!r} takes no loop gains")
    fields: dict[str, Any] = {}
    if model is not None:
        fields["vertical"] = VerticalMode(model)
    if gains is not None:
        fields["vertical_gains"] = tuple(float(g) for g in gains)
    if spec.baro_time_constant_s is not None:
        fields["baro_time_constant_s"] = spec.baro_time_constant_s
    return SmootherOptions(**fields)


def summary_text(r: Report) -> str:
    """A short plain-text summary of a judged flight: estimates, verdicts, overall (numbers in
    the report's units; a missing or non-finite one shows as "—")."""

    def f(x: float | None, digits: int = 4) -> str:
        return "—" if x is None or not math.isfinite(x) else f"{x:.{digits}g}"

    lines = [f"model: {r.model} ({r.headline_reason})"]
    if r.solution is not None:
        lines.append(f"INS solution: {r.solution.kind} (decided by {r.solution.decided_by})")
    if r.fit is not None:
        fit = r.fit
        lines.append(
            f"model fit: variance factor {f(fit.variance_factor, 3)} (tolerance "
            f"{f(fit.tolerance, 3)}), σ ×{f(max(1.0, fit.sigma_scale), 3)}, "
            f"{'fits' if fit.fits else 'DOES NOT FIT'}"
        )
    lines.append("")
    lines.append(f"{'estimate':<24}{'value':>12}   {'σ':>10}  unit")
    for name, e in r.estimates.items():
        lines.append(f"{name:<24}{f(e.value):>12} ± {f(e.sigma, 3):>10}  {e.unit}")
    lines += ["", f"{'criterion':<24}{'value':>12}   {'σ':>10}  {'limit':>8}  {'unit':<7} result"]
    for v in r.verdicts:
        lines.append(
            f"{v.criterion:<24}{f(v.value):>12} ± {f(v.sigma, 3):>10}  "
            f"{f(v.limit, 3):>8}  {v.unit:<7} {v.result.upper()}"
        )

    def yes_no(x: bool | None) -> str:
        return "n/a" if x is None else ("yes" if x else "no")

    lines += [
        "",
        "gyro drift dominates both position and tilt error (the paper's conclusion): "
        f"predicted {yes_no(r.ranking.paper_holds_predicted)}, "
        f"observed {yes_no(r.ranking.paper_holds_observed)}",
    ]
    lines += ["", f"warnings: {len(r.warnings)}", f"overall: {r.overall.upper()}"]
    if r.overall_reason:
        lines.append(f"  {r.overall_reason}")
    return "\n".join(lines)


__all__ = [
    "INS_KINDS",
    "MODELS",
    "STAGES",
    "VERTICAL_MODELS",
    "FlightOutcome",
    "PipelineError",
    "ProcessOptions",
    "Progress",
    "process_flight",
    "run_config",
    "smoother_options",
    "summary_text",
]
