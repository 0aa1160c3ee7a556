"""``navcert process``: one flight end to end (ingest → align → estimate → report)."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from navcert.cli.values import parse_gains, parse_lever_arm
from navcert.pipeline import (
    INS_KINDS,
    MODELS,
    STAGES,
    VERTICAL_MODELS,
    ProcessOptions,
    process_flight,
    summary_text,
)


def _names(values: tuple[str, ...]) -> tuple[str, ...] | None:
    """Repeated and/or comma-separated names → one tuple (None: keep the format default)."""
    names = tuple(n.strip() for v in values for n in v.split(",") if n.strip())
    return names or None


class _StageBar:
    """Progress per stage on stderr (tqdm); none with --quiet."""

    def __init__(self, enabled: bool) -> None:
        self.bar = None
        if enabled:
            from navcert.cli.bars import Bar  # no monitor thread: the pipeline may fork

            self.bar = Bar(total=len(STAGES), file=sys.stderr, unit="stage", leave=False)

    def __call__(self, stage: str, state: str) -> None:
        if self.bar is None:
            return
        if state == "start":
            self.bar.set_description(stage)
        else:
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


@click.command("process")
@click.option(
    "--ins",
    "ins",
    required=True,
    type=click.Path(path_type=Path),
    help="INS log file (or ROS 2 bag folder).",
)
@click.option(
    "--gnss",
    type=click.Path(path_type=Path),
    default=None,
    help="Reference GNSS log, when not in the INS file.",
)
@click.option(
    "--config",
    type=click.Path(path_type=Path),
    default=None,
    help="Run configuration TOML: acceptance criteria, INS class, [estimator], [alignment], "
    "[reference], [roles] (navcert config init writes one; a criteria file is one). Default: "
    "navigation-grade INS, built-in settings. The flags below win over it.",
)
@click.option(
    "--out",
    "out",
    required=True,
    type=click.Path(path_type=Path),
    help="Output directory (written complete or not at all).",
)
@click.option(
    "--model",
    type=click.Choice(MODELS),
    default=None,
    help="Error model: auto (the default, [estimator] model) picks 3d when the log has attitude.",
)
@click.option(
    "--offset",
    type=float,
    default=None,
    help="Given INS → reference clock offset [s] instead of estimating it ([alignment] "
    "given_offset_s).",
)
@click.option(
    "--lever-arm",
    callback=parse_lever_arm,
    default=None,
    help="INS → GNSS antenna lever arm X,Y,Z [m], body FRD ([alignment] lever_arm_b_m).",
)
@click.option(
    "--ins-topic",
    multiple=True,
    help="Message type / topic of the INS (repeatable or comma-separated).",
)
@click.option(
    "--gnss-topic",
    multiple=True,
    help="Message type / topic of the reference (repeatable or comma-separated).",
)
@click.option(
    "--ins-kind",
    type=click.Choice(INS_KINDS),
    default=None,
    help="State the INS solution: free (unaided), corrected (the paper's loop) or fused "
    "(fuses the reference: unaided-INS criteria are then not applicable). Default: judged "
    "from the log's provenance and the data.",
)
@click.option(
    "--vertical",
    type=click.Choice(VERTICAL_MODELS),
    default=None,
    help="The INS's vertical channel for the 3-D model: identify (its loop gains by maximum "
    "likelihood from the flight; the default), loop (stated gains, or the 3rd-order loop of "
    "[vertical] baro_time_constant), free, gnss_height, baro. Wins over [vertical] model.",
)
@click.option(
    "--vertical-gains",
    callback=parse_gains,
    default=None,
    help="Stated vertical-loop gains K1,K2,K3 (δṙ_D −= k1 δr_D; δv̇_D += −k2 δr_D + a; "
    "ȧ = −k3 δr_D), e.g. 0.0283,4e-4,0 for a 2nd-order loop ω0 = 0.02 rad/s, ζ = 0.707.",
)
@click.option("--no-pdf", is_flag=True, help="Do not write report.pdf.")
@click.option("--quiet", "-q", is_flag=True, help="No progress bar.")
def process(
    ins: Path,
    gnss: Path | None,
    config: Path | None,
    out: Path,
    model: str | None,
    offset: float | None,
    lever_arm: tuple[float, float, float] | None,
    ins_topic: tuple[str, ...],
    gnss_topic: tuple[str, ...],
    ins_kind: str | None,
    vertical: str | None,
    vertical_gains: tuple[float, float, float] | None,
    no_pdf: bool,
    quiet: bool,
) -> None:
    """Judge one flight's INS against a reference and write its acceptance report.

    Writes OUT/report.html, report.pdf, report.json and estimate.parquet (all or none) and
    prints the estimates, the verdicts and the overall result.

    \b
    Exit status:
      0  the INS passes every criterion
      1  it fails at least one criterion
      2  could not decide (a verdict is inconclusive and none fails), or the
         criteria do not apply (a GNSS-fused INS solution: not_applicable),
         or the input is unusable / an error occurred (one line on stderr)
    """
    options = ProcessOptions(
        model=model,
        offset_s=offset,
        lever_arm_b_m=lever_arm,
        ins_topics=_names(ins_topic),
        gnss_topics=_names(gnss_topic),
        pdf=not no_pdf,
        ins_kind=ins_kind,
        vertical=vertical,
        vertical_gains=vertical_gains,
    )
    bar = _StageBar(enabled=not quiet)
    try:
        outcome = process_flight(ins, gnss, out, config_path=config, options=options, progress=bar)
    finally:
        bar.close()
    click.echo(summary_text(outcome.judged))
    click.echo(f"outputs: {out}")
    timing = ", ".join(f"{k} {v:.2f} s" for k, v in outcome.timings_s.items())
    click.echo(f"time: {timing}", err=True)
    sys.exit(outcome.exit_code)
